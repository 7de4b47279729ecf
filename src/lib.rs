//! graphopt facade.
pub use graphopt_derive::{Edge, Vertex};
