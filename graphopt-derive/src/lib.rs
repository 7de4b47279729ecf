//! Derive macros for graphopt.
