//! The spanning-tree initial guess (g2o's `-guess`).
//!
//! From the roots (the fixed poses; without any, the first pose of each kind), a shortest-path
//! tree is grown by Dijkstra's algorithm over the edges, with cost `1 / trace(Ω)` per edge
//! (roughly the variance the edge adds along the path), so that each vertex is reached through
//! the most certain chain of measurements. Each reached vertex is then placed by composing the
//! measurement of its tree edge with its parent's estimate:
//!
//! - `EdgeSE2`, `EdgeSE3` (measuring `Z = Xᵢ⁻¹ Xⱼ`): `Xⱼ = Xᵢ Z`, or `Xᵢ = Xⱼ Z⁻¹`;
//! - `EdgeSE2PointXY` (`z = Xᵢ⁻¹ p`): `p = Xᵢ z`; `EdgeSE3PointXYZ` (`z = (Xᵢ P)⁻¹ p`):
//!   `p = Xᵢ P z`. Landmarks are leaves: a pose is never placed from a landmark.
//!
//! Vertices the tree does not reach keep their estimate; roots are not moved.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use graphopt_core::{Graph, Vertex, VertexId};

use crate::slam2d::{EdgeSE2, EdgeSE2PointXY, VertexPointXY, VertexSE2};
use crate::slam3d::{EdgeSE3, EdgeSE3PointXYZ, VertexPointXYZ, VertexSE3};

/// Which edge a tree link follows, and in which direction.
#[derive(Clone, Copy, Debug)]
pub(crate) enum LinkKind {
    /// The `edge`-th `EdgeSE2`, from `i` to `j` when `forward`.
    Se2 { edge: u32, forward: bool },
    /// The `edge`-th `EdgeSE2PointXY`, from the pose to the point.
    Se2Xy { edge: u32 },
    /// The `edge`-th `EdgeSE3`, from `i` to `j` when `forward`.
    Se3 { edge: u32, forward: bool },
    /// The `edge`-th `EdgeSE3PointXYZ`, from the pose to the point.
    Se3Xyz { edge: u32 },
}

/// A directed link between two vertices (insertion indices). 24 bytes, indices as `u32`: the
/// links and the tree's parents are fresh memory, and on this machine every fresh page costs
/// a fault of about 3 µs (40-byte links were a quarter of the 2D start's faults on M3500).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Link {
    pub from: u32,
    pub to: u32,
    pub cost: f64,
    pub kind: LinkKind,
}

/// `k` as a link index (a graph has fewer than 2³² vertices and edges of a type: their
/// stores alone would outgrow any memory).
fn index(k: usize) -> u32 {
    u32::try_from(k).expect("fewer than 2^32 vertices and edges of a type")
}

/// Which families of edges to follow.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Families {
    pub planar: bool,
    pub spatial: bool,
}

/// A shortest-path tree: the reached vertices in the order they were reached (roots first),
/// and the link each non-root vertex was reached by ([`Tree::parent`]).
pub(crate) struct Tree {
    pub order: Vec<usize>,
    /// The forward links (one per edge followed), and per vertex the one it was reached by:
    /// `2 k` for link `k`, `2 k + 1` for it reversed, `u32::MAX` for none. Four bytes per
    /// vertex where a copy of the link took 24 (fresh memory: a fault per 4 KiB page).
    links: Vec<Link>,
    parent: Vec<u32>,
    pub reached: Vec<bool>,
    pub is_root: Vec<bool>,
}

impl Tree {
    /// The link vertex `v` was reached by (`None` for roots and unreached vertices).
    pub fn parent(&self, v: usize) -> Option<Link> {
        let code = self.parent[v];
        (code != u32::MAX).then(|| link_of(&self.links, code))
    }
}

/// Whether a link can be followed backwards: a pose-pose edge composes either way; a landmark
/// is a leaf, never a pose's parent.
fn reversible(kind: LinkKind) -> bool {
    matches!(kind, LinkKind::Se2 { .. } | LinkKind::Se3 { .. })
}

/// The link of adjacency code `code` (`2 k`: link `k`; `2 k + 1`: link `k` reversed).
fn link_of(links: &[Link], code: u32) -> Link {
    let l = links[(code >> 1) as usize];
    if code & 1 == 0 {
        return l;
    }
    Link {
        from: l.to,
        to: l.from,
        cost: l.cost,
        kind: match l.kind {
            LinkKind::Se2 { edge, forward } => LinkKind::Se2 {
                edge,
                forward: !forward,
            },
            LinkKind::Se3 { edge, forward } => LinkKind::Se3 {
                edge,
                forward: !forward,
            },
            other => other,
        },
    }
}

fn cost(trace: f64) -> Option<f64> {
    (trace.is_finite() && trace > 0.0).then(|| 1.0 / trace)
}

/// The links of every edge of the chosen families, forward (from `i` to `j`, from the pose to
/// the landmark); the tree follows pose-pose links both ways ([`reversible`]).
pub(crate) fn links(graph: &Graph, families: Families) -> Vec<Link> {
    let mut capacity = 0;
    if families.planar {
        capacity += graph.edges_of::<EdgeSE2, 3, 6>().len()
            + graph.edges_of::<EdgeSE2PointXY, 2, 5>().len();
    }
    if families.spatial {
        capacity += graph.edges_of::<EdgeSE3, 6, 12>().len()
            + graph.edges_of::<EdgeSE3PointXYZ, 3, 9>().len();
    }
    let mut out = Vec::with_capacity(capacity);
    if families.planar {
        for (k, e) in graph.edges_of::<EdgeSE2, 3, 6>().iter().enumerate() {
            if let Some(c) = cost(e.information.trace()) {
                let (i, j) = (e.ids.0.index(), e.ids.1.index());
                out.push(Link {
                    from: index(i),
                    to: index(j),
                    cost: c,
                    kind: LinkKind::Se2 {
                        edge: index(k),
                        forward: true,
                    },
                });
            }
        }
        for (k, e) in graph.edges_of::<EdgeSE2PointXY, 2, 5>().iter().enumerate() {
            if let Some(c) = cost(e.information.trace()) {
                let (i, j) = (e.ids.0.index(), e.ids.1.index());
                out.push(Link {
                    from: index(i),
                    to: index(j),
                    cost: c,
                    kind: LinkKind::Se2Xy { edge: index(k) },
                });
            }
        }
    }
    if families.spatial {
        for (k, e) in graph.edges_of::<EdgeSE3, 6, 12>().iter().enumerate() {
            if let Some(c) = cost(e.information.trace()) {
                let (i, j) = (e.ids.0.index(), e.ids.1.index());
                out.push(Link {
                    from: index(i),
                    to: index(j),
                    cost: c,
                    kind: LinkKind::Se3 {
                        edge: index(k),
                        forward: true,
                    },
                });
            }
        }
        for (k, e) in graph.edges_of::<EdgeSE3PointXYZ, 3, 9>().iter().enumerate() {
            if let Some(c) = cost(e.information.trace()) {
                let (i, j) = (e.ids.0.index(), e.ids.1.index());
                out.push(Link {
                    from: index(i),
                    to: index(j),
                    cost: c,
                    kind: LinkKind::Se3Xyz { edge: index(k) },
                });
            }
        }
    }
    out
}

/// The roots: every fixed pose of the chosen families; for a family with poses but no fixed
/// one, its first pose (the gauge a solver would pick).
pub(crate) fn roots(graph: &Graph, families: Families) -> Vec<usize> {
    fn of<V: Vertex>(graph: &Graph, out: &mut Vec<usize>) {
        let ids: Vec<VertexId<V>> = graph.vertex_ids_of::<V>();
        let fixed: Vec<usize> = ids
            .iter()
            .filter(|&&v| graph.is_fixed(v))
            .map(|v| v.index())
            .collect();
        match (fixed.is_empty(), ids.first()) {
            (false, _) => out.extend(fixed),
            (true, Some(first)) => out.push(first.index()),
            (true, None) => {}
        }
    }
    let mut out = Vec::new();
    if families.planar {
        of::<VertexSE2>(graph, &mut out);
    }
    if families.spatial {
        of::<VertexSE3>(graph, &mut out);
    }
    out
}

#[derive(PartialEq)]
struct Item(f64, usize);
impl Eq for Item {}
impl PartialOrd for Item {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Item {
    // Reversed: BinaryHeap is a max-heap, Dijkstra pops the cheapest first.
    fn cmp(&self, other: &Self) -> Ordering {
        other.0.total_cmp(&self.0).then(other.1.cmp(&self.1))
    }
}

/// Dijkstra's shortest-path tree over `links` (pose-pose ones both ways) from `roots`, on `n`
/// vertices.
pub(crate) fn shortest_path_tree(n: usize, links: Vec<Link>, roots: &[usize]) -> Tree {
    // The links leaving each vertex, as adjacency codes (`link_of`), compressed: one
    // allocation where a vector per vertex cost an allocation each and their growth. `first`
    // counts, then is the running fill position, then (shifted back) each vertex's start.
    assert!(
        links.len() < 1 << 31,
        "fewer than 2^31 edges: the adjacency codes are u32"
    );
    let mut first = vec![0u32; n + 1];
    for l in &links {
        first[l.from as usize + 1] += 1;
        if reversible(l.kind) {
            first[l.to as usize + 1] += 1;
        }
    }
    for v in 0..n {
        first[v + 1] += first[v];
    }
    let mut out = vec![0u32; first[n] as usize];
    for (k, l) in links.iter().enumerate() {
        let code = 2 * index(k);
        let from = l.from as usize;
        out[first[from] as usize] = code;
        first[from] += 1;
        if reversible(l.kind) {
            let to = l.to as usize;
            out[first[to] as usize] = code + 1;
            first[to] += 1;
        }
    }
    // Each `first[v]` now ends vertex v's run: the start of v + 1.
    for v in (0..n).rev() {
        first[v + 1] = first[v];
    }
    first[0] = 0;
    let mut dist = vec![f64::INFINITY; n];
    let mut parent = vec![u32::MAX; n];
    let mut reached = vec![false; n];
    let mut is_root = vec![false; n];
    let mut order = Vec::with_capacity(n);
    let mut heap = BinaryHeap::with_capacity(n);
    for &r in roots {
        dist[r] = 0.0;
        is_root[r] = true;
        heap.push(Item(0.0, r));
    }
    while let Some(Item(d, v)) = heap.pop() {
        if reached[v] || d > dist[v] {
            continue;
        }
        reached[v] = true;
        order.push(v);
        for &code in &out[first[v] as usize..first[v + 1] as usize] {
            let l = &links[(code >> 1) as usize];
            let to = if code & 1 == 0 { l.to } else { l.from } as usize;
            let nd = d + l.cost;
            if !reached[to] && nd < dist[to] {
                dist[to] = nd;
                parent[to] = code;
                heap.push(Item(nd, to));
            }
        }
    }
    Tree {
        order,
        links,
        parent,
        reached,
        is_root,
    }
}

/// The tree over the chosen families from their roots.
pub(crate) fn tree(graph: &Graph, families: Families) -> Tree {
    shortest_path_tree(
        graph.num_vertices(),
        links(graph, families),
        &roots(graph, families),
    )
}

/// Places every vertex the tree reaches by composing its tree edge's measurement with its
/// parent's estimate (see the module docs); returns the number of vertices placed.
pub(crate) fn place_along(graph: &mut Graph, tree: &Tree) -> usize {
    let mut placed = 0;
    for &v in &tree.order {
        let Some(link) = tree.parent(v) else {
            continue;
        };
        if tree.is_root[v] || graph.is_fixed(graph.any_vertex(v).expect("in range")) {
            continue;
        }
        match link.kind {
            LinkKind::Se2 { edge, forward } => {
                let e = &graph.edges_of::<EdgeSE2, 3, 6>()[edge as usize];
                let (ids, z) = (e.ids, e.measurement);
                let x = if forward {
                    (ids.1, graph.vertex(ids.0).0 * z)
                } else {
                    (ids.0, graph.vertex(ids.1).0 * z.inverse())
                };
                graph.vertex_mut(x.0).0 = x.1;
            }
            LinkKind::Se2Xy { edge } => {
                let e = &graph.edges_of::<EdgeSE2PointXY, 2, 5>()[edge as usize];
                let (ids, z) = (e.ids, e.measurement);
                let p = graph.vertex(ids.0).0.transform(&z);
                *graph.vertex_mut::<VertexPointXY>(ids.1) = VertexPointXY(p);
            }
            LinkKind::Se3 { edge, forward } => {
                let e = &graph.edges_of::<EdgeSE3, 6, 12>()[edge as usize];
                let (ids, z) = (e.ids, e.measurement);
                let x = if forward {
                    (ids.1, graph.vertex(ids.0).0 * z)
                } else {
                    (ids.0, graph.vertex(ids.1).0 * z.inverse())
                };
                *graph.vertex_mut::<VertexSE3>(x.0) = VertexSE3(x.1);
            }
            LinkKind::Se3Xyz { edge } => {
                let e = &graph.edges_of::<EdgeSE3PointXYZ, 3, 9>()[edge as usize];
                let (ids, z) = (e.ids, e.offset.transform(&e.measurement));
                let p = graph.vertex(ids.0).0.transform(&z);
                *graph.vertex_mut::<VertexPointXYZ>(ids.1) = VertexPointXYZ(p);
            }
        }
        placed += 1;
    }
    placed
}

/// The spanning-tree initial guess for every 2D and 3D pose and landmark the tree from the
/// fixed poses reaches (see the module docs). Returns the number of vertices placed.
///
/// ```
/// use graphopt_core::{Graph, nalgebra::Matrix3};
/// use graphopt_types::{init, EdgeSE2, VertexSE2, SE2};
/// let mut g = Graph::new();
/// let a = g.add_vertex(VertexSE2::default());
/// let b = g.add_vertex(VertexSE2::default());
/// g.set_fixed(a, true);
/// g.add_edge(EdgeSE2::new(a, b, SE2::new(1.0, 0.0, 0.5), Matrix3::identity())).unwrap();
/// assert_eq!(init::spanning_tree(&mut g), 1);
/// assert_eq!(g.vertex(b).0, SE2::new(1.0, 0.0, 0.5));
/// ```
pub fn spanning_tree(graph: &mut Graph) -> usize {
    let families = Families {
        planar: true,
        spatial: true,
    };
    let t = tree(graph, families);
    place_along(graph, &t)
}
