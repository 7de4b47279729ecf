//! Property test of g2o I/O: random graphs of SE2 poses, XY landmarks, SE3 poses and XYZ
//! points, with every edge type between them, sparse file ids and `FIX` lines, written to g2o
//! text and read back, are the same graph: the same file ids, bit-identical estimates, the same
//! fixed vertices and edge counts, and text that is a fixed point of one more write/read.

use graphopt_core::VertexId;
use graphopt_types::se3::so3_exp;
use graphopt_types::slam3d::set_se3_offset;
use graphopt_types::{
    EdgePointXYZ, EdgeSE2, EdgeSE2PointXY, EdgeSE2Prior, EdgeSE3, EdgeSE3PointXYZ, EdgeSE3Prior,
    G2oGraph, Tags, VertexPointXY, VertexPointXYZ, VertexSE2, VertexSE3, SE2, SE3,
};
use nalgebra::{SMatrix, Vector2, Vector3};
use proptest::prelude::*;
use proptest::sample::Index;

/// Cases: enough to explore, few enough for debug builds.
const CASES: u32 = 64;

fn vec3(r: f64) -> impl Strategy<Value = Vector3<f64>> {
    (-r..=r, -r..=r, -r..=r).prop_map(|(x, y, z)| Vector3::new(x, y, z))
}

fn se2() -> impl Strategy<Value = SE2> {
    (-100.0..100.0f64, -100.0..100.0f64, -3.2..3.2f64).prop_map(|(x, y, t)| SE2::new(x, y, t))
}

fn se3() -> impl Strategy<Value = SE3> {
    (
        vec3(100.0),
        vec3(1.8).prop_filter("angle below π", |w| w.norm() < 3.1),
    )
        .prop_map(|(t, w)| SE3::new(t, so3_exp(&w)))
}

fn spd<const N: usize>() -> impl Strategy<Value = SMatrix<f64, N, N>> {
    prop::collection::vec(-10.0..=10.0f64, N * N).prop_map(|v| {
        let a = SMatrix::<f64, N, N>::from_column_slice(&v);
        a * a.transpose() + SMatrix::<f64, N, N>::identity()
    })
}

/// An edge between the vertices at two sampled positions, with a measurement and information.
type EdgeSpec<M, I> = (Index, Index, M, I);

/// A random graph, as its parts.
#[derive(Debug, Clone)]
struct Spec {
    se2: Vec<SE2>,
    xy: Vec<Vector2<f64>>,
    se3: Vec<SE3>,
    xyz: Vec<Vector3<f64>>,
    /// Distinct file ids, at least one per vertex.
    ids: Vec<i64>,
    fixed: Vec<Index>,
    offset: SE3,
    se2_edges: Vec<EdgeSpec<SE2, SMatrix<f64, 3, 3>>>,
    xy_edges: Vec<EdgeSpec<Vector2<f64>, SMatrix<f64, 2, 2>>>,
    se2_priors: Vec<EdgeSpec<SE2, SMatrix<f64, 3, 3>>>,
    se3_edges: Vec<EdgeSpec<SE3, SMatrix<f64, 6, 6>>>,
    se3_priors: Vec<EdgeSpec<SE3, SMatrix<f64, 6, 6>>>,
    xyz_edges: Vec<EdgeSpec<Vector3<f64>, SMatrix<f64, 3, 3>>>,
    point_edges: Vec<EdgeSpec<Vector3<f64>, SMatrix<f64, 3, 3>>>,
}

fn edges<M: std::fmt::Debug + Clone, I: std::fmt::Debug + Clone>(
    m: impl Strategy<Value = M>,
    i: impl Strategy<Value = I>,
) -> impl Strategy<Value = Vec<EdgeSpec<M, I>>> {
    prop::collection::vec((any::<Index>(), any::<Index>(), m, i), 0..6)
}

fn spec() -> impl Strategy<Value = Spec> {
    (
        (
            prop::collection::vec(se2(), 0..6),
            prop::collection::vec(vec3(100.0).prop_map(|v| v.xy()), 0..4),
            prop::collection::vec(se3(), 0..6),
            prop::collection::vec(vec3(100.0), 0..4),
            prop::collection::hash_set(-10_000i64..10_000, 20),
            prop::collection::vec(any::<Index>(), 0..3),
            se3(),
        ),
        (
            edges(se2(), spd::<3>()),
            edges(vec3(10.0).prop_map(|v| v.xy()), spd::<2>()),
            edges(se2(), spd::<3>()),
            edges(se3(), spd::<6>()),
            edges(se3(), spd::<6>()),
            edges(vec3(10.0), spd::<3>()),
            edges(vec3(10.0), spd::<3>()),
        ),
    )
        .prop_map(
            |(
                (se2, xy, se3, xyz, ids, fixed, offset),
                (se2_edges, xy_edges, se2_priors, se3_edges, se3_priors, xyz_edges, point_edges),
            )| Spec {
                se2,
                xy,
                se3,
                xyz,
                ids: ids.into_iter().collect(),
                fixed,
                offset,
                se2_edges,
                xy_edges,
                se2_priors,
                se3_edges,
                se3_priors,
                xyz_edges,
                point_edges,
            },
        )
}

/// Two distinct positions among `n` (`None` below two).
fn pair(a: &Index, b: &Index, n: usize) -> Option<(usize, usize)> {
    if n < 2 {
        return None;
    }
    let i = a.index(n);
    let j = (i + 1 + b.index(n - 1)) % n;
    Some((i, j))
}

fn build(s: &Spec) -> G2oGraph {
    let mut g = G2oGraph::new();
    let mut ids = s.ids.iter().copied();
    let mut id = || ids.next().expect("20 ids for at most 20 vertices");
    let p2: Vec<VertexId<VertexSE2>> = s
        .se2
        .iter()
        .map(|x| g.add_vertex(id(), VertexSE2(*x)))
        .collect();
    let l2: Vec<VertexId<VertexPointXY>> =
        s.xy.iter()
            .map(|x| g.add_vertex(id(), VertexPointXY(*x)))
            .collect();
    let p3: Vec<VertexId<VertexSE3>> = s
        .se3
        .iter()
        .map(|x| g.add_vertex(id(), VertexSE3(*x)))
        .collect();
    let l3: Vec<VertexId<VertexPointXYZ>> = s
        .xyz
        .iter()
        .map(|x| g.add_vertex(id(), VertexPointXYZ(*x)))
        .collect();
    let n = g.graph.num_vertices();
    for k in &s.fixed {
        if n > 0 {
            let v = g.graph.any_vertex(k.index(n)).unwrap();
            g.graph.set_fixed(v, true);
        }
    }
    set_se3_offset(&mut g, 7, &s.offset);
    for (a, b, z, info) in &s.se2_edges {
        if let Some((i, j)) = pair(a, b, p2.len()) {
            g.graph
                .add_edge(EdgeSE2::new(p2[i], p2[j], *z, *info))
                .unwrap();
        }
    }
    for (a, b, z, info) in &s.xy_edges {
        if !p2.is_empty() && !l2.is_empty() {
            let e = EdgeSE2PointXY::new(p2[a.index(p2.len())], l2[b.index(l2.len())], *z, *info);
            g.graph.add_edge(e).unwrap();
        }
    }
    for (a, _, z, info) in &s.se2_priors {
        if !p2.is_empty() {
            g.graph
                .add_edge(EdgeSE2Prior::new(p2[a.index(p2.len())], *z, *info))
                .unwrap();
        }
    }
    for (a, b, z, info) in &s.se3_edges {
        if let Some((i, j)) = pair(a, b, p3.len()) {
            g.graph
                .add_edge(EdgeSE3::new(p3[i], p3[j], *z, *info))
                .unwrap();
        }
    }
    for (a, _, z, info) in &s.se3_priors {
        if !p3.is_empty() {
            let e = EdgeSE3Prior::new(p3[a.index(p3.len())], *z, *info, 7, s.offset);
            g.graph.add_edge(e).unwrap();
        }
    }
    for (a, b, z, info) in &s.xyz_edges {
        if !p3.is_empty() && !l3.is_empty() {
            let e = EdgeSE3PointXYZ::new(
                p3[a.index(p3.len())],
                l3[b.index(l3.len())],
                *z,
                *info,
                7,
                s.offset,
            );
            g.graph.add_edge(e).unwrap();
        }
    }
    for (a, b, z, info) in &s.point_edges {
        if let Some((i, j)) = pair(a, b, l3.len()) {
            g.graph
                .add_edge(EdgePointXYZ::new(l3[i], l3[j], *z, *info))
                .unwrap();
        }
    }
    g
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(CASES))]

    #[test]
    fn random_graphs_survive_a_g2o_round_trip(s in spec()) {
        let g = build(&s);
        let tags = Tags::standard();
        let (text, unwritten) = g.to_text(&tags);
        prop_assert_eq!(unwritten, 0);
        let back = G2oGraph::parse(&text).map_err(|e| TestCaseError::fail(format!("{e}\n{text}")))?;
        prop_assert_eq!(&back.file_ids, &g.file_ids);
        prop_assert!(back.skipped.is_empty());
        prop_assert_eq!(back.graph.num_edges(), g.graph.num_edges());
        prop_assert_eq!(back.graph.num_fixed(), g.graph.num_fixed());
        for (k, &fid) in g.file_ids.iter().enumerate() {
            let v = g.graph.any_vertex(k).unwrap();
            let w = back.by_id[&fid];
            prop_assert_eq!(back.graph.is_fixed(w), g.graph.is_fixed(v), "vertex {}", fid);
            if let (Some(a), Some(b)) = (g.id::<VertexSE2>(fid), back.id::<VertexSE2>(fid)) {
                prop_assert_eq!(g.graph.vertex(a), back.graph.vertex(b));
            } else if let (Some(a), Some(b)) = (g.id::<VertexPointXY>(fid), back.id::<VertexPointXY>(fid)) {
                prop_assert_eq!(g.graph.vertex(a), back.graph.vertex(b));
            } else if let (Some(a), Some(b)) = (g.id::<VertexSE3>(fid), back.id::<VertexSE3>(fid)) {
                prop_assert_eq!(
                    g.graph.vertex(a).0.to_vector_qt(),
                    back.graph.vertex(b).0.to_vector_qt()
                );
            } else if let (Some(a), Some(b)) = (g.id::<VertexPointXYZ>(fid), back.id::<VertexPointXYZ>(fid)) {
                prop_assert_eq!(g.graph.vertex(a), back.graph.vertex(b));
            } else {
                prop_assert!(false, "vertex {} changed type", fid);
            }
        }
        // Edges: what the parsed graph writes is what the original wrote.
        let (again, _) = back.to_text(&tags);
        prop_assert_eq!(again, text);
    }
}
