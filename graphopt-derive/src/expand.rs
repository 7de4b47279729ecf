//! Code generation. Everything emitted lives in `const _: () = { … };`, names the core by
//! the path [`krate::core_path`] resolves (absolute unless the user wrote otherwise) and is `#[automatically_derived]`; trait-bound obligations are spanned on
//! the user's tokens so a failure points at the offending type or function.

use proc_macro2::{Literal, Span, TokenStream, TokenTree};
use quote::{format_ident, quote, quote_spanned, ToTokens};
use syn::spanned::Spanned;
use syn::{DeriveInput, Ident, Index, Type};

use crate::ast::{EdgeInput, VertexInput};
use crate::attr::JacobianMode;
use crate::krate;
use crate::valid::{self, Ctxt};

/// `#[derive(Vertex)]`.
pub fn derive_vertex(input: &DeriveInput) -> Result<TokenStream, syn::Error> {
    let cx = Ctxt::default();
    let ast = VertexInput::from_ast(&cx, input);
    let checked = ast.as_ref().and_then(|a| valid::vertex(&cx, a));
    let krate = ast
        .as_ref()
        .map(|a| krate::core_path(&cx, a.attrs.krate.as_ref(), "Vertex"));
    cx.check()?;
    match (&ast, checked, krate) {
        (Some(ast), Some(v), Some(krate)) => Ok(vertex(ast, &v, &krate)),
        _ => Err(internal()),
    }
}

/// `#[derive(Edge)]`.
pub fn derive_edge(input: &DeriveInput) -> Result<TokenStream, syn::Error> {
    let cx = Ctxt::default();
    let ast = EdgeInput::from_ast(&cx, input);
    let checked = ast.as_ref().and_then(|a| valid::edge(&cx, a));
    let krate = ast
        .as_ref()
        .map(|a| krate::core_path(&cx, a.attrs.krate.as_ref(), "Edge"));
    cx.check()?;
    match (&ast, checked, krate) {
        (Some(ast), Some(e), Some(krate)) => Ok(edge(ast, &e, &krate)),
        _ => Err(internal()),
    }
}

/// Only reached if a check failed without recording why.
fn internal() -> syn::Error {
    syn::Error::new(
        proc_macro2::Span::call_site(),
        "graphopt-derive: invalid input rejected without a diagnostic",
    )
}

/// `tokens` with every span set to `span`: the core path inside `quote_spanned!` output, so
/// that an unmet bound is reported once, on the user's token, as with a literal path.
fn respan(tokens: &TokenStream, span: Span) -> TokenStream {
    tokens
        .clone()
        .into_iter()
        .map(|mut t| {
            if let TokenTree::Group(g) = &t {
                let mut inner = proc_macro2::Group::new(g.delimiter(), respan(&g.stream(), span));
                inner.set_span(span);
                t = TokenTree::Group(inner);
            } else {
                t.set_span(span);
            }
            t
        })
        .collect()
}

fn mentions(tokens: TokenStream, ident: &Ident) -> bool {
    tokens.into_iter().any(|t| match t {
        TokenTree::Ident(i) => i == *ident,
        TokenTree::Group(g) => mentions(g.stream(), ident),
        _ => false,
    })
}

fn vertex(ast: &VertexInput, v: &valid::Vertex, krate: &TokenStream) -> TokenStream {
    let ident = ast.ident();
    let dim = Literal::usize_unsuffixed(v.dim);
    let oplus = v.oplus;
    let Some(t) = v.scalar else {
        return quote! {
            const _: () = {
                #[automatically_derived]
                impl #krate::Vertex for #ident {
                    const DIM: usize = #dim;
                    #[inline]
                    fn oplus(&mut self, delta: &[f64]) {
                        #oplus(self, delta)
                    }
                }
            };
        };
    };
    let lifted = ast.fields.iter().map(|f| {
        let m = &f.member;
        let value = if mentions(f.ty.to_token_stream(), t) {
            let k = respan(krate, f.ty.span());
            quote_spanned!(f.ty.span()=> #k::Lift::lift::<__S>(&self.#m))
        } else {
            quote_spanned!(f.ty.span()=> ::core::clone::Clone::clone(&self.#m))
        };
        quote!(#m: #value)
    });
    quote! {
        const _: () = {
            #[automatically_derived]
            impl #krate::Vertex for #ident<f64> {
                const DIM: usize = #dim;
                #[inline]
                fn oplus(&mut self, delta: &[f64]) {
                    #oplus(self, delta)
                }
            }
            #[automatically_derived]
            impl #krate::Lift for #ident<f64> {
                type Lifted<__S: #krate::Real> = #ident<__S>;
                #[inline]
                fn lift<__S: #krate::Real>(&self) -> #ident<__S> {
                    #ident { #(#lifted,)* }
                }
            }
            #[automatically_derived]
            impl #krate::AutoDiffVertex for #ident<f64> {
                #[inline(always)]
                fn as_lifted(&self) -> &#ident<f64> {
                    self
                }
                #[inline]
                fn oplus_lifted<__S: #krate::Real>(
                    x: &mut <Self as #krate::Lift>::Lifted<__S>,
                    delta: &[__S],
                ) {
                    #oplus(x, delta)
                }
            }
        };
    }
}

fn edge(ast: &EdgeInput, e: &valid::Edge, krate: &TokenStream) -> TokenStream {
    let ident = &ast.input.ident;
    let vt: &[Type] = e.vertices;
    let n = vt.len();
    let idx: Vec<Index> = (0..n).map(Index::from).collect();
    let dk: Vec<Ident> = (0..n).map(|k| format_ident!("__GRAPHOPT_D{}", k)).collect();
    let ok: Vec<Ident> = (0..n).map(|k| format_ident!("__GRAPHOPT_O{}", k)).collect();
    let vk: Vec<Ident> = (0..n).map(|k| format_ident!("__v{}", k)).collect();
    let jk: Vec<Ident> = (0..n).map(|k| format_ident!("__j{}", k)).collect();
    let ed = Literal::usize_unsuffixed(e.dim);
    let dims = vt.iter().zip(&dk).map(|(ty, d)| {
        let k = respan(krate, ty.span());
        quote_spanned! {ty.span()=>
            const #d: usize = <#ty as #k::Vertex>::DIM;
        }
    });
    let offsets = (0..n).map(|k| {
        let o = &ok[k];
        let prev = &dk[..k];
        quote!(const #o: usize = 0 #(+ #prev)*;)
    });
    let vs = quote!((#(#vt,)*));
    let na = quote!(#krate::nalgebra);
    let error = e.error;
    let (ids, info, meas) = (e.ids, e.information, e.measurement);
    let (ids_m, info_m, meas_m, meas_ty) = (&ids.member, &info.member, &meas.member, meas.ty);
    let ids_body = quote_spanned!(ids.ty.span()=> self.#ids_m);
    let info_body = quote_spanned!(info.ty.span()=> &self.#info_m);
    let f64_args: Vec<TokenStream> = vt
        .iter()
        .zip(&idx)
        .map(|(ty, i)| match e.mode {
            JacobianMode::AutoDiff | JacobianMode::SparseAutoDiff => {
                let k = respan(krate, ty.span());
                quote_spanned! {ty.span()=>
                    <#ty as #k::AutoDiffVertex>::as_lifted(x.#i)
                }
            }
            _ => quote!(x.#i),
        })
        .collect();
    let error_call = quote_spanned! {error.span()=>
        let __e: #na::SVector<f64, #ed> = #error(self, #(#f64_args),*);
    };
    let linearize = match e.mode {
        JacobianMode::Numeric => quote!(),
        JacobianMode::AutoDiff | JacobianMode::SparseAutoDiff => {
            let sparse = e.mode == JacobianMode::SparseAutoDiff;
            let lifts = vt.iter().zip(&idx).enumerate().map(|(k, (ty, i))| {
                let (v, d, o) = (&vk[k], &dk[k], &ok[k]);
                let kr = respan(krate, ty.span());
                quote_spanned! {ty.span()=>
                    let #v = #kr::autodiff::lift_perturbed::<
                        #ty, __GRAPHOPT_D, #d, #sparse
                    >(x.#i, #o);
                }
            });
            let kr = respan(krate, error.span());
            let call = quote_spanned! {error.span()=>
                let __e: #na::SVector<#kr::Jet<__GRAPHOPT_D, #sparse>, #ed> =
                    #error(self, #(&#vk),*);
            };
            quote! {
                #[inline]
                fn linearize(
                    &self,
                    x: <#vs as #krate::VertexSet>::Refs<'_>,
                ) -> (#na::SVector<f64, #ed>, #na::SMatrix<f64, #ed, __GRAPHOPT_D>) {
                    #(#lifts)*
                    #call
                    #krate::autodiff::split_jets(&__e)
                }
            }
        }
        JacobianMode::Analytic => {
            let Some(jac) = e.jacobians else {
                return internal().into_compile_error();
            };
            let call = quote_spanned! {jac.span()=>
                let (#(#jk,)*): (#(#na::SMatrix<f64, #ed, #dk>,)*) = #jac(self, #(x.#idx),*);
            };
            quote! {
                #[inline]
                fn linearize(
                    &self,
                    x: <#vs as #krate::VertexSet>::Refs<'_>,
                ) -> (#na::SVector<f64, #ed>, #na::SMatrix<f64, #ed, __GRAPHOPT_D>) {
                    let __e = <Self as #krate::Edge<#ed, __GRAPHOPT_D>>::error(self, x);
                    #call
                    let mut __jac = #na::SMatrix::<f64, #ed, __GRAPHOPT_D>::zeros();
                    #(__jac.fixed_view_mut::<#ed, #dk>(0, #ok).copy_from(&#jk);)*
                    (__e, __jac)
                }
            }
        }
    };
    quote! {
        const _: () = {
            #(#dims)*
            #(#offsets)*
            const __GRAPHOPT_D: usize = 0 #(+ #dk)*;

            #[automatically_derived]
            impl #krate::Edge<#ed, __GRAPHOPT_D> for #ident {
                type Vertices = #vs;
                #[inline]
                fn vertices(&self) -> <#vs as #krate::VertexSet>::Ids {
                    #ids_body
                }
                #[inline]
                fn information(&self) -> &#na::SMatrix<f64, #ed, #ed> {
                    #info_body
                }
                #[inline]
                fn error(
                    &self,
                    x: <#vs as #krate::VertexSet>::Refs<'_>,
                ) -> #na::SVector<f64, #ed> {
                    #error_call
                    __e
                }
                #linearize
            }

            #[automatically_derived]
            impl #krate::Measured for #ident {
                type Measurement = #meas_ty;
                #[inline]
                fn measurement(&self) -> &#meas_ty {
                    &self.#meas_m
                }
                #[inline]
                fn set_measurement(&mut self, m: #meas_ty) {
                    self.#meas_m = m;
                }
            }
        };
    }
}
