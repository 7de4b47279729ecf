//! Incremental optimization: add vertices and edges online and re-solve only what changed
//! (iSAM2's algorithm, Kaess et al. 2012, on a block Cholesky factor).
//!
//! An online SLAM system adds a pose and its measurements many times a second and needs the
//! new estimate at once; re-running a batch optimization each time redoes the whole
//! factorization. [`Incremental`] owns a graph and keeps, between updates:
//!
//! - a **linearization point** per vertex and the linearized local system (`Jᵀ Ω J`,
//!   `Jᵀ Ω e`) of every edge at it;
//! - a block Cholesky factor `H = L Lᵀ` of the Gauss-Newton system at those points, in an
//!   elimination order built incrementally, with the forward-substituted right-hand side `y`
//!   (`L y = −b`), so that the estimate is `x = x_lin ⊞ Δ` with `Lᵀ Δ = y`.
//!
//! An [`update`](Incremental::update) takes the vertices and edges added since the last one and:
//!
//! 1. **fluid relinearization**: every `relinearize_skip` updates, each vertex whose `Δ` has an
//!    entry of magnitude at least `relinearize_threshold` gets its linearization point moved
//!    to its estimate (and `Δ` reset to 0); the edges touching it are linearized again, as are
//!    the new edges;
//! 2. the **affected set** is the closure under elimination-tree ancestors of the vertices of
//!    those edges. Columns of `L` outside it are unchanged: a column depends only on the
//!    entries of `H` in its elimination subtree. The affected columns are eliminated again,
//!    after every unaffected one, in a fresh fill-reducing order of the affected part (AMD,
//!    with the vertices of new edges last, as iSAM2's constrained COLAMD), so the newest
//!    vertices sit at the root and the next update, which touches them again, stays small.
//!    The elimination is multifrontal and supernodal: a run of columns sharing one structure
//!    (a clique of iSAM2's Bayes tree) is eliminated in one frontal matrix and keeps one update
//!    matrix (what eliminating its subtree adds to its rows), so an unaffected subtree whose
//!    top hangs below an affected column enters through that one stored matrix: the matrix
//!    form of iSAM2's cached boundary factors. A run the affected set cuts is split: its
//!    unaffected lower part keeps its columns and gets an update matrix computed from them
//!    (iSAM2 re-eliminates the whole clique);
//!
//!    When the update only adds edges (nothing relinearized, no full reordering due) and each
//!    new edge has at most one vertex already in the system, step 2 is replaced by an
//!    **in-place row update** (the `rows` submodule): the new vertices are appended to the
//!    order and the edges' square-root rows are folded into `Lᵀ` by Householder reflections
//!    up the tree from their old vertex, `O(k m d)` per column on those paths instead of the
//!    `O(m³)` of eliminating the dense top again. The update matrices of the supernode tops on
//!    the paths go stale and are recomputed from the columns when a later refactorization
//!    needs them; the next refactorization reorders;
//! 3. **partial back-substitution**: `Δ` is recomputed for the affected vertices, then down the
//!    tree into a subtree only while some vertex above it changed by more than
//!    `wildfire_threshold` (iSAM2's wildfire); the graph's estimates are `x_lin ⊞ Δ` of the
//!    vertices recomputed.
//!
//! With `relinearize_threshold = 0` and `relinearize_skip = 1` every vertex is relinearized at
//! every update, every column is affected, and an update is exactly one Gauss-Newton step
//! from the current estimate.
//!
//! Every vertex and edge type works (shipped, hand-written, derive-generated), with robust
//! kernels and edge weights applied at each linearization. Fixed vertices stay out of the
//! system (they anchor the gauge); a vertex enters the system with its first edge, so a pose
//! may be added before its measurements.

mod front;
mod rows;

use std::time::Instant;

use crate::edge::Edge;
use crate::error::{GraphError, OptimizeError, SolverError};
use crate::graph::{Graph, VertexStores};
use crate::solver::ordering::amd_upper;
use crate::solver::PIVOT_TOLERANCE;
use crate::vertex::{AnyVertexId, Vertex, VertexId};

const NONE: u32 = u32::MAX;

/// Settings of an [`Incremental`] optimizer; the defaults are GTSAM's `ISAM2Params`.
#[derive(Clone, Debug, PartialEq)]
pub struct IncrementalOptions {
    /// A vertex is relinearized when an entry of its `Δ` (tangent coordinates, since its
    /// linearization point) reaches this magnitude. 0 relinearizes every vertex.
    pub relinearize_threshold: f64,
    /// Relinearization is checked every this many updates (1: at every update).
    pub relinearize_skip: usize,
    /// Back-substitution descends into a subtree only when a vertex above it changed by more
    /// than this (largest entry of the change of `Δ`). 0 recomputes every `Δ`.
    pub wildfire_threshold: f64,
    /// Every this many updates, the factor's size is compared with a fresh AMD ordering's;
    /// 0 never checks.
    pub fill_check_interval: usize,
    /// When the factor holds more than this many times the entries of a fresh ordering's, the
    /// next update reorders and refactors everything.
    pub max_fill_ratio: f64,
    /// When an update only adds edges (nothing relinearized), each with at most one vertex
    /// already in the system, update the factor in place by the edges' rows (see the
    /// module documentation: no reordering, the next refactorization reorders) instead of
    /// refactoring the affected part (iSAM2's scheme, which `false` keeps to).
    pub row_updates: bool,
}

impl Default for IncrementalOptions {
    fn default() -> Self {
        Self {
            relinearize_threshold: 0.1,
            relinearize_skip: 10,
            wildfire_threshold: 0.001,
            fill_check_interval: 500,
            max_fill_ratio: 2.0,
            row_updates: true,
        }
    }
}

/// What one [`Incremental::update`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct UpdateStats {
    /// Vertices that entered the linear system.
    pub new_vertices: usize,
    /// Edges that entered the problem.
    pub new_edges: usize,
    /// Vertices whose linearization point moved.
    pub relinearized: usize,
    /// Edges linearized (new ones and those of relinearized vertices).
    pub linearized_edges: usize,
    /// Block columns of `L` eliminated again (the affected set).
    pub affected: usize,
    /// Vertices whose `Δ` was recomputed.
    pub recomputed: usize,
    /// Whether every column was reordered and refactored.
    pub full: bool,
    /// Scalar entries stored for `L` after the update.
    pub factor_entries: usize,
    /// Entries of the frontal matrices of the refactored supernodes (`Σ m²`): the dense work.
    pub front_entries: usize,
    /// Supernodes the affected set entered above their bottom: their unaffected lower part
    /// kept its columns and got its update matrix from them (see [`Incremental::update`]).
    pub split: usize,
    /// Whether the factor was updated in place by the new edges' rows instead of refactored
    /// (see the module documentation); `affected` counts the columns changed and new then.
    pub in_place: bool,
    /// Cached update matrices that in-place updates had left stale and this update needed
    /// (recomputed from the columns below them).
    pub refreshed: usize,
    /// Wall time of the update, in seconds.
    pub seconds: f64,
    /// Of which the back-substitution (`Δ` and the estimates of the recomputed vertices).
    pub solve_seconds: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct EdgeRef {
    fam: u32,
    e: u32,
}

/// Block column `v` of `L`: the diagonal block and one block per row (a later vertex).
#[derive(Default)]
struct Column {
    /// Row vertices of the off-diagonal blocks; sorted by position when the column was made
    /// (so the first is the elimination-tree parent).
    /// Their blocks follow the diagonal block in the panel, consecutively, in this order.
    rows: Vec<u32>,
    /// Rows of the panel: the vertex's dimension plus those of its row blocks.
    m: usize,
    /// `m × d`, column-major: the diagonal block (lower triangle), then the row blocks.
    panel: Vec<f64>,
    /// The update matrix: what eliminating this column's subtree adds to the rows' part of
    /// the system, `s × s` column-major (`s = m − d`; only the lower triangle is meaningful,
    /// full storage being what the blocked kernels of [`front`] work on), rows as in `rows`.
    update: Vec<f64>,
    /// Its right-hand side, `m − d` entries.
    u: Vec<f64>,
    /// Whether this column tops its supernode (the only one of the run that caches its update
    /// matrix; the others are refactored with it).
    top: bool,
    /// Whether a row update (see [`rows`]) changed the columns below this top since its update
    /// matrix was computed: `update` and `u` are empty then, recomputed when needed.
    stale: bool,
}

/// An incremental optimizer (iSAM2-class): see the [module documentation](self).
///
/// ```
/// use graphopt_core::incremental::{Incremental, IncrementalOptions};
/// use graphopt_core::{Edge, Vertex, VertexId};
/// use graphopt_core::nalgebra::{SMatrix, SVector};
/// #[derive(Clone, Debug)]
/// struct P(f64);
/// impl Vertex for P { const DIM: usize = 1; fn oplus(&mut self, d: &[f64]) { self.0 += d[0]; } }
/// #[derive(Clone, Debug)]
/// struct Diff((VertexId<P>, VertexId<P>), f64, SMatrix<f64, 1, 1>);
/// impl Edge<1, 2> for Diff {
///     type Vertices = (P, P);
///     fn vertices(&self) -> (VertexId<P>, VertexId<P>) { self.0 }
///     fn information(&self) -> &SMatrix<f64, 1, 1> { &self.2 }
///     fn error(&self, (a, b): (&P, &P)) -> SVector<f64, 1> {
///         SVector::<f64, 1>::new(b.0 - a.0 - self.1)
///     }
/// }
/// let mut inc = Incremental::new(IncrementalOptions::default());
/// let a = inc.add_vertex(P(0.0));
/// inc.set_fixed(a, true).unwrap();
/// let mut prev = a;
/// for k in 1..=3 {
///     let v = inc.add_vertex(P(0.0));
///     inc.add_edge(Diff((prev, v), 1.0, SMatrix::<f64, 1, 1>::new(1.0))).unwrap();
///     inc.update().unwrap();
///     // The edges are linear: one step solves them (to the numeric Jacobian's precision).
///     assert!((inc.graph().vertex(v).0 - k as f64).abs() < 1e-6);
///     prev = v;
/// }
/// ```
pub struct Incremental {
    /// The estimate: `x_lin ⊞ Δ` for every vertex in the system, the initial estimate of the
    /// others.
    graph: Graph,
    /// The linearization point of every vertex (same stores as the graph's).
    lin: VertexStores,
    /// Settings.
    pub options: IncrementalOptions,
    updates: usize,
    needs_full: bool,

    // Per vertex (by insertion index).
    dim: Vec<usize>,
    doff: Vec<usize>,
    delta: Vec<f64>,
    /// The forward-substituted right-hand side of each column of `L` (laid out as `delta`):
    /// one flat array rather than a vector per column, so back-substitution reads it from
    /// the cache-resident array beside `Δ` instead of one more heap block per vertex.
    y: Vec<f64>,
    revealed: Vec<bool>,
    in_sys: Vec<bool>,
    pos: Vec<u64>,
    parent: Vec<u32>,
    children: Vec<Vec<u32>>,
    cols: Vec<Column>,
    /// Edges in the problem that touch the (free) vertex.
    vertex_edges: Vec<Vec<EdgeRef>>,
    /// Edges waiting for this (held back) vertex.
    pending_of: Vec<Vec<EdgeRef>>,
    /// Vertices in the system, in the order they entered.
    active: Vec<u32>,
    next_pos: u64,
    factor_entries: usize,
    update_entries: usize,

    // Per edge family.
    known_edges: Vec<usize>,
    cache: Vec<Vec<f64>>,
    missing: Vec<Vec<u8>>,
    entering: Vec<EdgeRef>,

    // Scratch marks: `mark[v] == epoch` means marked in the current pass.
    epoch: u32,
    mark: Vec<u32>,
    mark2: Vec<u32>,
    local: Vec<u32>,
    edge_mark: Vec<Vec<u32>>,
    /// Scratch of the numeric factorization: each row vertex's offset in the current panel.
    rowmap: Vec<u32>,
    /// Scratch of the back-substitution: the row blocks' `Δ` of one column.
    gather: Vec<f64>,
    /// Scratch of the row updates' Householder folding.
    fold_scratch: front::FoldScratch,
    /// Scratch of the refactorization: a frontal matrix's panel part and right-hand side.
    front_scratch: Vec<f64>,
    rhs_scratch: Vec<f64>,
    /// AVX2 + FMA for back-substitution's products where the processor has them.
    #[cfg(target_arch = "x86_64")]
    simd: Option<pulp::x86::V3>,
    /// `Σ m²` over the frontal matrices of the last refactorization.
    last_front_entries: usize,
    /// Stale update matrices recomputed in the current update.
    refreshed: usize,
    /// Supernodes split by the current in-place update.
    splits: usize,
}

impl Incremental {
    /// An empty problem.
    pub fn new(options: IncrementalOptions) -> Self {
        Self::from_graph(Graph::new(), options)
    }

    /// Takes over a graph: its vertices and edges enter the problem at the first update.
    pub fn from_graph(graph: Graph, options: IncrementalOptions) -> Self {
        let mut s = Self::empty(graph, options);
        s.sync_vertices(true);
        s
    }

    /// Takes over a graph but holds its vertices back: each enters with
    /// [`reveal`](Self::reveal), and an edge enters at the first update after all its vertices
    /// have been revealed. This replays a recorded problem in any order without copying its
    /// (typed) edges.
    pub fn holding_back(graph: Graph, options: IncrementalOptions) -> Self {
        let mut s = Self::empty(graph, options);
        s.sync_vertices(false);
        s
    }

    fn empty(graph: Graph, options: IncrementalOptions) -> Self {
        let lin = graph.stores.clone_all();
        Self {
            graph,
            lin,
            options,
            updates: 0,
            needs_full: false,
            dim: Vec::new(),
            doff: Vec::new(),
            delta: Vec::new(),
            y: Vec::new(),
            revealed: Vec::new(),
            in_sys: Vec::new(),
            pos: Vec::new(),
            parent: Vec::new(),
            children: Vec::new(),
            cols: Vec::new(),
            vertex_edges: Vec::new(),
            pending_of: Vec::new(),
            active: Vec::new(),
            next_pos: 0,
            factor_entries: 0,
            update_entries: 0,
            known_edges: Vec::new(),
            cache: Vec::new(),
            missing: Vec::new(),
            entering: Vec::new(),
            epoch: 0,
            mark: Vec::new(),
            mark2: Vec::new(),
            local: Vec::new(),
            edge_mark: Vec::new(),
            rowmap: Vec::new(),
            gather: Vec::new(),
            fold_scratch: front::FoldScratch::default(),
            front_scratch: Vec::new(),
            rhs_scratch: Vec::new(),
            #[cfg(target_arch = "x86_64")]
            simd: pulp::x86::V3::try_new(),
            last_front_entries: 0,
            refreshed: 0,
            splits: 0,
        }
    }

    /// The graph at the current estimate (`x_lin ⊞ Δ`, as of the last update).
    pub fn graph(&self) -> &Graph {
        &self.graph
    }

    /// The graph at the current estimate, giving up the incremental state.
    pub fn into_graph(self) -> Graph {
        self.graph
    }

    /// Number of updates run.
    pub fn updates(&self) -> usize {
        self.updates
    }

    /// Scalar entries stored for `L`.
    pub fn factor_entries(&self) -> usize {
        self.factor_entries
    }

    /// Scalar entries stored for the update matrices (the cached contributions of subtrees).
    pub fn update_entries(&self) -> usize {
        self.update_entries
    }

    /// Adds a vertex with its initial estimate. It enters the linear system with its first
    /// edge.
    pub fn add_vertex<V: Vertex>(&mut self, estimate: V) -> VertexId<V> {
        self.lin.push(estimate.clone());
        let id = self.graph.add_vertex(estimate);
        self.sync_vertices(true);
        id
    }

    /// Adds an edge; it enters the problem at the next update (once its vertices are revealed).
    pub fn add_edge<Ed, const E: usize, const D: usize>(
        &mut self,
        edge: Ed,
    ) -> Result<(), GraphError>
    where
        Ed: Edge<E, D>,
    {
        self.graph.add_edge(edge)
    }

    /// Sets the robust kernel of the edges of type `Ed` not yet linearized (see
    /// [`Graph::set_robust_kernel`]); edges already in the system get it when relinearized.
    pub fn set_robust_kernel<Ed: Edge<E, D>, const E: usize, const D: usize>(
        &mut self,
        kernel: Option<std::sync::Arc<dyn crate::robust::RobustKernel>>,
    ) {
        self.graph.set_robust_kernel::<Ed, E, D>(kernel);
    }

    /// Holds a vertex constant, or releases it; only before it has entered the system.
    pub fn set_fixed(
        &mut self,
        id: impl Into<AnyVertexId>,
        fixed: bool,
    ) -> Result<(), IncrementalError> {
        let v = id.into().index();
        if self.in_sys.get(v).copied().unwrap_or(false) {
            return Err(IncrementalError::InSystem { index: v });
        }
        self.graph.set_fixed(AnyVertexId(v as u32), fixed);
        Ok(())
    }

    /// Sets the initial estimate of a vertex that has not entered the system yet (e.g. a held
    /// back pose, from the current estimate of its predecessor).
    pub fn set_estimate<V: Vertex>(
        &mut self,
        id: VertexId<V>,
        estimate: V,
    ) -> Result<(), IncrementalError> {
        let v = id.index();
        if self.in_sys.get(v).copied().unwrap_or(false) {
            return Err(IncrementalError::InSystem { index: v });
        }
        *self.lin.get_one_mut::<V>(id.local as usize) = estimate.clone();
        *self.graph.vertex_mut(id) = estimate;
        Ok(())
    }

    /// Reveals a held-back vertex (see [`holding_back`](Self::holding_back)): the edges whose
    /// vertices are then all revealed enter at the next update.
    pub fn reveal(&mut self, id: impl Into<AnyVertexId>) {
        let v = id.into().index();
        if v >= self.revealed.len() || self.revealed[v] {
            return;
        }
        self.revealed[v] = true;
        for er in std::mem::take(&mut self.pending_of[v]) {
            let m = &mut self.missing[er.fam as usize][er.e as usize];
            *m -= 1;
            if *m == 0 {
                self.entering.push(er);
            }
        }
    }

    /// Whether a vertex is in the linear system.
    pub fn in_system(&self, id: impl Into<AnyVertexId>) -> bool {
        self.in_sys.get(id.into().index()).copied().unwrap_or(false)
    }

    /// Registers vertices added to the graph since the last call.
    fn sync_vertices(&mut self, revealed: bool) {
        let n = self.graph.num_vertices();
        for v in self.dim.len()..n {
            let d = self.graph.vertex_dim(AnyVertexId(v as u32));
            self.dim.push(d);
            self.doff.push(self.delta.len());
            self.delta.resize(self.delta.len() + d, 0.0);
            self.y.resize(self.delta.len(), 0.0);
            self.revealed.push(revealed);
            self.in_sys.push(false);
            self.pos.push(0);
            self.parent.push(NONE);
            self.children.push(Vec::new());
            self.cols.push(Column::default());
            self.vertex_edges.push(Vec::new());
            self.pending_of.push(Vec::new());
            self.mark.push(0);
            self.mark2.push(0);
            self.local.push(NONE);
        }
    }

    /// Registers edges added since the last call: they enter now, or wait for their vertices.
    fn sync_edges(&mut self) {
        self.sync_vertices(true);
        let nf = self.graph.families.len();
        self.known_edges.resize(nf, 0);
        self.cache.resize_with(nf, Vec::new);
        self.missing.resize_with(nf, Vec::new);
        self.edge_mark.resize_with(nf, Vec::new);
        for f in 0..nf {
            let fam = &self.graph.families[f];
            let len = fam.len();
            self.missing[f].resize(len, 0);
            self.edge_mark[f].resize(len, 0);
            for e in self.known_edges[f]..len {
                let er = EdgeRef {
                    fam: f as u32,
                    e: e as u32,
                };
                let mut missing = 0u8;
                for &(g, _) in fam.edge_vertices(e) {
                    if !self.revealed[g as usize] {
                        missing += 1;
                        self.pending_of[g as usize].push(er);
                    }
                }
                self.missing[f][e] = missing;
                if missing == 0 {
                    self.entering.push(er);
                }
            }
            self.known_edges[f] = len;
        }
    }

    /// A fresh mark value. A pass uses `epoch` and two variants of it with a high bit set
    /// (`| 1 << 31`, `| 1 << 30`), so epochs stay below `2²⁹`; past that every mark is reset.
    fn next_epoch(&mut self) -> u32 {
        self.epoch += 1;
        if self.epoch >= 1 << 29 {
            self.mark.iter_mut().for_each(|m| *m = 0);
            self.mark2.iter_mut().for_each(|m| *m = 0);
            self.edge_mark
                .iter_mut()
                .for_each(|f| f.iter_mut().for_each(|m| *m = 0));
            self.epoch = 1;
        }
        self.epoch
    }

    fn is_free(&self, g: usize) -> bool {
        !self.graph.entry(g).fixed
    }

    /// Sets the graph's estimate of `v` to `x_lin ⊞ Δ`.
    fn write_estimate(&mut self, v: usize) {
        let e = *self.graph.entry(v);
        let s = e.store as usize;
        let store = &mut self.graph.stores.stores[s];
        store.assign_one(self.lin.stores[s].as_ref(), e.local as usize);
        store.oplus(
            e.local as usize,
            &self.delta[self.doff[v]..self.doff[v] + self.dim[v]],
        );
    }

    /// Adds the vertices and edges given since the last update, relinearizes what moved,
    /// refactors the affected part of the system and updates the estimate.
    ///
    /// On an error (a singular system: a part of the graph that nothing anchors) the estimate
    /// is unchanged, the new edges stay in the problem, and the next update refactors
    /// everything.
    pub fn update(&mut self) -> Result<UpdateStats, OptimizeError> {
        let t = Instant::now();
        self.refreshed = 0;
        self.splits = 0;
        self.sync_edges();
        self.updates += 1;
        let entering = std::mem::take(&mut self.entering);
        let mut stats = UpdateStats {
            new_edges: entering.len(),
            ..Default::default()
        };
        let epoch = self.next_epoch();

        // New edges: their free vertices enter the system.
        for &er in &entering {
            self.edge_mark[er.fam as usize][er.e as usize] = epoch;
            let vs: Vec<u32> = self.graph.families[er.fam as usize]
                .edge_vertices(er.e as usize)
                .iter()
                .map(|&(g, _)| g)
                .collect();
            for g in vs {
                let g = g as usize;
                if !self.is_free(g) {
                    continue;
                }
                if !self.in_sys[g] {
                    self.in_sys[g] = true;
                    self.active.push(g as u32);
                    stats.new_vertices += 1;
                }
                self.vertex_edges[g].push(er);
            }
        }
        let mut lin_edges = entering.clone();

        // Fluid relinearization.
        let skip = self.options.relinearize_skip.max(1);
        if self.updates % skip == 0 {
            let thr = self.options.relinearize_threshold;
            for i in 0..self.active.len() {
                let v = self.active[i] as usize;
                let d = &self.delta[self.doff[v]..self.doff[v] + self.dim[v]];
                let big = d.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                if big >= thr {
                    let e = *self.graph.entry(v);
                    let s = e.store as usize;
                    self.lin.stores[s]
                        .assign_one(self.graph.stores.stores[s].as_ref(), e.local as usize);
                    self.delta[self.doff[v]..self.doff[v] + self.dim[v]]
                        .iter_mut()
                        .for_each(|x| *x = 0.0);
                    stats.relinearized += 1;
                    for &er in &self.vertex_edges[v] {
                        let m = &mut self.edge_mark[er.fam as usize][er.e as usize];
                        if *m != epoch {
                            *m = epoch;
                            lin_edges.push(er);
                        }
                    }
                }
            }
        }
        stats.linearized_edges = lin_edges.len();
        lin_edges.sort_unstable_by_key(|er| (er.fam, er.e));
        let mut start = 0;
        while start < lin_edges.len() {
            let f = lin_edges[start].fam;
            let end = start + lin_edges[start..].partition_point(|er| er.fam == f);
            let ids: Vec<u32> = lin_edges[start..end].iter().map(|er| er.e).collect();
            self.graph.families[f as usize].linearize_into(
                &self.lin,
                &ids,
                &mut self.cache[f as usize],
            );
            start = end;
        }

        // The affected set: ancestors of every vertex of a (re)linearized edge.
        let mut last = Vec::new();
        for &er in &entering {
            for &(g, _) in self.graph.families[er.fam as usize].edge_vertices(er.e as usize) {
                if self.is_free(g as usize) && self.mark2[g as usize] != epoch {
                    self.mark2[g as usize] = epoch;
                    last.push(g);
                }
            }
        }
        if self.options.fill_check_interval > 0
            && self.updates % self.options.fill_check_interval == 0
            && !self.active.is_empty()
        {
            let fresh = self.fresh_factor_entries();
            if self.factor_entries as f64 > self.options.max_fill_ratio * fresh as f64 {
                self.needs_full = true;
            }
        }
        let full = self.needs_full;
        let new: Vec<u32> = self.active[self.active.len() - stats.new_vertices..].to_vec();
        if !full
            && self.options.row_updates
            && stats.relinearized == 0
            && self.can_update_rows(&entering, &new)
        {
            match self.update_rows(&entering, &new, epoch) {
                Ok(Some(order)) => {
                    stats.in_place = true;
                    stats.split = std::mem::take(&mut self.splits);
                    stats.affected = order.len();
                    let ts = Instant::now();
                    stats.recomputed = self.back_substitute(&order, &order, epoch);
                    stats.solve_seconds = ts.elapsed().as_secs_f64();
                    stats.factor_entries = self.factor_entries;
                    stats.refreshed = std::mem::take(&mut self.refreshed);
                    stats.seconds = t.elapsed().as_secs_f64();
                    return Ok(stats);
                }
                // An edge's rows cannot carry its gradient: refactor as usual.
                Ok(None) => {}
                Err(e) => {
                    self.needs_full = true;
                    return Err(OptimizeError::Singular { source: e });
                }
            }
        }
        let mut affected = Vec::new();
        if full {
            for &v in &self.active {
                self.mark[v as usize] = epoch;
            }
            affected = self.active.clone();
        } else {
            for &er in &lin_edges {
                for &(g, _) in self.graph.families[er.fam as usize].edge_vertices(er.e as usize) {
                    let mut v = g;
                    if !self.is_free(v as usize) {
                        continue;
                    }
                    while v != NONE && self.mark[v as usize] != epoch {
                        self.mark[v as usize] = epoch;
                        affected.push(v);
                        v = self.parent[v as usize];
                    }
                }
            }
        }
        // A column below an affected one in the same supernode caches no update matrix. The
        // affected part of a run is always its upper part (the ancestors of an affected column
        // are affected), and the lower part's columns are still valid: they become a
        // supernode of their own, whose update matrix is computed from them (iSAM2 would
        // re-eliminate the whole clique; at the top of a closure-dense tree the run is a
        // clique of a hundred poses, and the affected part usually its last one or two).
        if !full {
            for i in 0..affected.len() {
                let a = affected[i] as usize;
                for ci in 0..self.children[a].len() {
                    let c = self.children[a][ci] as usize;
                    if self.mark[c] != epoch && !self.cols[c].top {
                        self.refreshed += self.ensure_fresh(c, true) - 1;
                        stats.split += 1;
                    }
                }
            }
        }
        stats.full = full;
        stats.affected = affected.len();
        if !affected.is_empty() {
            match self.refactor(&affected, epoch) {
                Ok(order) => {
                    stats.front_entries = self.last_front_entries;
                    self.needs_full = false;
                    let ts = Instant::now();
                    stats.recomputed = self.back_substitute(&affected, &order, epoch);
                    stats.solve_seconds = ts.elapsed().as_secs_f64();
                }
                Err(e) => {
                    self.needs_full = true;
                    return Err(OptimizeError::Singular { source: e });
                }
            }
        }
        stats.factor_entries = self.factor_entries;
        stats.refreshed = std::mem::take(&mut self.refreshed);
        stats.seconds = t.elapsed().as_secs_f64();
        Ok(stats)
    }

    /// The vertices of edge `er` with their column offsets in the edge's Jacobian.
    fn edge_layout(&self, er: EdgeRef, buf: &mut Vec<(u32, usize)>) {
        buf.clear();
        let mut off = 0;
        for &(g, _) in self.graph.families[er.fam as usize].edge_vertices(er.e as usize) {
            buf.push((g, off));
            off += self.dim[g as usize];
        }
    }

    /// Makes column `c`, the upper end of the unaffected lower part `P` of a run (`c` and the
    /// chain of run members below it), the top of its own supernode: its update matrix is what
    /// eliminating `P`'s subtree adds to `c`'s rows,
    /// `U = Σ (the update matrices of P's other children, on those rows) − L_rP L_rPᵀ`,
    /// `L_rP` the rows of `P`'s columns at `c`'s rows (the last rows of each member's panel,
    /// the members sharing one structure), and its right-hand side `u = Σ u_child − L_rP y_P`.
    /// That is `O(s² |P|)` against the `O(|P|² m)` of eliminating `P` again. The update
    /// matrices of `P`'s other children must be fresh (see [`Self::ensure_fresh`]); this
    /// also recomputes a stale top's.
    fn compute_update(&mut self, c: usize) {
        let mut members = vec![c];
        while let Some(&ch) = self.children[*members.last().expect("c")]
            .iter()
            .find(|&&ch| !self.cols[ch as usize].top)
        {
            members.push(ch as usize);
        }
        let mut rowmap = std::mem::take(&mut self.rowmap);
        rowmap.resize(self.dim.len(), NONE);
        let mut s = 0;
        for &r in &self.cols[c].rows {
            rowmap[r as usize] = s as u32;
            s += self.dim[r as usize];
        }
        let mut update = vec![0.0; s * s];
        let mut u = vec![0.0; s];
        // The other children's update matrices, where both rows are `c`'s rows (their other
        // rows are members of `P`).
        let mut smap: Vec<usize> = Vec::new();
        for &a in &members {
            for &ch in &self.children[a] {
                let col = &self.cols[ch as usize];
                if !col.top {
                    continue;
                }
                smap.clear();
                for &rb in &col.rows {
                    let t = rowmap[rb as usize];
                    let d = self.dim[rb as usize];
                    if t == NONE {
                        smap.extend(std::iter::repeat_n(usize::MAX, d));
                    } else {
                        smap.extend(t as usize..t as usize + d);
                    }
                }
                let sc = smap.len();
                for (&t, &v) in smap.iter().zip(&col.u) {
                    if t != usize::MAX {
                        u[t] += v;
                    }
                }
                for jj in 0..sc {
                    let tc = smap[jj];
                    if tc == usize::MAX {
                        continue;
                    }
                    let seg = &col.update[jj * sc + jj..(jj + 1) * sc];
                    for (&tr, &v) in smap[jj..].iter().zip(seg) {
                        if tr == usize::MAX {
                            continue;
                        }
                        let (r, cc) = if tr >= tc { (tr, tc) } else { (tc, tr) };
                        update[cc * s + r] += v;
                    }
                }
            }
        }
        for &r in &self.cols[c].rows {
            rowmap[r as usize] = NONE;
        }
        self.rowmap = rowmap;
        // −L_rP L_rPᵀ and −L_rP y_P, from the members' columns gathered side by side.
        let k: usize = members.iter().map(|&a| self.dim[a]).sum();
        let mut g = Vec::with_capacity(s * k);
        let mut y = Vec::with_capacity(k);
        for &a in &members {
            let col = &self.cols[a];
            for t in 0..self.dim[a] {
                g.extend_from_slice(&col.panel[(t + 1) * col.m - s..(t + 1) * col.m]);
            }
            y.extend_from_slice(&self.y[self.doff[a]..][..self.dim[a]]);
        }
        front::subtract_gram(&g, s, k, &mut update);
        for (t, &yt) in y.iter().enumerate() {
            for (x, &l) in u.iter_mut().zip(&g[t * s..(t + 1) * s]) {
                *x -= l * yt;
            }
        }
        self.update_entries += update.len();
        self.update_entries -= self.cols[c].update.len();
        let col = &mut self.cols[c];
        col.update = update;
        col.u = u;
        col.top = true;
        col.stale = false;
    }

    /// Eliminates the affected columns again (the marks of `epoch` flag them), in a fresh
    /// order with the vertices of new edges (`mark2 == epoch`) at the end; commits the new
    /// columns only when every pivot is positive. Returns the affected vertices in their new
    /// elimination order.
    ///
    /// Multifrontal: column `a`'s frontal matrix holds `H`'s entries of `a` and the update
    /// matrices of its children in the new tree: the affected children made just before, and
    /// the orphaned subtree roots (unaffected columns whose parent is affected), whose stored
    /// update matrix sums the whole unaffected subtree's contribution (iSAM2's cached factor).
    fn refactor(&mut self, affected: &[u32], epoch: u32) -> Result<Vec<u32>, SolverError> {
        let n = affected.len();
        for (i, &a) in affected.iter().enumerate() {
            self.local[a as usize] = i as u32;
        }
        let in_a = |mark: &[u32], v: u32| mark[v as usize] == epoch;
        // The orphaned subtree roots: their rows are all affected (ancestors of an affected
        // parent).
        let mut orphans = Vec::new();
        for &a in affected {
            for &c in &self.children[a as usize] {
                if !in_a(&self.mark, c) {
                    orphans.push(c);
                }
            }
        }
        for &o in &orphans {
            self.refreshed += self.ensure_fresh(o as usize, false);
        }
        // The block graph of the affected part: edges among affected vertices, and a clique
        // on the rows of each orphan (its update matrix couples them).
        let mut adj: Vec<Vec<u32>> = vec![Vec::new(); n];
        let mut layout = Vec::new();
        for (i, &a) in affected.iter().enumerate() {
            for &er in &self.vertex_edges[a as usize] {
                self.edge_layout(er, &mut layout);
                for &(u, _) in &layout {
                    if u != a && in_a(&self.mark, u) {
                        adj[i].push(self.local[u as usize]);
                    }
                }
            }
        }
        let mut clique = Vec::new();
        for &o in &orphans {
            clique.clear();
            clique.extend(
                self.cols[o as usize]
                    .rows
                    .iter()
                    .map(|&r| self.local[r as usize]),
            );
            for (x, &p) in clique.iter().enumerate() {
                for &q in &clique[x + 1..] {
                    adj[p as usize].push(q);
                    adj[q as usize].push(p);
                }
            }
        }
        for l in &mut adj {
            l.sort_unstable();
            l.dedup();
        }
        // Order: AMD, then the vertices of new edges moved last (stable).
        let amd: Vec<u32> = if n > 2 {
            let mut col_ptr = Vec::with_capacity(n + 1);
            let mut row_idx = Vec::new();
            col_ptr.push(0);
            for (j, l) in adj.iter().enumerate() {
                row_idx.extend(l.iter().map(|&i| i as usize).filter(|&i| i < j));
                row_idx.push(j);
                col_ptr.push(row_idx.len());
            }
            amd_upper(n, &col_ptr, &row_idx)?
                .into_iter()
                .map(|i| i as u32)
                .collect()
        } else {
            (0..n as u32).collect()
        };
        let is_last = |mark2: &[u32], v: u32| mark2[v as usize] == epoch;
        let mut order: Vec<u32> = amd
            .iter()
            .copied()
            .filter(|&i| !is_last(&self.mark2, affected[i as usize]))
            .collect();
        order.extend(
            amd.iter()
                .copied()
                .filter(|&i| is_last(&self.mark2, affected[i as usize])),
        );
        let mut rank = vec![0u32; n];
        for (r, &i) in order.iter().enumerate() {
            rank[i as usize] = r as u32;
        }
        // Symbolic factorization of the affected part, in ranks; the orphans' new parents.
        let mut lists: Vec<Vec<u32>> = vec![Vec::new(); n];
        for (i, l) in adj.iter().enumerate() {
            let ri = rank[i];
            lists[ri as usize].extend(l.iter().map(|&j| rank[j as usize]).filter(|&rj| rj > ri));
        }
        let mut orphans_of: Vec<Vec<u32>> = vec![Vec::new(); n];
        for &o in &orphans {
            let mut rr: Vec<u32> = self.cols[o as usize]
                .rows
                .iter()
                .map(|&r| rank[self.local[r as usize] as usize])
                .collect();
            rr.sort_unstable();
            if let Some((&first, rest)) = rr.split_first() {
                lists[first as usize].extend_from_slice(rest);
                orphans_of[first as usize].push(o);
            }
        }
        let mut structs: Vec<Vec<u32>> = Vec::with_capacity(n);
        for r in 0..n {
            let mut s = std::mem::take(&mut lists[r]);
            s.sort_unstable();
            s.dedup();
            if let Some((&p, rest)) = s.split_first() {
                lists[p as usize].extend_from_slice(rest);
            }
            structs.push(s);
        }
        // Numeric factorization by supernodes: runs of consecutive ranks where each column's
        // structure is its successor plus the successor's structure (a chain sharing one
        // structure). A run is eliminated in one frontal matrix and caches one update matrix, at
        // its top; its columns are then stored one by one (for back-substitution).
        let mut new_cols: Vec<Column> = Vec::with_capacity(n);
        // Their right-hand sides, in the same order (committed with them).
        let mut new_y: Vec<f64> = Vec::new();
        let mut new_children: Vec<Vec<u32>> = vec![Vec::new(); n];
        let mut rowmap = std::mem::take(&mut self.rowmap);
        rowmap.resize(self.dim.len(), NONE);
        let mut smap: Vec<usize> = Vec::new();
        let (mut front_buf, mut rhs_buf) = (
            std::mem::take(&mut self.front_scratch),
            std::mem::take(&mut self.rhs_scratch),
        );
        let mut r0 = 0;
        self.last_front_entries = 0;
        while r0 < n {
            let mut r1 = r0;
            while r1 + 1 < n
                && structs[r1].first() == Some(&(r1 as u32 + 1))
                && structs[r1][1..] == structs[r1 + 1][..]
            {
                r1 += 1;
            }
            let members: Vec<usize> = (r0..=r1)
                .map(|r| affected[order[r] as usize] as usize)
                .collect();
            let top_rows: Vec<u32> = structs[r1]
                .iter()
                .map(|&rr| affected[order[rr as usize] as usize])
                .collect();
            let mut member_off = Vec::with_capacity(members.len());
            let mut m = 0;
            for &a in &members {
                member_off.push(m);
                rowmap[a] = m as u32;
                m += self.dim[a];
            }
            let ds = m;
            for &v in &top_rows {
                rowmap[v as usize] = m as u32;
                m += self.dim[v as usize];
            }
            // The frontal matrix: its first `ds` columns (`m × ds`, column-major, becoming the
            // panels of `L`), its trailing `s × s` part (column-major, lower triangle; becoming
            // the update matrix in place), and its right-hand side.
            let s = m - ds;
            self.last_front_entries += m * m;
            // The panel part and the right-hand side are scratch, reused from front to front
            // (a fresh large allocation is a fresh mapping, page-faulted in as it is zeroed);
            // the update matrix becomes the column's.
            front_buf.clear();
            front_buf.resize(m * ds, 0.0);
            let front = &mut front_buf;
            let mut update = vec![0.0; s * s];
            rhs_buf.clear();
            rhs_buf.resize(m, 0.0);
            let rhs = &mut rhs_buf;
            // H: the cached local systems of the edges at each member, into its columns.
            for (mi, &a) in members.iter().enumerate() {
                let (da, o) = (self.dim[a], member_off[mi]);
                for &er in &self.vertex_edges[a] {
                    self.edge_layout(er, &mut layout);
                    let width = self.graph.families[er.fam as usize].jacobian_width();
                    let stride = width * width + width;
                    let local = &self.cache[er.fam as usize]
                        [er.e as usize * stride..(er.e as usize + 1) * stride];
                    let oa = layout
                        .iter()
                        .find(|&&(g, _)| g as usize == a)
                        .map(|&(_, o)| o)
                        .expect("vertex of its own edge");
                    for c in 0..da {
                        rhs[o + c] -= local[width * width + oa + c];
                    }
                    for &(u, ou) in &layout {
                        let target = rowmap[u as usize];
                        // Rows before `a` belong to an earlier column.
                        if target == NONE || (target as usize) < o || !self.is_free(u as usize) {
                            continue;
                        }
                        let target = target as usize;
                        let du = self.dim[u as usize];
                        for c in 0..da {
                            let src = &local[(oa + c) * width + ou..][..du];
                            let dst = &mut front[(o + c) * m + target..][..du];
                            for (x, &h) in dst.iter_mut().zip(src) {
                                *x += h;
                            }
                        }
                    }
                }
            }
            let max_diag = (0..ds).fold(0.0f64, |mx, c| mx.max(front[c * m + c].abs()));
            // Extend-add the update matrices of the children outside the run.
            let outside = |c: u32| {
                let rc = rank[self.local[c as usize] as usize] as usize;
                !(r0..=r1).contains(&rc)
            };
            let mut kids: Vec<(bool, u32)> = Vec::new();
            for r in r0..=r1 {
                kids.extend(
                    new_children[r]
                        .iter()
                        .filter(|&&c| outside(c))
                        .map(|&c| (true, c)),
                );
                kids.extend(orphans_of[r].iter().map(|&o| (false, o)));
            }
            for (from_new, c) in kids {
                let col = if from_new {
                    &new_cols[rank[self.local[c as usize] as usize] as usize]
                } else {
                    &self.cols[c as usize]
                };
                // The child's scalar rows in the front. U's lower triangle is in the child's row
                // order; an entry that lands above the front's diagonal (an orphan's rows keep
                // their old order) is added transposed.
                smap.clear();
                for &rb in &col.rows {
                    let t = rowmap[rb as usize] as usize;
                    smap.extend(t..t + self.dim[rb as usize]);
                }
                for (&t, &v) in smap.iter().zip(&col.u) {
                    rhs[t] += v;
                }
                let sc = smap.len();
                let monotone = smap.windows(2).all(|w| w[0] < w[1]);
                for jj in 0..sc {
                    let tc = smap[jj];
                    let seg = &col.update[jj * sc + jj..(jj + 1) * sc];
                    let rows_j = &smap[jj..];
                    if monotone && tc >= ds {
                        // Column `tc − ds` of the trailing part.
                        let dst = &mut update[(tc - ds) * s..(tc - ds + 1) * s];
                        for (&tr, &v) in rows_j.iter().zip(seg) {
                            dst[tr - ds] += v;
                        }
                    } else if monotone {
                        let dst = &mut front[tc * m..(tc + 1) * m];
                        for (&tr, &v) in rows_j.iter().zip(seg) {
                            dst[tr] += v;
                        }
                    } else {
                        for (&tr, &v) in rows_j.iter().zip(seg) {
                            let (r, c) = if tr >= tc { (tr, tc) } else { (tc, tr) };
                            if c < ds {
                                front[c * m + r] += v;
                            } else {
                                update[(c - ds) * s + r - ds] += v;
                            }
                        }
                    }
                }
            }
            for &a in &members {
                rowmap[a] = NONE;
            }
            for &v in &top_rows {
                rowmap[v as usize] = NONE;
            }
            let epsilon = PIVOT_TOLERANCE * max_diag.max(f64::MIN_POSITIVE);
            // The panel becomes `L`'s columns, the trailing part `F_rr − L_r L_rᵀ` (the update
            // matrix).
            if let Err(c) = front::eliminate(front, m, ds, &mut update, epsilon) {
                self.rowmap = rowmap;
                let mi = member_off.partition_point(|&o| o <= c) - 1;
                return Err(SolverError::NotPositiveDefinite {
                    column: Some(members[mi]),
                });
            }
            // Forward substitution by columns (contiguous in the panel; by rows it would stride
            // over the whole front): `y = L₁₁⁻¹ f₁` in the first `ds` entries, and the update
            // matrix's right-hand side `u = f_r − L_r y` in the rest.
            for c in 0..ds {
                let col = &front[c * m..(c + 1) * m];
                let yc = rhs[c] / col[c];
                rhs[c] = yc;
                for (x, &l) in rhs[c + 1..].iter_mut().zip(&col[c + 1..]) {
                    *x -= l * yc;
                }
            }
            let u = rhs[ds..].to_vec();
            // One column per member: its rows are the later members and the run's rows.
            let last = members.len() - 1;
            let (mut update, mut u) = (Some(update), Some(u));
            for (mi, &a) in members.iter().enumerate() {
                let (da, o) = (self.dim[a], member_off[mi]);
                let mut rows: Vec<u32> = members[mi + 1..].iter().map(|&v| v as u32).collect();
                rows.extend_from_slice(&top_rows);
                let mi_m = m - o;
                let mut panel = Vec::with_capacity(mi_m * da);
                for c in 0..da {
                    panel.extend_from_slice(&front[(o + c) * m + o..(o + c + 1) * m]);
                }
                if let Some(&p) = rows.first() {
                    new_children[rank[self.local[p as usize] as usize] as usize].push(a as u32);
                }
                let top = mi == last;
                new_y.extend_from_slice(&rhs[o..o + da]);
                new_cols.push(Column {
                    rows,
                    m: mi_m,
                    panel,
                    update: if top {
                        update.take().unwrap_or_default()
                    } else {
                        Vec::new()
                    },
                    u: if top {
                        u.take().unwrap_or_default()
                    } else {
                        Vec::new()
                    },
                    top,
                    stale: false,
                });
            }
            r0 = r1 + 1;
        }
        self.rowmap = rowmap;
        (self.front_scratch, self.rhs_scratch) = (front_buf, rhs_buf);
        // Commit.
        let base = self.next_pos;
        self.next_pos += n as u64;
        for &a in affected {
            self.children[a as usize].clear();
        }
        let mut yo = 0;
        for (r, col) in new_cols.into_iter().enumerate() {
            let a = affected[order[r] as usize] as usize;
            let da = self.dim[a];
            self.y[self.doff[a]..][..da].copy_from_slice(&new_y[yo..yo + da]);
            yo += da;
            self.pos[a] = base + r as u64;
            self.parent[a] = col.rows.first().copied().unwrap_or(NONE);
            self.factor_entries -= self.cols[a].panel.len();
            self.factor_entries += col.panel.len();
            self.update_entries -= self.cols[a].update.len();
            self.update_entries += col.update.len();
            self.cols[a] = col;
        }
        for r in 0..n {
            let a = affected[order[r] as usize];
            let p = self.parent[a as usize];
            if p != NONE {
                self.children[p as usize].push(a);
            }
        }
        for (r, os) in orphans_of.iter().enumerate() {
            let p = affected[order[r] as usize];
            for &o in os {
                self.parent[o as usize] = p;
                self.children[p as usize].push(o);
            }
        }
        Ok(order.iter().map(|&i| affected[i as usize]).collect())
    }

    /// Recomputes `Δ` of the affected vertices (in `order`, their elimination order) and down
    /// the tree while a vertex above changed by more than the wildfire threshold; writes their
    /// estimates. Returns how many were recomputed.
    ///
    /// Below the affected set the tree is walked a level at a time: a column's rows are its
    /// ancestors, so once a level is solved the next one's wildfire tests are all decided.
    /// After a loop closure most of the tree is recomputed, one column of a hundred entries
    /// each, and the time goes into waiting for memory: each column's entry, rows and panel
    /// are separate heap blocks, a dependent chain of cache misses per column when visited
    /// one by one. Testing a whole level first lets those loads of different columns overlap
    /// (the first touch of each panel included), and the test reads the parent (one of its
    /// rows) from the per-vertex `parent` array before it reads the column's rows.
    fn back_substitute(&mut self, _affected: &[u32], order: &[u32], epoch: u32) -> usize {
        let wf = self.options.wildfire_threshold;
        // `mark2 == changed` flags vertices whose Δ changed by more than `wf`.
        let changed = epoch | 1 << 30;
        let mut count = 0;
        let mut level = Vec::new();
        for &a in order.iter().rev() {
            if self.solve_delta(a as usize, wf) {
                self.mark2[a as usize] = changed;
            }
            count += 1;
            for &c in &self.children[a as usize] {
                if self.mark[c as usize] != epoch {
                    level.push(c);
                }
            }
        }
        let mut next = Vec::new();
        let mut pass = Vec::new();
        while !level.is_empty() {
            pass.clear();
            let mut touched = 0.0;
            for &c in &level {
                let c = c as usize;
                let col = &self.cols[c];
                let p = self.parent[c];
                debug_assert!(p == NONE || col.rows.contains(&p));
                let any = (p != NONE && self.mark2[p as usize] == changed)
                    || col.rows.iter().any(|&r| self.mark2[r as usize] == changed);
                if any {
                    let last_row = col.rows.last().copied().unwrap_or(0);
                    touched += col.panel.first().copied().unwrap_or(0.0) + f64::from(last_row);
                    pass.push(c as u32);
                }
            }
            std::hint::black_box(touched);
            for &c in &pass {
                let c = c as usize;
                if self.solve_delta(c, wf) {
                    self.mark2[c] = changed;
                }
                count += 1;
                next.extend_from_slice(&self.children[c]);
            }
            std::mem::swap(&mut level, &mut next);
            next.clear();
        }
        count
    }

    /// `Δ_v = L_vv⁻ᵀ (y_v − Σ L_rvᵀ Δ_r)`; writes the estimate; whether an entry changed by more
    /// than `wf`.
    fn solve_delta(&mut self, v: usize, wf: f64) -> bool {
        let d = self.dim[v];
        let col = &self.cols[v];
        let m = col.m;
        // The row blocks' Δ, gathered in panel order (the row blocks are consecutive from row
        // `d`), so each column's sum is one contiguous dot product; into a buffer of the final
        // length (the row blocks fill rows `d..m`), cheaper per block than appending.
        let mut xr = std::mem::take(&mut self.gather);
        xr.resize(m - d, 0.0);
        let mut t = 0;
        for &r in &col.rows {
            let (o, dr) = (self.doff[r as usize], self.dim[r as usize]);
            copy_block(&mut xr[t..t + dr], &self.delta[o..o + dr]);
            t += dr;
        }
        debug_assert_eq!(t, m - d);
        let mut x = [0.0f64; 16];
        let mut heap;
        let x: &mut [f64] = if d <= 16 {
            &mut x[..d]
        } else {
            heap = vec![0.0; d];
            &mut heap
        };
        // Three columns at a time in one pass over the gathered `Δ` (each entry loaded once
        // per three columns instead of once per column), the rest one by one.
        let y = &self.y[self.doff[v]..][..d];
        let mut c0 = 0;
        while c0 + 3 <= d {
            let cols3 = [
                &col.panel[c0 * m + d..(c0 + 1) * m],
                &col.panel[(c0 + 1) * m + d..(c0 + 2) * m],
                &col.panel[(c0 + 2) * m + d..(c0 + 3) * m],
            ];
            #[cfg(target_arch = "x86_64")]
            let sums = match self.simd {
                Some(simd) => simd.vectorize(
                    #[inline(always)]
                    || dot3_fma(simd, cols3, &xr),
                ),
                None => dot3(cols3, &xr),
            };
            #[cfg(not(target_arch = "x86_64"))]
            let sums = dot3(cols3, &xr);
            for k in 0..3 {
                x[c0 + k] = y[c0 + k] - sums[k];
            }
            c0 += 3;
        }
        for c in c0..d {
            x[c] = y[c] - dot(&col.panel[c * m + d..(c + 1) * m], &xr);
        }
        self.gather = xr;
        for c in (0..d).rev() {
            let mut s = x[c];
            for i in c + 1..d {
                s -= col.panel[c * m + i] * x[i];
            }
            x[c] = s / col.panel[c * m + c];
        }
        let old = &mut self.delta[self.doff[v]..self.doff[v] + d];
        let mut big = 0.0f64;
        for (o, &n) in old.iter_mut().zip(x.iter()) {
            big = big.max((n - *o).abs());
            *o = n;
        }
        self.write_estimate(v);
        big > wf
    }

    /// Recomputes every `Δ` from the current factor (no wildfire cut-off) and writes every
    /// estimate: the exact solution of the current linear system.
    pub fn refresh_estimate(&mut self) {
        let mut order = self.active.clone();
        order.sort_unstable_by_key(|&v| std::cmp::Reverse(self.pos[v as usize]));
        for v in order {
            self.solve_delta(v as usize, f64::INFINITY);
        }
    }

    /// Scalar entries of `L` for a fresh AMD ordering of the whole system (the fill check).
    fn fresh_factor_entries(&mut self) -> usize {
        let n = self.active.len();
        for (i, &v) in self.active.iter().enumerate() {
            self.local[v as usize] = i as u32;
        }
        let mut adj: Vec<Vec<usize>> = vec![Vec::new(); n];
        let mut layout = Vec::new();
        for (i, &v) in self.active.iter().enumerate() {
            for &er in &self.vertex_edges[v as usize] {
                self.edge_layout(er, &mut layout);
                for &(u, _) in &layout {
                    if u != v && self.in_sys[u as usize] {
                        let j = self.local[u as usize] as usize;
                        if j < i {
                            adj[i].push(j);
                        }
                    }
                }
            }
        }
        let dims: Vec<usize> = self.active.iter().map(|&v| self.dim[v as usize]).collect();
        let Ok(pattern) = crate::structure::BlockPattern::from_block_adjacency(dims, adj) else {
            return usize::MAX;
        };
        match crate::solver::ordering::best(&pattern) {
            Ok(b) => b.cost.nnz as usize,
            Err(_) => usize::MAX,
        }
    }
}

/// Errors of the incremental optimizer's set-up calls.
#[derive(Debug, thiserror::Error, Clone, PartialEq, Eq)]
pub enum IncrementalError {
    /// The vertex is already in the linear system: its flags and linearization point belong
    /// to the optimizer now.
    #[error("vertex #{index} is already in the incremental system")]
    InSystem {
        /// Insertion index of the vertex.
        index: usize,
    },
}

/// `Σ aᵢ bᵢ` with four independent partial sums, so the loop vectorizes (a single running sum
/// is a chain of dependent additions the compiler may not reorder).
fn dot(a: &[f64], b: &[f64]) -> f64 {
    debug_assert_eq!(a.len(), b.len());
    let mut acc = [0.0f64; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..4 {
            acc[k] += x[k] * y[k];
        }
    }
    let mut tail = 0.0;
    for (x, y) in ra.iter().zip(rb) {
        tail += x * y;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// Three [`dot`]s against one `b`, in one pass (each sum in `dot`'s order: the same bits).
fn dot3(a: [&[f64]; 3], b: &[f64]) -> [f64; 3] {
    let n = b.len();
    debug_assert!(a.iter().all(|x| x.len() == n));
    let mut acc = [[0.0f64; 4]; 3];
    let full = n - n % 4;
    let mut i = 0;
    while i < full {
        let y = &b[i..i + 4];
        for (accj, aj) in acc.iter_mut().zip(&a) {
            let x = &aj[i..i + 4];
            for k in 0..4 {
                accj[k] += x[k] * y[k];
            }
        }
        i += 4;
    }
    let mut out = [0.0; 3];
    for ((o, accj), aj) in out.iter_mut().zip(&acc).zip(&a) {
        let mut tail = 0.0;
        for (x, y) in aj[full..].iter().zip(&b[full..]) {
            tail += x * y;
        }
        *o = (accj[0] + accj[1]) + (accj[2] + accj[3]) + tail;
    }
    out
}

/// [`dot3`] with AVX2 fused multiply-adds, four rows at a time: back-substitution is most of
/// an update's instructions where a loop closure moves much of the graph (thousands of
/// columns of a hundred rows and more at the top of the tree). A fused product rounds once,
/// so the sums differ from [`dot3`]'s in the last bits; which one runs is decided once per
/// optimizer by the processor (pulp's run-time detection), as the Schur complement's kernels.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn dot3_fma(simd: pulp::x86::V3, a: [&[f64]; 3], b: &[f64]) -> [f64; 3] {
    use pulp::f64x4;
    let n = b.len();
    debug_assert!(a.iter().all(|x| x.len() == n));
    let quad = |x: &[f64]| f64x4(x[0], x[1], x[2], x[3]);
    let zero = simd.splat_f64x4(0.0);
    let mut acc = [zero; 3];
    let chunks = a[0]
        .chunks_exact(4)
        .zip(a[1].chunks_exact(4))
        .zip(a[2].chunks_exact(4))
        .zip(b.chunks_exact(4));
    for (((x0, x1), x2), y) in chunks {
        let y = quad(y);
        acc[0] = simd.mul_add_f64x4(quad(x0), y, acc[0]);
        acc[1] = simd.mul_add_f64x4(quad(x1), y, acc[1]);
        acc[2] = simd.mul_add_f64x4(quad(x2), y, acc[2]);
    }
    let full = n - n % 4;
    let mut out = [0.0; 3];
    for ((o, s), aj) in out.iter_mut().zip(acc).zip(&a) {
        let mut tail = 0.0f64;
        for (x, y) in aj[full..].iter().zip(&b[full..]) {
            tail = x.mul_add(*y, tail);
        }
        *o = (s.0 + s.1) + (s.2 + s.3) + tail;
    }
    out
}

/// Copies a vertex-sized block (`dst` and `src` of one length). For the dimensions of the
/// shipped vertices the copy has a size known at compile time and is inlined: a `memcpy` call
/// per block of 2 to 6 values costs more than the copy, and back-substitution and the row
/// updates copy one per row block.
#[inline]
fn copy_block(dst: &mut [f64], src: &[f64]) {
    match src.len() {
        2 => dst.copy_from_slice(&<[f64; 2]>::try_from(src).expect("2")),
        3 => dst.copy_from_slice(&<[f64; 3]>::try_from(src).expect("3")),
        6 => dst.copy_from_slice(&<[f64; 6]>::try_from(src).expect("6")),
        _ => dst.copy_from_slice(src),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The three-column products of back-substitution: `dot3` gives `dot`'s bits, the AVX2
    /// kernel the same sums to rounding, at every length (whole quads and tails).
    #[test]
    fn three_column_products_agree_with_dot() {
        for n in [0usize, 1, 3, 4, 5, 8, 11, 64, 131] {
            let col = |j: usize| -> Vec<f64> {
                (0..n)
                    .map(|i| ((i * 7 + j * 3) % 11) as f64 * 0.37 - 1.9)
                    .collect()
            };
            let (a0, a1, a2) = (col(0), col(1), col(2));
            let b: Vec<f64> = (0..n).map(|i| 1.0 / (i as f64 + 1.7)).collect();
            let plain = dot3([&a0, &a1, &a2], &b);
            let each = [dot(&a0, &b), dot(&a1, &b), dot(&a2, &b)];
            assert_eq!(plain, each, "n = {n}");
            #[cfg(target_arch = "x86_64")]
            if let Some(simd) = pulp::x86::V3::try_new() {
                let fused = simd.vectorize(|| dot3_fma(simd, [&a0, &a1, &a2], &b));
                for (f, p) in fused.iter().zip(&plain) {
                    let scale: f64 = a0.iter().zip(&b).map(|(x, y)| (x * y).abs()).sum();
                    assert!(
                        (f - p).abs() <= 1e-14 * scale.max(1.0),
                        "n = {n}: {f} vs {p}"
                    );
                }
                if n > 0 {
                    assert!(fused.iter().any(|&f| f != 0.0));
                }
            }
        }
    }
}
