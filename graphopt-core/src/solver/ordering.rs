//! Fill-reducing orderings of the block graph, and their cost.
//!
//! The cost of a sparse Cholesky factorization is decided by the ordering before a single
//! number is computed. Approximate minimum degree (AMD) is fast and good on pose graphs, but
//! its result depends on the order it starts from (ties are broken by position): on
//! sphere2500, AMD from six different starting orders needs between 293 and 397 Mflop.
//! METIS' nested dissection, tried on the shared datasets, was never better than AMD
//! (sphere2500 356 Mflop, M3500 9.2 against 6.5), so [`best`] restarts AMD from its own
//! result a few times when the factorization is expensive, and keeps the ordering with the
//! fewest floating-point operations, counted exactly on the block graph (cheap: the block
//! graph is 9 to 36 times smaller than the scalar one). CHOLMOD's `nmethods` works the same
//! way: try several orderings, keep the cheapest.
//!
//! All orderings work on blocks (one node per vertex, weighted by its dimension): a block is
//! never split, so the factor keeps dense blocks and the structure can order `H` once.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::amd;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, SymbolicCholeskyRaw, SymmetricOrdering,
};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::SymbolicSparseColMatRef;
use faer::Side;

use crate::error::SolverError;
use crate::structure::BlockPattern;

/// Restarts of AMD (from its previous result) when the factorization is expensive.
pub const AMD_RESTARTS: usize = 5;

/// Restarts stop after this many in a row that found nothing cheaper.
pub const RESTART_PATIENCE: usize = 2;

/// Restarts are tried when the factorization's flops exceed this many per stored block of
/// `H`: then one factorization costs far more than one AMD run (which is about linear in the
/// block pattern), and the few factorizations of an optimization repay the restarts. Sparse
/// 2D pose graphs (Intel: 150, M3500: 700), parking-garage (2,700) and the simulated 2D
/// worlds (3,000 poses: 2,000; 10,000: 5,000; 20,000: 5,900) stay below: there the restarts
/// cut the flops by 0-13 %, which the supernodal factorization hardly feels, and cost more
/// than they save (10,000-pose world, pinned, alternating: analysis 0.54x, factorization
/// 0.99x, the whole run 0.87x without them). sphere2500 (53,000) goes above: a quarter fewer
/// flops, the whole run 0.97x with them.
pub const RESTART_FLOPS_PER_BLOCK: f64 = 20_000.0;

/// Restarts are tried only on block graphs of at most this many stored blocks (upper pattern,
/// diagonal included). Beyond the cache, one AMD run costs about half a factorization, and
/// restarts stop finding cheaper orders. Measured (one core, first AMD against its restarts):
/// AMD takes 134 ns per stored block on sphere2500 (7,446 blocks; restarts: 397 → 293 Mflop,
/// a factorization 33 ms against 1 ms per restart), 256 ns on the simulated 2D world of
/// 20,000 poses (58 k blocks; −9 %), 313 ns at 50,000 poses (147 k; −12 %), then 505 ns at
/// 100,000 poses (301 k), 947 ns at 200,000 (588 k) and 1.2 µs at 1,000,000 (3.0 M), where
/// no restart was cheaper than the first order (+3 to +11 %): there two restarts cost 0.58 s
/// and 7.0 s (analysis 14.6 s, one f32 factorization 6.8 s) for nothing.
pub const RESTART_MAX_BLOCKS: usize = 200_000;

/// The work a factorization in some ordering will take.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FactorCost {
    /// Scalar entries of `L` (lower triangle, diagonal included).
    pub nnz: f64,
    /// Floating-point operations of the factorization, `Σ_j |L_{*j}|²` over scalar columns.
    pub flops: f64,
}

/// AMD on the block graph: the old block index at each new position.
pub fn amd_order(pattern: &BlockPattern) -> Result<Vec<usize>, SolverError> {
    amd_of(block_graph(pattern))
}

/// The upper block pattern of `H` as a faer symbolic matrix.
fn block_graph(pattern: &BlockPattern) -> SymbolicSparseColMatRef<'_, usize> {
    let nb = pattern.num_blocks();
    SymbolicSparseColMatRef::new_checked(
        nb,
        nb,
        &pattern.block_col_ptr,
        None,
        &pattern.block_row_idx,
    )
}

/// The block pattern of `L` (by column, rows sorted, the diagonal first) when the blocks are
/// factored in `order` (old block index at each new position; `None`: as they are), in the
/// new numbering: `(column pointers, block rows)`.
pub(crate) fn factor_pattern(
    pattern: &BlockPattern,
    order: Option<&[usize]>,
) -> Result<(Vec<usize>, Vec<usize>), SolverError> {
    let nb = pattern.num_blocks();
    let mut inv = vec![0usize; if order.is_some() { nb } else { 0 }];
    let ordering = match order {
        Some(order) => {
            for (new, &old) in order.iter().enumerate() {
                inv[old] = new;
            }
            SymmetricOrdering::Custom(faer::perm::PermRef::new_checked(order, &inv, nb))
        }
        None => SymmetricOrdering::Identity,
    };
    let params = CholeskySymbolicParams {
        supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SIMPLICIAL,
        ..Default::default()
    };
    let symbolic = factorize_symbolic_cholesky(block_graph(pattern), Side::Upper, ordering, params)
        .map_err(|e| SolverError::Factorization(format!("{e:?}")))?;
    let SymbolicCholeskyRaw::Simplicial(l) = symbolic.raw() else {
        unreachable!("simplicial was forced");
    };
    Ok((l.col_ptr().to_vec(), l.row_idx().to_vec()))
}

/// AMD on a symmetric block graph given as its upper pattern (rows `i ≤ j` of each column `j`,
/// sorted, diagonal included): the old index at each new position.
pub(crate) fn amd_upper(
    n: usize,
    col_ptr: &[usize],
    row_idx: &[usize],
) -> Result<Vec<usize>, SolverError> {
    amd_of(SymbolicSparseColMatRef::new_checked(
        n, n, col_ptr, None, row_idx,
    ))
}

fn amd_of(sym: SymbolicSparseColMatRef<'_, usize>) -> Result<Vec<usize>, SolverError> {
    let nb = sym.ncols();
    let mut perm = vec![0usize; nb];
    let mut perm_inv = vec![0usize; nb];
    let mut mem = MemBuffer::try_new(amd::order_scratch::<usize>(nb, sym.compute_nnz()))
        .map_err(|_| SolverError::Factorization("out of memory".into()))?;
    amd::order(
        &mut perm,
        &mut perm_inv,
        sym,
        amd::Control::default(),
        MemStack::new(&mut mem),
    )
    .map_err(|e| SolverError::Factorization(format!("{e:?}")))?;
    Ok(perm)
}

/// The exact cost of factoring `pattern` with its blocks in `order` (old block index at each
/// new position), from the block elimination structure weighted by block dimensions.
pub fn factor_cost(pattern: &BlockPattern, order: &[usize]) -> Result<FactorCost, SolverError> {
    Ok(cost_by_counts(pattern, Some(order)))
}

/// The cost of factoring `pattern` with its blocks in `order` (`None`: as they are), counted
/// without forming `L`: the rows of each block column of `L` are the block columns whose row
/// subtree (in the elimination tree) reaches it, so walking every row subtree once, adding the
/// row block's dimension to each column it passes, gives the scalar rows below every diagonal
/// block. The same count as [`cost_of`] on [`factor_pattern`]'s result (tested), in the time of
/// one pass over `L`'s block pattern and no memory for it: on the 1,000,000-pose 2D world
/// (26 M blocks in `L`) 1.3 s for `factor_pattern` and its cost, against the walk's 0.25 s,
/// paid once per AMD ordering compared and once per analysis.
pub(crate) fn cost_by_counts(pattern: &BlockPattern, order: Option<&[usize]>) -> FactorCost {
    const NONE: usize = usize::MAX;
    let nb = pattern.num_blocks();
    let mut new_of = vec![0usize; nb];
    match order {
        Some(order) => {
            for (new, &old) in order.iter().enumerate() {
                new_of[old] = new;
            }
        }
        None => new_of.iter_mut().enumerate().for_each(|(k, v)| *v = k),
    }
    let dim = |new: usize| pattern.block_dim[order.map_or(new, |o| o[new])];
    // Per new block column, its neighbors of lower new index (the upper pattern, permuted).
    let mut ptr = vec![0usize; nb + 1];
    for c in 0..nb {
        for &r in &pattern.block_row_idx[pattern.block_col_ptr[c]..pattern.block_col_ptr[c + 1]] {
            if r != c {
                ptr[new_of[r].max(new_of[c]) + 1] += 1;
            }
        }
    }
    for j in 0..nb {
        ptr[j + 1] += ptr[j];
    }
    let mut fill = ptr[..nb].to_vec();
    let mut lower = vec![0usize; ptr[nb]];
    for c in 0..nb {
        for &r in &pattern.block_row_idx[pattern.block_col_ptr[c]..pattern.block_col_ptr[c + 1]] {
            if r != c {
                let (a, b) = (new_of[r], new_of[c]);
                let col = a.max(b);
                lower[fill[col]] = a.min(b);
                fill[col] += 1;
            }
        }
    }
    drop(fill);
    // Row subtrees, as faer's `prefactorize_symbolic_cholesky`, weighted: row block `j` of
    // column `i` adds `dim(j)` scalar rows below column `i`'s diagonal block.
    let mut parent = vec![NONE; nb];
    let mut visited = vec![NONE; nb];
    let mut below = vec![0usize; nb];
    for j in 0..nb {
        visited[j] = j;
        let dj = dim(j);
        for &start in &lower[ptr[j]..ptr[j + 1]] {
            let mut i = start;
            while visited[i] != j {
                if parent[i] == NONE {
                    parent[i] = j;
                }
                below[i] += dj;
                visited[i] = j;
                i = parent[i];
            }
        }
    }
    let mut cost = FactorCost {
        nnz: 0.0,
        flops: 0.0,
    };
    for (j, &below) in below.iter().enumerate() {
        let d = dim(j);
        // Scalar column c of the block has d - c + below entries.
        for c in 0..d {
            let count = ((d - c) + below) as f64;
            cost.nnz += count;
            cost.flops += count * count;
        }
    }
    cost
}

/// The cost of a factorization whose block pattern of `L` is `l` (from [`factor_pattern`]
/// with the same `order`).
#[cfg(test)]
pub(crate) fn cost_of(
    pattern: &BlockPattern,
    order: Option<&[usize]>,
    (col_ptr, row_idx): &(Vec<usize>, Vec<usize>),
) -> FactorCost {
    let old = |j: usize| order.map_or(j, |o| o[j]);
    let mut cost = FactorCost {
        nnz: 0.0,
        flops: 0.0,
    };
    for j in 0..pattern.num_blocks() {
        let d = pattern.block_dim[old(j)];
        // Scalar rows of L below block column j's diagonal block.
        let below: f64 = row_idx[col_ptr[j]..col_ptr[j + 1]]
            .iter()
            .filter(|&&i| i != j)
            .map(|&i| pattern.block_dim[old(i)] as f64)
            .sum();
        // Scalar column c of the block has d - c + below entries.
        for c in 0..d {
            let count = (d - c) as f64 + below;
            cost.nnz += count;
            cost.flops += count * count;
        }
    }
    cost
}

/// The block ordering [`best`] chose, with its cost.
#[derive(Clone, Debug)]
pub struct BlockOrdering {
    /// The old block index at each new position.
    pub order: Vec<usize>,
    /// The cost of factoring in this order.
    pub cost: FactorCost,
    /// How many AMD orderings were compared.
    pub tried: usize,
}

/// AMD on the block graph, restarted from its own result up to [`AMD_RESTARTS`] times (until
/// [`RESTART_PATIENCE`] restarts in a row find nothing cheaper) when the factorization is
/// expensive and the graph not too large ([`RESTART_FLOPS_PER_BLOCK`],
/// [`RESTART_MAX_BLOCKS`]); the ordering with the fewest flops.
pub fn best(pattern: &BlockPattern) -> Result<BlockOrdering, SolverError> {
    let order = amd_order(pattern)?;
    let cost = factor_cost(pattern, &order)?;
    let mut best = BlockOrdering {
        order,
        cost,
        tried: 1,
    };
    let blocks = pattern.block_row_idx.len();
    if cost.flops <= RESTART_FLOPS_PER_BLOCK * blocks as f64 || blocks > RESTART_MAX_BLOCKS {
        return Ok(best);
    }
    let mut current = best.order.clone();
    let mut stale = 0;
    for _ in 0..AMD_RESTARTS {
        let (col_ptr, row_idx) = permuted_upper(pattern, &current);
        let nb = pattern.num_blocks();
        let sym = SymbolicSparseColMatRef::new_checked(nb, nb, &col_ptr, None, &row_idx);
        let next = amd_of(sym)?;
        current = next.iter().map(|&k| current[k]).collect();
        let cost = factor_cost(pattern, &current)?;
        best.tried += 1;
        if cost.flops < best.cost.flops {
            best.order.clone_from(&current);
            best.cost = cost;
            stale = 0;
        } else {
            stale += 1;
            if stale == RESTART_PATIENCE {
                break;
            }
        }
    }
    Ok(best)
}

/// The upper block pattern (diagonal included, rows sorted) with blocks in `order`.
fn permuted_upper(pattern: &BlockPattern, order: &[usize]) -> (Vec<usize>, Vec<usize>) {
    let nb = pattern.num_blocks();
    let mut inv = vec![0usize; nb];
    for (new, &old) in order.iter().enumerate() {
        inv[old] = new;
    }
    let mut count = vec![0usize; nb];
    for j in 0..nb {
        for &i in &pattern.block_row_idx[pattern.block_col_ptr[j]..pattern.block_col_ptr[j + 1]] {
            count[inv[i].max(inv[j])] += 1;
        }
    }
    let mut col_ptr = Vec::with_capacity(nb + 1);
    col_ptr.push(0);
    for c in &count {
        col_ptr.push(col_ptr.last().unwrap() + c);
    }
    let mut fill = col_ptr[..nb].to_vec();
    let mut row_idx = vec![0usize; col_ptr[nb]];
    for j in 0..nb {
        for &i in &pattern.block_row_idx[pattern.block_col_ptr[j]..pattern.block_col_ptr[j + 1]] {
            let (r, c) = (inv[i].min(inv[j]), inv[i].max(inv[j]));
            row_idx[fill[c]] = r;
            fill[c] += 1;
        }
    }
    for j in 0..nb {
        row_idx[col_ptr[j]..col_ptr[j + 1]].sort_unstable();
    }
    (col_ptr, row_idx)
}

/// The block adjacency (rows below each column, as [`BlockPattern::from_block_adjacency`]
/// takes it) of a `k × k` grid, 4-neighbor, with one diagonal per cell when `diagonal`.
#[cfg(test)]
pub(crate) fn grid_adjacency(k: usize, diagonal: bool) -> Vec<Vec<usize>> {
    let mut adj = vec![Vec::new(); k * k];
    for r in 0..k {
        for c in 0..k {
            let v = r * k + c;
            if c + 1 < k {
                adj[v + 1].push(v);
            }
            if r + 1 < k {
                adj[v + k].push(v);
            }
            if diagonal && r + 1 < k && c + 1 < k {
                adj[v + k + 1].push(v);
            }
        }
    }
    adj
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A `k × k` grid of blocks of dimension `d` (4-neighbor).
    fn grid(k: usize, d: usize) -> BlockPattern {
        BlockPattern::from_block_adjacency(vec![d; k * k], grid_adjacency(k, false)).unwrap()
    }

    fn is_permutation(order: &[usize], n: usize) -> bool {
        let mut seen = vec![false; n];
        order.len() == n
            && order
                .iter()
                .all(|&v| v < n && !std::mem::replace(&mut seen[v], true))
    }

    #[test]
    fn cost_of_a_chain_is_exact() {
        // A chain in its natural order has no fill: column j of L holds its diagonal block
        // and the next block; with d = 2: counts 2+2, 1+2 per block, the last block 2, 1.
        let n = 10;
        let adj: Vec<Vec<usize>> = (0..n)
            .map(|j| if j > 0 { vec![j - 1] } else { vec![] })
            .collect();
        let p = BlockPattern::from_block_adjacency(vec![2; n], adj).unwrap();
        let order: Vec<usize> = (0..n).collect();
        let c = factor_cost(&p, &order).unwrap();
        assert_eq!(c.nnz, ((n - 1) * (4 + 3) + 3) as f64);
        assert_eq!(c.flops, ((n - 1) * (16 + 9) + 5) as f64);
    }

    #[test]
    fn cost_matches_the_scalar_symbolic_factorization() {
        // nnz(L) counted on blocks equals faer's simplicial analysis of the scalar matrix.
        let p = grid(12, 3);
        let order = amd_order(&p).unwrap();
        let c = factor_cost(&p, &order).unwrap();
        let mut perm = Vec::new();
        for &b in &order {
            perm.extend(p.block_start[b]..p.block_start[b + 1]);
        }
        let mut inv = vec![0; perm.len()];
        for (k, &o) in perm.iter().enumerate() {
            inv[o] = k;
        }
        let sym =
            SymbolicSparseColMatRef::new_checked(p.dim(), p.dim(), &p.col_ptr, None, &p.row_idx);
        let params = CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SIMPLICIAL,
            ..Default::default()
        };
        let perm = faer::perm::PermRef::new_checked(&perm, &inv, p.dim());
        let s =
            factorize_symbolic_cholesky(sym, Side::Upper, SymmetricOrdering::Custom(perm), params)
                .unwrap();
        assert_eq!(s.len_val() as f64, c.nnz);
    }

    #[test]
    fn counted_cost_equals_the_cost_of_the_factor_pattern() {
        // Mixed block dimensions (poses and landmarks), in AMD's order, in a reversed order
        // and as they are.
        let k = 9;
        let dims: Vec<usize> = (0..k * k).map(|b| [3, 2, 6][b % 3]).collect();
        let p = BlockPattern::from_block_adjacency(dims, grid_adjacency(k, true)).unwrap();
        let amd = amd_order(&p).unwrap();
        let reversed: Vec<usize> = (0..k * k).rev().collect();
        for order in [Some(amd.as_slice()), Some(reversed.as_slice()), None] {
            let l = factor_pattern(&p, order).unwrap();
            assert_eq!(cost_by_counts(&p, order), cost_of(&p, order, &l));
        }
    }

    #[test]
    fn best_is_a_permutation_never_worse_than_one_amd() {
        for k in [5, 40] {
            let p = grid(k, 6);
            let one = factor_cost(&p, &amd_order(&p).unwrap()).unwrap();
            let b = best(&p).unwrap();
            assert!(is_permutation(&b.order, k * k));
            assert!(b.cost.flops <= one.flops);
            assert_eq!(b.cost, factor_cost(&p, &b.order).unwrap());
            // The small grid is cheap to factor: one AMD run is enough.
            assert_eq!(b.tried == 1, k == 5, "k = {k}: tried {}", b.tried);
        }
    }

    #[test]
    fn permuted_upper_is_the_same_graph() {
        let p = grid(6, 1);
        let order: Vec<usize> = (0..36).rev().collect();
        let (col_ptr, row_idx) = permuted_upper(&p, &order);
        assert_eq!(row_idx.len(), p.block_row_idx.len());
        for j in 0..36 {
            let rows = &row_idx[col_ptr[j]..col_ptr[j + 1]];
            assert_eq!(*rows.last().unwrap(), j, "diagonal last");
            for &i in rows {
                // New (i, j) is old (35 - i, 35 - j).
                let (oi, oj) = (35 - i, 35 - j);
                let (r, c) = (oi.min(oj), oi.max(oj));
                assert!(p.block_row_idx[p.block_col_ptr[c]..p.block_col_ptr[c + 1]].contains(&r));
            }
        }
    }
}
