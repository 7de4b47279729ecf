//! Rotation-first global initialization in 2D (LAGO-style: Carlone et al., "A fast and
//! accurate approximation for planar pose graph optimization", 2014).
//!
//! 1. **Orientations.** A shortest-path tree from the fixed poses gives each pose an
//!    *unwrapped* angle `θ̃` (measured angle increments summed along the tree, never wrapped).
//!    Each edge `(i, j)` measuring `Δθ` is regularized to `δ = Δθ + 2π kᵢⱼ`,
//!    `kᵢⱼ = round((θ̃ⱼ − θ̃ᵢ − Δθ) / 2π)` (zero on tree edges), which removes the wrap-around of
//!    loop closures. Then `min Σ wᵢⱼ (θⱼ − θᵢ − δᵢⱼ)²` is linear, with `wᵢⱼ = 1 / Σ_θθ`
//!    (`Σ = Ω⁻¹`, or `Ω_θθ` if `Ω` is singular); the fixed poses keep their angle.
//! 2. **Positions** given the orientations: the edge error's translation part
//!    `R_zᵀ(Rᵢᵀ(tⱼ − tᵢ) − t_z)` is linear in the positions, so
//!    `min Σ (tⱼ − tᵢ − Rᵢ t_z)ᵀ Wᵢⱼ (tⱼ − tᵢ − Rᵢ t_z)` with `Wᵢⱼ = Rᵢ R_z Ω_tt R_zᵀ Rᵢᵀ`, and
//!    likewise for landmarks seen from a pose (`p − tᵢ = Rᵢ z`, `W = Rᵢ Ω Rᵢᵀ`).
//!
//! Both are sparse linear least-squares problems solved by the faer sparse Cholesky.
//! Vertices the tree does not reach keep their estimate.

use std::f64::consts::PI;

use graphopt_core::Graph;
use nalgebra::{Matrix1, Matrix2, Vector1, Vector2};

use super::linear::{isotropic, solve, solve_positions, PositionRelation, Preparation, Relation};
use super::spanning_tree::{tree, Families, LinkKind};
use super::{Analysis, InitError};
use crate::se2::SE2;
use crate::slam2d::{EdgeSE2, EdgeSE2PointXY, VertexPointXY, VertexSE2};

/// Whether numbers seen so far are one multiple: none seen yet, all `c` (to rounding: within
/// `1e-12` relative), or not.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Multiple {
    Unknown,
    Is(f64),
    None,
}

impl Multiple {
    /// After also seeing `x` (`None`: not a number that could be one).
    fn and(self, x: Option<f64>) -> Self {
        match (self, x) {
            (_, None) | (Multiple::None, _) => Multiple::None,
            (_, Some(x)) if !(x.is_finite() && x > 0.0) => Multiple::None,
            (Multiple::Unknown, Some(x)) => Multiple::Is(x),
            (Multiple::Is(c), Some(x)) if (x - c).abs() <= 1e-12 * x.max(c) => Multiple::Is(c),
            (Multiple::Is(_), Some(_)) => Multiple::None,
        }
    }
}

/// What a vertex is, for the 2D initialization: a pose or a landmark (with its index in its
/// type's store), or another type (reached through no 2D edge).
#[derive(Clone, Copy, Debug)]
enum Kind {
    Pose(usize),
    Point(usize),
    Other,
}

/// Rotation-first global initialization of every 2D pose and landmark reached from the fixed
/// poses (see the module docs). Returns the number of vertices whose estimate was set.
///
/// ```
/// use graphopt_core::{Graph, nalgebra::Matrix3};
/// use graphopt_types::{init, EdgeSE2, VertexSE2, SE2};
/// let mut g = Graph::new();
/// let v: Vec<_> = (0..3).map(|_| g.add_vertex(VertexSE2::default())).collect();
/// g.set_fixed(v[0], true);
/// let z = SE2::new(1.0, 0.0, 2.0 * std::f64::consts::PI / 3.0);
/// for k in 0..3 {
///     g.add_edge(EdgeSE2::new(v[k], v[(k + 1) % 3], z, Matrix3::identity())).unwrap();
/// }
/// assert_eq!(init::global_2d(&mut g).unwrap(), 2);
/// assert!(g.chi2() < 1e-20);
/// ```
pub fn global_2d(graph: &mut Graph) -> Result<usize, InitError> {
    global_2d_ordered(graph, None)
}

/// [`global_2d`], its linear solves ordered and analyzed as `analysis` says (see
/// [`initialize_ordered`](super::initialize_ordered)).
pub(crate) fn global_2d_ordered(
    graph: &mut Graph,
    analysis: Option<&Analysis<'_>>,
) -> Result<usize, InitError> {
    // No 2D pose, nothing to set (landmarks are placed from poses): spare the tree.
    if graph.vertices_of::<VertexSE2>().is_empty() {
        return Ok(0);
    }
    let families = Families {
        planar: true,
        spatial: false,
    };
    let t = tree(graph, families);
    let n = graph.num_vertices();
    // Each vertex's type and place in its store, looked up once: a typed lookup hashes the
    // type, and the loops below would do it several times per vertex (4 % of the start).
    // The k-th vertex of a type in insertion order is the k-th of its store.
    let mut kind = vec![Kind::Other; n];
    for (k, id) in graph.vertex_ids_of::<VertexSE2>().iter().enumerate() {
        kind[id.index()] = Kind::Pose(k);
    }
    for (k, id) in graph.vertex_ids_of::<VertexPointXY>().iter().enumerate() {
        kind[id.index()] = Kind::Point(k);
    }
    let known: Vec<bool> = (0..n)
        .map(|v| t.is_root[v] || graph.is_fixed(graph.any_vertex(v).expect("in range")))
        .collect();
    let poses = graph.vertices_of::<VertexSE2>();
    let points = graph.vertices_of::<VertexPointXY>();
    let edges = graph.edges_of::<EdgeSE2, 3, 6>();

    // 1. Orientations: unwrapped tree angles, regularized edges, one linear solve.
    let mut unwrapped = vec![0.0; n];
    for &v in &t.order {
        match t.parent(v) {
            Some(l) if !t.is_root[v] => {
                if let LinkKind::Se2 { edge, forward } = l.kind {
                    let dtheta = edges[edge as usize].measurement.theta;
                    unwrapped[v] =
                        unwrapped[l.from as usize] + if forward { dtheta } else { -dtheta };
                }
            }
            _ => {
                if let Kind::Pose(k) = kind[v] {
                    unwrapped[v] = poses[k].0.theta;
                }
            }
        }
    }
    let mut angle_known: Vec<Option<Vector1<f64>>> = vec![Some(Vector1::zeros()); n];
    for &v in &t.order {
        if matches!(kind[v], Kind::Pose(_)) && !known[v] {
            angle_known[v] = None;
        } else {
            angle_known[v] = Some(Vector1::new(unwrapped[v]));
        }
    }
    let mut relations = Vec::with_capacity(edges.len());
    // Whether the positions' matrix will be a multiple `c` of the angles' (see below): every
    // edge in both, its isotropic translation weight `c` times its angle weight.
    let mut multiple = Multiple::Unknown;
    for e in edges {
        let (i, j) = (e.ids.0.index(), e.ids.1.index());
        if !(t.reached[i] && t.reached[j]) {
            continue;
        }
        let dtheta = e.measurement.theta;
        let k = ((unwrapped[j] - unwrapped[i] - dtheta) / (2.0 * PI)).round();
        let w = match e.information.try_inverse() {
            Some(cov) if cov[(2, 2)] > 0.0 => 1.0 / cov[(2, 2)],
            _ => e.information[(2, 2)],
        };
        let s = isotropic(&e.information.fixed_view::<2, 2>(0, 0).into_owned());
        multiple = multiple.and(s.map(|s| s / w));
        if !(w.is_finite() && w > 0.0) {
            multiple = Multiple::None;
            continue;
        }
        relations.push(Relation {
            i,
            j,
            a: Matrix1::identity(),
            c: Vector1::new(dtheta + 2.0 * PI * k),
            w: Matrix1::new(w),
        });
    }
    // The position solve reuses the angles' AMD order when it has the same unknowns and pairs
    // (pose graphs without landmarks).
    let mut prepared = Preparation::new(analysis);
    let theta: Vec<f64> = solve(&angle_known[..], relations.as_slice(), &mut prepared)?
        .iter()
        .map(|x| x[0])
        .collect();

    // 2. Positions given the orientations. Each pose's rotation is computed once (of the
    // normalized angle, as the pose will hold it), not once per edge it starts.
    let rotation: Vec<Matrix2<f64>> = theta
        .iter()
        .map(|&a| SE2::new(0.0, 0.0, a).rotation())
        .collect();
    let mut pos_known: Vec<Option<Vector2<f64>>> = vec![Some(Vector2::zeros()); n];
    for &v in &t.order {
        pos_known[v] = match (known[v], kind[v]) {
            (false, _) => None,
            (true, Kind::Pose(k)) => Some(poses[k].0.t),
            (true, Kind::Point(k)) => Some(points[k].0),
            (true, Kind::Other) => Some(Vector2::zeros()),
        };
    }
    let landmarks = graph.edges_of::<EdgeSE2PointXY, 2, 5>();
    // With the same edges and unknowns (no landmark placed) and weights in one proportion
    // (uniform information, as in simulated worlds), the positions' isotropic system is `c`
    // times the angles': their factorization serves (`next_is_multiple`), as it did when the
    // two matrices were compared entry by entry, without keeping the angles' matrix.
    let landmark_placed = landmarks
        .iter()
        .any(|e| t.reached[e.ids.0.index()] && t.reached[e.ids.1.index()]);
    if let (Multiple::Is(c), false) = (multiple, landmark_placed) {
        prepared.next_is_multiple(c);
    }
    let relations = |with_frame: bool, sink: &mut dyn FnMut(PositionRelation<2>)| {
        for e in edges {
            let (i, j) = (e.ids.0.index(), e.ids.1.index());
            if t.reached[i] && t.reached[j] {
                sink(PositionRelation {
                    i,
                    j,
                    c: rotation[i] * e.measurement.t,
                    r: if with_frame {
                        rotation[i] * e.measurement.rotation()
                    } else {
                        Matrix2::identity()
                    },
                    omega: e.information.fixed_view::<2, 2>(0, 0).into_owned(),
                    scale: 1.0,
                });
            }
        }
        for e in landmarks {
            let (i, j) = (e.ids.0.index(), e.ids.1.index());
            if t.reached[i] && t.reached[j] {
                sink(PositionRelation {
                    i,
                    j,
                    c: rotation[i] * e.measurement,
                    r: if with_frame {
                        rotation[i]
                    } else {
                        Matrix2::identity()
                    },
                    omega: e.information,
                    scale: 1.0,
                });
            }
        }
    };
    // Vertices outside the tree take no part: they are "known" and in no relation.
    let positions = solve_positions(&pos_known, relations, &mut prepared)?;

    // One pass per store (each borrowed mutably once).
    let unknown = || t.order.iter().copied().filter(|&v| !known[v]);
    let pose_store = graph.vertices_of_mut::<VertexSE2>();
    for v in unknown() {
        if let Kind::Pose(k) = kind[v] {
            pose_store[k] = VertexSE2(SE2::new(positions[v].x, positions[v].y, theta[v]));
        }
    }
    let point_store = graph.vertices_of_mut::<VertexPointXY>();
    for v in unknown() {
        if let Kind::Point(k) = kind[v] {
            point_store[k] = VertexPointXY(positions[v]);
        }
    }
    let set = unknown().count();
    Ok(set)
}
