//! Attribute keys (one constant each) and their parsing into raw, unvalidated values.

use proc_macro2::Span;
use syn::meta::ParseNestedMeta;
use syn::punctuated::Punctuated;
use syn::spanned::Spanned;
use syn::{Attribute, Ident, LitInt, LitStr, Path, Token, Type};

use crate::valid::Ctxt;

/// `#[vertex(...)]` / `#[edge(...)]`: the attribute names.
pub const VERTEX: &str = "vertex";
/// See [`VERTEX`].
pub const EDGE: &str = "edge";

/// `dim = N`: tangent dimension (vertex) or error dimension (edge).
pub const DIM: &str = "dim";
/// `oplus = path`: the vertex update, `fn(&mut V<T>, &[T])`.
pub const OPLUS: &str = "oplus";
/// `vertices(A, B, ...)`: the edge's vertex types, in Jacobian column order.
pub const VERTICES: &str = "vertices";
/// `error = path`: the error function.
pub const ERROR: &str = "error";
/// `jacobian = "autodiff" | "autodiff-sparse" | "numeric" | "analytic"`.
pub const JACOBIAN: &str = "jacobian";
/// `jacobians = path`: the analytic Jacobian blocks (with `jacobian = "analytic"`).
pub const JACOBIANS: &str = "jacobians";
/// `crate = path` (or `crate = "path"`): where the core crate is, as seen from the user's
/// crate (`graphopt::core`, `::graphopt_core`, a renamed dependency); found from the user's
/// `Cargo.toml` when absent.
pub const CRATE: &str = "crate";
/// Field attribute `#[edge(ids)]`: the tuple of vertex handles.
pub const IDS: &str = "ids";
/// Field attribute `#[edge(measurement)]`.
pub const MEASUREMENT: &str = "measurement";
/// Field attribute `#[edge(information)]`: the information matrix `Ω`.
pub const INFORMATION: &str = "information";

/// Keys accepted in `#[vertex(...)]`.
pub const VERTEX_KEYS: &[&str] = &[DIM, OPLUS, CRATE];
/// Keys accepted in `#[edge(...)]` on the struct.
pub const EDGE_KEYS: &[&str] = &[VERTICES, DIM, ERROR, JACOBIAN, JACOBIANS, CRATE];
/// Keys accepted in `#[edge(...)]` on a field.
pub const FIELD_KEYS: &[&str] = &[IDS, MEASUREMENT, INFORMATION];

/// How an edge's Jacobian is obtained.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JacobianMode {
    /// Forward-mode dual numbers (default).
    AutoDiff,
    /// Forward-mode with block-sparse jets (`Jet<D, true>`: each vertex's lanes apart).
    SparseAutoDiff,
    /// Central differences (the core's default `linearize`).
    Numeric,
    /// User-supplied blocks.
    Analytic,
}

/// The raw contents of `#[vertex(...)]`.
#[derive(Default)]
pub struct VertexAttrs {
    /// `dim = N`.
    pub dim: Option<LitInt>,
    /// `oplus = path`.
    pub oplus: Option<Path>,
    /// `crate = path`.
    pub krate: Option<Path>,
}

/// The raw contents of `#[edge(...)]` on the struct.
#[derive(Default)]
pub struct EdgeAttrs {
    /// `vertices(...)` with the span of the key.
    pub vertices: Option<(Span, Vec<Type>)>,
    /// `dim = N`.
    pub dim: Option<LitInt>,
    /// `error = path`.
    pub error: Option<Path>,
    /// `jacobian = "..."` with the span of the literal.
    pub jacobian: Option<(JacobianMode, Span)>,
    /// `jacobians = path`.
    pub jacobians: Option<Path>,
    /// `crate = path`.
    pub krate: Option<Path>,
}

/// The role a field attribute gives a field.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FieldRole {
    /// `#[edge(ids)]`.
    Ids,
    /// `#[edge(measurement)]`.
    Measurement,
    /// `#[edge(information)]`.
    Information,
}

/// The closest known key to a misspelled one, if it is close enough to suggest.
fn suggest(key: &str, known: &[&'static str]) -> Option<&'static str> {
    fn dist(a: &str, b: &str) -> usize {
        let b: Vec<char> = b.chars().collect();
        let mut prev: Vec<usize> = (0..=b.len()).collect();
        for (i, ca) in a.chars().enumerate() {
            let mut cur = vec![i + 1];
            for (j, cb) in b.iter().enumerate() {
                let sub = prev[j] + usize::from(ca != *cb);
                cur.push(sub.min(prev[j + 1] + 1).min(cur[j] + 1));
            }
            prev = cur;
        }
        prev[b.len()]
    }
    let best = *known.iter().min_by_key(|k| dist(key, k))?;
    (dist(key, best) <= 2.max(key.len() / 3)).then_some(best)
}

/// The error for a key not in `known`, spanned on the key.
fn unknown_key(meta: &ParseNestedMeta, attr: &str, known: &[&'static str]) -> syn::Error {
    let key = meta
        .path
        .get_ident()
        .map(Ident::to_string)
        .unwrap_or_else(|| {
            let p = &meta.path;
            quote::quote!(#p).to_string()
        });
    let list = known
        .iter()
        .map(|k| format!("`{k}`"))
        .collect::<Vec<_>>()
        .join(", ");
    let hint = match suggest(&key, known) {
        Some(s) => format!("; did you mean `{s}`?"),
        None => String::new(),
    };
    syn::Error::new(
        meta.path.span(),
        format!("unknown `{attr}` attribute `{key}`: expected one of {list}{hint}"),
    )
}

/// Records an unknown key and consumes its value (`= value` or `(...)`), so that the keys
/// after it are still parsed and checked.
fn skip_unknown(
    cx: &Ctxt,
    meta: &ParseNestedMeta,
    attr: &str,
    known: &[&'static str],
) -> syn::Result<()> {
    cx.syn_error(unknown_key(meta, attr, known));
    if meta.input.peek(Token![=]) {
        meta.value()?.parse::<syn::Expr>()?;
    } else if meta.input.peek(syn::token::Paren) {
        let _content;
        syn::parenthesized!(_content in meta.input);
    }
    Ok(())
}

/// The value of `crate = ...`: a path, or a string holding one (serde's spelling).
fn crate_path(meta: &ParseNestedMeta) -> syn::Result<Path> {
    let value = meta.value()?;
    if value.peek(LitStr) {
        let s: LitStr = value.parse()?;
        s.parse::<Path>().map_err(|_| {
            syn::Error::new(
                s.span(),
                format!(
                    "expected a path to the core crate, e.g. `graphopt::core`, found \"{}\"",
                    s.value()
                ),
            )
        })
    } else {
        Path::parse_mod_style(value)
    }
}

fn set_once<T>(cx: &Ctxt, slot: &mut Option<T>, value: T, meta: &ParseNestedMeta, key: &str) {
    if slot.is_some() {
        cx.error(meta.path.span(), format!("duplicate attribute key `{key}`"));
    } else {
        *slot = Some(value);
    }
}

/// Parses every `#[vertex(...)]` attribute.
pub fn vertex_attrs(cx: &Ctxt, attrs: &[Attribute]) -> VertexAttrs {
    let mut out = VertexAttrs::default();
    for attr in attrs.iter().filter(|a| a.path().is_ident(VERTEX)) {
        let r = attr.parse_nested_meta(|meta| {
            if meta.path.is_ident(DIM) {
                let v: LitInt = meta.value()?.parse()?;
                set_once(cx, &mut out.dim, v, &meta, DIM);
            } else if meta.path.is_ident(OPLUS) {
                let v: Path = meta.value()?.parse()?;
                set_once(cx, &mut out.oplus, v, &meta, OPLUS);
            } else if meta.path.is_ident(CRATE) {
                let v = crate_path(&meta)?;
                set_once(cx, &mut out.krate, v, &meta, CRATE);
            } else {
                skip_unknown(cx, &meta, VERTEX, VERTEX_KEYS)?;
            }
            Ok(())
        });
        if let Err(e) = r {
            cx.syn_error(e);
        }
    }
    out
}

/// Parses every `#[edge(...)]` attribute on the struct.
pub fn edge_attrs(cx: &Ctxt, attrs: &[Attribute]) -> EdgeAttrs {
    let mut out = EdgeAttrs::default();
    for attr in attrs.iter().filter(|a| a.path().is_ident(EDGE)) {
        let r = attr.parse_nested_meta(|meta| {
            if meta.path.is_ident(VERTICES) {
                let content;
                syn::parenthesized!(content in meta.input);
                let list = Punctuated::<Type, Token![,]>::parse_terminated(&content)?;
                let v = (meta.path.span(), list.into_iter().collect());
                set_once(cx, &mut out.vertices, v, &meta, VERTICES);
            } else if meta.path.is_ident(DIM) {
                let v: LitInt = meta.value()?.parse()?;
                set_once(cx, &mut out.dim, v, &meta, DIM);
            } else if meta.path.is_ident(ERROR) {
                let v: Path = meta.value()?.parse()?;
                set_once(cx, &mut out.error, v, &meta, ERROR);
            } else if meta.path.is_ident(JACOBIANS) {
                let v: Path = meta.value()?.parse()?;
                set_once(cx, &mut out.jacobians, v, &meta, JACOBIANS);
            } else if meta.path.is_ident(CRATE) {
                let v = crate_path(&meta)?;
                set_once(cx, &mut out.krate, v, &meta, CRATE);
            } else if meta.path.is_ident(JACOBIAN) {
                let s: LitStr = meta.value()?.parse()?;
                let mode = match s.value().as_str() {
                    "autodiff" => JacobianMode::AutoDiff,
                    "autodiff-sparse" => JacobianMode::SparseAutoDiff,
                    "numeric" => JacobianMode::Numeric,
                    "analytic" => JacobianMode::Analytic,
                    other => {
                        return Err(syn::Error::new(
                            s.span(),
                            format!(
                                "unknown Jacobian mode \"{other}\": expected \"autodiff\", \
                                 \"autodiff-sparse\", \"numeric\" or \"analytic\""
                            ),
                        ))
                    }
                };
                set_once(cx, &mut out.jacobian, (mode, s.span()), &meta, JACOBIAN);
            } else {
                skip_unknown(cx, &meta, EDGE, EDGE_KEYS)?;
            }
            Ok(())
        });
        if let Err(e) = r {
            cx.syn_error(e);
        }
    }
    out
}

/// Parses the `#[edge(...)]` attributes of one field into its roles, with their spans.
pub fn field_roles(cx: &Ctxt, attrs: &[Attribute]) -> Vec<(FieldRole, Span)> {
    let mut out = Vec::new();
    for attr in attrs.iter().filter(|a| a.path().is_ident(EDGE)) {
        let r = attr.parse_nested_meta(|meta| {
            let role = if meta.path.is_ident(IDS) {
                FieldRole::Ids
            } else if meta.path.is_ident(MEASUREMENT) {
                FieldRole::Measurement
            } else if meta.path.is_ident(INFORMATION) {
                FieldRole::Information
            } else {
                cx.unknown_field_key();
                return skip_unknown(cx, &meta, EDGE, FIELD_KEYS);
            };
            out.push((role, meta.path.span()));
            Ok(())
        });
        if let Err(e) = r {
            cx.syn_error(e);
        }
    }
    out
}
