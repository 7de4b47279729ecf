//! The linear least-squares problems of the global initializations, on the faer sparse
//! Cholesky.
//!
//! Unknowns `x_v ∈ ℝᴺ`, one per node; relations `r = x_j − A x_i − c` with weight `W`
//! (symmetric positive semi-definite). Minimizing `Σ rᵀ W r` with some nodes known gives the
//! normal equations `H x = b`, `H = Σ Jᵀ W J`, `b = Σ Jᵀ W c'`, with `J_i = −A`, `J_j = I` and
//! `c' = c − Σ_known J x_known`. `H` has the graph's block pattern ([`BlockPattern`]), and is
//! solved by [`SparseCholesky`] through the [`LinearSolver`] trait.

use std::sync::Arc;

use graphopt_core::solver::ordering::amd_order;
use graphopt_core::solver::{BlockSymbolic, BlockSystem};
use graphopt_core::{BlockPattern, LinearSolver, SolverError, SparseCholesky};
use nalgebra::{SMatrix, SVector};

use super::{Analysis, InitError};

/// One relation `x_j − A x_i − c ≈ 0` with weight `W`, for `K` right-hand sides at once (the
/// columns of `c` and of the unknowns share `A` and `W`, hence one factorization).
pub(crate) struct Relation<const N: usize, const K: usize> {
    /// Node `i` (multiplied by `A`).
    pub i: usize,
    /// Node `j`.
    pub j: usize,
    /// `A`.
    pub a: SMatrix<f64, N, N>,
    /// `c`.
    pub c: SMatrix<f64, N, K>,
    /// `W`.
    pub w: SMatrix<f64, N, N>,
}

/// The relations of one solve, handed one at a time: a slice of them, or relations made on
/// the fly ([`FromFn`]) where collecting them would only cost fresh memory (a 3×3-block
/// relation is 232 bytes; on parking-garage the rotations' were 1.4 MB, 350 page faults).
pub(crate) trait Relations<const N: usize, const K: usize> {
    /// Calls `f` on every relation, in the same order every time.
    fn each(&self, f: &mut dyn FnMut(&Relation<N, K>));
}

impl<const N: usize, const K: usize> Relations<N, K> for [Relation<N, K>] {
    fn each(&self, f: &mut dyn FnMut(&Relation<N, K>)) {
        self.iter().for_each(f);
    }
}

/// The known values of the nodes of one solve, `None` for an unknown: a slice of them, or a
/// view of another solve's (the positions as rows, [`Rows`]) that costs no copy.
pub(crate) trait Known<const N: usize, const K: usize> {
    /// Number of nodes.
    fn len(&self) -> usize;
    /// Node `v`'s known value, if it has one.
    fn get(&self, v: usize) -> Option<SMatrix<f64, N, K>>;
}

impl<const N: usize, const K: usize> Known<N, K> for [Option<SMatrix<f64, N, K>>] {
    fn len(&self) -> usize {
        <[_]>::len(self)
    }
    fn get(&self, v: usize) -> Option<SMatrix<f64, N, K>> {
        self[v]
    }
}

/// Known `N`-vectors seen as `1 × N` rows (the scalar position solve's `N` right-hand sides).
struct Rows<'a, const N: usize>(&'a [Option<SVector<f64, N>>]);

impl<const N: usize> Known<1, N> for Rows<'_, N> {
    fn len(&self) -> usize {
        self.0.len()
    }
    fn get(&self, v: usize) -> Option<SMatrix<f64, 1, N>> {
        self.0[v].map(|x| x.transpose())
    }
}

/// Relations made by a function that hands each to its sink.
pub(crate) struct FromFn<F>(pub F);

impl<const N: usize, const K: usize, F> Relations<N, K> for FromFn<F>
where
    F: Fn(&mut dyn FnMut(&Relation<N, K>)),
{
    fn each(&self, f: &mut dyn FnMut(&Relation<N, K>)) {
        (self.0)(f)
    }
}

/// What the solves of one initialization share: the caller's elimination order, if any, and
/// the preparation of the last solve ([`Prepared`]).
pub(crate) struct Preparation<'a> {
    /// The optimizer's order and block symbolic factor ([`Analysis`]), if given.
    analysis: Option<Analysis<'a>>,
    prepared: Option<Prepared>,
    /// `c` when the next solve's matrix is `c` times the one factored last
    /// ([`next_is_multiple`](Self::next_is_multiple)).
    multiple: Option<f64>,
}

impl<'a> Preparation<'a> {
    /// A preparation that orders and analyzes the unknowns as `analysis` says, if given.
    pub(crate) fn new(analysis: Option<&Analysis<'a>>) -> Self {
        Self {
            analysis: analysis.copied(),
            prepared: None,
            multiple: None,
        }
    }

    /// Tells the next [`solve`] that its matrix is `c > 0` times the one factored last (the
    /// caller knows it from the relations' weights: the 2D start's positions after its angles,
    /// with uniform information): it then assembles only its right-hand sides and solves with
    /// that factorization, `c H x = b` being `H (c x) = b`. Ignored when that solve's unknowns
    /// or block size are not those of the last one.
    pub(crate) fn next_is_multiple(&mut self, c: f64) {
        self.multiple = (c.is_finite() && c > 0.0).then_some(c);
    }
}

/// The factorization a preparation holds.
enum Factor {
    /// On the optimizer's block symbolic factor, the matrix assembled in place.
    Shared(BlockSystem),
    /// On a pattern of its own.
    Own {
        pattern: BlockPattern,
        solver: SparseCholesky,
    },
}

/// The unknowns numbered in a fill-reducing order, their pattern and its symbolic analysis:
/// computed by the first [`solve`] and reused by the next ones over the same unknowns and
/// block size (3D: the rotations and the translations of the poses). A solve over the same
/// unknowns and pairs with another block size (2D: the angles, then the positions) keeps the
/// order and redoes only the analysis.
struct Prepared {
    unknown: Vec<bool>,
    dim: usize,
    block: Vec<usize>,
    /// Number of unknown blocks.
    blocks: usize,
    factor: Factor,
    /// The related pairs of unknowns, in their first numbering, and the AMD order of them
    /// (both empty on the optimizer's block graph, [`Prepared::on_analysis`]).
    pairs: Vec<(usize, usize)>,
    order: Vec<usize>,
    /// Whether `factor` holds a factorization (of the last solve's matrix).
    factored: bool,
    /// Factorizations made (for tests).
    factorizations: usize,
}

impl Prepared {
    /// Numbers the unknowns by `rank` when it ranks them all (the optimizer's ordering of the
    /// same graph: no second AMD, and its restarts' lower fill for free), else by AMD (one run
    /// on their graph: the factorizations here are a fraction of an optimizer iteration, so
    /// restarts would not pay off), and analyzes the pattern, already ordered, so that the
    /// block factorization applies when `L` is sparse.
    fn new<const N: usize, const K: usize>(
        unknown: Vec<bool>,
        relations: &(impl Relations<N, K> + ?Sized),
        previous: Option<Prepared>,
        rank: Option<&[u32]>,
        symbolic: Option<&Arc<BlockSymbolic>>,
    ) -> Result<Self, InitError> {
        if let (Some(rank), Some(symbolic)) = (rank, symbolic) {
            if let Some(p) = Self::on_analysis(&unknown, relations, rank, symbolic)? {
                return Ok(Self { unknown, ..p });
            }
        }
        let mut first = vec![usize::MAX; unknown.len()];
        let mut nb = 0;
        for (v, &u) in unknown.iter().enumerate() {
            if u {
                first[v] = nb;
                nb += 1;
            }
        }
        let mut pairs: Vec<(usize, usize)> = Vec::new();
        relations.each(&mut |r| {
            let (bi, bj) = (first[r.i], first[r.j]);
            if bi != usize::MAX && bj != usize::MAX && bi != bj {
                pairs.push((bi, bj));
            }
        });
        let adjacency = |map: &dyn Fn(usize) -> usize| {
            let mut adj: Vec<Vec<usize>> = vec![Vec::new(); nb];
            for &(a, b) in &pairs {
                let (a, b) = (map(a), map(b));
                adj[a.max(b)].push(a.min(b));
            }
            adj
        };
        let ranked = rank.and_then(|rank| {
            let mut by_rank: Vec<(u32, usize)> = (0..unknown.len())
                .filter(|&v| unknown[v])
                .map(|v| (rank.get(v).copied().unwrap_or(u32::MAX), first[v]))
                .collect();
            if by_rank.iter().any(|&(r, _)| r == u32::MAX) {
                return None;
            }
            by_rank.sort_unstable();
            Some(by_rank.into_iter().map(|(_, b)| b).collect())
        });
        let order = match (previous, ranked) {
            (Some(p), _) if !p.order.is_empty() && p.unknown == unknown && p.pairs == pairs => {
                p.order
            }
            (_, Some(order)) => order,
            _ => amd_order(&BlockPattern::from_block_adjacency(
                vec![1; nb],
                adjacency(&|b| b),
            )?)?,
        };
        let mut position = vec![0; nb];
        for (new, &old) in order.iter().enumerate() {
            position[old] = new;
        }
        let block = first
            .iter()
            .map(|&b| if b == usize::MAX { b } else { position[b] })
            .collect();
        let mut pattern =
            BlockPattern::from_block_adjacency(vec![N; nb], adjacency(&|b| position[b]))?;
        pattern.ordered = true;
        pattern.orderings_tried = 1;
        let mut solver = SparseCholesky::default();
        match symbolic {
            Some(s) => solver.analyze_sharing(&pattern, s)?,
            None => solver.analyze(&pattern)?,
        }
        Ok(Self {
            unknown,
            dim: N,
            block,
            blocks: nb,
            factor: Factor::Own { pattern, solver },
            pairs,
            order,
            factored: false,
            factorizations: 0,
        })
    }
}

impl Prepared {
    /// The preparation on the optimizer's block graph, when the unknowns are exactly the
    /// vertices `rank` ranks (its blocks, numbered as it numbers them) and every relation
    /// between two of them is a block of its pattern (`symbolic`'s): the matrix is then
    /// assembled directly in a factor laid out on that symbolic factor ([`BlockSystem`]),
    /// without collecting, sorting and deduplicating the relations' pairs, and with no
    /// pattern, values or scatter map of its own (on parking-garage about 350 fresh pages).
    /// Blocks of the pattern no relation fills (an edge left out here) hold zeros, which the
    /// factorization carries exactly. `None` when the unknowns or the pairs differ, or the
    /// block size has no kernels of its own (then the unknowns are numbered and their
    /// pattern built from the relations, [`Prepared::new`]). The returned `unknown` is
    /// empty: the caller moves its own in.
    fn on_analysis<const N: usize, const K: usize>(
        unknown: &[bool],
        relations: &(impl Relations<N, K> + ?Sized),
        rank: &[u32],
        symbolic: &Arc<BlockSymbolic>,
    ) -> Result<Option<Self>, InitError> {
        let (col_ptr, row_idx) = symbolic.block_pattern();
        let nb = col_ptr.len() - 1;
        if rank.len() != unknown.len() {
            return Ok(None);
        }
        let mut block = vec![usize::MAX; unknown.len()];
        let mut seen = vec![false; nb];
        let mut count = 0;
        for (v, (&u, &r)) in unknown.iter().zip(rank).enumerate() {
            match (u, r as usize) {
                (false, _) if r == u32::MAX => {}
                (true, r) if r < nb && !seen[r] => {
                    seen[r] = true;
                    block[v] = r;
                    count += 1;
                }
                _ => return Ok(None),
            }
        }
        if count != nb {
            return Ok(None);
        }
        let in_pattern = |a: usize, b: usize| {
            let (i, j) = (a.min(b), a.max(b));
            row_idx[col_ptr[j]..col_ptr[j + 1]]
                .binary_search(&i)
                .is_ok()
        };
        let mut related = true;
        relations.each(&mut |r| {
            let (bi, bj) = (block[r.i], block[r.j]);
            related &= bi == usize::MAX || bj == usize::MAX || in_pattern(bi, bj);
        });
        if !related {
            return Ok(None);
        }
        let Ok(system) = BlockSystem::new(symbolic, N) else {
            return Ok(None);
        };
        Ok(Some(Self {
            unknown: Vec::new(),
            dim: N,
            block,
            blocks: nb,
            factor: Factor::Shared(system),
            pairs: Vec::new(),
            order: Vec::new(),
            factored: false,
            factorizations: 0,
        }))
    }
}

/// Solves the weighted linear least-squares problem over `known.len()` nodes: `known[v]` is
/// the fixed value of node `v`, or `None` for an unknown. Returns every node's value (known
/// ones unchanged). Fails if the unknowns are not determined (a singular `H`). `preparation`
/// keeps the ordering and analysis for the next solve over the same unknowns.
pub(crate) fn solve<const N: usize, const K: usize>(
    known: &(impl Known<N, K> + ?Sized),
    relations: &(impl Relations<N, K> + ?Sized),
    preparation: &mut Preparation<'_>,
) -> Result<Vec<SMatrix<f64, N, K>>, InitError> {
    let rank = preparation.analysis.map(|a| a.rank);
    let symbolic = preparation.analysis.and_then(|a| a.block_symbolic);
    let multiple = preparation.multiple.take();
    let prepared = &mut preparation.prepared;
    let mut out: Vec<SMatrix<f64, N, K>> = (0..known.len())
        .map(|v| known.get(v).unwrap_or_else(SMatrix::zeros))
        .collect();
    let unknown: Vec<bool> = (0..known.len()).map(|v| known.get(v).is_none()).collect();
    if !unknown.iter().any(|&u| u) {
        return Ok(out);
    }
    if !prepared
        .as_ref()
        .is_some_and(|p| p.dim == N && p.unknown == unknown)
    {
        *prepared = Some(Prepared::new(
            unknown,
            relations,
            prepared.take(),
            rank,
            symbolic,
        )?);
    }
    let p = prepared.as_mut().expect("prepared above");
    // A multiple of the matrix factored last keeps that factorization (see
    // `Preparation::next_is_multiple`): only the right-hand sides are assembled.
    let reuse = multiple.filter(|_| p.factored && p.dim == N);
    let dim = p.blocks * N;
    let block = &p.block;
    let mut values = match (&mut p.factor, reuse) {
        (_, Some(_)) => Vec::new(),
        (Factor::Shared(system), None) => {
            system.clear();
            Vec::new()
        }
        (Factor::Own { pattern, .. }, None) => vec![0.0; pattern.nnz()],
    };
    let mut rhs = vec![0.0; dim * K];
    let identity = SMatrix::<f64, N, N>::identity();
    let mut failed: Option<SolverError> = None;
    relations.each(&mut |r| {
        let ji = -r.a;
        let mut c = r.c;
        let mut terms: [(usize, SMatrix<f64, N, N>); 2] =
            [(usize::MAX, ji), (usize::MAX, identity)];
        match known.get(r.i) {
            Some(x) => c -= ji * x,
            None => terms[0].0 = block[r.i],
        }
        match known.get(r.j) {
            Some(x) => c -= x,
            None => terms[1].0 = block[r.j],
        }
        for &(ba, ja) in &terms {
            if ba == usize::MAX {
                continue;
            }
            let jtw = ja.transpose() * r.w;
            let g = jtw * c;
            for col in 0..K {
                for k in 0..N {
                    rhs[col * dim + ba * N + k] += g[(k, col)];
                }
            }
            if reuse.is_some() {
                continue;
            }
            for &(bb, jb) in &terms {
                if bb == usize::MAX || bb < ba {
                    continue;
                }
                let m = jtw * jb;
                match &mut p.factor {
                    Factor::Shared(system) => {
                        if let Err(e) = system.add_block(ba, bb, &m) {
                            failed.get_or_insert(e);
                        }
                    }
                    Factor::Own { pattern, .. } => add_block(pattern, &mut values, ba, bb, &m),
                }
            }
        }
    });
    if let Some(e) = failed {
        return Err(e.into());
    }
    let scale = match reuse {
        Some(c) => 1.0 / c,
        None => {
            p.factored = false;
            match &mut p.factor {
                Factor::Shared(system) => system.factor()?,
                Factor::Own { pattern, solver } => solver.factor(pattern, &values)?,
            }
            p.factored = true;
            p.factorizations += 1;
            1.0
        }
    };
    drop(values);
    for col in rhs.chunks_mut(dim) {
        match &mut p.factor {
            Factor::Shared(system) => system.solve(col)?,
            Factor::Own { solver, .. } => solver.solve(col)?,
        }
        if scale != 1.0 {
            col.iter_mut().for_each(|x| *x *= scale);
        }
    }
    for (v, &b) in block.iter().enumerate() {
        if b != usize::MAX {
            out[v] = SMatrix::from_fn(|k, col| rhs[col * dim + b * N + k]);
        }
    }
    Ok(out)
}

/// `s` if `m = s I` exactly (`s ≥ 0`, finite).
pub(crate) fn isotropic<const N: usize>(m: &SMatrix<f64, N, N>) -> Option<f64> {
    let s = m[(0, 0)];
    let diagonal = (0..N).all(|r| (0..N).all(|c| m[(r, c)] == if r == c { s } else { 0.0 }));
    (diagonal && s.is_finite() && s >= 0.0).then_some(s)
}

/// A relation of positions `x_j − x_i − c ≈ 0` weighted by `scale · R Ω Rᵀ` (a measurement
/// in a frame rotated by `R`, with information `Ω`): the second stage of the global starts.
#[derive(Clone, Copy)]
pub(crate) struct PositionRelation<const N: usize> {
    pub i: usize,
    pub j: usize,
    pub c: SVector<f64, N>,
    /// `R`, when the producer was asked for it (`with_frame`); otherwise the identity, unused:
    /// isotropic information needs no frame, and computing it cost a sine and cosine per 2D
    /// edge per pass (three passes: 5 % of M3500's start).
    pub r: SMatrix<f64, N, N>,
    pub omega: SMatrix<f64, N, N>,
    pub scale: f64,
}

/// Solves the position relations that `relations(with_frame, sink)` hands to its sink, one at a
/// time (as [`solve`]; it is called several times, and must hand the same relations each time:
/// they are never collected, half a megabyte of fresh, page-faulted memory on M3500), their
/// frames `R` computed only when `with_frame` is true. When every `Ω` is
/// isotropic (`s I`, as in most simulated and benchmark files) the weight is `scale · s I`
/// whatever the rotation, the `N` coordinates decouple, and they are `N` right-hand sides of
/// one scalar system: a 1×1-block factorization (with uniform information the very one of
/// the 2D angles, [`Preparation::next_is_multiple`]) instead of an `N×N`-block one.
pub(crate) fn solve_positions<const N: usize>(
    known: &[Option<SVector<f64, N>>],
    relations: impl Fn(bool, &mut dyn FnMut(PositionRelation<N>)),
    preparation: &mut Preparation<'_>,
) -> Result<Vec<SVector<f64, N>>, InitError> {
    let mut all_isotropic = true;
    relations(false, &mut |r| {
        all_isotropic &= isotropic(&r.omega).is_some()
    });
    if all_isotropic {
        let scalar = FromFn(|sink: &mut dyn FnMut(&Relation<1, N>)| {
            relations(false, &mut |r| {
                let s = isotropic(&r.omega).expect("checked above");
                sink(&Relation {
                    i: r.i,
                    j: r.j,
                    a: SMatrix::identity(),
                    c: r.c.transpose(),
                    w: SMatrix::from_element(s * r.scale),
                })
            })
        });
        // In place: a row and a column of `N` values have the same layout.
        Ok(solve(&Rows(known), &scalar, preparation)?
            .into_iter()
            .map(|x| x.transpose())
            .collect())
    } else {
        let block = FromFn(|sink: &mut dyn FnMut(&Relation<N, 1>)| {
            relations(true, &mut |r| {
                sink(&Relation {
                    i: r.i,
                    j: r.j,
                    a: SMatrix::identity(),
                    c: r.c,
                    w: r.r * r.omega * r.r.transpose() * r.scale,
                })
            })
        });
        solve(known, &block, preparation)
    }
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
    // Every block is N × N: block (bi, bj) starts N rows per block above it in its columns,
    // and the diagonal block is the column's last.
    let (c0, c1) = (pattern.block_col_ptr[bj], pattern.block_col_ptr[bj + 1]);
    let above = if bi == bj {
        c1 - c0 - 1
    } else {
        pattern.block_row_idx[c0..c1]
            .binary_search(&bi)
            .expect("relation block in the pattern")
    };
    let base = N * above;
    let col0 = pattern.block_start[bj];
    for c in 0..N {
        let start = pattern.col_ptr[col0 + c] + base;
        let rows = if bi == bj { c + 1 } else { N };
        for r in 0..rows {
            values[start + r] += m[(r, c)];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, Rotation2, Vector2};

    /// A ring of six nodes with two chords, node 0 known: position relations with isotropic
    /// information of different sizes, measurements in frames rotated by different angles.
    fn ring(scale_of: impl Fn(usize) -> f64) -> Vec<PositionRelation<2>> {
        let pairs = [
            (0, 1),
            (1, 2),
            (2, 3),
            (3, 4),
            (4, 5),
            (5, 0),
            (1, 4),
            (2, 5),
        ];
        pairs
            .iter()
            .enumerate()
            .map(|(k, &(i, j))| PositionRelation {
                i,
                j,
                c: Vector2::new(1.0 + 0.1 * k as f64, -0.3 * k as f64),
                r: *Rotation2::new(0.7 * k as f64).matrix(),
                omega: Matrix2::identity() * (1.0 + k as f64),
                scale: scale_of(k),
            })
            .collect()
    }

    fn known() -> Vec<Option<Vector2<f64>>> {
        let mut known = vec![None; 6];
        known[0] = Some(Vector2::new(0.5, -1.0));
        known
    }

    /// The general `N × N`-block solve of the same relations.
    fn general(relations: &[PositionRelation<2>]) -> Vec<Vector2<f64>> {
        let relations: Vec<Relation<2, 1>> = relations
            .iter()
            .map(|r| Relation {
                i: r.i,
                j: r.j,
                a: SMatrix::identity(),
                c: r.c,
                w: r.r * r.omega * r.r.transpose() * r.scale,
            })
            .collect();
        solve(
            &known()[..],
            relations.as_slice(),
            &mut Preparation::new(None),
        )
        .unwrap()
    }

    /// [`solve_positions`] of the relations, node 0 known.
    fn solve_ring(
        relations: &[PositionRelation<2>],
        preparation: &mut Preparation<'_>,
    ) -> Vec<Vector2<f64>> {
        solve_positions(
            &known(),
            |_, sink| relations.iter().for_each(|r| sink(*r)),
            preparation,
        )
        .unwrap()
    }

    fn assert_close(a: &[Vector2<f64>], b: &[Vector2<f64>]) {
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).norm() <= 1e-10 * (1.0 + y.norm()), "{x} vs {y}");
        }
    }

    #[test]
    fn isotropic_positions_solve_as_scalar_systems_with_the_general_answer() {
        let relations = ring(|k| if k == 3 { 0.0 } else { 1.0 });
        let scalar = solve_ring(&relations, &mut Preparation::new(None));
        assert_close(&scalar, &general(&relations));
        assert_eq!(
            scalar[0],
            Vector2::new(0.5, -1.0),
            "known nodes keep their value"
        );
    }

    #[test]
    fn anisotropic_information_takes_the_general_solve() {
        let mut relations = ring(|_| 1.0);
        relations[2].omega[(1, 1)] = 7.0;
        relations[4].omega[(0, 1)] = 0.5;
        relations[4].omega[(1, 0)] = 0.5;
        assert!(isotropic(&relations[2].omega).is_none());
        let x = solve_ring(&relations, &mut Preparation::new(None));
        assert_close(&x, &general(&relations));
    }

    fn factorizations(preparation: &Preparation<'_>) -> usize {
        preparation.prepared.as_ref().unwrap().factorizations
    }

    #[test]
    fn a_multiple_of_the_factored_matrix_reuses_its_factorization() {
        let mut preparation = Preparation::new(None);
        let first = ring(|_| 1.0);
        solve_ring(&first, &mut preparation);
        assert_eq!(factorizations(&preparation), 1);
        // Three times the weights, said so: the same factorization, the new system's solution.
        let second = ring(|_| 3.0);
        preparation.next_is_multiple(3.0);
        let x = solve_ring(&second, &mut preparation);
        assert_eq!(factorizations(&preparation), 1);
        assert_close(&x, &general(&second));
        // Not said: factored anew (the hint holds for one solve only).
        let third = ring(|k| 1.0 + k as f64);
        let x = solve_ring(&third, &mut preparation);
        assert_eq!(factorizations(&preparation), 2);
        assert_close(&x, &general(&third));
        // A hint for a solve of another block size is ignored: the anisotropic 2 × 2 system.
        let mut fourth = ring(|_| 1.0);
        fourth[2].omega[(1, 1)] = 7.0;
        preparation.next_is_multiple(2.0);
        let x = solve_ring(&fourth, &mut preparation);
        assert_close(&x, &general(&fourth));
        // Nor is a hint that is no multiple.
        preparation.next_is_multiple(-1.0);
        assert_eq!(preparation.multiple, None);
    }

    #[test]
    fn on_the_optimizers_symbolic_factor_the_system_is_assembled_in_place() {
        use graphopt_core::solver::SupernodalChoice;
        // The ring's unknowns 1..=5 as blocks 0..=4 of a 3 × 3-block system, as the optimizer
        // would have analyzed it (node 0 is known: outside the order).
        let mut adj = vec![Vec::new(); 5];
        for &(i, j) in &[(1, 2), (2, 3), (3, 4), (4, 5), (1, 4), (2, 5)] {
            let (a, b): (usize, usize) = (i - 1, j - 1);
            adj[a.max(b)].push(a.min(b));
        }
        let mut pattern = BlockPattern::from_block_adjacency(vec![3; 5], adj).unwrap();
        pattern.ordered = true;
        let mut solver = SparseCholesky::new(SupernodalChoice::Block);
        solver.analyze(&pattern).unwrap();
        let symbolic = solver.block_symbolic().expect("a block factor");
        let rank: Vec<u32> = (0..6)
            .map(|v| if v == 0 { u32::MAX } else { v - 1 })
            .collect();
        let analysis = Analysis {
            rank: &rank,
            block_symbolic: Some(&symbolic),
        };
        for relations in [ring(|_| 1.0), {
            let mut r = ring(|k| 1.0 + k as f64);
            r[4].omega[(0, 1)] = 0.5;
            r[4].omega[(1, 0)] = 0.5;
            r
        }] {
            let mut preparation = Preparation::new(Some(&analysis));
            let x = solve_ring(&relations, &mut preparation);
            assert!(matches!(
                preparation.prepared.as_ref().unwrap().factor,
                Factor::Shared(_)
            ));
            assert_close(&x, &general(&relations));
        }
    }
}
