//! Derive macros for graphopt: `#[derive(Vertex)]` and `#[derive(Edge)]`.
//!
//! A new vertex or edge type is an annotated struct. The error is written once, generic over
//! the scalar ([`Real`](../graphopt_core/autodiff/trait.Real.html)); the macros generate the
//! fixed-size `graphopt_core::Vertex` / `graphopt_core::Edge<E, D>` impls, with `E` and `D`
//! emitted as concrete constants, and forward-mode autodiff on a stack-allocated
//! `Jet<D>` (one derivative lane per tangent coordinate of the edge's vertices), each vertex
//! moved through its own `oplus`.
//!
//! # Worked example
//!
//! A 2D point that lies on a circle of unknown center and radius:
//!
//! ```
//! use graphopt_core::nalgebra::{Matrix1, SVector};
//! use graphopt_core::{Real, VertexId};
//! use graphopt_derive::{Edge, Vertex};
//!
//! /// A circle `(cx, cy, r)`; `x ⊞ δ = x + δ`.
//! #[derive(Clone, Debug, Vertex)]
//! #[vertex(dim = 3, oplus = add3)]
//! struct Circle<T = f64> { cx: T, cy: T, r: T }
//!
//! fn add3<T: Real>(c: &mut Circle<T>, d: &[T]) {
//!     c.cx += d[0];
//!     c.cy += d[1];
//!     c.r += d[2];
//! }
//!
//! /// The signed distance of a measured point to the circle.
//! #[derive(Clone, Debug, Edge)]
//! #[edge(vertices(Circle), dim = 1, error = Self::residual)] // jacobian = "autodiff" by default
//! struct OnCircle {
//!     #[edge(ids)]
//!     ids: (VertexId<Circle>,),
//!     #[edge(measurement)]
//!     point: [f64; 2],
//!     #[edge(information)]
//!     info: Matrix1<f64>,
//! }
//!
//! impl OnCircle {
//!     fn residual<T: Real>(&self, c: &Circle<T>) -> SVector<T, 1> {
//!         let dx = c.cx - self.point[0];
//!         let dy = c.cy - self.point[1];
//!         SVector::<T, 1>::new((dx * dx + dy * dy).sqrt() - c.r)
//!     }
//! }
//!
//! // Every edge of this type linearizes with fixed-size stack matrices:
//! use graphopt_core::{Edge, Graph};
//! let mut g = Graph::new();
//! let c = g.add_vertex(Circle { cx: 0.1, cy: -0.2, r: 1.5 });
//! let e = OnCircle { ids: (c,), point: [1.0, 0.0], info: Matrix1::identity() };
//! let (err, jac) = e.linearize((g.vertex(c),));
//! let num = graphopt_core::numeric_jacobian(&e, (g.vertex(c),));
//! assert!((jac - num).abs().max() < 1e-8);
//! assert_eq!(err[0], e.error((g.vertex(c),))[0]);
//! g.add_edge(e).unwrap();
//! ```
//!
//! # `#[derive(Vertex)]`
//!
//! `#[vertex(dim = N, oplus = path)]` on a struct:
//!
//! | key | meaning |
//! | --- | --- |
//! | `dim = N` | tangent dimension, `N ≥ 1` (becomes `Vertex::DIM`) |
//! | `oplus = path` | the update `x ← x ⊞ δ`, a function `fn<T: Real>(&mut V<T>, &[T])` |
//! | `crate = path` | optional: where the core crate is (see *Finding the core* below) |
//!
//! On a struct generic over one scalar type parameter (`struct V<T = f64>`, fields of types
//! mentioning `T` such as `T`, `[T; 3]`, `SVector<T, 3>`; other fields are cloned), it
//! implements `Vertex`, `Lift` and `AutoDiffVertex` for `V<f64>`, so autodiff edges can use it.
//! The default `= f64` lets `V` name the estimate. On a non-generic struct it implements
//! `Vertex` only, with `oplus` a `fn(&mut V, &[f64])`; such vertices work with numeric and
//! analytic edges.
//!
//! # `#[derive(Edge)]`
//!
//! `#[edge(...)]` on the struct:
//!
//! | key | meaning |
//! | --- | --- |
//! | `vertices(A, B, ...)` | the vertex types, 1 to 6, in Jacobian column order |
//! | `dim = E` | error dimension, `E ≥ 1` |
//! | `error = path` | `fn(&self, &A<T>, &B<T>, ...) -> SVector<T, E>`, generic over `T: Real` for autodiff, with `f64` vertices otherwise |
//! | `jacobian = "autodiff"` | default: forward-mode dual numbers `Jet<D>`, `D = Σ dim(Vᵢ)` |
//! | `jacobian = "autodiff-sparse"` | block-sparse jets `Jet<D, true>`: each vertex's lanes apart, so products across vertices skip the zeros; pays when the error function inlines (mark it `#[inline(always)]`), costs branches when it does not |
//! | `jacobian = "numeric"` | central differences through each vertex's `oplus` |
//! | `jacobian = "analytic"` | with `jacobians = path`: `fn(&self, &A, &B, ...) -> (SMatrix<f64, E, dim(A)>, SMatrix<f64, E, dim(B)>, ...)`, one block per vertex, always a tuple |
//! | `crate = path` | optional: where the core crate is (see *Finding the core* below) |
//!
//! and on exactly one field each:
//!
//! | field attribute | field |
//! | --- | --- |
//! | `#[edge(ids)]` | the vertex handles, `(VertexId<A>, VertexId<B>, ...)` |
//! | `#[edge(measurement)]` | the measurement (exposed through `graphopt_core::Measured`) |
//! | `#[edge(information)]` | the information matrix, `SMatrix<f64, E, E>` |
//!
//! # Finding the core
//!
//! The generated code names the core crate by a path found from the user's `Cargo.toml`: a
//! crate that depends on the facade `graphopt` only gets `::graphopt::core`, one that depends
//! on `graphopt-core` gets `::graphopt_core` (renamed dependencies are followed). Where that
//! cannot work (a re-export of graphopt under another crate, a build without cargo), name it:
//! `#[vertex(..., crate = my_reexport::core)]`, or `crate = "my_reexport::core"` as serde's
//! `#[serde(crate = "...")]` is spelled.
//!
//! Mistakes are reported all at once, each on the offending token: an unknown key (with a
//! suggestion), `dim = 0`, a missing or duplicate field role, an information matrix of the
//! wrong size, no or more than six vertices, a type that is not a vertex, an enum.

mod ast;
mod attr;
mod expand;
mod krate;
mod valid;

use proc_macro::TokenStream;
use syn::{parse_macro_input, DeriveInput};

/// Derives `graphopt_core::Vertex` (and, for a scalar-generic struct, `Lift` and
/// `AutoDiffVertex`). See the [crate docs](crate).
#[proc_macro_derive(Vertex, attributes(vertex))]
pub fn derive_vertex(input: TokenStream) -> TokenStream {
    let input = parse_macro_input!(input as DeriveInput);
    expand::derive_vertex(&input)
        .unwrap_or_else(syn::Error::into_compile_error)
        .into()
}

/// Derives `graphopt_core::Edge<E, D>` and `graphopt_core::Measured`. See the
/// [crate docs](crate).
#[proc_macro_derive(Edge, attributes(edge))]
pub fn derive_edge(input: TokenStream) -> TokenStream {
    let input = parse_macro_input!(input as DeriveInput);
    expand::derive_edge(&input)
        .unwrap_or_else(syn::Error::into_compile_error)
        .into()
}
