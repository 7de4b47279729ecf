//! graphopt facade.
