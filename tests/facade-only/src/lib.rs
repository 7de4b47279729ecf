//! A user crate that depends on the `graphopt` facade only, as a new user's crate would: it
//! derives its own vertex and edges, one of them on the built-in `VertexSE2` (an autodiff
//! vertex: the error receives its scalar-generic lift, `SE2<T>`), and the tests optimize a
//! small world made of them (`tests/facade.rs`).
//!
//! The derives find the core through the facade (`graphopt::core`) from this crate's
//! `Cargo.toml`; [`Beacon`] and [`BeaconPrior`] name it explicitly instead, as serde's
//! `#[serde(crate = "...")]` does, in both accepted spellings.

use graphopt::core::nalgebra::{Matrix1, Matrix2, SVector, Vector2};
use graphopt::core::Real;
use graphopt::types::{VertexSE2, SE2};
use graphopt::{Edge, Vertex, VertexId};

/// A radio beacon at an unknown position in the plane; `p ⊞ δ = p + δ`.
#[derive(Clone, Debug, Vertex)]
#[vertex(dim = 2, oplus = beacon_oplus, crate = graphopt::core)]
pub struct Beacon<T = f64> {
    /// Position, metres.
    pub p: Vector2<T>,
}

fn beacon_oplus<T: Real>(b: &mut Beacon<T>, d: &[T]) {
    b.p.x += d[0];
    b.p.y += d[1];
}

/// A measured distance from a robot pose (the built-in `VertexSE2`) to a beacon,
/// differentiated automatically.
#[derive(Clone, Debug, Edge)]
#[edge(vertices(VertexSE2, Beacon), dim = 1, error = Self::residual)]
pub struct Range {
    /// `(pose, beacon)`.
    #[edge(ids)]
    pub ids: (VertexId<VertexSE2>, VertexId<Beacon>),
    /// The measured distance, metres.
    #[edge(measurement)]
    pub range: f64,
    /// `1/σ²`.
    #[edge(information)]
    pub info: Matrix1<f64>,
}

impl Range {
    fn residual<T: Real>(&self, x: &SE2<T>, b: &Beacon<T>) -> SVector<T, 1> {
        let d = b.p - x.t;
        SVector::<T, 1>::new((d.x * d.x + d.y * d.y).sqrt() - self.range)
    }
}

/// A prior on a beacon's position (it was surveyed), differentiated automatically.
#[derive(Clone, Debug, Edge)]
#[edge(vertices(Beacon), dim = 2, error = Self::residual, crate = "graphopt::core")]
pub struct BeaconPrior {
    /// The beacon.
    #[edge(ids)]
    pub ids: (VertexId<Beacon>,),
    /// Its surveyed position.
    #[edge(measurement)]
    pub at: Vector2<f64>,
    /// Information of the survey.
    #[edge(information)]
    pub info: Matrix2<f64>,
}

impl BeaconPrior {
    fn residual<T: Real>(&self, b: &Beacon<T>) -> SVector<T, 2> {
        SVector::<T, 2>::new(b.p.x - self.at.x, b.p.y - self.at.y)
    }
}

/// A measured distance between two beacons (a tape measure), differentiated automatically;
/// the core path comes from this crate's `Cargo.toml`.
#[derive(Clone, Debug, Edge)]
#[edge(vertices(Beacon, Beacon), dim = 1, error = Self::residual)]
pub struct BeaconBaseline {
    /// Two beacons.
    #[edge(ids)]
    pub ids: (VertexId<Beacon>, VertexId<Beacon>),
    /// Their measured distance, metres.
    #[edge(measurement)]
    pub length: f64,
    /// `1/σ²`.
    #[edge(information)]
    pub info: Matrix1<f64>,
}

impl BeaconBaseline {
    fn residual<T: Real>(&self, a: &Beacon<T>, b: &Beacon<T>) -> SVector<T, 1> {
        let d = b.p - a.p;
        SVector::<T, 1>::new((d.x * d.x + d.y * d.y).sqrt() - self.length)
    }
}
