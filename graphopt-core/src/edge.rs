//! Edges: error functions of one or more vertices.
//!
//! An edge `k` contributes `e_kᵀ Ω_k e_k` to the objective, where `e_k ∈ ℝ^E` is its error and
//! `Ω_k` its information matrix (inverse covariance of the measurement). Linearizing it gives
//! `J_k = ∂e_k(x ⊞ δ)/∂δ` at `δ = 0`, of size `E × D` with `D` the sum of its vertices' tangent
//! dimensions, the columns grouped by vertex in the order of [`Edge::Vertices`].

use nalgebra::{SMatrix, SVector};

use crate::vertex::VertexSet;

/// Step of the central differences used by [`numeric_jacobian`].
///
/// `1e-6` balances truncation error (`O(h²)`) against rounding (`O(ε/h)`): both near `1e-12`
/// relative for unit-scale errors.
pub const NUMERIC_STEP: f64 = 1e-6;

/// An error function over a fixed set of vertex types, with fixed error dimension `E` and
/// total tangent dimension `D` (the sum of the vertices' [`Vertex::DIM`](crate::Vertex::DIM)).
///
/// `E` and `D` are const parameters so that the error, the Jacobian and the information are
/// fixed-size, stack-allocated nalgebra matrices, and the accumulation loop of each edge type is
/// monomorphized. `D` must equal `<Self::Vertices as VertexSet>::TOTAL_DIM`; adding an edge whose
/// `D` disagrees fails to compile.
///
/// Only [`Edge::error`] is required: the Jacobian defaults to central differences through each
/// vertex's `oplus`. Override [`Edge::linearize`] to supply analytic Jacobians, or use
/// `#[derive(Edge)]` for forward-mode autodiff.
///
/// ```
/// use graphopt_core::{Edge, Vertex, VertexId};
/// use nalgebra::{SMatrix, SVector};
/// #[derive(Clone, Debug)]
/// struct Scalar(f64);
/// impl Vertex for Scalar {
///     const DIM: usize = 1;
///     fn oplus(&mut self, d: &[f64]) { self.0 += d[0]; }
/// }
/// /// Measures `x_j - x_i`.
/// #[derive(Clone, Debug)]
/// struct Difference { ids: (VertexId<Scalar>, VertexId<Scalar>), z: f64, info: SMatrix<f64, 1, 1> }
/// impl Edge<1, 2> for Difference {
///     type Vertices = (Scalar, Scalar);
///     fn vertices(&self) -> (VertexId<Scalar>, VertexId<Scalar>) { self.ids }
///     fn information(&self) -> &SMatrix<f64, 1, 1> { &self.info }
///     fn error(&self, (a, b): (&Scalar, &Scalar)) -> SVector<f64, 1> {
///         SVector::<f64, 1>::new(b.0 - a.0 - self.z)
///     }
/// }
/// ```
pub trait Edge<const E: usize, const D: usize>: Clone + Send + Sync + 'static {
    /// The vertex types this edge connects, as a tuple: `(VertexSE2, VertexSE2)`.
    type Vertices: VertexSet;

    /// The handles of the connected vertices.
    fn vertices(&self) -> <Self::Vertices as VertexSet>::Ids;

    /// The information matrix `Ω` (symmetric positive semi-definite).
    fn information(&self) -> &SMatrix<f64, E, E>;

    /// The error at the given estimates.
    fn error(&self, x: <Self::Vertices as VertexSet>::Refs<'_>) -> SVector<f64, E>;

    /// The error and its Jacobian with respect to the vertices' tangent increments.
    ///
    /// The default uses central differences ([`numeric_jacobian`]).
    fn linearize(
        &self,
        x: <Self::Vertices as VertexSet>::Refs<'_>,
    ) -> (SVector<f64, E>, SMatrix<f64, E, D>) {
        (self.error(x), numeric_jacobian(self, x))
    }
}

/// Central-difference Jacobian of `edge.error` through each vertex's `oplus`:
/// column `c` is `(e(x ⊞ h·u_c) − e(x ⊞ −h·u_c)) / 2h` with `h = NUMERIC_STEP`.
///
/// This is both the default Jacobian of every edge and the reference that analytic and
/// autodiff Jacobians are tested against.
pub fn numeric_jacobian<Ed, const E: usize, const D: usize>(
    edge: &Ed,
    x: <Ed::Vertices as VertexSet>::Refs<'_>,
) -> SMatrix<f64, E, D>
where
    Ed: Edge<E, D>,
{
    numeric_jacobian_with::<Ed::Vertices, E, D>(x, NUMERIC_STEP, |x| edge.error(x))
}

/// Central-difference Jacobian of any function of a vertex set, with step `h`.
pub fn numeric_jacobian_with<S: VertexSet, const E: usize, const D: usize>(
    x: S::Refs<'_>,
    h: f64,
    f: impl Fn(S::Refs<'_>) -> SVector<f64, E>,
) -> SMatrix<f64, E, D> {
    assert_eq!(
        D,
        S::TOTAL_DIM,
        "Jacobian width D must equal the vertices' total dimension"
    );
    let mut jac = SMatrix::<f64, E, D>::zeros();
    let mut delta = SVector::<f64, D>::zeros();
    let mut col = 0;
    for k in 0..S::N {
        let d = S::dim(k);
        for c in 0..d {
            delta[c] = h;
            let plus = S::with_perturbed(x, k, &delta.as_slice()[..d], &f);
            delta[c] = -h;
            let minus = S::with_perturbed(x, k, &delta.as_slice()[..d], &f);
            delta[c] = 0.0;
            jac.set_column(col, &((plus - minus) / (2.0 * h)));
            col += 1;
        }
    }
    jac
}
