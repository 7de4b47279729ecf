//! Semantic checks. Every mistake is recorded with a span on the offending token, and all of
//! them are reported at once (as serde's `Ctxt` does).

use std::cell::RefCell;

use proc_macro2::Span;
use quote::ToTokens;
use syn::spanned::Spanned;
use syn::{GenericArgument, GenericParam, Ident, LitInt, Path, PathArguments, Type};

use crate::ast::{EdgeInput, Field, VertexInput};
use crate::attr::{self, FieldRole, JacobianMode};

/// Most vertices an edge may connect: the core implements `VertexSet` for tuples up to six.
pub const MAX_VERTICES: usize = 6;

/// Collects errors.
#[derive(Default)]
pub struct Ctxt {
    errors: RefCell<Vec<syn::Error>>,
    unknown_field_key: std::cell::Cell<bool>,
}

impl Ctxt {
    /// Records an error at `span`.
    pub fn error(&self, span: Span, msg: impl std::fmt::Display) {
        self.errors.borrow_mut().push(syn::Error::new(span, msg));
    }
    /// Notes that a field attribute had an unknown key: a "missing field" error would then
    /// only repeat it.
    pub fn unknown_field_key(&self) {
        self.unknown_field_key.set(true);
    }
    /// Records a parse error.
    pub fn syn_error(&self, e: syn::Error) {
        self.errors.borrow_mut().push(e);
    }
    /// All recorded errors combined, or `Ok` if there were none.
    pub fn check(self) -> Result<(), syn::Error> {
        let mut it = self.errors.into_inner().into_iter();
        match it.next() {
            None => Ok(()),
            Some(mut first) => {
                for e in it {
                    first.combine(e);
                }
                Err(first)
            }
        }
    }
}

/// A checked vertex.
pub struct Vertex<'a> {
    /// `DIM`.
    pub dim: usize,
    /// The update function.
    pub oplus: &'a Path,
    /// The scalar type parameter, if the struct is generic over its scalar.
    pub scalar: Option<&'a Ident>,
}

fn dim(cx: &Ctxt, lit: Option<&LitInt>, what: &str, at: Span) -> Option<usize> {
    let Some(lit) = lit else {
        cx.error(at, format!("missing `dim = N` ({what}) in the attribute"));
        return None;
    };
    match lit.base10_parse::<usize>() {
        Ok(0) => {
            cx.error(lit.span(), format!("`dim` must be at least 1 ({what})"));
            None
        }
        Ok(n) => Some(n),
        Err(e) => {
            cx.syn_error(e);
            None
        }
    }
}

/// Checks a `#[derive(Vertex)]` input.
pub fn vertex<'a>(cx: &Ctxt, v: &'a VertexInput<'a>) -> Option<Vertex<'a>> {
    let at = v.ident().span();
    let d = dim(cx, v.attrs.dim.as_ref(), "the tangent dimension", at);
    let oplus = v.attrs.oplus.as_ref();
    if oplus.is_none() {
        cx.error(
            at,
            "missing `oplus = path` in `#[vertex(...)]`: a function `fn(&mut Self, &[f64])`, \
             generic over the scalar for autodiff (`fn<T: Real>(&mut Pose<T>, &[T])`)",
        );
    }
    let mut scalar = None;
    let mut bad = false;
    for p in &v.input.generics.params {
        match p {
            GenericParam::Type(t) if scalar.is_none() => scalar = Some(&t.ident),
            _ => {
                cx.error(
                    p.span(),
                    "a vertex may have one generic parameter only: its scalar type \
                     (`struct Pose<T = f64>`)",
                );
                bad = true;
            }
        }
    }
    if bad {
        return None;
    }
    Some(Vertex {
        dim: d?,
        oplus: oplus?,
        scalar,
    })
}

/// A checked edge.
pub struct Edge<'a> {
    /// Vertex types, in order.
    pub vertices: &'a [Type],
    /// Error dimension `E`.
    pub dim: usize,
    /// The error function.
    pub error: &'a Path,
    /// Jacobian mode.
    pub mode: JacobianMode,
    /// The analytic Jacobian function (with [`JacobianMode::Analytic`]).
    pub jacobians: Option<&'a Path>,
    /// `#[edge(ids)]`.
    pub ids: &'a Field<'a>,
    /// `#[edge(measurement)]`.
    pub measurement: &'a Field<'a>,
    /// `#[edge(information)]`.
    pub information: &'a Field<'a>,
}

/// `(rows, cols)` of an information type written as `SMatrix<f64, R, C>` or `MatrixN<f64>`
/// with literal sizes; `None` for any other spelling (then rustc checks the type).
fn matrix_shape(ty: &Type) -> Option<(usize, usize)> {
    let Type::Path(p) = ty else { return None };
    let seg = p.path.segments.last()?;
    let name = seg.ident.to_string();
    let PathArguments::AngleBracketed(args) = &seg.arguments else {
        return None;
    };
    let lits: Vec<Option<usize>> = args
        .args
        .iter()
        .map(|a| match a {
            GenericArgument::Const(syn::Expr::Lit(syn::ExprLit {
                lit: syn::Lit::Int(i),
                ..
            })) => i.base10_parse().ok(),
            GenericArgument::Const(syn::Expr::Block(b)) => {
                b.block.stmts.first().and_then(|s| match s {
                    syn::Stmt::Expr(
                        syn::Expr::Lit(syn::ExprLit {
                            lit: syn::Lit::Int(i),
                            ..
                        }),
                        None,
                    ) => i.base10_parse().ok(),
                    _ => None,
                })
            }
            _ => None,
        })
        .collect();
    match name.as_str() {
        "SMatrix" if lits.len() == 3 => Some((lits[1]?, lits[2]?)),
        _ => {
            let n: usize = name.strip_prefix("Matrix")?.parse().ok()?;
            (lits.len() == 1 && (1..=6).contains(&n)).then_some((n, n))
        }
    }
}

fn role_field<'a>(
    cx: &Ctxt,
    e: &'a EdgeInput<'a>,
    role: FieldRole,
    key: &str,
    what: &str,
) -> Option<&'a Field<'a>> {
    let with: Vec<(&Field, Span)> = e
        .fields
        .iter()
        .flat_map(|f| {
            f.roles
                .iter()
                .filter(move |(r, _)| *r == role)
                .map(move |(_, s)| (f, *s))
        })
        .collect();
    match with.as_slice() {
        [] if cx.unknown_field_key.get() => None,
        [] => {
            cx.error(
                e.input.ident.span(),
                format!("missing {what} field: mark one field with `#[edge({key})]`"),
            );
            None
        }
        [(f, _)] => Some(f),
        [_, rest @ ..] => {
            for (_, s) in rest {
                cx.error(
                    *s,
                    format!("duplicate `#[edge({key})]`: exactly one field holds the {what}"),
                );
            }
            None
        }
    }
}

/// Checks a `#[derive(Edge)]` input.
pub fn edge<'a>(cx: &Ctxt, e: &'a EdgeInput<'a>) -> Option<Edge<'a>> {
    let at = e.input.ident.span();
    let a = &e.attrs;
    if !e.input.generics.params.is_empty() {
        cx.error(
            e.input.generics.span(),
            "`#[derive(Edge)]` does not support generic edge structs",
        );
    }
    let vertices = match &a.vertices {
        None => {
            cx.error(
                at,
                "missing `vertices(...)` in `#[edge(...)]`: the vertex types, e.g. \
                 `#[edge(vertices(VertexSE2, VertexSE2))]`",
            );
            None
        }
        Some((span, list)) if list.is_empty() => {
            cx.error(*span, "an edge connects at least one vertex");
            None
        }
        Some((_, list)) if list.len() > MAX_VERTICES => {
            cx.error(
                list[MAX_VERTICES].span(),
                format!(
                    "an edge connects at most {MAX_VERTICES} vertices, found {}",
                    list.len()
                ),
            );
            None
        }
        Some((_, list)) => Some(list.as_slice()),
    };
    let d = dim(cx, a.dim.as_ref(), "the error dimension", at);
    if a.error.is_none() {
        cx.error(
            at,
            "missing `error = path` in `#[edge(...)]`: the error function, e.g. \
             `error = Self::residual`",
        );
    }
    let mode = a.jacobian.map_or(JacobianMode::AutoDiff, |(m, _)| m);
    match (mode, &a.jacobians) {
        (JacobianMode::Analytic, None) => cx.error(
            a.jacobian.map_or(at, |(_, s)| s),
            "`jacobian = \"analytic\"` needs `jacobians = path`: a function returning one \
             Jacobian block per vertex",
        ),
        (
            JacobianMode::AutoDiff | JacobianMode::SparseAutoDiff | JacobianMode::Numeric,
            Some(p),
        ) => cx.error(
            p.span(),
            "`jacobians = ...` is only used with `jacobian = \"analytic\"`",
        ),
        _ => {}
    }
    let ids = role_field(cx, e, FieldRole::Ids, attr::IDS, "vertex handles");
    let measurement = role_field(
        cx,
        e,
        FieldRole::Measurement,
        attr::MEASUREMENT,
        "measurement",
    );
    let information = role_field(
        cx,
        e,
        FieldRole::Information,
        attr::INFORMATION,
        "information matrix",
    );
    if let (Some(info), Some(d)) = (information, d) {
        if let Some((r, c)) = matrix_shape(info.ty) {
            if (r, c) != (d, d) {
                cx.error(
                    info.ty.span(),
                    format!(
                        "information matrix is {r}×{c} but the error has dimension {d}: \
                         expected `SMatrix<f64, {d}, {d}>` (found `{}`)",
                        info.ty.to_token_stream().to_string().replace(' ', "")
                    ),
                );
            }
        }
    }
    Some(Edge {
        vertices: vertices?,
        dim: d?,
        error: a.error.as_ref()?,
        mode,
        jacobians: a.jacobians.as_ref(),
        ids: ids?,
        measurement: measurement?,
        information: information?,
    })
}
