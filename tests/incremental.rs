//! The incremental optimizer against batch optimization: with relinearization at every update
//! an update is one Gauss-Newton step; with the default (fluid) relinearization a replay ends
//! where batch optimization does.

use graphopt::core::incremental::{Incremental, IncrementalOptions};
use graphopt::core::nalgebra::{Matrix2, Matrix3, SVector, Vector2};
use graphopt::core::robust::Huber;
use graphopt::core::{AlgorithmKind, Edge, Optimizer, Options, VertexSet};
use graphopt::types::sim::world2d::{World2d, World2dConfig};
use graphopt::types::sim::world3d::{sphere, Sphere3dConfig};
use graphopt::types::{EdgeSE2, EdgeSE2PointXY, EdgeSE3, VertexPointXY, VertexSE2, VertexSE3, SE2};
use graphopt::{Graph, Vertex, VertexId};

/// A point in the plane with a Euclidean update, declared with the derive as a user would.
#[derive(Clone, Debug, Vertex)]
#[vertex(dim = 2, oplus = point_oplus)]
struct Point<T = f64> {
    p: [T; 2],
}

fn point_oplus<T: graphopt::core::Real>(x: &mut Point<T>, d: &[T]) {
    x.p[0] += d[0];
    x.p[1] += d[1];
}

/// A measured squared distance between two points (nonlinear), by the derive's autodiff.
#[derive(Clone, Debug, graphopt::Edge)]
#[edge(vertices(Point, Point), dim = 1, error = Self::residual)]
struct SquaredRange {
    #[edge(ids)]
    ids: (VertexId<Point>, VertexId<Point>),
    #[edge(measurement)]
    d2: f64,
    #[edge(information)]
    info: graphopt::core::nalgebra::Matrix1<f64>,
}

impl SquaredRange {
    fn residual<T: graphopt::core::Real>(&self, a: &Point<T>, b: &Point<T>) -> SVector<T, 1> {
        let (dx, dy) = (b.p[0] - a.p[0], b.p[1] - a.p[1]);
        SVector::<T, 1>::new(dx * dx + dy * dy - T::from_f64(self.d2))
    }
}

/// A measured offset between two points (linear), by the derive's autodiff.
#[derive(Clone, Debug, graphopt::Edge)]
#[edge(vertices(Point, Point), dim = 2, error = Self::residual)]
struct Offset {
    #[edge(ids)]
    ids: (VertexId<Point>, VertexId<Point>),
    #[edge(measurement)]
    z: [f64; 2],
    #[edge(information)]
    info: Matrix2<f64>,
}

impl Offset {
    fn residual<T: graphopt::core::Real>(&self, a: &Point<T>, b: &Point<T>) -> SVector<T, 2> {
        SVector::<T, 2>::new(
            b.p[0] - a.p[0] - T::from_f64(self.z[0]),
            b.p[1] - a.p[1] - T::from_f64(self.z[1]),
        )
    }
}

/// A small deterministic generator (tests must not depend on a random crate's stream).
struct Lcg(u64);
impl Lcg {
    fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (u, v) = (self.uniform().max(1e-300), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// The vertices (by insertion index) of every edge of type `Ed`.
fn edge_vertices<Ed: Edge<E, D>, const E: usize, const D: usize>(e: &Ed) -> Vec<usize> {
    let mut buf = Vec::new();
    <Ed::Vertices as VertexSet>::indices(&e.vertices(), &mut buf);
    buf.iter().map(|&(g, _)| g as usize).collect()
}

/// Copies every edge of type `Ed` of `src` whose vertices are all below `n` into `dst`.
fn copy_edges<Ed: Edge<E, D>, const E: usize, const D: usize>(
    src: &Graph,
    dst: &mut Graph,
    n: usize,
) {
    for e in src.edges_of::<Ed, E, D>() {
        if edge_vertices(e).iter().all(|&v| v < n) {
            dst.add_edge(e.clone()).unwrap();
        }
    }
}

/// Copies vertex `v` of `src` (with its estimate and fixed flag) to the end of `dst`.
fn copy_vertex(src: &Graph, dst: &mut Graph, v: usize) {
    let id = src.any_vertex(v).unwrap();
    let new = if let Some(t) = src.typed::<VertexSE2>(id) {
        dst.add_vertex(*src.vertex(t)).untyped()
    } else if let Some(t) = src.typed::<VertexSE3>(id) {
        dst.add_vertex(*src.vertex(t)).untyped()
    } else if let Some(t) = src.typed::<VertexPointXY>(id) {
        dst.add_vertex(*src.vertex(t)).untyped()
    } else if let Some(t) = src.typed::<Point>(id) {
        dst.add_vertex(src.vertex(t).clone()).untyped()
    } else {
        panic!("vertex type not handled by the test")
    };
    assert_eq!(new.index(), v);
    dst.set_fixed(new, src.is_fixed(id));
}

/// The graph made of the first `n` vertices of `src` (at their current estimates) and the
/// edges among them.
fn prefix(src: &Graph, n: usize) -> Graph {
    let mut g = Graph::new();
    for v in 0..n {
        copy_vertex(src, &mut g, v);
    }
    copy_edges::<EdgeSE2, 3, 6>(src, &mut g, n);
    copy_edges::<EdgeSE3, 6, 12>(src, &mut g, n);
    copy_edges::<EdgeSE2PointXY, 2, 5>(src, &mut g, n);
    copy_edges::<SquaredRange, 1, 4>(src, &mut g, n);
    copy_edges::<Offset, 2, 4>(src, &mut g, n);
    g
}

/// Tangent-free comparison of two vertices of the same type: largest difference of their
/// coordinates (translation and rotation entries).
fn vertex_difference(a: &Graph, b: &Graph, v: usize) -> f64 {
    let (ia, ib) = (a.any_vertex(v).unwrap(), b.any_vertex(v).unwrap());
    let max = |x: &[f64], y: &[f64]| {
        x.iter()
            .zip(y)
            .fold(0.0f64, |m, (p, q)| m.max((p - q).abs()))
    };
    if let (Some(x), Some(y)) = (a.typed::<VertexSE2>(ia), b.typed::<VertexSE2>(ib)) {
        let (p, q) = (a.vertex(x).0, b.vertex(y).0);
        let (tp, tq) = (p.to_vector(), q.to_vector());
        return max(&[tp[0], tp[1]], &[tq[0], tq[1]])
            .max(max(p.rotation().as_slice(), q.rotation().as_slice()));
    }
    if let (Some(x), Some(y)) = (a.typed::<VertexSE3>(ia), b.typed::<VertexSE3>(ib)) {
        let (p, q) = (a.vertex(x).isometry(), b.vertex(y).isometry());
        let (r, s) = (p.to_homogeneous(), q.to_homogeneous());
        return max(r.as_slice(), s.as_slice());
    }
    if let (Some(x), Some(y)) = (a.typed::<VertexPointXY>(ia), b.typed::<VertexPointXY>(ib)) {
        return max(a.vertex(x).0.as_slice(), b.vertex(y).0.as_slice());
    }
    if let (Some(x), Some(y)) = (a.typed::<Point>(ia), b.typed::<Point>(ib)) {
        return max(&a.vertex(x).p, &b.vertex(y).p);
    }
    panic!("vertex type not handled by the test")
}

/// Sets the estimate of held-back vertex `k` from the current estimate of an earlier vertex
/// `j` (the last pose revealed, or the last point), keeping the offset the initial estimates
/// have: how a SLAM front end places a new pose by composing odometry onto the latest
/// estimate. `anchor` tracks `j`.
fn place(inc: &mut Incremental, initial: &Graph, k: usize, anchor: &mut Option<usize>) {
    let id = initial.any_vertex(k).unwrap();
    let cur = inc.graph();
    let new_anchor = if let Some(t) = initial.typed::<VertexSE2>(id) {
        if let Some(j) = *anchor {
            let tj = initial
                .typed::<VertexSE2>(initial.any_vertex(j).unwrap())
                .unwrap();
            let rel = initial.vertex(tj).0.inverse_compose(&initial.vertex(t).0);
            let new = VertexSE2(cur.vertex(tj).0.compose(&rel));
            inc.set_estimate(t, new).unwrap();
        }
        true
    } else if let Some(t) = initial.typed::<VertexSE3>(id) {
        if let Some(j) = *anchor {
            let tj = initial
                .typed::<VertexSE3>(initial.any_vertex(j).unwrap())
                .unwrap();
            let rel = initial.vertex(tj).isometry().inverse() * initial.vertex(t).isometry();
            let new = VertexSE3::from(cur.vertex(tj).isometry() * rel);
            inc.set_estimate(t, new).unwrap();
        }
        true
    } else if let Some(t) = initial.typed::<VertexPointXY>(id) {
        if let Some(j) = *anchor {
            let tj = initial
                .typed::<VertexSE2>(initial.any_vertex(j).unwrap())
                .unwrap();
            let rel = initial.vertex(tj).0.inverse_transform(&initial.vertex(t).0);
            let new = VertexPointXY(cur.vertex(tj).0.transform(&rel));
            inc.set_estimate(t, new).unwrap();
        }
        false
    } else if let Some(t) = initial.typed::<Point>(id) {
        if let Some(j) = *anchor {
            let tj = initial
                .typed::<Point>(initial.any_vertex(j).unwrap())
                .unwrap();
            let (a, b, c) = (initial.vertex(tj).p, initial.vertex(t).p, cur.vertex(tj).p);
            let new = Point {
                p: [c[0] + b[0] - a[0], c[1] + b[1] - a[1]],
            };
            inc.set_estimate(t, new).unwrap();
        }
        true
    } else {
        panic!("vertex type not handled by the test")
    };
    if new_anchor {
        *anchor = Some(k);
    }
}

/// Replays `graph` vertex by vertex (insertion order) with relinearization at every update
/// and checks that each update's estimate is one batch Gauss-Newton step from the estimate
/// before it. Returns the number of updates checked.
fn check_gauss_newton_steps(graph: Graph, tolerance: f64) -> usize {
    let n = graph.num_vertices();
    let options = IncrementalOptions {
        relinearize_threshold: 0.0,
        relinearize_skip: 1,
        wildfire_threshold: 0.0,
        ..IncrementalOptions::default()
    };
    let mut inc = Incremental::holding_back(graph, options);
    let mut checked = 0;
    for k in 0..n {
        inc.reveal(inc.graph().any_vertex(k).unwrap());
        // The batch reference: the revealed part at the current estimate, one GN step.
        let mut reference = prefix(inc.graph(), k + 1);
        let has_edges = reference.num_edges() > 0
            && (0..=k).any(|v| !reference.is_fixed(reference.any_vertex(v).unwrap()));
        let stats = inc.update().unwrap();
        if !has_edges || stats.affected == 0 {
            continue;
        }
        let mut gn = Optimizer::new(Options {
            algorithm: AlgorithmKind::GaussNewton,
            max_iterations: 1,
            ..Options::default()
        });
        gn.optimize(&mut reference).unwrap();
        let worst = (0..=k)
            .map(|v| vertex_difference(inc.graph(), &reference, v))
            .fold(0.0f64, f64::max);
        assert!(
            worst < tolerance,
            "update {k}: incremental and batch Gauss-Newton differ by {worst:e}"
        );
        // Every vertex was relinearized, so every column was refactored.
        assert_eq!(stats.relinearized, stats.affected, "update {k}: {stats:?}");
        checked += 1;
    }
    checked
}

/// Replays `graph` without relinearization and without the wildfire cut-off: every
/// linearization point stays the initial estimate, so each update's estimate must be one
/// Gauss-Newton step from the initial estimate of the revealed part, although only the
/// affected columns are refactored (orphaned subtrees enter through their update matrices)
/// or the factor is updated in place by the new rows. `refactor_every`: `None` leaves the
/// choice to the optimizer (in place whenever it can); `Some(p)` forbids in-place updates at
/// every `p`-th update, so that refactorizations meet the columns and stale update matrices
/// that in-place updates left.
fn check_partial_refactorization(
    graph: Graph,
    tolerance: f64,
    refactor_every: Option<usize>,
) -> usize {
    let n = graph.num_vertices();
    let initial = prefix(&graph, n);
    let options = IncrementalOptions {
        relinearize_skip: usize::MAX,
        wildfire_threshold: 0.0,
        ..IncrementalOptions::default()
    };
    let mut inc = Incremental::holding_back(graph, options);
    let (mut partial, mut affected) = (0, 0);
    let (mut in_place, mut refactored, mut refreshed, mut split) = (0, 0, 0, 0);
    for k in 0..n {
        inc.reveal(inc.graph().any_vertex(k).unwrap());
        inc.options.row_updates = refactor_every.is_none_or(|p| k % p != 0);
        let stats = inc.update().unwrap();
        if stats.affected == 0 {
            continue;
        }
        in_place += stats.in_place as usize;
        refactored += !stats.in_place as usize;
        refreshed += stats.refreshed;
        split += stats.split;
        let mut reference = prefix(&initial, k + 1);
        let mut gn = Optimizer::new(Options {
            algorithm: AlgorithmKind::GaussNewton,
            max_iterations: 1,
            ..Options::default()
        });
        gn.optimize(&mut reference).unwrap();
        let worst = (0..=k)
            .map(|v| vertex_difference(inc.graph(), &reference, v))
            .fold(0.0f64, f64::max);
        assert!(
            worst < tolerance,
            "update {k}: incremental and batch differ by {worst:e}"
        );
        let in_system = (0..=k)
            .filter(|&v| inc.in_system(inc.graph().any_vertex(v).unwrap()))
            .count();
        partial += (stats.affected < in_system) as usize;
        affected += stats.affected;
    }
    assert!(
        partial > n / 2,
        "only {partial} of {n} updates were partial"
    );
    // Both ways of updating the factor were exercised as intended.
    assert!(in_place > n / 2, "only {in_place} of {n} updates in place");
    if refactor_every.is_some() {
        assert!(
            refactored > n / 10 && refreshed > 0 && split > 0,
            "{refactored} refactorizations, {refreshed} stale update matrices recomputed, \
             {split} supernodes split"
        );
    }
    affected
}

#[test]
fn without_relinearization_each_update_solves_the_whole_linear_system_2d() {
    check_partial_refactorization(world2d(150, 17), 1e-8, None);
    check_partial_refactorization(world2d(150, 17), 1e-8, Some(3));
}

#[test]
fn without_relinearization_each_update_solves_the_whole_linear_system_3d() {
    check_partial_refactorization(world3d(6, 12, 23), 1e-8, None);
    check_partial_refactorization(world3d(6, 12, 23), 1e-8, Some(4));
}

#[test]
fn without_relinearization_each_update_solves_the_whole_linear_system_landmarks() {
    check_partial_refactorization(landmark_world(60, 5), 1e-8, None);
    check_partial_refactorization(landmark_world(60, 5), 1e-8, Some(3));
}

/// A 2D pose graph with landmarks: a loop of poses, landmarks on a grid seen within a radius.
fn landmark_world(poses: usize, seed: u64) -> Graph {
    let mut rng = Lcg(seed);
    let mut g = Graph::new();
    let truth: Vec<SE2> = (0..poses)
        .map(|k| {
            let a = k as f64 / poses as f64 * std::f64::consts::TAU;
            SE2::new(
                5.0 * a.cos(),
                5.0 * a.sin(),
                a + std::f64::consts::FRAC_PI_2,
            )
        })
        .collect();
    let marks: Vec<Vector2<f64>> = (0..16)
        .map(|i| Vector2::new(-6.0 + 4.0 * (i % 4) as f64, -6.0 + 4.0 * (i / 4) as f64))
        .collect();
    let mut estimate = truth[0];
    let mut prev: Option<VertexId<VertexSE2>> = None;
    let mut mark_ids: Vec<Option<VertexId<VertexPointXY>>> = vec![None; marks.len()];
    let info3 = Matrix3::from_diagonal(&graphopt::core::nalgebra::Vector3::new(
        400.0, 400.0, 2500.0,
    ));
    for k in 0..poses {
        if k > 0 {
            let z = truth[k - 1].inverse_compose(&truth[k]);
            let z = SE2::new(
                z.to_vector()[0] + 0.05 * rng.normal(),
                z.to_vector()[1] + 0.05 * rng.normal(),
                z.to_vector()[2] + 0.02 * rng.normal(),
            );
            estimate = estimate.compose(&z);
            let v = g.add_vertex(VertexSE2(estimate));
            g.add_edge(EdgeSE2::new(prev.unwrap(), v, z, info3))
                .unwrap();
            prev = Some(v);
        } else {
            let v = g.add_vertex(VertexSE2(estimate));
            g.set_fixed(v, true);
            prev = Some(v);
        }
        let pose = prev.unwrap();
        for (i, m) in marks.iter().enumerate() {
            let local = truth[k].inverse_transform(m);
            if local.norm() > 4.5 {
                continue;
            }
            let z = local + Vector2::new(0.03 * rng.normal(), 0.03 * rng.normal());
            let id = *mark_ids[i]
                .get_or_insert_with(|| g.add_vertex(VertexPointXY(estimate.transform(&z))));
            g.add_edge(EdgeSE2PointXY::new(
                pose,
                id,
                z,
                Matrix2::identity() * 400.0,
            ))
            .unwrap();
        }
    }
    g
}

/// A chain of derive-declared points with offsets and nonlinear squared ranges to earlier ones.
fn derive_world(points: usize, seed: u64) -> Graph {
    let mut rng = Lcg(seed);
    let mut g = Graph::new();
    let truth: Vec<[f64; 2]> = (0..points)
        .map(|k| [k as f64 * 0.7, (k as f64 * 0.9).sin() * 2.0])
        .collect();
    let mut ids: Vec<VertexId<Point>> = Vec::new();
    for k in 0..points {
        let p = if k == 0 {
            truth[0]
        } else {
            let prev = g.vertex(ids[k - 1]).p;
            [
                prev[0] + truth[k][0] - truth[k - 1][0] + 0.02 * rng.normal(),
                prev[1] + truth[k][1] - truth[k - 1][1] + 0.02 * rng.normal(),
            ]
        };
        let v = g.add_vertex(Point { p });
        if k == 0 {
            g.set_fixed(v, true);
        } else {
            let z = [
                truth[k][0] - truth[k - 1][0] + 0.02 * rng.normal(),
                truth[k][1] - truth[k - 1][1] + 0.02 * rng.normal(),
            ];
            g.add_edge(Offset {
                ids: (ids[k - 1], v),
                z,
                info: Matrix2::identity() * 2500.0,
            })
            .unwrap();
        }
        if k >= 3 {
            let j = k - 3;
            let (dx, dy) = (truth[k][0] - truth[j][0], truth[k][1] - truth[j][1]);
            g.add_edge(SquaredRange {
                ids: (ids[j], v),
                d2: dx * dx + dy * dy + 0.01 * rng.normal(),
                info: graphopt::core::nalgebra::Matrix1::new(1e4),
            })
            .unwrap();
        }
        ids.push(v);
    }
    g
}

fn world2d(poses: usize, seed: u64) -> Graph {
    let mut w = World2d::simulate(&World2dConfig::for_poses(poses), seed)
        .graph
        .graph;
    let first = w.any_vertex(0).unwrap();
    w.set_fixed(first, true);
    w
}

fn world3d(rings: usize, per_ring: usize, seed: u64) -> Graph {
    let config = Sphere3dConfig {
        rings,
        poses_per_ring: per_ring,
        radius: 10.0,
        ..Sphere3dConfig::default()
    };
    let mut w = sphere(&config, seed).graph.graph;
    let first = w.any_vertex(0).unwrap();
    w.set_fixed(first, true);
    w
}

#[test]
fn with_relinearization_at_every_update_an_update_is_one_gauss_newton_step_2d() {
    let g = world2d(60, 3);
    assert!(g.num_edges() > 59, "the world has loop closures");
    assert!(check_gauss_newton_steps(g, 1e-9) > 50);
}

#[test]
fn with_relinearization_at_every_update_an_update_is_one_gauss_newton_step_3d() {
    let g = world3d(4, 8, 5);
    assert!(check_gauss_newton_steps(g, 1e-9) > 25);
}

#[test]
fn with_relinearization_at_every_update_an_update_is_one_gauss_newton_step_landmarks() {
    let g = landmark_world(40, 11);
    assert!(g.vertex_ids_of::<VertexPointXY>().len() > 8);
    assert!(check_gauss_newton_steps(g, 1e-9) > 30);
}

#[test]
fn with_relinearization_at_every_update_an_update_is_one_gauss_newton_step_derive() {
    let g = derive_world(30, 2);
    assert!(check_gauss_newton_steps(g, 1e-9) > 25);
}

/// Replays `graph` with the default options (fluid relinearization, partial
/// back-substitution), then checks that batch optimization from the final estimate changes
/// chi2 by less than `1e-3` relative. Returns (incremental chi2, batch chi2).
fn check_against_batch(graph: Graph, options: IncrementalOptions) -> (f64, f64, usize) {
    let n = graph.num_vertices();
    let initial = prefix(&graph, n);
    let mut inc = Incremental::holding_back(graph, options);
    let mut affected_total = 0;
    let mut anchor = None;
    for k in 0..n {
        place(&mut inc, &initial, k, &mut anchor);
        inc.reveal(inc.graph().any_vertex(k).unwrap());
        affected_total += inc.update().unwrap().affected;
    }
    let chi2 = inc.graph().chi2();
    let mut g = inc.into_graph();
    let s = Optimizer::new(Options::default()).optimize(&mut g).unwrap();
    let rel = (chi2 - s.final_robust_chi2).abs() / s.final_robust_chi2;
    assert!(
        rel < 1e-3,
        "incremental chi2 {chi2} against batch {}: {rel:e} relative",
        s.final_robust_chi2
    );
    (chi2, s.final_robust_chi2, affected_total)
}

/// Incremental: under a third of the columns a full refactorization at every update would
/// eliminate.
fn assert_incremental(affected_total: usize, n: usize) {
    assert!(
        affected_total < n * (n + 1) / 6,
        "{affected_total} columns refactored over {n} updates"
    );
}

/// Relinearization and wildfire at a tenth of the default thresholds, relinearization checked
/// at every update.
fn finer() -> IncrementalOptions {
    IncrementalOptions {
        relinearize_threshold: 0.01,
        relinearize_skip: 1,
        wildfire_threshold: 1e-4,
        ..IncrementalOptions::default()
    }
}

#[test]
fn a_replay_ends_where_batch_optimization_does_2d() {
    let (_, _, affected) = check_against_batch(world2d(400, 7), IncrementalOptions::default());
    assert_incremental(affected, 400);
}

#[test]
fn a_replay_ends_where_batch_optimization_does_3d() {
    let (_, _, affected) = check_against_batch(world3d(12, 16, 9), IncrementalOptions::default());
    assert_incremental(affected, 192);
}

#[test]
fn a_replay_ends_where_batch_optimization_does_with_landmarks() {
    // Landmarks seen from 4 m turn 0.1 rad of pose error into 0.4 m: the default threshold
    // (0.1 in tangent units) leaves the replay 1.2e-3 above the optimum here; 0.01 is the
    // threshold this problem's units call for.
    check_against_batch(landmark_world(120, 4), finer());
}

#[test]
fn a_replay_ends_where_batch_optimization_does_with_derive_edges() {
    check_against_batch(derive_world(80, 8), finer());
}

#[test]
fn robust_kernels_apply() {
    // A false loop closure between far-apart poses, 80 updates before the end (each update
    // is one reweighted step): with Huber on every edge the incremental result agrees with
    // batch optimization under the same kernel, and differs from the result without one.
    // Each relinearization reweights an edge: with the default thresholds the replay ends
    // 2e-2 above the robust optimum here, with the finer ones 2e-4.
    let run = |robust: bool| check_against_batch(robust_world(robust), finer()).0;
    let (plain, robust) = (run(false), run(true));
    assert!(plain > robust * 1.01, "plain {plain}, robust {robust}");
}

/// A 2D world with one false loop closure, with Huber on every edge when `robust`.
fn robust_world(robust: bool) -> Graph {
    {
        let mut g = world2d(150, 21);
        let ids = g.vertex_ids_of::<VertexSE2>();
        g.add_edge(EdgeSE2::new(
            ids[10],
            ids[70],
            SE2::new(0.5, 0.0, 0.0),
            Matrix3::identity() * 100.0,
        ))
        .unwrap();
        if robust {
            g.set_robust_kernel::<EdgeSE2, 3, 6>(Some(std::sync::Arc::new(Huber::new(1.0))));
        }
        g
    }
}

#[test]
fn built_online_with_add_vertex_and_add_edge() {
    // The same world built vertex by vertex through the optimizer, rather than revealed.
    let src = world2d(120, 13);
    let mut inc = Incremental::new(IncrementalOptions::default());
    let mut ids: Vec<VertexId<VertexSE2>> = Vec::new();
    for v in src.vertex_ids_of::<VertexSE2>() {
        let id = inc.add_vertex(*src.vertex(v));
        if src.is_fixed(v) {
            inc.set_fixed(id, true).unwrap();
        }
        // Same insertion order: the source's handles name the same vertices here.
        for e in src.edges_of::<EdgeSE2, 3, 6>() {
            if e.ids.0.index().max(e.ids.1.index()) == id.index() {
                inc.add_edge(e.clone()).unwrap();
            }
        }
        ids.push(id);
        inc.update().unwrap();
    }
    // Once in the system, a vertex's flags belong to the optimizer.
    assert!(inc.set_fixed(ids[5], true).is_err());
    let chi2 = inc.graph().chi2();
    let mut g = inc.into_graph();
    let s = Optimizer::new(Options::default()).optimize(&mut g).unwrap();
    assert!((chi2 - s.final_chi2).abs() < 1e-3 * s.final_chi2);
}

#[test]
fn an_unanchored_system_is_an_error_until_anchored() {
    let mut inc = Incremental::new(IncrementalOptions::default());
    let a = inc.add_vertex(VertexSE2::new(0.0, 0.0, 0.0));
    let b = inc.add_vertex(VertexSE2::new(1.0, 0.0, 0.0));
    inc.add_edge(EdgeSE2::new(
        a,
        b,
        SE2::new(1.0, 0.0, 0.0),
        Matrix3::identity(),
    ))
    .unwrap();
    assert!(inc.update().is_err(), "nothing fixes the gauge");
    // A prior anchors it: the next update refactors everything and succeeds.
    inc.add_edge(graphopt::types::EdgeSE2Prior::new(
        a,
        SE2::new(0.0, 0.0, 0.0),
        Matrix3::identity(),
    ))
    .unwrap();
    let stats = inc.update().unwrap();
    assert!(stats.full);
    assert!((inc.graph().vertex(b).0.to_vector()[0] - 1.0).abs() < 1e-9);
}
