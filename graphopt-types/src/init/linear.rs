//! The linear least-squares problems of the global initializations, on the faer sparse
//! Cholesky.
//!
//! Unknowns `x_v ∈ ℝᴺ`, one per node; relations `r = x_j − A x_i − c` with weight `W`
//! (symmetric positive semi-definite). Minimizing `Σ rᵀ W r` with some nodes known gives the
//! normal equations `H x = b`, `H = Σ Jᵀ W J`, `b = Σ Jᵀ W c'`, with `J_i = −A`, `J_j = I` and
//! `c' = c − Σ_known J x_known`. `H` has the graph's block pattern ([`BlockPattern`]), and is
//! solved by [`SparseCholesky`] through the [`LinearSolver`] trait.

use graphopt_core::{BlockPattern, LinearSolver, SparseCholesky};
use nalgebra::{SMatrix, SVector};

use super::InitError;

/// One relation `x_j − A x_i − c ≈ 0` with weight `W`.
pub(crate) struct Relation<const N: usize> {
    /// Node `i` (multiplied by `A`).
    pub i: usize,
    /// Node `j`.
    pub j: usize,
    /// `A`.
    pub a: SMatrix<f64, N, N>,
    /// `c`.
    pub c: SVector<f64, N>,
    /// `W`.
    pub w: SMatrix<f64, N, N>,
}

/// Solves the weighted linear least-squares problem over `known.len()` nodes: `known[v]` is
/// the fixed value of node `v`, or `None` for an unknown. Returns every node's value (known
/// ones unchanged). Fails if the unknowns are not determined (a singular `H`).
pub(crate) fn solve<const N: usize>(
    known: &[Option<SVector<f64, N>>],
    relations: &[Relation<N>],
) -> Result<Vec<SVector<f64, N>>, InitError> {
    let mut block = vec![usize::MAX; known.len()];
    let mut nb = 0;
    for (v, k) in known.iter().enumerate() {
        if k.is_none() {
            block[v] = nb;
            nb += 1;
        }
    }
    let mut out: Vec<SVector<f64, N>> = known
        .iter()
        .map(|k| k.unwrap_or_else(SVector::zeros))
        .collect();
    if nb == 0 {
        return Ok(out);
    }
    let mut adj: Vec<Vec<usize>> = vec![Vec::new(); nb];
    for r in relations {
        let (bi, bj) = (block[r.i], block[r.j]);
        if bi != usize::MAX && bj != usize::MAX && bi != bj {
            adj[bi.max(bj)].push(bi.min(bj));
        }
    }
    let pattern = BlockPattern::from_block_adjacency(vec![N; nb], adj)?;
    let mut values = vec![0.0; pattern.nnz()];
    let mut rhs = vec![0.0; pattern.dim()];
    let identity = SMatrix::<f64, N, N>::identity();
    for r in relations {
        let ji = -r.a;
        let mut c = r.c;
        let mut terms: [(usize, SMatrix<f64, N, N>); 2] =
            [(usize::MAX, ji), (usize::MAX, identity)];
        match known[r.i] {
            Some(x) => c -= ji * x,
            None => terms[0].0 = block[r.i],
        }
        match known[r.j] {
            Some(x) => c -= x,
            None => terms[1].0 = block[r.j],
        }
        for &(ba, ja) in &terms {
            if ba == usize::MAX {
                continue;
            }
            let jtw = ja.transpose() * r.w;
            let g = jtw * c;
            for k in 0..N {
                rhs[ba * N + k] += g[k];
            }
            for &(bb, jb) in &terms {
                if bb == usize::MAX || bb < ba {
                    continue;
                }
                add_block(&pattern, &mut values, ba, bb, &(jtw * jb));
            }
        }
    }
    let mut solver = SparseCholesky::default();
    solver.analyze(&pattern)?;
    solver.factor(&pattern, &values)?;
    solver.solve(&mut rhs)?;
    for (v, &b) in block.iter().enumerate() {
        if b != usize::MAX {
            out[v] = SVector::from_column_slice(&rhs[b * N..(b + 1) * N]);
        }
    }
    Ok(out)
}

/// Adds `m` to block `(bi, bj)` of the upper triangle (`bi ≤ bj`; on the diagonal only the
/// upper part of `m` is used, and a pair `i ≠ j` of a relation adds its `(i, j)` block once).
fn add_block<const N: usize>(
    pattern: &BlockPattern,
    values: &mut [f64],
    bi: usize,
    bj: usize,
    m: &SMatrix<f64, N, N>,
) {
    let base = pattern
        .block_base(bi, bj)
        .expect("relation block in the pattern");
    let col0 = pattern.block_start[bj];
    for c in 0..N {
        let start = pattern.col_ptr[col0 + c] + base;
        let rows = if bi == bj { c + 1 } else { N };
        for r in 0..rows {
            values[start + r] += m[(r, c)];
        }
    }
}
