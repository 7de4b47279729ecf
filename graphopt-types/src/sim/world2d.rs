//! A Manhattan-like 2D world: a robot drives on a unit grid, turning at intersections;
//! odometry links consecutive poses; a loop closure is added whenever the robot is back near
//! a pose it visited long ago. Measurements carry Gaussian noise, and the initial estimate is
//! the noisy odometry chained from the first pose, as a real robot would report it.

use nalgebra::Matrix3;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};

use crate::io::g2o::G2oGraph;
use crate::se2::SE2;
use crate::slam2d::{EdgeSE2, VertexSE2};

/// Settings of the 2D world.
#[derive(Clone, Debug)]
pub struct World2dConfig {
    /// Number of poses.
    pub poses: usize,
    /// Standard deviation of the translation noise of every measurement (metres).
    pub sigma_translation: f64,
    /// Standard deviation of the rotation noise of every measurement (radians).
    pub sigma_rotation: f64,
    /// Probability of turning (left or right) at each step.
    pub turn_probability: f64,
    /// A loop closure is added to earlier poses within this distance (metres)...
    pub closure_radius: f64,
    /// ...that are at least this many steps back.
    pub closure_min_gap: usize,
    /// At most this many loop closures per pose.
    pub closures_per_pose: usize,
    /// Side of the square the robot stays in (grid cells); it turns back at the border.
    pub extent: i64,
    /// False loop closures to add, as a fraction of the genuine ones (between random pairs of
    /// poses at least two ids apart with no edge yet, with a measurement drawn at random and
    /// the information of a true closure), to test outlier rejection. 0 for none.
    pub outlier_fraction: f64,
}

impl World2dConfig {
    /// The default world with `poses` poses, its square grown with `√poses` so that the
    /// density of revisits (and so the fill of the factorization) stays like the default's:
    /// 1,000 poses in a 25 × 25 square, 100,000 in about 221 × 221.
    pub fn for_poses(poses: usize) -> Self {
        Self {
            poses,
            extent: ((poses as f64).sqrt() * 0.35).round().max(12.0) as i64,
            ..Self::default()
        }
    }
}

impl Default for World2dConfig {
    fn default() -> Self {
        Self {
            poses: 1000,
            sigma_translation: 0.05,
            sigma_rotation: 0.01,
            turn_probability: 0.3,
            closure_radius: 0.5,
            closure_min_gap: 10,
            closures_per_pose: 2,
            extent: 12,
            outlier_fraction: 0.0,
        }
    }
}

/// A simulated world: the graph (initial estimate from noisy odometry) and the true poses.
pub struct World2d {
    /// The graph, with file ids `0..poses` and the first pose fixed.
    pub graph: G2oGraph,
    /// True pose of each vertex.
    pub ground_truth: Vec<SE2>,
    /// Number of odometry edges.
    pub odometry_edges: usize,
    /// Number of genuine loop closures.
    pub loop_closures: usize,
    /// Number of false loop closures.
    pub outliers: usize,
    /// The file ids `(i, j)` of each false loop closure's vertices, in the edge's order.
    pub false_edges: Vec<(i64, i64)>,
}

impl World2d {
    /// Simulates a world.
    pub fn simulate(config: &World2dConfig, seed: u64) -> Self {
        let mut rng = StdRng::seed_from_u64(seed);
        let n = config.poses.max(2);
        // True trajectory on the grid.
        let mut truth = Vec::with_capacity(n);
        let (mut x, mut y, mut heading) = (0i64, 0i64, 0i64); // heading in quarter turns
        truth.push(SE2::new(0.0, 0.0, 0.0));
        for _ in 1..n {
            if rng.gen::<f64>() < config.turn_probability {
                heading += if rng.gen::<bool>() { 1 } else { -1 };
            }
            for _ in 0..4 {
                let (dx, dy) = step(heading);
                if (x + dx).abs() <= config.extent && (y + dy).abs() <= config.extent {
                    break;
                }
                heading += 1;
            }
            let (dx, dy) = step(heading);
            x += dx;
            y += dy;
            truth.push(SE2::new(
                x as f64,
                y as f64,
                heading as f64 * std::f64::consts::FRAC_PI_2,
            ));
        }
        let nt = Normal::new(0.0, config.sigma_translation.max(0.0)).expect("finite sigma");
        let nr = Normal::new(0.0, config.sigma_rotation.max(0.0)).expect("finite sigma");
        let noisy = |rel: SE2, rng: &mut StdRng| {
            if config.sigma_translation == 0.0 && config.sigma_rotation == 0.0 {
                return rel;
            }
            rel.compose(&SE2::new(nt.sample(rng), nt.sample(rng), nr.sample(rng)))
        };
        let info = Matrix3::from_diagonal(&nalgebra::Vector3::new(
            1.0 / config.sigma_translation.max(1e-3).powi(2),
            1.0 / config.sigma_translation.max(1e-3).powi(2),
            1.0 / config.sigma_rotation.max(1e-3).powi(2),
        ));

        let mut g = G2oGraph::new();
        let mut ids = Vec::with_capacity(n);
        let mut estimate = truth[0];
        let mut odometry = Vec::with_capacity(n);
        for i in 0..n {
            if i > 0 {
                let z = noisy(truth[i - 1].inverse() * truth[i], &mut rng);
                estimate = estimate * z;
                odometry.push(z);
            }
            ids.push(g.add_vertex(i as i64, VertexSE2(estimate)));
        }
        g.graph.set_fixed(ids[0], true);
        for i in 1..n {
            let e = EdgeSE2::new(ids[i - 1], ids[i], odometry[i - 1], info);
            g.graph.add_edge(e).expect("vertices exist");
        }
        // Loop closures: a spatial hash of visited grid cells.
        let mut cells: std::collections::HashMap<(i64, i64), Vec<usize>> = Default::default();
        let mut closures = Vec::new();
        for (i, p) in truth.iter().enumerate() {
            let key = (p.t.x.round() as i64, p.t.y.round() as i64);
            if let Some(prev) = cells.get(&key) {
                let mut added = 0;
                for &j in prev.iter().rev() {
                    if added >= config.closures_per_pose {
                        break;
                    }
                    if i - j >= config.closure_min_gap
                        && (truth[j].t - p.t).norm() <= config.closure_radius
                    {
                        closures.push((j, i));
                        added += 1;
                    }
                }
            }
            cells.entry(key).or_default().push(i);
        }
        for &(j, i) in &closures {
            let z = noisy(truth[j].inverse() * truth[i], &mut rng);
            g.graph
                .add_edge(EdgeSE2::new(ids[j], ids[i], z, info))
                .expect("vertices exist");
        }
        let outliers = (config.outlier_fraction * closures.len().max(1) as f64).round() as usize;
        let mut taken: std::collections::HashSet<(usize, usize)> =
            closures.iter().copied().collect();
        let mut false_edges = Vec::with_capacity(outliers);
        let mut added = 0;
        // Pairs at least two ids apart, not yet linked: (n−1)(n−2)/2 minus the closures.
        let free = (n.saturating_sub(1) * n.saturating_sub(2) / 2).saturating_sub(closures.len());
        while added < outliers.min(free) {
            let a = rng.gen_range(0..n);
            let b = rng.gen_range(0..n);
            if a.abs_diff(b) < 2 || !taken.insert((a.min(b), a.max(b))) {
                continue;
            }
            let z = SE2::new(
                rng.gen_range(-5.0..5.0),
                rng.gen_range(-5.0..5.0),
                rng.gen_range(-3.1..3.1),
            );
            g.graph
                .add_edge(EdgeSE2::new(ids[a.min(b)], ids[a.max(b)], z, info))
                .expect("vertices exist");
            false_edges.push((a.min(b) as i64, a.max(b) as i64));
            added += 1;
        }
        World2d {
            graph: g,
            ground_truth: truth,
            odometry_edges: n - 1,
            loop_closures: closures.len(),
            outliers: added,
            false_edges,
        }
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

    /// The ground truth as a graph with the same vertices and edges (for writing it out).
    pub fn ground_truth_graph(&self) -> G2oGraph {
        let mut gt = G2oGraph::new();
        for (i, p) in self.ground_truth.iter().enumerate() {
            gt.add_vertex(self.graph.file_ids[i], VertexSE2(*p));
        }
        gt
    }
}

fn step(heading: i64) -> (i64, i64) {
    match heading.rem_euclid(4) {
        0 => (1, 0),
        1 => (0, 1),
        2 => (-1, 0),
        _ => (0, -1),
    }
}

/// Root-mean-square position error of the `VertexSE2` estimates against a ground truth,
/// after aligning the first pose (the gauge).
pub fn rms_position_error(graph: &graphopt_core::Graph, truth: &[SE2]) -> f64 {
    let est = graph.vertices_of::<VertexSE2>();
    if est.is_empty() || truth.is_empty() {
        return 0.0;
    }
    let align = truth[0] * est[0].0.inverse();
    let sum: f64 = est
        .iter()
        .zip(truth)
        .map(|(e, t)| (align.compose(&e.0).t - t.t).norm_squared())
        .sum();
    (sum / est.len().min(truth.len()) as f64).sqrt()
}
