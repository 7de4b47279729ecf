//! Marginal covariances of chosen vertices, from a sparse Cholesky factor of `H`.
//!
//! At the estimate `x̂`, the Gauss-Newton approximation `H = Σ Jᵀ Ω J` of the cost (no factor ½,
//! so that `Ω` is the inverse covariance of a measurement) is the information matrix of the
//! free vertices; their joint covariance is `Σ = H⁻¹`. The covariance of vertex `v` is the
//! diagonal block `Σ_vv`, and the cross-covariance of `v` and `w` the block `Σ_vw` (rows of
//! `v`, columns of `w`).
//!
//! **Coordinates.** Every block is expressed in the vertices' tangent spaces at the estimate,
//! in the coordinates of their [`oplus`](crate::Vertex::oplus) update: if `x = x̂ ⊞ δ`, then
//! `Σ_vv = E[δ_v δ_vᵀ]`, component `i` of `δ` being the `i`-th entry of the slice `oplus`
//! takes. Fixed vertices are not estimated and have no covariance. Marginalized vertices are
//! included like any other. With robust kernels, `H` is the reweighted one the optimizer uses
//! (`ρ'(s)·Ω` per edge, see [`crate::robust`]), as g2o does.
//!
//! **Method.** `H` is built at the current estimate, undamped, whatever solver optimized it,
//! and factored afresh as a *simplicial* `P H Pᵀ = L Lᵀ` (faer, AMD ordering). `Σ` is never
//! formed: only the entries needed are computed, with the recursion of Takahashi et al. (as
//! g2o's `MarginalCovarianceCholesky`), which follows from `Σ L = L⁻ᵀ` (upper triangular,
//! diagonal `1/L_jj`) for `i ≥ j` in the permuted order:
//!
//! ```text
//! Σ_ij = ( δ_ij / L_jj − Σ_{k > j, L_kj ≠ 0} L_kj Σ_ik ) / L_jj
//! ```
//!
//! Each entry is memoized; the recursion runs on an explicit stack, so deep elimination trees
//! (long pose chains) cannot overflow the call stack.
//!
//! A pivot below `1e-14 · max diag(H)` ([`PIVOT_TOLERANCE`]) means `H` is singular (typically
//! the gauge is not fixed: no vertex is held fixed and no prior anchors the graph), reported
//! as [`MarginalsError::Singular`].

use std::collections::HashMap;

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{LltError, LltRegularization};
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, SymbolicCholeskyRaw, SymmetricOrdering,
};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Par, Side};
use nalgebra::DMatrix;
use thiserror::Error;

use crate::error::OptimizeError;
use crate::family::Accumulator;
use crate::graph::Graph;
use crate::solver::PIVOT_TOLERANCE;
use crate::structure::{Structure, NOT_IN_SYSTEM};
use crate::AnyVertexId;

/// Errors recovering marginal covariances.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum MarginalsError {
    /// A requested vertex is not in the graph.
    #[error("vertex #{index} is not in the graph")]
    UnknownVertex {
        /// Insertion index of the vertex.
        index: usize,
    },
    /// A requested vertex is fixed: it is not estimated and has no covariance.
    #[error("vertex #{index} is fixed: it is not estimated, so it has no covariance")]
    Fixed {
        /// Insertion index of the vertex.
        index: usize,
    },
    /// `H` is singular or indefinite at the estimate.
    #[error("the information matrix H is singular at the estimate (pivot {column:?} of the factorization), so the covariance is unbounded: is the gauge fixed (a vertex held fixed or a prior in every connected component), and is every vertex constrained in all its dimensions?")]
    Singular {
        /// Column (in the factor's ordering) where the factorization broke down, if known.
        column: Option<usize>,
    },
    /// The structure of `H` could not be built (e.g. every vertex is fixed).
    #[error("cannot build the system: {0}")]
    Structure(OptimizeError),
    /// The sparse factorization failed in another way (out of memory, index overflow).
    #[error("sparse factorization failed: {0}")]
    Factorization(String),
}

/// Covariance blocks, in the order they were asked for.
#[derive(Clone, Debug, PartialEq)]
pub struct Covariances {
    /// `Σ_vv` of each requested vertex `v`: `dim(v) × dim(v)`, symmetric.
    pub blocks: Vec<DMatrix<f64>>,
    /// `Σ_vw` of each requested pair `(v, w)`: `dim(v) × dim(w)`.
    pub cross: Vec<DMatrix<f64>>,
}

/// The covariance blocks of `vertices` and the cross-covariance blocks of `pairs`, from `H`
/// at the graph's current estimate (see the [module documentation](self) for the coordinates
/// and the method).
///
/// ```
/// # use graphopt_core::{Edge, Graph, Vertex, VertexId};
/// # use graphopt_core::nalgebra::{SMatrix, SVector};
/// # #[derive(Clone, Debug)] struct P(f64);
/// # impl Vertex for P { const DIM: usize = 1; fn oplus(&mut self, d: &[f64]) { self.0 += d[0]; } }
/// # #[derive(Clone, Debug)] struct Diff((VertexId<P>, VertexId<P>), SMatrix<f64, 1, 1>);
/// # impl Edge<1, 2> for Diff {
/// #     type Vertices = (P, P);
/// #     fn vertices(&self) -> (VertexId<P>, VertexId<P>) { self.0 }
/// #     fn information(&self) -> &SMatrix<f64, 1, 1> { &self.1 }
/// #     fn error(&self, (a, b): (&P, &P)) -> SVector<f64, 1> { SVector::<f64, 1>::new(b.0 - a.0) }
/// # }
/// use graphopt_core::marginals::covariances;
/// // A chain a — b — c, `a` fixed, each link with variance 1/4: var(c) = 1/4 + 1/4.
/// let mut g = Graph::new();
/// let (a, b, c) = (g.add_vertex(P(0.0)), g.add_vertex(P(0.0)), g.add_vertex(P(0.0)));
/// g.set_fixed(a, true);
/// let info = SMatrix::<f64, 1, 1>::new(4.0);
/// g.add_edge(Diff((a, b), info)).unwrap();
/// g.add_edge(Diff((b, c), info)).unwrap();
/// let cov = covariances(&g, &[c.into()], &[(b.into(), c.into())]).unwrap();
/// assert!((cov.blocks[0][(0, 0)] - 0.5).abs() < 1e-12);
/// assert!((cov.cross[0][(0, 0)] - 0.25).abs() < 1e-12);
/// ```
pub fn covariances(
    graph: &Graph,
    vertices: &[AnyVertexId],
    pairs: &[(AnyVertexId, AnyVertexId)],
) -> Result<Covariances, MarginalsError> {
    for &v in vertices
        .iter()
        .chain(pairs.iter().flat_map(|(a, b)| [a, b]))
    {
        if v.index() >= graph.num_vertices() {
            return Err(MarginalsError::UnknownVertex { index: v.index() });
        }
        if graph.is_fixed(v) {
            return Err(MarginalsError::Fixed { index: v.index() });
        }
    }
    let structure = Structure::build(graph).map_err(MarginalsError::Structure)?;
    let factor = FactorL::new(graph, &structure)?;
    let mut tk = Takahashi::new(&factor);
    let p = &structure.pattern;
    // First scalar index and dimension of a (free) vertex.
    let span = |v: AnyVertexId| {
        let b = structure.block_of[v.index()];
        debug_assert_ne!(b, NOT_IN_SYSTEM);
        let b = b as usize;
        (p.block_start[b], p.block_dim[b])
    };
    let mut block = |a: AnyVertexId, b: AnyVertexId| {
        let ((ra, da), (rb, db)) = (span(a), span(b));
        DMatrix::from_fn(da, db, |r, c| {
            tk.entry(factor.perm_inv[ra + r], factor.perm_inv[rb + c])
        })
    };
    let blocks = vertices.iter().map(|&v| block(v, v)).collect();
    let cross = pairs.iter().map(|&(a, b)| block(a, b)).collect();
    Ok(Covariances { blocks, cross })
}

/// A simplicial factor `P H Pᵀ = L Lᵀ`, lower triangle by columns.
struct FactorL {
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    values: Vec<f64>,
    /// `L_jj` of each column.
    diag: Vec<f64>,
    /// Position in the factor's ordering of each scalar unknown of `H`.
    perm_inv: Vec<usize>,
}

impl FactorL {
    /// Builds `H` at the graph's estimate and factors it.
    fn new(graph: &Graph, structure: &Structure) -> Result<Self, MarginalsError> {
        let p = &structure.pattern;
        let n = p.dim();
        let mut h = vec![0.0; p.nnz()];
        let mut b = vec![0.0; n];
        let mut acc = Accumulator {
            col_ptr: &p.col_ptr,
            h: &mut h,
            b: &mut b,
        };
        for (fam, layout) in graph.families.iter().zip(&structure.layouts) {
            fam.linearize_shared(&graph.stores, layout, &mut acc);
        }
        let sym = SymbolicSparseColMatRef::new_checked(n, n, &p.col_ptr, None, &p.row_idx);
        let params = CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SIMPLICIAL,
            ..Default::default()
        };
        let symbolic =
            factorize_symbolic_cholesky(sym, Side::Upper, SymmetricOrdering::Amd, params)
                .map_err(|e| MarginalsError::Factorization(format!("{e:?}")))?;
        let mut mem = MemBuffer::try_new(
            symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
        )
        .map_err(|_| MarginalsError::Factorization("out of memory".into()))?;
        let mut values = vec![0.0; symbolic.len_val()];
        let max_diag = (0..n).fold(0.0f64, |m, j| m.max(h[p.diag_index(j)].abs()));
        // A pivot at or below epsilon becomes infinite (as in the sparse Cholesky solver), so a
        // singular direction shows up as a non-finite factor entry.
        let regularization = LltRegularization {
            dynamic_regularization_delta: f64::INFINITY,
            dynamic_regularization_epsilon: PIVOT_TOLERANCE * max_diag.max(f64::MIN_POSITIVE),
        };
        symbolic
            .factorize_numeric_llt(
                &mut values,
                SparseColMatRef::new(sym, &h),
                Side::Upper,
                regularization,
                Par::Seq,
                MemStack::new(&mut mem),
                Default::default(),
            )
            .map_err(|e| match e {
                LltError::NonPositivePivot { index } => MarginalsError::Singular {
                    column: Some(index),
                },
            })?;
        if values.iter().any(|v| !v.is_finite()) {
            return Err(MarginalsError::Singular { column: None });
        }
        let SymbolicCholeskyRaw::Simplicial(s) = symbolic.raw() else {
            return Err(MarginalsError::Factorization(
                "expected a simplicial factorization".into(),
            ));
        };
        let col_ptr = s.col_ptr().to_vec();
        let row_idx = s.row_idx().to_vec();
        let mut diag = vec![0.0; n];
        for j in 0..n {
            for q in col_ptr[j]..col_ptr[j + 1] {
                if row_idx[q] == j {
                    diag[j] = values[q];
                }
            }
        }
        // Every value is finite here; a pivot that is not positive is still singular.
        if let Some(j) = diag.iter().position(|&d| d <= 0.0) {
            return Err(MarginalsError::Singular { column: Some(j) });
        }
        let perm_inv = match symbolic.perm() {
            Some(perm) => perm.arrays().1.to_vec(),
            None => (0..n).collect(),
        };
        Ok(Self {
            col_ptr,
            row_idx,
            values,
            diag,
            perm_inv,
        })
    }
}

/// Entries of `Σ = (L Lᵀ)⁻¹` on demand, memoized.
struct Takahashi<'a> {
    l: &'a FactorL,
    memo: HashMap<(usize, usize), f64>,
    stack: Vec<(usize, usize)>,
}

impl<'a> Takahashi<'a> {
    fn new(l: &'a FactorL) -> Self {
        Self {
            l,
            memo: HashMap::new(),
            stack: Vec::new(),
        }
    }

    /// `Σ_ij` (symmetric) in the factor's ordering.
    fn entry(&mut self, i: usize, j: usize) -> f64 {
        let key = (i.max(j), i.min(j));
        if let Some(&v) = self.memo.get(&key) {
            return v;
        }
        let l = self.l;
        self.stack.push(key);
        // Σ_rc (r ≥ c) needs Σ_{r,k} for every k > c with L_kc ≠ 0; each of those has a larger
        // smaller index than c, or is (k, c) with k > c whose own needs all have one, so the
        // recursion terminates. A pair may be pushed again before it is computed: it is then
        // found in the memo.
        while let Some(&(r, c)) = self.stack.last() {
            if self.memo.contains_key(&(r, c)) {
                self.stack.pop();
                continue;
            }
            let mut ready = true;
            let mut sum = 0.0;
            for q in l.col_ptr[c]..l.col_ptr[c + 1] {
                let k = l.row_idx[q];
                if k <= c {
                    continue;
                }
                let dep = (r.max(k), r.min(k));
                match self.memo.get(&dep) {
                    Some(&v) => sum += l.values[q] * v,
                    None => {
                        self.stack.push(dep);
                        ready = false;
                    }
                }
            }
            if ready {
                let d = l.diag[c];
                let delta = if r == c { 1.0 / d } else { 0.0 };
                self.memo.insert((r, c), (delta - sum) / d);
                self.stack.pop();
            }
        }
        self.memo[&key]
    }
}
