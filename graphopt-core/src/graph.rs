//! The graph: typed vertex stores and one typed collection per edge type ("edge families").
//!
//! Vertices of type `V` live in one `Vec<V>`; edges of type `Ed` live in one `Vec<Ed>`.
//! The optimizer reaches each edge family through a single dynamic call per pass, and
//! the loop inside it is monomorphized for `Ed`.

use std::any::{Any, TypeId};
use std::collections::HashMap;
use std::sync::Arc;

use crate::edge::Edge;
use crate::error::GraphError;
use crate::family::{EdgeFamily, Family};
use crate::robust::RobustKernel;
use crate::vertex::{AnyVertexId, Vertex, VertexId, VertexSet};

/// Type-erased store of all vertices of one type.
pub(crate) trait AnyStore: Send + Sync {
    fn as_any(&self) -> &dyn Any;
    fn as_any_mut(&mut self) -> &mut dyn Any;
    fn dim(&self) -> usize;
    fn oplus(&mut self, local: usize, delta: &[f64]);
    fn clone_box(&self) -> Box<dyn AnyStore>;
    fn copy_from(&mut self, other: &dyn AnyStore);
    fn type_name(&self) -> &'static str;
    /// Sets vertex `local` to a copy of the same vertex in `other` (a store of the same type).
    fn assign_one(&mut self, other: &dyn AnyStore, local: usize);
}

impl<V: Vertex> AnyStore for Vec<V> {
    fn as_any(&self) -> &dyn Any {
        self
    }
    fn as_any_mut(&mut self) -> &mut dyn Any {
        self
    }
    fn dim(&self) -> usize {
        V::DIM
    }
    fn oplus(&mut self, local: usize, delta: &[f64]) {
        self[local].oplus(delta)
    }
    fn clone_box(&self) -> Box<dyn AnyStore> {
        Box::new(self.clone())
    }
    fn copy_from(&mut self, other: &dyn AnyStore) {
        let other = other
            .as_any()
            .downcast_ref::<Vec<V>>()
            .expect("snapshot store of the same type");
        self.clone_from(other);
    }
    fn type_name(&self) -> &'static str {
        std::any::type_name::<V>()
    }
    fn assign_one(&mut self, other: &dyn AnyStore, local: usize) {
        let other = other
            .as_any()
            .downcast_ref::<Vec<V>>()
            .expect("store of the same type");
        self[local].clone_from(&other[local]);
    }
}

/// All vertex stores of a graph, indexed by vertex type.
#[derive(Default)]
pub struct VertexStores {
    pub(crate) stores: Vec<Box<dyn AnyStore>>,
    types: Vec<TypeId>,
    index: HashMap<TypeId, usize>,
}

impl VertexStores {
    /// The estimates of every vertex of type `V`, indexed by the handles' local index.
    pub fn get<V: Vertex>(&self) -> &[V] {
        match self.index.get(&TypeId::of::<V>()) {
            Some(&s) => self.stores[s]
                .as_any()
                .downcast_ref::<Vec<V>>()
                .expect("store registered under its own TypeId"),
            None => &[],
        }
    }

    /// The estimates of every vertex of type `V`, mutable (empty, and no store created, if
    /// there is none).
    pub(crate) fn get_mut<V: Vertex>(&mut self) -> &mut [V] {
        match self.index.get(&TypeId::of::<V>()) {
            Some(&s) => self.stores[s]
                .as_any_mut()
                .downcast_mut::<Vec<V>>()
                .expect("store registered under its own TypeId"),
            None => &mut [],
        }
    }

    /// A copy of every store (same types, same store indices).
    pub(crate) fn clone_all(&self) -> Self {
        Self {
            stores: self.stores.iter().map(|s| s.clone_box()).collect(),
            types: self.types.clone(),
            index: self.index.clone(),
        }
    }

    /// Appends a vertex to the store of `V`; returns its store index and local index.
    pub(crate) fn push<V: Vertex>(&mut self, v: V) -> (usize, usize) {
        let (s, vec) = self.get_mut_or_insert::<V>();
        vec.push(v);
        (s, vec.len() - 1)
    }

    /// Mutable access to one vertex of type `V`.
    pub(crate) fn get_one_mut<V: Vertex>(&mut self, local: usize) -> &mut V {
        &mut self.get_mut_or_insert::<V>().1[local]
    }

    fn get_mut_or_insert<V: Vertex>(&mut self) -> (usize, &mut Vec<V>) {
        let next = self.stores.len();
        let s = *self.index.entry(TypeId::of::<V>()).or_insert(next);
        if s == next {
            self.stores.push(Box::new(Vec::<V>::new()));
            self.types.push(TypeId::of::<V>());
        }
        let store = self.stores[s]
            .as_any_mut()
            .downcast_mut::<Vec<V>>()
            .expect("store registered under its own TypeId");
        (s, store)
    }
}

/// Where one vertex lives and how the optimizer treats it.
#[derive(Clone, Copy, Debug)]
pub(crate) struct VertexEntry {
    pub store: u32,
    pub local: u32,
    pub fixed: bool,
    pub marginalized: bool,
}

/// A saved copy of every estimate, to undo a rejected step.
pub struct Snapshot {
    stores: Vec<Box<dyn AnyStore>>,
}

/// A least-squares problem on a graph: vertices (state variables) and edges (error terms).
///
/// ```
/// use graphopt_core::{Edge, Graph, Vertex, VertexId};
/// use nalgebra::{SMatrix, SVector};
/// #[derive(Clone, Debug)]
/// struct Scalar(f64);
/// impl Vertex for Scalar {
///     const DIM: usize = 1;
///     fn oplus(&mut self, d: &[f64]) { self.0 += d[0]; }
/// }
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
/// let mut g = Graph::new();
/// let a = g.add_vertex(Scalar(0.0));
/// let b = g.add_vertex(Scalar(0.0));
/// g.set_fixed(a, true);
/// g.add_edge(Difference { ids: (a, b), z: 1.0, info: SMatrix::<f64, 1, 1>::new(2.0) }).unwrap();
/// assert_eq!(g.chi2(), 2.0);
/// ```
#[derive(Default)]
pub struct Graph {
    pub(crate) stores: VertexStores,
    pub(crate) vertices: Vec<VertexEntry>,
    pub(crate) families: Vec<Box<dyn EdgeFamily>>,
    family_index: HashMap<TypeId, usize>,
    /// The family the last edge went to: readers add millions of edges of one type in a
    /// row, and a hash of the type per edge cost as much as storing the edge.
    last_family: Option<(TypeId, usize)>,
    /// The vertex indices of the edge being added (reused: no allocation per edge).
    idx_scratch: Vec<(u32, u32)>,
    /// Bumped whenever vertices or edges are added or flags change: the structure of `H`
    /// built for one topology is reused only while this is unchanged.
    pub(crate) topology_version: u64,
}

impl Graph {
    /// An empty graph.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a vertex with the given initial estimate.
    pub fn add_vertex<V: Vertex>(&mut self, estimate: V) -> VertexId<V> {
        let (store, vec) = self.stores.get_mut_or_insert::<V>();
        let local = vec.len() as u32;
        vec.push(estimate);
        let global = self.vertices.len() as u32;
        self.vertices.push(VertexEntry {
            store: store as u32,
            local,
            fixed: false,
            marginalized: false,
        });
        self.topology_version += 1;
        VertexId::new(global, local)
    }

    /// Adds an edge. Fails if it refers to a vertex not in this graph, or connects a vertex
    /// to itself.
    pub fn add_edge<Ed, const E: usize, const D: usize>(
        &mut self,
        edge: Ed,
    ) -> Result<(), GraphError>
    where
        Ed: Edge<E, D>,
    {
        const {
            assert!(
                D == <Ed::Vertices as VertexSet>::TOTAL_DIM,
                "edge Jacobian width D differs from the sum of its vertices' dimensions"
            )
        };
        let mut idx = std::mem::take(&mut self.idx_scratch);
        idx.clear();
        <Ed::Vertices as VertexSet>::indices(&edge.vertices(), &mut idx);
        for (k, &(g, l)) in idx.iter().enumerate() {
            let ok = self.vertices.get(g as usize).is_some_and(|v| {
                v.local == l
                    && self.stores.stores[v.store as usize].dim()
                        == <Ed::Vertices as VertexSet>::dim(k)
            });
            // (An error drops the buffer: the next edge allocates one again.)
            if !ok {
                return Err(GraphError::UnknownVertex { index: g as usize });
            }
            if idx[..k].iter().any(|&(h, _)| h == g) {
                return Err(GraphError::SelfLoop { index: g as usize });
            }
        }
        self.family_mut::<Ed, E, D>().push(edge, &idx);
        self.idx_scratch = idx;
        self.topology_version += 1;
        Ok(())
    }

    /// The family of `Ed`, created empty if the graph has none yet.
    fn family_mut<Ed: Edge<E, D>, const E: usize, const D: usize>(
        &mut self,
    ) -> &mut Family<Ed, E, D> {
        let t = TypeId::of::<Ed>();
        let f = match self.last_family {
            Some((lt, f)) if lt == t => f,
            _ => {
                let next = self.families.len();
                let f = *self.family_index.entry(t).or_insert(next);
                if f == next {
                    self.families.push(Box::new(Family::<Ed, E, D>::new()));
                    self.topology_version += 1;
                }
                self.last_family = Some((t, f));
                f
            }
        };
        self.families[f]
            .as_any_mut()
            .downcast_mut::<Family<Ed, E, D>>()
            .expect("family registered under its own TypeId")
    }

    fn family<Ed: Edge<E, D>, const E: usize, const D: usize>(&self) -> Option<&Family<Ed, E, D>> {
        let &f = self.family_index.get(&TypeId::of::<Ed>())?;
        self.families[f].as_any().downcast_ref::<Family<Ed, E, D>>()
    }

    /// Sets the robust kernel of every edge of type `Ed`, including edges added later
    /// (`None` removes it). Replaces any per-edge kernel of that type. See [`crate::robust`]
    /// for the semantics: the cost becomes `Σ ρ(eᵀ Ω e)`.
    ///
    /// ```
    /// # use graphopt_core::{Edge, Graph, Vertex, VertexId};
    /// # use graphopt_core::nalgebra::{SMatrix, SVector};
    /// # #[derive(Clone, Debug)] struct P(f64);
    /// # impl Vertex for P { const DIM: usize = 1; fn oplus(&mut self, d: &[f64]) { self.0 += d[0]; } }
    /// # #[derive(Clone, Debug)] struct Prior(VertexId<P>, f64, SMatrix<f64, 1, 1>);
    /// # impl Edge<1, 1> for Prior {
    /// #     type Vertices = (P,);
    /// #     fn vertices(&self) -> (VertexId<P>,) { (self.0,) }
    /// #     fn information(&self) -> &SMatrix<f64, 1, 1> { &self.2 }
    /// #     fn error(&self, (p,): (&P,)) -> SVector<f64, 1> { SVector::<f64, 1>::new(p.0 - self.1) }
    /// # }
    /// use std::sync::Arc;
    /// use graphopt_core::robust::Huber;
    /// let mut g = Graph::new();
    /// let p = g.add_vertex(P(0.0));
    /// g.add_edge(Prior(p, 3.0, SMatrix::<f64, 1, 1>::new(1.0))).unwrap();
    /// assert_eq!(g.chi2(), 9.0);
    /// g.set_robust_kernel::<Prior, 1, 1>(Some(Arc::new(Huber::new(1.0))));
    /// assert_eq!(g.chi2(), 5.0); // 2·δ·√s − δ² with √s = 3
    /// assert_eq!(g.plain_chi2(), 9.0);
    /// ```
    pub fn set_robust_kernel<Ed: Edge<E, D>, const E: usize, const D: usize>(
        &mut self,
        kernel: Option<Arc<dyn RobustKernel>>,
    ) {
        self.family_mut::<Ed, E, D>().set_kernel(kernel);
    }

    /// Sets the robust kernel of the `index`-th edge of type `Ed` (in insertion order, as in
    /// [`edges_of`](Self::edges_of)); `None` removes it.
    ///
    /// # Panics
    /// If there are not more than `index` edges of type `Ed`.
    pub fn set_edge_robust_kernel<Ed: Edge<E, D>, const E: usize, const D: usize>(
        &mut self,
        index: usize,
        kernel: Option<Arc<dyn RobustKernel>>,
    ) {
        self.family_mut::<Ed, E, D>().set_edge_kernel(index, kernel);
    }

    /// The robust kernel of the `index`-th edge of type `Ed`, if it has one.
    pub fn robust_kernel<Ed: Edge<E, D>, const E: usize, const D: usize>(
        &self,
        index: usize,
    ) -> Option<&Arc<dyn RobustKernel>> {
        self.family::<Ed, E, D>()?.edge_kernel(index)
    }

    /// Sets the robust kernel (`None` removes it) of every edge, of any type, whose vertices
    /// satisfy `pred`; returns the number of edges matched. Edges added later are not affected.
    ///
    /// This is how the CLI applies `--robust-non-sequential`: the predicate sees the vertices
    /// of each edge, in the edge's order, and chooses by their file ids.
    pub fn set_robust_kernel_where(
        &mut self,
        kernel: Option<Arc<dyn RobustKernel>>,
        mut pred: impl FnMut(&[AnyVertexId]) -> bool,
    ) -> usize {
        let mut buf = Vec::new();
        let mut count = 0;
        for fam in &mut self.families {
            count += fam.set_robust_kernel_where(kernel.clone(), &mut |vs| {
                buf.clear();
                buf.extend(vs.iter().map(|&(g, _)| AnyVertexId(g)));
                pred(&buf)
            });
        }
        count
    }

    /// Whether any edge has a robust kernel.
    pub fn has_robust_kernels(&self) -> bool {
        self.families.iter().any(|f| f.has_robust_kernels())
    }

    /// Sets a weight `c ≥ 0` on every edge, in the order of
    /// [`edge_vertex_lists`](Self::edge_vertex_lists) (family by family, each in insertion
    /// order): an edge then adds `c·ρ'(s)·JᵀΩJ` to `H` and costs `c·ρ(s)`. `None` sets every
    /// weight back to 1. The structure of `H` does not change, so a [`System`](crate::System)
    /// built for this graph stays valid: this is how graduated non-convexity ([`crate::gnc`])
    /// reweights its stages.
    ///
    /// # Panics
    /// If `weights` does not hold [`num_edges`](Self::num_edges) entries.
    pub fn set_edge_weights(&mut self, weights: Option<&[f64]>) {
        match weights {
            None => self.families.iter_mut().for_each(|f| f.set_weights(None)),
            Some(w) => {
                assert_eq!(w.len(), self.num_edges(), "one weight per edge");
                let mut start = 0;
                for f in &mut self.families {
                    let n = f.len();
                    f.set_weights(Some(&w[start..start + n]));
                    start += n;
                }
            }
        }
    }

    /// Whether any edge has a weight other than 1 ([`set_edge_weights`](Self::set_edge_weights)).
    pub fn has_edge_weights(&self) -> bool {
        self.families.iter().any(|f| f.has_weights())
    }

    /// `eᵀ Ω e` of every edge at the current estimate, ignoring kernels and weights, in the
    /// order of [`edge_vertex_lists`](Self::edge_vertex_lists), into `out` (resized).
    pub fn edge_squared_errors(&self, out: &mut Vec<f64>) {
        out.resize(self.num_edges(), 0.0);
        let parallel = rayon::current_num_threads() > 1;
        let mut start = 0;
        for f in &self.families {
            let n = f.len();
            f.squared_errors(&self.stores, &mut out[start..start + n], parallel);
            start += n;
        }
    }

    /// The error dimension of every edge, in the order of
    /// [`edge_vertex_lists`](Self::edge_vertex_lists).
    pub fn edge_error_dims(&self) -> Vec<usize> {
        self.families
            .iter()
            .flat_map(|f| std::iter::repeat_n(f.error_dim(), f.len()))
            .collect()
    }

    /// Removes every edge `k` (in the order of [`edge_vertex_lists`](Self::edge_vertex_lists))
    /// with `keep[k] == false`; returns how many were removed. The topology changes: a
    /// [`System`](crate::System) built before is no longer valid.
    ///
    /// # Panics
    /// If `keep` does not hold [`num_edges`](Self::num_edges) entries.
    pub fn retain_edges(&mut self, keep: &[bool]) -> usize {
        assert_eq!(keep.len(), self.num_edges(), "one flag per edge");
        let mut start = 0;
        for f in &mut self.families {
            let n = f.len();
            f.retain_edges(&keep[start..start + n]);
            start += n;
        }
        self.topology_version += 1;
        keep.iter().filter(|&&k| !k).count()
    }

    /// The current estimate of a vertex.
    pub fn vertex<V: Vertex>(&self, id: VertexId<V>) -> &V {
        &self.stores.get::<V>()[id.local as usize]
    }

    /// The typed handle of a vertex, if it has type `V`.
    pub fn typed<V: Vertex>(&self, id: AnyVertexId) -> Option<VertexId<V>> {
        let e = self.vertices.get(id.index())?;
        let s = *self.stores.index.get(&TypeId::of::<V>())?;
        (e.store as usize == s).then(|| VertexId::new(id.0, e.local))
    }

    /// The handles of every vertex of type `V`, in insertion order of that type.
    pub fn vertex_ids_of<V: Vertex>(&self) -> Vec<VertexId<V>> {
        let Some(&s) = self.stores.index.get(&TypeId::of::<V>()) else {
            return Vec::new();
        };
        self.vertices
            .iter()
            .enumerate()
            .filter(|(_, e)| e.store as usize == s)
            .map(|(g, e)| VertexId::new(g as u32, e.local))
            .collect()
    }

    /// The `TypeId` of the vertex's Rust type.
    pub fn vertex_type_id(&self, id: AnyVertexId) -> TypeId {
        self.stores.types[self.vertices[id.index()].store as usize]
    }

    /// The type name of the vertex's Rust type.
    pub fn vertex_type_name(&self, id: AnyVertexId) -> &'static str {
        self.stores.stores[self.vertices[id.index()].store as usize].type_name()
    }

    /// Whether the vertex has type `V`.
    pub fn is_type<V: Vertex>(&self, id: AnyVertexId) -> bool {
        self.typed::<V>(id).is_some()
    }

    /// Mutable access to the estimate of a vertex (e.g. to set an initial guess).
    pub fn vertex_mut<V: Vertex>(&mut self, id: VertexId<V>) -> &mut V {
        &mut self.stores.get_mut_or_insert::<V>().1[id.local as usize]
    }

    /// Every vertex of type `V`, in insertion order of that type.
    pub fn vertices_of<V: Vertex>(&self) -> &[V] {
        self.stores.get::<V>()
    }

    /// Every vertex of type `V`, in insertion order of that type (indexed as
    /// [`vertices_of`](Self::vertices_of)), mutable: many estimates set with one lookup of the
    /// type, where [`vertex_mut`](Self::vertex_mut) looks it up (a hash) per vertex.
    pub fn vertices_of_mut<V: Vertex>(&mut self) -> &mut [V] {
        self.stores.get_mut::<V>()
    }

    /// Every edge of type `Ed`, in insertion order.
    pub fn edges_of<Ed: Edge<E, D>, const E: usize, const D: usize>(&self) -> &[Ed] {
        match self.family_index.get(&TypeId::of::<Ed>()) {
            Some(&f) => self.families[f]
                .as_any()
                .downcast_ref::<Family<Ed, E, D>>()
                .map(|f| f.edges())
                .unwrap_or(&[]),
            None => &[],
        }
    }

    /// Where the edges of type `Ed` start in the order of
    /// [`edge_vertex_lists`](Self::edge_vertex_lists) (the order of the per-edge vectors:
    /// weights, squared errors): edge `k` of [`edges_of`](Self::edges_of) is entry
    /// `offset + k`. `None` if the graph has no such edge.
    pub fn edge_offset_of<Ed: Edge<E, D>, const E: usize, const D: usize>(&self) -> Option<usize> {
        let &f = self.family_index.get(&TypeId::of::<Ed>())?;
        Some(self.families[..f].iter().map(|f| f.len()).sum())
    }

    /// Holds a vertex constant (it is left out of the linear system), or releases it.
    pub fn set_fixed(&mut self, id: impl Into<AnyVertexId>, fixed: bool) {
        let v = &mut self.vertices[id.into().index()];
        // Setting the flag it already has changes no structure built on the graph.
        if v.fixed != fixed {
            v.fixed = fixed;
            self.topology_version += 1;
        }
    }

    /// Whether a vertex is held constant.
    pub fn is_fixed(&self, id: impl Into<AnyVertexId>) -> bool {
        self.vertices[id.into().index()].fixed
    }

    /// Marks a vertex for elimination by the Schur complement (landmarks, BA points).
    pub fn set_marginalized(&mut self, id: impl Into<AnyVertexId>, marginalized: bool) {
        let v = &mut self.vertices[id.into().index()];
        if v.marginalized != marginalized {
            v.marginalized = marginalized;
            self.topology_version += 1;
        }
    }

    /// Whether a vertex is marked for elimination by the Schur complement.
    pub fn is_marginalized(&self, id: impl Into<AnyVertexId>) -> bool {
        self.vertices[id.into().index()].marginalized
    }

    /// Number of vertices of every type.
    pub fn num_vertices(&self) -> usize {
        self.vertices.len()
    }

    /// Number of edges of every type.
    pub fn num_edges(&self) -> usize {
        self.families.iter().map(|f| f.len()).sum()
    }

    /// Number of vertices held fixed.
    pub fn num_fixed(&self) -> usize {
        self.vertices.iter().filter(|v| v.fixed).count()
    }

    /// Tangent dimension of a vertex.
    pub fn vertex_dim(&self, id: AnyVertexId) -> usize {
        self.stores.stores[self.vertices[id.index()].store as usize].dim()
    }

    /// The handle of the `index`-th vertex (in insertion order), if any.
    pub fn any_vertex(&self, index: usize) -> Option<AnyVertexId> {
        (index < self.vertices.len()).then_some(AnyVertexId(index as u32))
    }

    /// The objective the optimizer minimizes: `Σ ρ(eᵀ Ω e)` over all edges, with `ρ` the
    /// edge's robust kernel or `ρ(s) = s` without one (no factor ½). Without robust kernels
    /// this is the chi2 g2o reports, [`plain_chi2`](Self::plain_chi2).
    pub fn chi2(&self) -> f64 {
        self.families
            .iter()
            .map(|f| f.chi2(&self.stores, rayon::current_num_threads() > 1))
            .sum()
    }

    /// The sum over all edges of `eᵀ Ω e`, ignoring robust kernels, as g2o reports chi2.
    pub fn plain_chi2(&self) -> f64 {
        self.families
            .iter()
            .map(|f| f.plain_chi2(&self.stores, rayon::current_num_threads() > 1))
            .sum()
    }

    /// Per edge family: type name and edge count.
    pub fn edge_counts(&self) -> Vec<(&'static str, usize)> {
        self.families
            .iter()
            .map(|f| (f.type_name(), f.len()))
            .collect()
    }

    /// Per vertex type: type name and vertex count.
    pub fn vertex_counts(&self) -> Vec<(&'static str, usize)> {
        let mut counts = vec![0usize; self.stores.stores.len()];
        for v in &self.vertices {
            counts[v.store as usize] += 1;
        }
        self.stores
            .stores
            .iter()
            .zip(counts)
            .map(|(s, c)| (s.type_name(), c))
            .collect()
    }

    /// The vertices each edge connects (indices into all vertices), family by family.
    pub fn edge_vertex_lists(&self) -> impl Iterator<Item = Vec<AnyVertexId>> + '_ {
        self.families.iter().flat_map(|f| {
            (0..f.len()).map(move |e| {
                f.edge_vertices(e)
                    .iter()
                    .map(|&(g, _)| AnyVertexId(g))
                    .collect()
            })
        })
    }

    /// Applies `delta` to the vertex: `x ← x ⊞ δ`.
    pub fn oplus(&mut self, id: AnyVertexId, delta: &[f64]) {
        let v = self.vertices[id.index()];
        self.stores.stores[v.store as usize].oplus(v.local as usize, delta);
    }

    /// Saves every estimate.
    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            stores: self.stores.stores.iter().map(|s| s.clone_box()).collect(),
        }
    }

    /// Restores every estimate from a snapshot of this graph.
    pub fn restore(&mut self, snapshot: &Snapshot) {
        for (s, saved) in self.stores.stores.iter_mut().zip(&snapshot.stores) {
            s.copy_from(saved.as_ref());
        }
    }

    /// Connected components of the graph (vertices linked by edges), each a sorted list.
    pub fn connected_components(&self) -> Vec<Vec<AnyVertexId>> {
        let n = self.vertices.len();
        let mut parent: Vec<usize> = (0..n).collect();
        fn find(p: &mut [usize], mut x: usize) -> usize {
            while p[x] != x {
                p[x] = p[p[x]];
                x = p[x];
            }
            x
        }
        for f in &self.families {
            for e in 0..f.len() {
                let vs = f.edge_vertices(e);
                let r0 = find(&mut parent, vs[0].0 as usize);
                for &(g, _) in &vs[1..] {
                    let r = find(&mut parent, g as usize);
                    parent[r] = r0;
                }
            }
        }
        let mut groups: HashMap<usize, Vec<AnyVertexId>> = HashMap::new();
        for v in 0..n {
            let r = find(&mut parent, v);
            groups.entry(r).or_default().push(AnyVertexId(v as u32));
        }
        let mut out: Vec<_> = groups.into_values().collect();
        out.sort_by_key(|c| c[0]);
        out
    }

    pub(crate) fn entry(&self, id: usize) -> &VertexEntry {
        &self.vertices[id]
    }
}

impl<V> From<VertexId<V>> for AnyVertexId {
    fn from(id: VertexId<V>) -> Self {
        AnyVertexId(id.global)
    }
}
