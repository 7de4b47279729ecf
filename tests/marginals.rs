//! Marginal covariances against the dense inverse of `H`, known answers on a chain, and the
//! errors (singular system, fixed or unknown vertex).

use std::sync::Arc;

use graphopt::core::marginals::{covariances, MarginalsError};
use graphopt::core::robust::Cauchy;
use graphopt::core::VertexId;
use graphopt::core::{AnyVertexId, Edge, Graph, Optimizer, Options, SparseCholesky, System};
use graphopt::types::sim::world2d::{World2d, World2dConfig};
use graphopt::types::{EdgeSE2, EdgeSE2PointXY, VertexPointXY};
use nalgebra::{DMatrix, Matrix2, SMatrix, SVector, Vector2};

/// `H⁻¹` of the system built at the graph's estimate, densely, and each vertex's first row.
fn dense_inverse(g: &mut Graph) -> (DMatrix<f64>, Vec<Option<usize>>) {
    let mut sys = System::new(g, Box::new(SparseCholesky::default())).unwrap();
    sys.build(g);
    let s = sys.structure();
    let p = &s.pattern;
    let n = p.dim();
    let mut h = DMatrix::zeros(n, n);
    let values = sys.hessian_values();
    for j in 0..n {
        for q in p.col_ptr[j]..p.col_ptr[j + 1] {
            let i = p.row_idx[q];
            h[(i, j)] = values[q];
            h[(j, i)] = values[q];
        }
    }
    let start = s
        .block_of
        .iter()
        .map(|&b| (b != u32::MAX).then(|| p.block_start[b as usize]))
        .collect();
    (h.try_inverse().expect("H invertible"), start)
}

fn check(g: &mut Graph, ids: &[AnyVertexId], pairs: &[(AnyVertexId, AnyVertexId)]) -> f64 {
    let cov = covariances(g, ids, pairs).unwrap();
    let (inv, start) = dense_inverse(g);
    let mut worst = 0.0f64;
    let mut compare = |got: &DMatrix<f64>, a: AnyVertexId, b: AnyVertexId| {
        let (ra, rb) = (start[a.index()].unwrap(), start[b.index()].unwrap());
        let (da, db) = (g.vertex_dim(a), g.vertex_dim(b));
        assert_eq!(got.shape(), (da, db));
        let want = inv.view((ra, rb), (da, db));
        let scale = inv.amax();
        worst = worst.max((got - want).amax() / scale);
    };
    for (m, &v) in cov.blocks.iter().zip(ids) {
        compare(m, v, v);
        assert!((m - m.transpose()).amax() <= 1e-12 * m.amax(), "symmetric");
    }
    for (m, &(a, b)) in cov.cross.iter().zip(pairs) {
        compare(m, a, b);
    }
    worst
}

/// A small 2D world with landmarks: poses, odometry, loop closures, and points seen from
/// several poses.
fn small_world(seed: u64) -> (Graph, Vec<AnyVertexId>, Vec<AnyVertexId>) {
    let mut w = World2d::simulate(
        &World2dConfig {
            poses: 60,
            ..Default::default()
        },
        seed,
    );
    let g = &mut w.graph.graph;
    let poses: Vec<AnyVertexId> = (0..g.num_vertices())
        .map(|i| g.any_vertex(i).unwrap())
        .collect();
    let pose_ids = g.vertex_ids_of::<graphopt::types::VertexSE2>();
    let mut points = Vec::new();
    for k in 0..5 {
        let truth = Vector2::new(k as f64 * 0.7 - 1.0, 0.5 + 0.3 * k as f64);
        let pt = g.add_vertex(VertexPointXY(truth + Vector2::new(0.1, -0.05)));
        points.push(pt.into());
        for &i in &[k * 7 + 2, k * 7 + 9, k * 11 + 1] {
            let pose = w.ground_truth[i];
            let z = pose.inverse_transform(&truth);
            g.add_edge(EdgeSE2PointXY::new(
                pose_ids[i],
                pt,
                z,
                Matrix2::identity() * 100.0,
            ))
            .unwrap();
        }
    }
    Optimizer::new(Options::default()).optimize(g).unwrap();
    let graph = std::mem::take(&mut w.graph.graph);
    (graph, poses, points)
}

#[test]
fn blocks_match_the_dense_inverse_of_h() {
    for seed in [1, 2] {
        let (mut g, poses, points) = small_world(seed);
        let ids = [poses[1], poses[30], poses[59], points[0], points[4]];
        let pairs = [
            (poses[1], poses[2]),   // neighbours
            (poses[3], poses[57]),  // far apart
            (poses[57], poses[3]),  // the transpose
            (poses[10], points[2]), // pose-landmark, different sizes
            (points[1], points[3]), // landmark-landmark
            (poses[20], poses[20]), // a diagonal block as a pair
        ];
        let worst = check(&mut g, &ids, &pairs);
        eprintln!("seed {seed}: worst relative difference to the dense inverse {worst:e}");
        assert!(worst < 1e-10, "{worst}");
        let c = covariances(&g, &[], &pairs[1..3]).unwrap();
        // Each comes from solves for its own columns: equal to rounding.
        let (a, b) = (c.cross[0].transpose(), &c.cross[1]);
        assert!((&a - b).amax() <= 1e-12 * a.amax(), "{a} vs {b}");
    }
}

#[test]
fn marginalized_vertices_and_robust_kernels_are_covered() {
    let (mut g, poses, points) = small_world(3);
    for &p in &points {
        g.set_marginalized(p, true);
    }
    g.set_robust_kernel::<EdgeSE2, 3, 6>(Some(Arc::new(Cauchy::new(1.0))));
    let ids = [poses[5], points[2], poses[40]];
    let pairs = [(points[0], poses[12]), (poses[1], points[4])];
    let worst = check(&mut g, &ids, &pairs);
    assert!(worst < 1e-10, "{worst}");
    // The reweighted H gives other (larger) covariances than the plain one.
    let robust = covariances(&g, &[poses[40]], &[]).unwrap().blocks[0].clone();
    g.set_robust_kernel::<EdgeSE2, 3, 6>(None);
    let plain = covariances(&g, &[poses[40]], &[]).unwrap().blocks[0].clone();
    assert!(robust.trace() > plain.trace());
}

#[path = "support/scalar.rs"]
mod scalar;
use scalar::Scalar;

/// `e = x_j − x_i`, information `info`.
#[derive(Clone, Debug)]
struct Link((VertexId<Scalar>, VertexId<Scalar>), SMatrix<f64, 1, 1>);
impl Edge<1, 2> for Link {
    type Vertices = (Scalar, Scalar);
    fn vertices(&self) -> (VertexId<Scalar>, VertexId<Scalar>) {
        self.0
    }
    fn information(&self) -> &SMatrix<f64, 1, 1> {
        &self.1
    }
    fn error(&self, (a, b): (&Scalar, &Scalar)) -> SVector<f64, 1> {
        SVector::<f64, 1>::new(b.0 - a.0)
    }
    fn linearize(&self, x: (&Scalar, &Scalar)) -> (SVector<f64, 1>, SMatrix<f64, 1, 2>) {
        (self.error(x), SMatrix::<f64, 1, 2>::new(-1.0, 1.0))
    }
}

fn chain(n: usize, info: f64) -> (Graph, Vec<VertexId<Scalar>>) {
    let mut g = Graph::new();
    let ids: Vec<_> = (0..=n).map(|_| g.add_vertex(Scalar(0.0))).collect();
    for w in ids.windows(2) {
        g.add_edge(Link((w[0], w[1]), SMatrix::<f64, 1, 1>::new(info)))
            .unwrap();
    }
    (g, ids)
}

/// A random walk anchored at 0: `cov(x_i, x_j) = min(i, j) / info`. A long chain also checks
/// that the recursion does not overflow the call stack.
#[test]
fn a_long_chain_has_the_random_walk_covariance() {
    let n = 50_000;
    let (mut g, ids) = chain(n, 4.0);
    g.set_fixed(ids[0], true);
    let c = covariances(
        &g,
        &[ids[n].into(), ids[1].into(), ids[n / 2].into()],
        &[
            (ids[n / 3].into(), ids[n].into()),
            (ids[n].into(), ids[7].into()),
        ],
    )
    .unwrap();
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b;
    assert!(
        close(c.blocks[0][(0, 0)], n as f64 / 4.0),
        "{}",
        c.blocks[0]
    );
    assert!(close(c.blocks[1][(0, 0)], 0.25));
    assert!(close(c.blocks[2][(0, 0)], (n / 2) as f64 / 4.0));
    assert!(close(c.cross[0][(0, 0)], (n / 3) as f64 / 4.0));
    assert!(close(c.cross[1][(0, 0)], 7.0 / 4.0));
}

#[test]
fn singular_fixed_and_unknown_vertices_are_clear_errors() {
    // No vertex fixed: the gauge is free and H singular.
    let (g, ids) = chain(10, 1.0);
    let err = covariances(&g, &[ids[3].into()], &[]).unwrap_err();
    assert!(matches!(err, MarginalsError::Singular { .. }), "{err:?}");
    assert!(err.to_string().contains("gauge"), "{err}");

    let (mut g, ids) = chain(10, 1.0);
    g.set_fixed(ids[0], true);
    let err = covariances(&g, &[ids[0].into()], &[]).unwrap_err();
    assert_eq!(err, MarginalsError::Fixed { index: 0 });
    let (other, _) = chain(99, 1.0);
    let stranger = other.any_vertex(99).unwrap();
    let err = covariances(&g, &[], &[(ids[1].into(), stranger)]).unwrap_err();
    assert_eq!(err, MarginalsError::UnknownVertex { index: 99 });
    // An unconstrained vertex (no edges) makes H singular too.
    g.add_vertex(Scalar(0.0));
    let err = covariances(&g, &[ids[2].into()], &[]).unwrap_err();
    assert!(matches!(err, MarginalsError::Singular { .. }), "{err:?}");
}
