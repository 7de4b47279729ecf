//! Vertices: state variables on a manifold.
//!
//! A vertex holds an estimate `x` and knows how to apply a tangent-space increment,
//! `x ← x ⊞ δ` with `δ ∈ ℝ^DIM`. The optimizer never looks inside the estimate: it only
//! asks for `DIM` and calls [`Vertex::oplus`]. Whether the update is applied on the left or
//! the right, and how the tangent coordinates are ordered, is a convention of each type and
//! is documented on that type.

use std::marker::PhantomData;

/// A state variable on a manifold with a fixed tangent dimension.
///
/// Implemented by hand, or with `#[derive(Vertex)]` from `graphopt-derive`.
///
/// ```
/// use graphopt_core::Vertex;
/// /// A scalar on the real line: `x ⊞ δ = x + δ`.
/// #[derive(Clone, Debug)]
/// struct Scalar(f64);
/// impl Vertex for Scalar {
///     const DIM: usize = 1;
///     fn oplus(&mut self, delta: &[f64]) { self.0 += delta[0]; }
/// }
/// let mut x = Scalar(1.0);
/// x.oplus(&[0.5]);
/// assert_eq!(x.0, 1.5);
/// ```
pub trait Vertex: Clone + Send + Sync + 'static {
    /// Dimension of the tangent space (the number of unknowns this vertex adds to `H`).
    const DIM: usize;
    /// Applies the increment `delta` (of length [`Self::DIM`]) in place: `x ← x ⊞ δ`.
    fn oplus(&mut self, delta: &[f64]);
}

/// A typed handle to a vertex in a [`Graph`](crate::Graph).
///
/// It indexes the graph's store of `V` directly, so no lookup by key and no downcast per access.
/// File ids (which may be sparse) are mapped to handles at the I/O boundary.
pub struct VertexId<V> {
    pub(crate) global: u32,
    pub(crate) local: u32,
    _marker: PhantomData<fn() -> V>,
}

impl<V> VertexId<V> {
    pub(crate) fn new(global: u32, local: u32) -> Self {
        Self {
            global,
            local,
            _marker: PhantomData,
        }
    }
    /// Index of the vertex among all vertices of the graph, in insertion order.
    pub fn index(&self) -> usize {
        self.global as usize
    }
    /// An untyped handle to the same vertex.
    pub fn untyped(&self) -> AnyVertexId {
        AnyVertexId(self.global)
    }
}

impl<V> Clone for VertexId<V> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<V> Copy for VertexId<V> {}
impl<V> PartialEq for VertexId<V> {
    fn eq(&self, other: &Self) -> bool {
        self.global == other.global
    }
}
impl<V> Eq for VertexId<V> {}
impl<V> std::hash::Hash for VertexId<V> {
    fn hash<H: std::hash::Hasher>(&self, state: &mut H) {
        self.global.hash(state)
    }
}
impl<V> std::fmt::Debug for VertexId<V> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "VertexId({})", self.global)
    }
}

/// A handle to a vertex of any type: its index among all vertices of the graph.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct AnyVertexId(pub(crate) u32);

impl AnyVertexId {
    /// Index of the vertex among all vertices of the graph, in insertion order.
    pub fn index(&self) -> usize {
        self.0 as usize
    }
}

/// The ordered set of vertex types an edge connects: a tuple `(V1,)`, `(V1, V2)`, … up to six.
///
/// It lets the core fetch an edge's vertices from their typed stores with no virtual call.
pub trait VertexSet: 'static {
    /// Number of vertices.
    const N: usize;
    /// Sum of the vertices' tangent dimensions: the number of columns of the edge Jacobian.
    const TOTAL_DIM: usize;
    /// The typed handles, e.g. `(VertexId<V1>, VertexId<V2>)`.
    type Ids: Copy + Send + Sync + std::fmt::Debug;
    /// Borrowed estimates, e.g. `(&V1, &V2)`.
    type Refs<'a>: Copy;
    /// Borrowed whole stores, e.g. `(&[V1], &[V2])`, fetched once per pass over a family.
    type Stores<'a>: Copy + Send + Sync;

    /// Tangent dimension of the `k`-th vertex.
    fn dim(k: usize) -> usize;
    /// Rust type name of the `k`-th vertex.
    fn type_name(k: usize) -> &'static str;
    /// Column offset of the `k`-th vertex in the edge Jacobian.
    fn offset(k: usize) -> usize {
        (0..k).map(Self::dim).sum()
    }
    /// `(global, local)` indices of the handles, in order.
    fn indices(ids: &Self::Ids, out: &mut Vec<(u32, u32)>);
    /// Borrows every store this set needs from the graph.
    fn stores(stores: &crate::graph::VertexStores) -> Self::Stores<'_>;
    /// Borrows the estimates at the given local indices.
    fn fetch<'a>(stores: Self::Stores<'a>, local: &[u32]) -> Self::Refs<'a>;
    /// The typed handles for untyped ones, or the position of the first one whose vertex has
    /// another type (or whose count is wrong: position `ids.len()`).
    fn resolve(graph: &crate::Graph, ids: &[AnyVertexId]) -> Result<Self::Ids, usize>;
    /// Calls `f` with the `k`-th vertex replaced by a copy updated by `delta` (length `dim(k)`).
    fn with_perturbed<R>(
        refs: Self::Refs<'_>,
        k: usize,
        delta: &[f64],
        f: impl FnOnce(Self::Refs<'_>) -> R,
    ) -> R;
}

macro_rules! impl_vertex_set {
    ($n:expr; $($V:ident $i:tt),+) => {
        impl<$($V: Vertex),+> VertexSet for ($($V,)+) {
            const N: usize = $n;
            const TOTAL_DIM: usize = 0 $(+ $V::DIM)+;
            type Ids = ($(VertexId<$V>,)+);
            type Refs<'a> = ($(&'a $V,)+);
            type Stores<'a> = ($(&'a [$V],)+);

            fn dim(k: usize) -> usize {
                match k {
                    $($i => $V::DIM,)+
                    _ => panic!("vertex position {k} out of range for an edge of {} vertices", $n),
                }
            }
            fn type_name(k: usize) -> &'static str {
                match k {
                    $($i => std::any::type_name::<$V>(),)+
                    _ => "?",
                }
            }
            fn indices(ids: &Self::Ids, out: &mut Vec<(u32, u32)>) {
                $(out.push((ids.$i.global, ids.$i.local));)+
            }
            fn stores(stores: &crate::graph::VertexStores) -> Self::Stores<'_> {
                ($(stores.get::<$V>(),)+)
            }
            fn resolve(graph: &crate::Graph, ids: &[AnyVertexId]) -> Result<Self::Ids, usize> {
                if ids.len() != $n {
                    return Err(ids.len().min($n));
                }
                Ok(($(graph.typed::<$V>(ids[$i]).ok_or($i as usize)?,)+))
            }
            fn fetch<'a>(stores: Self::Stores<'a>, local: &[u32]) -> Self::Refs<'a> {
                ($(&stores.$i[local[$i] as usize],)+)
            }
            fn with_perturbed<R>(
                refs: Self::Refs<'_>,
                k: usize,
                delta: &[f64],
                f: impl FnOnce(Self::Refs<'_>) -> R,
            ) -> R {
                #[allow(unused_mut)]
                let mut refs = refs;
                $(
                    if k == $i {
                        let mut v = refs.$i.clone();
                        v.oplus(delta);
                        refs.$i = &v;
                        return f(refs);
                    }
                )+
                panic!("vertex position {k} out of range for an edge of {} vertices", $n)
            }
        }
    };
}

impl_vertex_set!(1; A 0);
impl_vertex_set!(2; A 0, B 1);
impl_vertex_set!(3; A 0, B 1, C 2);
impl_vertex_set!(4; A 0, B 1, C 2, D 3);
impl_vertex_set!(5; A 0, B 1, C 2, D 3, E 4);
impl_vertex_set!(6; A 0, B 1, C 2, D 3, E 4, F 5);
