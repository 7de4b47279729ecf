//! Rotation-first global initialization in 3D by chordal relaxation (Martinec & Pajdla 2007;
//! Carlone et al., "Initialization techniques for 3D SLAM", ICRA 2015).
//!
//! 1. **Rotations.** Each edge `(i, j)` measuring `Z = Xᵢ⁻¹ Xⱼ` says `Rⱼ = Rᵢ R_z`. Relaxing
//!    `Rᵢ ∈ SO(3)` to any 3×3 matrix (9 unknowns per pose) makes
//!    `min Σ wᵢⱼ ‖Rⱼ − Rᵢ R_z‖²_F` linear: row `k` of `Rⱼ` is `R_zᵀ` times row `k` of `Rᵢ`.
//!    With an isotropic weight the three rows are three independent problems with the same
//!    matrix: one factorization of a 3×3-block system (an eighth of the optimizer's 6×6-block
//!    one) and three solves, instead of a 9×9-block system.
//!    The weight is `wᵢⱼ = trace(Ω_qq) / 12`: the error's rotational part is a quaternion vector
//!    (half the angle), so `Ω_qq / 4` is the information of the angle, per axis. The fixed poses
//!    keep their rotation. Each solution is projected to the nearest rotation by SVD:
//!    `M = U S Vᵀ ↦ U diag(1, 1, det(U Vᵀ)) Vᵀ`.
//! 2. **Translations** given the rotations: the error's translation part
//!    `R_zᵀ(Rᵢᵀ(tⱼ − tᵢ) − t_z)` is linear, so
//!    `min Σ (tⱼ − tᵢ − Rᵢ t_z)ᵀ Wᵢⱼ (…)`, `Wᵢⱼ = Rᵢ R_z Ω_tt R_zᵀ Rᵢᵀ`; a landmark seen through a
//!    sensor offset `P` gives `p − tᵢ = Rᵢ (P z)` with `W = Rᵢ P_R Ω P_Rᵀ Rᵢᵀ`.
//!
//! Both are sparse linear least-squares problems sharing one AMD ordering and symbolic analysis
//! (the unknowns are the same), factored by the sparse Cholesky the optimizer uses.
//! Vertices that the tree from the fixed poses does not reach keep their estimate.

use graphopt_core::gnc::{
    chi2_quantile, tls_initial_mu, weight_with, GncLoss, GncSchedule, REJECTED_BELOW,
};
use graphopt_core::Graph;
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

use super::linear::{solve, solve_positions, PositionRelation, Preparation, Relation, Relations};
use super::spanning_tree::{tree, Families};
use super::{Analysis, InitError};
use crate::se3::SE3;
use crate::slam3d::{EdgeSE3, EdgeSE3PointXYZ, VertexPointXYZ, VertexSE3};

/// The rotation relations `Rⱼᵀ = R_zᵀ Rᵢᵀ` with isotropic weights, made on the fly from the
/// `EdgeSE3`s whose two poses the tree reached (in edge order; the `r`-th such edge has weight
/// `w[r]`): collected, even as 96-byte records, they were parking-garage's largest fresh
/// memory in the start (0.6 MB, 147 page faults of about 3 µs).
struct RotationalRelations<'a> {
    edges: &'a [EdgeSE3],
    reached: &'a [bool],
    w: &'a [f64],
}

impl RotationalRelations<'_> {
    /// Calls `f(r, i, j, R_zᵀ)` for the `r`-th relation, in order.
    fn each_pair(&self, f: &mut dyn FnMut(usize, usize, usize, Matrix3<f64>)) {
        let mut r = 0;
        for e in self.edges {
            let (i, j) = (e.ids.0.index(), e.ids.1.index());
            if self.reached[i] && self.reached[j] {
                f(r, i, j, e.measurement.rotation_matrix().transpose());
                r += 1;
            }
        }
    }
}

impl Relations<3, 3> for RotationalRelations<'_> {
    fn each(&self, f: &mut dyn FnMut(&Relation<3, 3>)) {
        self.each_pair(&mut |r, i, j, a| {
            f(&Relation {
                i,
                j,
                a,
                c: Matrix3::zeros(),
                w: Matrix3::from_diagonal_element(self.w[r]),
            })
        })
    }
}

/// The rotation nearest (in the Frobenius norm) to `m`: the orthogonal polar factor of `m`
/// when `det m > 0`, by Newton's iteration `X ← (X + X⁻ᵀ) / 2` (quadratic; a relaxed rotation
/// is near one, and it converges in a handful of 3×3 inverses), otherwise, or if it does not
/// settle, `U diag(1, 1, ±1) Vᵀ` from the SVD. The SVD was an eighth of parking-garage's
/// start (3,300 instructions per pose); both agree to rounding (tested).
fn project(m: &Matrix3<f64>) -> Matrix3<f64> {
    if m.determinant() > 0.0 {
        let mut x = *m;
        for _ in 0..30 {
            let Some(inv) = x.try_inverse() else { break };
            let next = (x + inv.transpose()) * 0.5;
            let step = (next - x).norm_squared();
            x = next;
            if step <= 1e-30 * 3.0 {
                return x;
            }
        }
    }
    project_svd(m)
}

/// [`project`] by the SVD (any `m`).
fn project_svd(m: &Matrix3<f64>) -> Matrix3<f64> {
    let svd = m.svd(true, true);
    let (u, v_t) = (svd.u.expect("u requested"), svd.v_t.expect("v_t requested"));
    let d = (u * v_t).determinant().signum();
    u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * v_t
}

/// Rotation-first global initialization of every 3D pose and landmark reached from the fixed
/// poses (see the module docs). Returns the number of vertices whose estimate was set.
///
/// ```
/// use graphopt_core::{Graph, nalgebra::{Matrix6, UnitQuaternion, Vector3}};
/// use graphopt_types::{init, EdgeSE3, VertexSE3, SE3};
/// let mut g = Graph::new();
/// let v: Vec<_> = (0..4).map(|_| g.add_vertex(VertexSE3::default())).collect();
/// g.set_fixed(v[0], true);
/// let z = SE3::new(Vector3::new(1.0, 0.0, 0.0), UnitQuaternion::from_euler_angles(0.0, 0.0, 1.5707963267948966));
/// for k in 0..4 {
///     g.add_edge(EdgeSE3::new(v[k], v[(k + 1) % 4], z, Matrix6::identity())).unwrap();
/// }
/// assert_eq!(init::global_3d(&mut g).unwrap(), 3);
/// assert!(g.chi2() < 1e-20);
/// ```
pub fn global_3d(graph: &mut Graph) -> Result<usize, InitError> {
    global_3d_ordered(graph, None)
}

/// [`global_3d`], its linear solves ordered and analyzed as `analysis` says (see
/// [`initialize_ordered`](super::initialize_ordered)).
pub(crate) fn global_3d_ordered(
    graph: &mut Graph,
    analysis: Option<&Analysis<'_>>,
) -> Result<usize, InitError> {
    // No 3D pose, nothing to set (landmarks are placed from poses): spare the tree over the
    // whole graph (5 % of a 2D start).
    if graph.vertices_of::<VertexSE3>().is_empty() {
        return Ok(0);
    }
    global_3d_impl(graph, None, analysis).map(|r| r.vertices_set)
}

/// What [`global_3d_robust`] did.
#[derive(Clone, Debug, PartialEq)]
pub struct RobustStart {
    /// Vertices whose estimate was set.
    pub vertices_set: usize,
    /// The weight the rotation stage gave each edge, in the order of
    /// [`Graph::edge_vertex_lists`]: 0 or 1 for the `EdgeSE3` it decided, 1 for the known
    /// inliers and every other edge.
    pub weights: Vec<f64>,
    /// Graduated non-convexity stages on the rotations (after the first, unweighted solve).
    pub stages: usize,
}

/// [`global_3d`] made robust to false loop closures: graduated non-convexity (truncated least
/// squares, [`graphopt_core::gnc`]'s weights) on the chordal rotation problem, then the
/// positions with the edges it rejected left out.
///
/// The rotation stages use GTSAM's linear schedule (`μ ← 1.4 μ`, about 30 stages): they cost
/// one 3×3-block refactor each, and the superlinear schedule (about 10 stages) decided too
/// early here: on 1000-pose sphere worlds with 20 % and 50 % false closures it rejected 295
/// and 686 edges for 198 and 496 false ones; the linear one 202 and 500 at most.
///
/// Why rotations first: a false loop closure with a random rotation contradicts the rotations
/// its loop composes, and the rotation problem is linear (each stage one numeric refactor of a
/// 3×3-block system and three solves), so its GNC is cheap and starts from a convex problem.
/// The nonlinear GNC that follows then starts near the genuine solution, where the false
/// closures' residuals stand far above every genuine one, instead of from an odometry chain
/// whose drift makes the two alike (the README's sphere worlds).
///
/// `known_inlier[k]` (in the order of [`Graph::edge_vertex_lists`]) keeps edge `k` at weight 1
/// (the odometry); the threshold of the rotational residual `s = w ‖Rⱼ − Rᵢ R_z‖²_F / 2`
/// (`w = trace(Ω_qq) / 12`, so that `s ≈ w θ²`, the rotational part of the edge's `eᵀΩe`) is
/// the χ² quantile of 3 degrees of freedom at `inlier_probability`.
///
/// # Panics
/// If `known_inlier` does not hold one entry per edge.
pub fn global_3d_robust(
    graph: &mut Graph,
    known_inlier: &[bool],
    inlier_probability: f64,
) -> Result<RobustStart, InitError> {
    assert_eq!(known_inlier.len(), graph.num_edges(), "one flag per edge");
    global_3d_impl(graph, Some((known_inlier, inlier_probability)), None)
}

fn global_3d_impl(
    graph: &mut Graph,
    robust: Option<(&[bool], f64)>,
    analysis: Option<&Analysis<'_>>,
) -> Result<RobustStart, InitError> {
    let families = Families {
        planar: false,
        spatial: true,
    };
    let t = tree(graph, families);
    let n = graph.num_vertices();
    let known: Vec<bool> = (0..n)
        .map(|v| {
            !t.reached[v] || t.is_root[v] || graph.is_fixed(graph.any_vertex(v).expect("in range"))
        })
        .collect();
    // Each vertex's type and place in its store, looked up once: a typed lookup and a read
    // through a handle each hash the type, and the loops below would do so several times per
    // vertex. The k-th vertex of a type in insertion order is the k-th of its store.
    let mut pose_of = vec![None; n];
    for (k, id) in graph.vertex_ids_of::<VertexSE3>().iter().enumerate() {
        pose_of[id.index()] = Some(k);
    }
    let mut point_of = vec![None; n];
    for (k, id) in graph.vertex_ids_of::<VertexPointXYZ>().iter().enumerate() {
        point_of[id.index()] = Some(k);
    }

    // 1. Relaxed rotations, then projection to SO(3).
    // The unknown of pose v is Rᵥᵀ: its columns are the rows of Rᵥ, and `Rⱼ = Rᵢ R_z` reads
    // `Rⱼᵀ = R_zᵀ Rᵢᵀ`, three right-hand sides sharing one 3×3-block system.
    let poses = graph.vertices_of::<VertexSE3>();
    let rot_known: Vec<Option<Matrix3<f64>>> = (0..n)
        .map(|v| match (known[v], pose_of[v].map(|k| poses[k].0)) {
            (false, Some(_)) => None,
            (_, Some(x)) => Some(x.rotation_matrix().transpose()),
            (_, None) => Some(Matrix3::zeros()),
        })
        .collect();
    let offset = graph.edge_offset_of::<EdgeSE3, 6, 12>().unwrap_or(0);
    let edges = graph.edges_of::<EdgeSE3, 6, 12>();
    // Per relation (an edge both of whose poses are reached): its isotropic weight and, for
    // the robust start, the edge's index (order of `edge_vertex_lists`).
    let mut of_edge = Vec::new();
    let mut base = Vec::with_capacity(edges.len());
    for (k, e) in edges.iter().enumerate() {
        let (i, j) = (e.ids.0.index(), e.ids.1.index());
        if !(t.reached[i] && t.reached[j]) {
            continue;
        }
        let w = e.information.fixed_view::<3, 3>(3, 3).trace() / 12.0;
        let w = if w.is_finite() && w > 0.0 {
            w
        } else {
            e.information.trace() * 1e-6
        };
        if robust.is_some() {
            of_edge.push(offset + k);
        }
        base.push(w);
    }
    let reached = &t.reached[..];
    let relations = RotationalRelations {
        edges,
        reached,
        w: &base,
    };
    let mut prepared = Preparation::new(analysis);
    let rotations = |graph: &Graph, relaxed: &[Matrix3<f64>]| -> Vec<Matrix3<f64>> {
        let poses = graph.vertices_of::<VertexSE3>();
        (0..n)
            .map(|v| match (known[v], pose_of[v].map(|k| poses[k].0)) {
                (true, Some(x)) => x.rotation_matrix(),
                (false, Some(_)) => project(&relaxed[v].transpose()),
                _ => Matrix3::identity(),
            })
            .collect()
    };
    let relaxed = solve(&rot_known[..], &relations, &mut prepared)?;
    let mut rotation = rotations(graph, &relaxed);
    let mut weights = vec![1.0; graph.num_edges()];
    let mut stages = 0;
    if let Some((known_inlier, probability)) = robust {
        let c2 = chi2_quantile(probability, 3);
        let undecided: Vec<usize> = (0..base.len())
            .filter(|&r| !known_inlier[of_edge[r]])
            .collect();
        // The rotational residual of relation r: a = R_zᵀ, so R_z = aᵀ.
        let residuals = |rotation: &[Matrix3<f64>], s: &mut Vec<f64>| {
            s.clear();
            relations.each_pair(&mut |r, i, j, a| {
                s.push(base[r] * (rotation[j] - rotation[i] * a.transpose()).norm_squared() / 2.0)
            });
        };
        let mut s = Vec::new();
        residuals(&rotation, &mut s);
        if let Some(mu0) = tls_initial_mu(undecided.iter().map(|&r| (s[r], c2))) {
            let mut mu = mu0;
            let mut rw = vec![1.0; base.len()];
            let mut w = base.clone();
            let mut prev_cost = f64::INFINITY;
            while stages < 1000 {
                stages += 1;
                for &r in &undecided {
                    rw[r] = weight_with(GncLoss::Tls, GncSchedule::Linear, s[r], c2, mu);
                    w[r] = base[r] * rw[r];
                }
                let weighted = RotationalRelations {
                    edges,
                    reached,
                    w: &w,
                };
                let relaxed = solve(&rot_known[..], &weighted, &mut prepared)?;
                rotation = rotations(graph, &relaxed);
                residuals(&rotation, &mut s);
                let cost: f64 = (0..s.len()).map(|r| rw[r] * s[r]).sum();
                let settled = undecided
                    .iter()
                    .all(|&r| (rw[r] - rw[r].round()).abs() <= 1e-4);
                if settled
                    || (prev_cost.is_finite()
                        && (cost - prev_cost).abs() <= 1e-5 * prev_cost.max(1e-7))
                {
                    break;
                }
                prev_cost = cost;
                mu = GncSchedule::Linear.next_tls_mu(mu, 1.4);
            }
            // The decisions are final: an edge is kept iff its weight is at least one half.
            for &r in &undecided {
                weights[of_edge[r]] = if rw[r] >= REJECTED_BELOW { 1.0 } else { 0.0 };
            }
        }
    }

    // 2. Translations (and landmarks) given the rotations.
    let points = graph.vertices_of::<VertexPointXYZ>();
    let pos_known: Vec<Option<Vector3<f64>>> = (0..n)
        .map(|v| {
            if !known[v] {
                return None;
            }
            Some(match (pose_of[v], point_of[v]) {
                (Some(k), _) => poses[k].0.translation(),
                (None, Some(k)) => points[k].0,
                (None, None) => Vector3::zeros(),
            })
        })
        .collect();
    let landmarks = graph.edges_of::<EdgeSE3PointXYZ, 3, 9>();
    let relations = |with_frame: bool, sink: &mut dyn FnMut(PositionRelation<3>)| {
        for (k, e) in edges.iter().enumerate() {
            let (i, j) = (e.ids.0.index(), e.ids.1.index());
            if t.reached[i] && t.reached[j] {
                sink(PositionRelation {
                    i,
                    j,
                    c: rotation[i] * e.measurement.translation(),
                    r: if with_frame {
                        rotation[i] * e.measurement.rotation_matrix()
                    } else {
                        Matrix3::identity()
                    },
                    omega: e.information.fixed_view::<3, 3>(0, 0).into_owned(),
                    scale: weights[offset + k],
                });
            }
        }
        for e in landmarks {
            let (i, j) = (e.ids.0.index(), e.ids.1.index());
            if t.reached[i] && t.reached[j] {
                sink(PositionRelation {
                    i,
                    j,
                    c: rotation[i] * e.offset.transform(&e.measurement),
                    r: if with_frame {
                        rotation[i] * e.offset.rotation_matrix()
                    } else {
                        Matrix3::identity()
                    },
                    omega: e.information,
                    scale: 1.0,
                });
            }
        }
    };
    let positions = solve_positions(&pos_known, relations, &mut prepared)?;

    // One pass per store (each borrowed mutably once).
    let pose_store = graph.vertices_of_mut::<VertexSE3>();
    for v in (0..n).filter(|&v| !known[v]) {
        if let Some(k) = pose_of[v] {
            let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
                rotation[v],
            ));
            pose_store[k] = VertexSE3(SE3::new(positions[v], q));
        }
    }
    let point_store = graph.vertices_of_mut::<VertexPointXYZ>();
    for v in (0..n).filter(|&v| !known[v]) {
        if let Some(k) = point_of[v] {
            point_store[k] = VertexPointXYZ(positions[v]);
        }
    }
    let set = (0..n).filter(|&v| !known[v]).count();
    Ok(RobustStart {
        vertices_set: set,
        weights,
        stages,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    #[test]
    fn polar_projection_agrees_with_the_svd() {
        let mut state = 7u64;
        let mut next = move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for k in 0..200 {
            let r = Rotation3::new(Vector3::new(next(), next(), next()) * 6.0).into_inner();
            // Near a rotation (scaled, perturbed), as a relaxed one, and far from it.
            let noise = if k % 2 == 0 { 0.05 } else { 0.8 };
            let m = r * (0.5 + next().abs()) + Matrix3::from_fn(|_, _| noise * next());
            let (a, b) = (project(&m), project_svd(&m));
            assert!((a - b).norm() < 1e-12, "{k}: {a} vs {b}");
            assert!((a.transpose() * a - Matrix3::identity()).norm() < 1e-12);
            assert!((a.determinant() - 1.0).abs() < 1e-12);
        }
        // A reflection's nearest rotation: the SVD's, with the smallest singular value's sign
        // flipped.
        let m = Matrix3::from_diagonal(&Vector3::new(1.0, 2.0, -3.0));
        let a = project(&m);
        assert!((a.determinant() - 1.0).abs() < 1e-12);
        assert!((a - project_svd(&m)).norm() < 1e-12);
    }
}
