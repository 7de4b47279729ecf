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
//! **Method.** `H` is built at the current estimate, undamped, by the same [`System`] and
//! factored by the same [`LinearSolver`](crate::solver::LinearSolver) as the optimization (pass
//! the optimizer's system to [`covariances_in`]; [`covariances`] builds one with a
//! double-precision sparse Cholesky). `Σ` is never formed: the columns of `Σ` that the
//! requested blocks need are solved for, `Σ e_i = H⁻¹ e_i`, one solve per scalar column of each
//! distinct vertex asked about (`dim(v)` solves), and only the requested rows are kept. This works
//! for every solver, including the Schur complement of bundle adjustment (whose solve recovers
//! the eliminated points), at `O(nnz(L))` per column and `O(n)` memory.
//!
//! A pivot below `1e-14 · max diag(H)` ([`PIVOT_TOLERANCE`](crate::solver::PIVOT_TOLERANCE))
//! means `H` is singular (typically the gauge is not fixed: no vertex is held fixed and no prior
//! anchors the graph), reported as [`MarginalsError::Singular`].

use std::collections::HashMap;

use nalgebra::DMatrix;
use thiserror::Error;

use crate::error::{OptimizeError, SolverError};
use crate::graph::Graph;
use crate::solver::{Precision, SolverKind};
use crate::structure::NOT_IN_SYSTEM;
use crate::system::System;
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
    check(graph, vertices, pairs)?;
    let solver = SolverKind::Cholesky.build_with(Precision::Double);
    let mut system = System::new(graph, solver).map_err(MarginalsError::Structure)?;
    covariances_in(&mut system, graph, vertices, pairs)
}

/// As [`covariances`], on a system already built for `graph` (the optimizer's, from
/// [`Optimizer::prepare`](crate::Optimizer::prepare)): its structure, its solver and that
/// solver's symbolic analysis are reused, so the covariances come from the factorization the
/// optimization used (a mixed-precision factor is refined to its
/// [`REFINEMENT_TOLERANCE`](crate::solver::REFINEMENT_TOLERANCE) per column). `H` is rebuilt
/// at the current estimate, undamped.
///
/// # Panics
/// If the graph's topology changed since the system was built.
pub fn covariances_in(
    system: &mut System,
    graph: &Graph,
    vertices: &[AnyVertexId],
    pairs: &[(AnyVertexId, AnyVertexId)],
) -> Result<Covariances, MarginalsError> {
    check(graph, vertices, pairs)?;
    assert!(
        system.structure().is_current(graph),
        "the graph's topology changed since its system was built"
    );
    system.build_shared(graph);
    system.factor().map_err(|e| match e {
        SolverError::NotPositiveDefinite { column } => MarginalsError::Singular { column },
        other => MarginalsError::Factorization(other.to_string()),
    })?;
    let structure = system.structure();
    let p = &structure.pattern;
    let span = |v: AnyVertexId| {
        let b = structure.block_of[v.index()];
        debug_assert_ne!(b, NOT_IN_SYSTEM);
        let b = b as usize;
        (p.block_start[b], p.block_dim[b])
    };
    let spans: HashMap<usize, (usize, usize)> = vertices
        .iter()
        .chain(pairs.iter().flat_map(|(a, b)| [a, b]))
        .map(|&v| (v.index(), span(v)))
        .collect();
    // Which rows each column vertex's solves must keep: its own (blocks) and those of the
    // vertices it is paired with.
    // A map from column vertex to its entry, so that asking about many vertices stays linear.
    let mut rows_of: Vec<(AnyVertexId, Vec<AnyVertexId>)> = Vec::new();
    let mut entry_of: HashMap<usize, usize> = HashMap::new();
    let mut add = |col: AnyVertexId, row: AnyVertexId| {
        let k = *entry_of.entry(col.index()).or_insert_with(|| {
            rows_of.push((col, Vec::new()));
            rows_of.len() - 1
        });
        let rows = &mut rows_of[k].1;
        if !rows.contains(&row) {
            rows.push(row);
        }
    };
    for &v in vertices {
        add(v, v);
    }
    for &(a, b) in pairs {
        add(b, a);
    }
    let n = system.dim();
    let mut found: HashMap<(usize, usize), DMatrix<f64>> = HashMap::new();
    let mut x = vec![0.0; n];
    for (col, rows) in &rows_of {
        let (c0, dc) = spans[&col.index()];
        let mut blocks: Vec<DMatrix<f64>> = rows
            .iter()
            .map(|r| DMatrix::zeros(spans[&r.index()].1, dc))
            .collect();
        for c in 0..dc {
            x.iter_mut().for_each(|v| *v = 0.0);
            x[c0 + c] = 1.0;
            system.solve_factored(&mut x).map_err(|e| match e {
                SolverError::NonFinite => MarginalsError::Singular { column: None },
                other => MarginalsError::Factorization(other.to_string()),
            })?;
            for (block, r) in blocks.iter_mut().zip(rows) {
                let (r0, dr) = spans[&r.index()];
                for i in 0..dr {
                    block[(i, c)] = x[r0 + i];
                }
            }
        }
        for (block, r) in blocks.into_iter().zip(rows) {
            found.insert((r.index(), col.index()), block);
        }
    }
    let mut blocks: Vec<DMatrix<f64>> = vertices
        .iter()
        .map(|v| found[&(v.index(), v.index())].clone())
        .collect();
    // A solve is exact only to rounding: make the diagonal blocks exactly symmetric.
    for m in &mut blocks {
        let t = m.transpose();
        *m = (&*m + t) * 0.5;
    }
    let cross = pairs
        .iter()
        .map(|(a, b)| found[&(a.index(), b.index())].clone())
        .collect();
    Ok(Covariances { blocks, cross })
}

/// Every requested vertex is in the graph and free.
fn check(
    graph: &Graph,
    vertices: &[AnyVertexId],
    pairs: &[(AnyVertexId, AnyVertexId)],
) -> Result<(), MarginalsError> {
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
    Ok(())
}
