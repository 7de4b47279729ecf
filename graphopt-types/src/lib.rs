//! graphopt types.
