//! 3D pose-graph worlds with ground truth, using the g2o `VERTEX_SE3:QUAT` / `EDGE_SE3:QUAT`
//! types ([`VertexSE3`], [`EdgeSE3`]):
//!
//! - [`sphere`]: poses on rings of a sphere, as the sphere2500 benchmark: odometry along each
//!   ring and on to the next, and a loop closure from every pose to the pose at the same
//!   longitude on the previous ring;
//! - [`grid`]: a robot sweeping a 3D lattice (back and forth along x, row by row in y, layer by
//!   layer in z), with loop closures between lattice neighbours visited at different times.
//!
//! Each measurement is the true relative pose times a noise transform
//! `(N(0, σₜ²)³, Exp(N(0, σᵣ²)³))`; its information is `diag(σₜ⁻², σₜ⁻², σₜ⁻², 4σᵣ⁻², 4σᵣ⁻², 4σᵣ⁻²)`
//! (the error's rotational part is a quaternion vector, about half the angle). The initial
//! estimate chains the noisy odometry from the true first pose, which is fixed.
//! Deterministic for a given seed.
//!
//! `outlier_fraction` adds false loop closures, as a fraction of the genuine ones: random pairs
//! of poses at least two ids apart with no edge yet, a random measurement (translation uniform
//! in `[−5, 5]³` metres, a uniformly random rotation) and the information of a true closure. They
//! are drawn after everything else, so the genuine part of the world does not depend on them.

use std::collections::HashMap;

use nalgebra::{Isometry3, Matrix3, Matrix6, Rotation3, UnitQuaternion, Vector3, Vector6};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};

use crate::io::g2o::G2oGraph;
use crate::se3::{so3_exp, SE3};
use crate::slam3d::{EdgeSE3, VertexSE3};

/// Settings of the sphere world.
#[derive(Clone, Debug)]
pub struct Sphere3dConfig {
    /// Number of rings (latitudes).
    pub rings: usize,
    /// Poses per ring.
    pub poses_per_ring: usize,
    /// Radius of the sphere (metres).
    pub radius: f64,
    /// Standard deviation of the translation noise of every measurement (metres).
    pub sigma_translation: f64,
    /// Standard deviation of the rotation noise of every measurement (radians, per axis).
    pub sigma_rotation: f64,
    /// False loop closures to add, as a fraction of the genuine ones (see the module docs).
    pub outlier_fraction: f64,
}

impl Default for Sphere3dConfig {
    /// 50 rings of 50 poses on a sphere of radius 50, as sphere2500.
    fn default() -> Self {
        Self {
            rings: 50,
            poses_per_ring: 50,
            radius: 50.0,
            sigma_translation: 0.05,
            sigma_rotation: 0.01,
            outlier_fraction: 0.0,
        }
    }
}

/// Settings of the grid world.
#[derive(Clone, Debug)]
pub struct Grid3dConfig {
    /// Lattice size along x, y, z (cells).
    pub size: [usize; 3],
    /// Lattice spacing (metres).
    pub spacing: f64,
    /// Probability of a loop closure to each lattice neighbour visited earlier (not the
    /// odometry predecessor).
    pub closure_probability: f64,
    /// Standard deviation of the translation noise of every measurement (metres).
    pub sigma_translation: f64,
    /// Standard deviation of the rotation noise of every measurement (radians, per axis).
    pub sigma_rotation: f64,
    /// False loop closures to add, as a fraction of the genuine ones (see the module docs).
    pub outlier_fraction: f64,
}

impl Default for Grid3dConfig {
    /// A 10 × 10 × 4 lattice of unit spacing, closures with probability ½.
    fn default() -> Self {
        Self {
            size: [10, 10, 4],
            spacing: 1.0,
            closure_probability: 0.5,
            sigma_translation: 0.05,
            sigma_rotation: 0.01,
            outlier_fraction: 0.0,
        }
    }
}

/// A simulated 3D world.
pub struct World3d {
    /// The graph, file ids `0..n`, initial estimate from noisy odometry, vertex 0 fixed.
    pub graph: G2oGraph,
    /// True pose of each vertex, by insertion index (= file id).
    pub ground_truth: Vec<Isometry3<f64>>,
    /// Number of odometry edges.
    pub odometry_edges: usize,
    /// Number of genuine loop closures.
    pub loop_closures: usize,
    /// Number of false loop closures.
    pub outliers: usize,
    /// The file ids `(i, j)` of each false loop closure's vertices, in the edge's order.
    pub false_edges: Vec<(i64, i64)>,
}

impl World3d {
    /// The ground truth as a graph with the same vertices (and no edges), for writing it out.
    pub fn ground_truth_graph(&self) -> G2oGraph {
        let mut gt = G2oGraph::new();
        for (i, p) in self.ground_truth.iter().enumerate() {
            gt.add_vertex(self.graph.file_ids[i], VertexSE3::from(*p));
        }
        gt
    }

    /// The g2o text of [`ground_truth_graph`](Self::ground_truth_graph) followed by one
    /// `# FALSE_EDGE i j` comment line per false loop closure (read back by
    /// [`super::read_false_edges`]).
    pub fn ground_truth_text(&self) -> String {
        super::with_false_edges(
            self.ground_truth_graph()
                .to_text(&crate::io::g2o::Tags::standard())
                .0,
            &self.false_edges,
        )
    }
}

/// The sphere world (see the module docs).
pub fn sphere(config: &Sphere3dConfig, seed: u64) -> World3d {
    let rings = config.rings.max(1);
    let per_ring = config.poses_per_ring.max(2);
    let mut truth = Vec::with_capacity(rings * per_ring);
    for r in 0..rings {
        let lat = -std::f64::consts::FRAC_PI_2
            + std::f64::consts::PI * (r + 1) as f64 / (rings + 1) as f64;
        for k in 0..per_ring {
            let lon = 2.0 * std::f64::consts::PI * k as f64 / per_ring as f64;
            let up = Vector3::new(lat.cos() * lon.cos(), lat.cos() * lon.sin(), lat.sin());
            let forward = Vector3::new(-lon.sin(), lon.cos(), 0.0);
            let left = up.cross(&forward);
            let rot = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[forward, left, up]));
            truth.push(Isometry3::from_parts(
                (up * config.radius).into(),
                UnitQuaternion::from_rotation_matrix(&rot),
            ));
        }
    }
    let closures: Vec<(usize, usize)> =
        (per_ring..truth.len()).map(|i| (i - per_ring, i)).collect();
    build(
        truth,
        &closures,
        config.sigma_translation,
        config.sigma_rotation,
        config.outlier_fraction,
        seed,
    )
}

/// The grid world (see the module docs).
pub fn grid(config: &Grid3dConfig, seed: u64) -> World3d {
    let [nx, ny, nz] = config.size.map(|s| s.max(1) as i64);
    // Boustrophedon order: consecutive cells are lattice neighbours.
    let mut cells = Vec::with_capacity((nx * ny * nz) as usize);
    for z in 0..nz {
        for yy in 0..ny {
            let y = if z % 2 == 0 { yy } else { ny - 1 - yy };
            for xx in 0..nx {
                let x = if (z * ny + yy) % 2 == 0 {
                    xx
                } else {
                    nx - 1 - xx
                };
                cells.push([x, y, z]);
            }
        }
    }
    let mut truth = Vec::with_capacity(cells.len());
    let mut yaw = 0.0f64;
    for (i, c) in cells.iter().enumerate() {
        if let Some(next) = cells.get(i + 1) {
            let (dx, dy) = (next[0] - c[0], next[1] - c[1]);
            if dx != 0 || dy != 0 {
                yaw = (dy as f64).atan2(dx as f64);
            }
        }
        let p = Vector3::new(c[0] as f64, c[1] as f64, c[2] as f64) * config.spacing;
        truth.push(Isometry3::from_parts(
            p.into(),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
        ));
    }
    let index: HashMap<[i64; 3], usize> = cells.iter().enumerate().map(|(i, c)| (*c, i)).collect();
    // A separate stream for the closure choice keeps the noise stream independent of it.
    let mut pick = StdRng::seed_from_u64(seed ^ 0x9e37_79b9_7f4a_7c15);
    let mut closures = Vec::new();
    for (i, c) in cells.iter().enumerate() {
        for d in [
            [1, 0, 0],
            [0, 1, 0],
            [0, 0, 1],
            [-1, 0, 0],
            [0, -1, 0],
            [0, 0, -1],
        ] {
            let n = [c[0] + d[0], c[1] + d[1], c[2] + d[2]];
            if let Some(&j) = index.get(&n) {
                if j + 1 < i && pick.gen::<f64>() < config.closure_probability {
                    closures.push((j, i));
                }
            }
        }
    }
    build(
        truth,
        &closures,
        config.sigma_translation,
        config.sigma_rotation,
        config.outlier_fraction,
        seed,
    )
}

fn build(
    truth: Vec<Isometry3<f64>>,
    closures: &[(usize, usize)],
    sigma_t: f64,
    sigma_r: f64,
    outlier_fraction: f64,
    seed: u64,
) -> World3d {
    let mut rng = StdRng::seed_from_u64(seed);
    let nt = Normal::new(0.0, sigma_t.max(0.0)).expect("finite sigma");
    let nr = Normal::new(0.0, sigma_r.max(0.0)).expect("finite sigma");
    let mut noisy = |rel: Isometry3<f64>| -> SE3 {
        let t = Vector3::new(
            nt.sample(&mut rng),
            nt.sample(&mut rng),
            nt.sample(&mut rng),
        );
        let w = Vector3::new(
            nr.sample(&mut rng),
            nr.sample(&mut rng),
            nr.sample(&mut rng),
        );
        SE3(rel) * SE3::new(t, so3_exp(&w))
    };
    let it = 1.0 / sigma_t.max(1e-3).powi(2);
    let ir = 4.0 / sigma_r.max(1e-3).powi(2);
    let info = Matrix6::from_diagonal(&Vector6::new(it, it, it, ir, ir, ir));

    let n = truth.len();
    let mut g = G2oGraph::new();
    let mut ids = Vec::with_capacity(n);
    let mut odometry = Vec::with_capacity(n.saturating_sub(1));
    let mut estimate = SE3(truth[0]);
    for i in 0..n {
        if i > 0 {
            let z = noisy(truth[i - 1].inverse() * truth[i]);
            estimate = estimate * z;
            odometry.push(z);
        }
        ids.push(g.add_vertex(i as i64, VertexSE3(estimate)));
    }
    g.graph.set_fixed(ids[0], true);
    for i in 1..n {
        g.graph
            .add_edge(EdgeSE3::new(ids[i - 1], ids[i], odometry[i - 1], info))
            .expect("vertices exist");
    }
    for &(j, i) in closures {
        let z = noisy(truth[j].inverse() * truth[i]);
        g.graph
            .add_edge(EdgeSE3::new(ids[j], ids[i], z, info))
            .expect("vertices exist");
    }
    let wanted = (outlier_fraction.max(0.0) * closures.len().max(1) as f64).round() as usize;
    let mut taken: std::collections::HashSet<(usize, usize)> = closures.iter().copied().collect();
    let free = (n.saturating_sub(1) * n.saturating_sub(2) / 2).saturating_sub(closures.len());
    let mut false_edges = Vec::with_capacity(wanted);
    while false_edges.len() < wanted.min(free) {
        let a = rng.gen_range(0..n);
        let b = rng.gen_range(0..n);
        if a.abs_diff(b) < 2 || !taken.insert((a.min(b), a.max(b))) {
            continue;
        }
        let t = Vector3::new(
            rng.gen_range(-5.0..5.0),
            rng.gen_range(-5.0..5.0),
            rng.gen_range(-5.0..5.0),
        );
        // A uniformly random rotation: a normalized 4D Gaussian.
        let q = nalgebra::Quaternion::new(
            std_normal(&mut rng),
            std_normal(&mut rng),
            std_normal(&mut rng),
            std_normal(&mut rng),
        );
        let z = SE3(Isometry3::from_parts(
            t.into(),
            UnitQuaternion::from_quaternion(q),
        ));
        let (i, j) = (a.min(b), a.max(b));
        g.graph
            .add_edge(EdgeSE3::new(ids[i], ids[j], z, info))
            .expect("vertices exist");
        false_edges.push((i as i64, j as i64));
    }
    World3d {
        graph: g,
        ground_truth: truth,
        odometry_edges: n - 1,
        loop_closures: closures.len(),
        outliers: false_edges.len(),
        false_edges,
    }
}

fn std_normal(rng: &mut StdRng) -> f64 {
    rand_distr::StandardNormal.sample(rng)
}

/// Root-mean-square position error of the [`VertexSE3`] estimates against a ground truth (by
/// insertion order), after aligning the first pose (the gauge).
pub fn rms_position_error(graph: &graphopt_core::Graph, truth: &[Isometry3<f64>]) -> f64 {
    let est = graph.vertices_of::<VertexSE3>();
    if est.is_empty() || truth.is_empty() {
        return 0.0;
    }
    let align = truth[0] * est[0].isometry().inverse();
    let sum: f64 = est
        .iter()
        .zip(truth)
        .map(|(e, t)| {
            ((align * e.isometry()).translation.vector - t.translation.vector).norm_squared()
        })
        .sum();
    (sum / est.len().min(truth.len()) as f64).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sphere_counts_and_truth_consistency() {
        let cfg = Sphere3dConfig {
            rings: 5,
            poses_per_ring: 8,
            ..Default::default()
        };
        let w = sphere(&cfg, 7);
        assert_eq!(w.ground_truth.len(), 40);
        assert_eq!(w.odometry_edges, 39);
        assert_eq!(w.loop_closures, 32);
        assert_eq!(w.graph.graph.num_edges(), 71);
        for p in &w.ground_truth {
            assert!((p.translation.vector.norm() - cfg.radius).abs() < 1e-9);
        }
        // Noise-free: the initial estimate is the truth and chi2 is zero.
        let exact = sphere(
            &Sphere3dConfig {
                sigma_translation: 0.0,
                sigma_rotation: 0.0,
                ..cfg.clone()
            },
            7,
        );
        assert!(
            exact.graph.graph.chi2() < 1e-12,
            "{}",
            exact.graph.graph.chi2()
        );
        assert!(rms_position_error(&exact.graph.graph, &exact.ground_truth) < 1e-9);
        // Same seed, same world; another seed, another world.
        let again = sphere(&cfg, 7);
        assert_eq!(again.graph.graph.chi2(), w.graph.graph.chi2());
        assert_ne!(sphere(&cfg, 8).graph.graph.chi2(), w.graph.graph.chi2());
    }

    #[test]
    fn grid_is_a_serpentine_with_neighbour_closures() {
        let cfg = Grid3dConfig {
            size: [4, 3, 2],
            closure_probability: 1.0,
            sigma_translation: 0.0,
            sigma_rotation: 0.0,
            ..Default::default()
        };
        let w = grid(&cfg, 1);
        assert_eq!(w.ground_truth.len(), 24);
        for pair in w.ground_truth.windows(2) {
            let step = (pair[1].translation.vector - pair[0].translation.vector).norm();
            assert!((step - cfg.spacing).abs() < 1e-12);
        }
        // Every lattice adjacency (4·3·2 lattice: 3·3·2 + 4·2·2 + 4·3·1 = 46) is an edge:
        // 23 odometry, 23 closures.
        assert_eq!(w.odometry_edges + w.loop_closures, 46);
        assert!(w.graph.graph.chi2() < 1e-12);
    }
}
