//! A bundle-adjustment world with ground truth, in the BAL camera model
//! ([`VertexBalCamera`], [`EdgeBalProjection`](crate::sba::EdgeBalProjection)):
//!
//! - points uniform in a ball of radius `point_radius` about the origin;
//! - cameras evenly spaced on a circle of radius `camera_radius` about the z axis, at heights
//!   cycling through `−camera_height, 0, +camera_height`, each looking at the origin (down its
//!   −z axis, as BAL cameras do), with focal length `focal_length` and distortion `k1`, `k2`;
//! - camera `i` observes point `j` when it lies in front (`Pz < −0.1`), projects inside the
//!   image (`|u|, |v| ≤ image_half_size`) and a coin with probability `visibility` says so;
//!   points seen by fewer than two cameras are dropped (the rest are renumbered);
//! - each observation is the true projection plus `N(0, pixel_noise²)` per axis;
//! - the initial estimate perturbs every camera about its centre `c` (`R ← Exp(N(0, σᵣ²)³) R`,
//!   `c ← c + N(0, σₜ²)³`, `t = −R c`, `f ← f (1 + N(0, σ_f²))`) and every point
//!   (`X ← X + N(0, σₓ²)³`): the initial reprojection errors are a few pixels wherever the
//!   camera is, as in the BAL files (Ladybug-49 starts at about 7 pixels RMS).
//!
//! With [`BaLayout::Street`] the scene is a street instead, as the BAL city problems (Venice,
//! Final) are: cameras every `street_spacing` along the x axis (swaying a little sideways), each
//! looking ahead; points on the two facades at `±street_half_width`, up to `facade_height`;
//! each point is tracked by a run of consecutive cameras whose length is `2 + Exp(mean 3.5)`,
//! at most 12 (BAL's city files: tracks of 2 to about 12 views, mean about 5), placed ahead of
//! the run's last camera so that every camera of the run sees it. The reduced camera system is
//! then banded and sparse, nothing like the ring's dense one, and sizes of millions of
//! observations are generated in seconds (each point costs its track, not a pass over every
//! camera).
//!
//! Nothing is held fixed: as in BAL files, the 7-DOF similarity gauge is left to the damping of
//! the optimizer. Deterministic for a given seed.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector2, Vector3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};

use crate::io::bal::BalProblem;
use crate::sba::VertexBalCamera;
use crate::se3::{so3_exp, so3_log};

/// Where the cameras and the points are (see the module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum BaLayout {
    /// Cameras on a ring looking at the origin, points in a ball: every camera sees most points.
    #[default]
    Ring,
    /// Cameras along a street looking ahead, points on the facades, short tracks.
    Street,
}

impl std::str::FromStr for BaLayout {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "ring" => Ok(Self::Ring),
            "street" => Ok(Self::Street),
            other => Err(format!("unknown layout '{other}': expected ring or street")),
        }
    }
}

/// Settings of the bundle-adjustment world (see the module docs).
#[derive(Clone, Debug)]
pub struct BaConfig {
    /// The scene's layout.
    pub layout: BaLayout,
    /// Street: distance between consecutive cameras.
    pub street_spacing: f64,
    /// Street: distance from the street's axis to each facade.
    pub street_half_width: f64,
    /// Street: height of the facades.
    pub facade_height: f64,
    /// Number of cameras.
    pub num_cameras: usize,
    /// Number of points generated (those seen by fewer than two cameras are dropped).
    pub num_points: usize,
    /// Radius of the camera circle.
    pub camera_radius: f64,
    /// Height offset of the cameras (they cycle through `−h, 0, +h`).
    pub camera_height: f64,
    /// Radius of the ball holding the points.
    pub point_radius: f64,
    /// Focal length of every camera (pixels).
    pub focal_length: f64,
    /// First radial distortion coefficient of every camera.
    pub k1: f64,
    /// Second radial distortion coefficient of every camera.
    pub k2: f64,
    /// Half the width and height of the image (pixels).
    pub image_half_size: f64,
    /// Probability that a camera observes a point that is in its image.
    pub visibility: f64,
    /// Standard deviation of the pixel noise of every observation (pixels, per axis).
    pub pixel_noise: f64,
    /// Standard deviation of the initial camera rotation error (radians, per axis).
    pub rotation_noise: f64,
    /// Standard deviation of the initial error of each camera's centre (per axis).
    pub translation_noise: f64,
    /// Standard deviation of the initial relative focal-length error.
    pub focal_noise: f64,
    /// Standard deviation of the initial point error (per axis).
    pub point_noise: f64,
}

impl Default for BaConfig {
    fn default() -> Self {
        Self {
            layout: BaLayout::Ring,
            street_spacing: 1.0,
            street_half_width: 8.0,
            facade_height: 10.0,
            num_cameras: 16,
            num_points: 500,
            camera_radius: 10.0,
            camera_height: 2.0,
            point_radius: 3.0,
            focal_length: 500.0,
            k1: -0.05,
            k2: 0.01,
            image_half_size: 500.0,
            visibility: 0.7,
            pixel_noise: 1.0,
            rotation_noise: 0.01,
            translation_noise: 0.05,
            focal_noise: 0.01,
            point_noise: 0.05,
        }
    }
}

/// A simulated bundle-adjustment world.
pub struct BaWorld {
    /// The problem, with noisy observations and the perturbed initial estimate.
    pub problem: BalProblem,
    /// True camera of each camera index.
    pub true_cameras: Vec<VertexBalCamera>,
    /// True position of each point index.
    pub true_points: Vec<Vector3<f64>>,
}

impl BaWorld {
    /// The same observations with the true cameras and points as estimates (for writing the
    /// ground truth, or scoring it: its chi2 is about `2 · observations · pixel_noise²`).
    pub fn ground_truth(&self) -> BalProblem {
        let mut p = BalProblem::new();
        for c in &self.true_cameras {
            p.add_camera(*c);
        }
        for x in &self.true_points {
            p.add_point(*x);
        }
        for o in self.problem.observations().unwrap_or_default() {
            p.add_observation(o.camera, o.point, o.uv);
        }
        p
    }
}

/// The camera at `center` looking at `target` (the world's z axis up), BAL model.
fn look_at(
    center: Vector3<f64>,
    target: Vector3<f64>,
    f: f64,
    k1: f64,
    k2: f64,
) -> VertexBalCamera {
    // The camera's −z axis points from the centre to the target.
    let zc = (center - target).normalize();
    let xc = Vector3::z().cross(&zc).normalize();
    let yc = zc.cross(&xc);
    let r = Matrix3::from_rows(&[xc.transpose(), yc.transpose(), zc.transpose()]);
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    let t = -(r * center);
    VertexBalCamera::new(so3_log(&q), t, f, k1, k2)
}

fn normal(sigma: f64) -> Normal<f64> {
    Normal::new(0.0, sigma.abs()).unwrap_or_else(|_| Normal::new(0.0, 0.0).expect("σ = 0"))
}

fn noise3(rng: &mut StdRng, n: &Normal<f64>) -> Vector3<f64> {
    Vector3::new(n.sample(rng), n.sample(rng), n.sample(rng))
}

/// True cameras, true points and the noisy observations `(camera, point, uv)` of a layout.
type Scene = (
    Vec<VertexBalCamera>,
    Vec<Vector3<f64>>,
    Vec<(usize, usize, Vector2<f64>)>,
);

/// The bundle-adjustment world (see the module docs).
pub fn simulate(config: &BaConfig, seed: u64) -> BaWorld {
    let mut rng = StdRng::seed_from_u64(seed);
    let scene = match config.layout {
        BaLayout::Ring => ring(config, &mut rng),
        BaLayout::Street => street(config, &mut rng),
    };
    assemble(config, scene, &mut rng)
}

/// Whether a camera sees a point: in front of it and inside the image.
fn sees(config: &BaConfig, c: &VertexBalCamera, x: &Vector3<f64>) -> Option<Vector2<f64>> {
    let uv = c.project(x);
    (c.to_camera(x).z < -0.1
        && uv.x.abs() <= config.image_half_size
        && uv.y.abs() <= config.image_half_size)
        .then_some(uv)
}

/// The street layout (see the module docs).
fn street(config: &BaConfig, rng: &mut StdRng) -> Scene {
    let nc = config.num_cameras.max(2);
    let s = config.street_spacing;
    let center = |i: usize| {
        let x = i as f64 * s;
        Vector3::new(x, 0.5 * (x / 25.0).sin(), 1.5)
    };
    let cameras: Vec<VertexBalCamera> = (0..nc)
        .map(|i| {
            let c = center(i);
            let ahead = c + Vector3::new(10.0 * s, 0.0, 0.0);
            look_at(c, ahead, config.focal_length, config.k1, config.k2)
        })
        .collect();
    let pixel = normal(config.pixel_noise);
    let extra = rand_distr::Exp::new(1.0 / 3.5).expect("positive rate");
    let w = config.street_half_width;
    let mut points = Vec::with_capacity(config.num_points);
    let mut obs = Vec::with_capacity(config.num_points * 5);
    let mut seen = Vec::with_capacity(12);
    for _ in 0..config.num_points {
        let len = (2 + extra.sample(rng) as usize).min(12).min(nc);
        let last = rng.gen_range(len - 1..nc);
        let side = if rng.gen_bool(0.5) { 1.0 } else { -1.0 };
        // Ahead of the last camera by w to 3w: within every camera's field of view (half
        // angle 45° for the default focal length and image), the farthest 11 spacings further.
        let x = Vector3::new(
            center(last).x + rng.gen_range(w..3.0 * w),
            side * (w + rng.gen_range(-0.5..0.5)),
            rng.gen_range(0.0..config.facade_height),
        );
        seen.clear();
        seen.extend(
            (last + 1 - len..=last).filter_map(|i| sees(config, &cameras[i], &x).map(|uv| (i, uv))),
        );
        if seen.len() < 2 {
            continue;
        }
        let j = points.len();
        points.push(x);
        for &(i, uv) in &seen {
            obs.push((
                i,
                j,
                uv + Vector2::new(pixel.sample(rng), pixel.sample(rng)),
            ));
        }
    }
    (cameras, points, obs)
}

/// The ring layout (see the module docs).
fn ring(config: &BaConfig, rng: &mut StdRng) -> Scene {
    let nc = config.num_cameras.max(2);
    let cameras: Vec<VertexBalCamera> = (0..nc)
        .map(|i| {
            let a = 2.0 * std::f64::consts::PI * i as f64 / nc as f64;
            let h = config.camera_height * ((i % 3) as f64 - 1.0);
            let c = Vector3::new(
                config.camera_radius * a.cos(),
                config.camera_radius * a.sin(),
                h,
            );
            look_at(
                c,
                Vector3::zeros(),
                config.focal_length,
                config.k1,
                config.k2,
            )
        })
        .collect();

    let mut points = Vec::new();
    let mut obs: Vec<(usize, usize, Vector2<f64>)> = Vec::new();
    let pixel = normal(config.pixel_noise);
    for _ in 0..config.num_points {
        let x = loop {
            let v = Vector3::new(
                rng.gen_range(-1.0..=1.0),
                rng.gen_range(-1.0..=1.0),
                rng.gen_range(-1.0..=1.0),
            );
            if v.norm_squared() <= 1.0 {
                break v * config.point_radius;
            }
        };
        let seen: Vec<(usize, Vector2<f64>)> = cameras
            .iter()
            .enumerate()
            .filter_map(|(i, c)| {
                let visible = rng.gen_bool(config.visibility.clamp(0.0, 1.0));
                sees(config, c, &x).filter(|_| visible).map(|uv| (i, uv))
            })
            .collect();
        if seen.len() < 2 {
            continue;
        }
        let j = points.len();
        points.push(x);
        for (i, uv) in seen {
            obs.push((
                i,
                j,
                uv + Vector2::new(pixel.sample(rng), pixel.sample(rng)),
            ));
        }
    }

    (cameras, points, obs)
}

/// The problem from a scene: the initial estimate perturbed from the truth.
fn assemble(config: &BaConfig, (cameras, points, obs): Scene, rng: &mut StdRng) -> BaWorld {
    let rot = normal(config.rotation_noise);
    let tra = normal(config.translation_noise);
    let foc = normal(config.focal_noise);
    let pts = normal(config.point_noise);
    let mut problem = BalProblem::new();
    for c in &cameras {
        // The pose's error in the camera's own frame: turned about its centre, the centre
        // moved. (Turning `R` with `t = −R c` kept would swing the centre about the world's
        // origin, by `σᵣ |c|`: metres of error for a camera a kilometre down a street.)
        let r0 = so3_exp(&c.rotation_vector());
        let center = -(r0.inverse() * c.translation());
        let q = so3_exp(&noise3(rng, &rot)) * r0;
        let center = center + noise3(rng, &tra);
        let (k1, k2) = c.distortion();
        problem.add_camera(VertexBalCamera::new(
            so3_log(&q),
            -(q * center),
            c.focal_length() * (1.0 + foc.sample(rng)),
            k1,
            k2,
        ));
    }
    for x in &points {
        problem.add_point(x + noise3(rng, &pts));
    }
    for (i, j, uv) in obs {
        problem.add_observation(i, j, uv);
    }
    BaWorld {
        problem,
        true_cameras: cameras,
        true_points: points,
    }
}
