//! Block-sparse Cholesky `H = L Lᵀ` with dense `d × d` blocks, for very sparse factors.
//!
//! On 2D pose graphs `L` has a handful of 3 × 3 blocks per block column (Intel: 9 scalar
//! entries per column). There faer's scalar simplicial factorization spends its time finding
//! the pattern of every row again at each factorization, and the supernodal one dispatching
//! tiny dense kernels; neither is near the few hundred thousand multiply-adds the factor
//! needs. This factor is computed once symbolically on the *block* graph: the pattern of `L`
//! in blocks, where each entry of `H` goes, and, for every block column, the target of each
//! of its outer-product updates. A numeric factorization is then a fixed sequence of small
//! dense operations with no search (right-looking, column by column).
//!
//! It is used by [`SparseCholesky`](super::SparseCholesky) for patterns already in a
//! fill-reducing order whose factor is sparse (see [`super::BLOCK_FACTOR_BLOCKS_PER_COLUMN`]).

use std::sync::Arc;

use crate::error::SolverError;
use nalgebra::SMatrix;

use crate::structure::BlockPattern;

/// The block-level symbolic factor: which blocks `L` has and where each outer-product update
/// goes. It depends on the block graph of `H` and its order only, not on the blocks'
/// dimensions, so systems over the same graph with other block sizes share it: the global
/// start's 1 × 1 and 2 × 2 systems (2D) or 3 × 3 ones (3D) beside the optimizer's 3 × 3 or
/// 6 × 6 ([`SparseCholesky::analyze_sharing`](super::SparseCholesky::analyze_sharing)).
#[derive(Debug)]
pub struct BlockSymbolic {
    /// The upper block pattern of `H` it was computed for (what a sharing system must have).
    h_col_ptr: Vec<usize>,
    h_row_idx: Vec<usize>,
    /// Blocks of `L` by block column: `rows[col_ptr[j]]` is the diagonal `j`, then the
    /// off-diagonal block rows in increasing order.
    col_ptr: Vec<usize>,
    rows: Vec<usize>,
    /// Per block column `j`, for every pair `(a, b)` of its off-diagonal blocks with `a ≤ b`
    /// (in that order), the block of `L` that `L_bj L_ajᵀ` updates; `update_ptr[j]` starts
    /// column `j`'s list.
    update_ptr: Vec<usize>,
    update_target: Vec<u32>,
    /// For every block of `H` (by its index in `h_row_idx`), the index in `rows` of the block
    /// of `L` it initializes: block `(I, J)`, `I ≤ J`, of `H` is block `(J, I)` of `L`. It does
    /// not depend on the block dimensions, so every system sharing this factor places its
    /// entries without a search.
    h_in_l: Vec<u32>,
}

impl BlockSymbolic {
    /// Whether `pattern` has the block graph (in the same order) this was computed for.
    pub fn fits(&self, pattern: &BlockPattern) -> bool {
        pattern.block_col_ptr == self.h_col_ptr && pattern.block_row_idx == self.h_row_idx
    }

    /// The block upper pattern of `H` this was computed for, compressed by column (as
    /// [`BlockPattern::block_col_ptr`] and [`BlockPattern::block_row_idx`]): what a system
    /// over the same block graph is checked against before it shares this factor (a
    /// [`BlockSystem`] assembled on it).
    pub fn block_pattern(&self) -> (&[usize], &[usize]) {
        (&self.h_col_ptr, &self.h_row_idx)
    }

    /// Scalar entries of `L` (whole diagonal blocks) for these block dimensions.
    pub(crate) fn nnz(&self, dim: &[usize]) -> usize {
        (0..self.col_ptr.len() - 1)
            .map(|j| {
                let rows: usize = self.rows[self.col_ptr[j]..self.col_ptr[j + 1]]
                    .iter()
                    .map(|&i| dim[i])
                    .sum();
                rows * dim[j]
            })
            .sum()
    }
}

/// The symbolic and numeric block factor.
///
/// Block column `j` of `L` is stored as one dense column-major panel of `panel_rows[j] × dim[j]`
/// values: the diagonal block's rows first, then each off-diagonal block's rows.
pub(crate) struct BlockFactor {
    /// Dimension and first scalar index of each block (empty when they share one dimension,
    /// `uniform`: block `j` then starts at `D j`).
    dim: Vec<usize>,
    start: Vec<usize>,
    /// The blocks of `L` and the targets of the updates.
    sym: Arc<BlockSymbolic>,
    /// First row of each block within its column's panel (empty when `uniform`: block `p` of
    /// column `j` starts at row `D (p − col_ptr[j])`).
    row_in_panel: Vec<usize>,
    /// Offset of each panel in `values`, and its number of rows (empty when `uniform`: panel
    /// `j` starts at `D² col_ptr[j]` and has `D (col_ptr[j + 1] − col_ptr[j])` rows).
    panel_base: Vec<usize>,
    panel_rows: Vec<usize>,
    /// Position in `values` of each entry of `H`'s upper value array, as `u32`: half the fresh
    /// memory of `usize` (each new page costs a fault; parking-garage's start 65 of them), and
    /// a factor this sparse never nears 2³² entries (`block_factor_fits` keeps larger ones away).
    scatter: Vec<u32>,
    values: Vec<f64>,
    /// The common dimension of all blocks, if they share one of 1, 2, 3 or 6: then the dense
    /// kernels are compiled for it (fully unrolled) and the layout is arithmetic.
    uniform: Option<usize>,
}

impl BlockSymbolic {
    /// The update targets of the block factor `(col_ptr, rows)` of `pattern` (in its order).
    fn new(
        pattern: &BlockPattern,
        col_ptr: Vec<usize>,
        rows: Vec<usize>,
    ) -> Result<Self, SolverError> {
        let nb = pattern.num_blocks();
        for j in 0..nb {
            if rows[col_ptr[j]] != j {
                return Err(SolverError::Factorization(
                    "block factor: diagonal not first in its column".into(),
                ));
            }
        }
        let missing = || SolverError::Factorization("block factor: block missing from L".into());
        // The targets of column j's updates: for its off-diagonal blocks a ≤ b, the position
        // of row b in column a. They are found target column by target column: column a's
        // rows are scattered into a dense map once, and every column j with a block in row a
        // (L's row structure, the transpose of the column lists) reads its targets from it,
        // one lookup per pair. A binary search per pair cost as much as one numeric
        // factorization (2D worlds: 21-31 % of an optimization's profile), a forward walk per
        // (j, a) half of that; this a quarter (callgrind, simulated 10,000-pose 2D world, the
        // whole symbolic analysis: 765 M instructions → 337 M → 199 M).
        let offdiag = |j: usize| col_ptr[j + 1] - col_ptr[j] - 1;
        let mut update_ptr = Vec::with_capacity(nb + 1);
        update_ptr.push(0usize);
        for j in 0..nb {
            let k = offdiag(j);
            update_ptr.push(update_ptr[j] + k * (k + 1) / 2);
        }
        let pairs = update_ptr[nb];
        if pairs > u32::MAX as usize || rows.len() > u32::MAX as usize {
            return Err(SolverError::Factorization("block factor: too large".into()));
        }
        // Row structure: for each block row a, the columns j < a holding it and its index
        // among j's off-diagonal blocks.
        let mut row_ptr = vec![0usize; nb + 1];
        for j in 0..nb {
            for &a in &rows[col_ptr[j] + 1..col_ptr[j + 1]] {
                row_ptr[a + 1] += 1;
            }
        }
        for a in 0..nb {
            row_ptr[a + 1] += row_ptr[a];
        }
        let mut fill = row_ptr.clone();
        let mut in_row = vec![(0u32, 0u32); row_ptr[nb]];
        for j in 0..nb {
            for (t, &a) in rows[col_ptr[j] + 1..col_ptr[j + 1]].iter().enumerate() {
                in_row[fill[a]] = (j as u32, t as u32);
                fill[a] += 1;
            }
        }
        let mut update_target = vec![0u32; pairs];
        let mut map = vec![u32::MAX; nb];
        for ia in 0..nb {
            let base = col_ptr[ia];
            for (p, &r) in rows[base..col_ptr[ia + 1]].iter().enumerate() {
                map[r] = (base + p) as u32;
            }
            for &(j, a) in &in_row[row_ptr[ia]..row_ptr[ia + 1]] {
                let (j, a) = (j as usize, a as usize);
                let off = &rows[col_ptr[j] + 1..col_ptr[j + 1]];
                let k = off.len();
                // Pairs (a', b) of column j with a' < a come first: Σ (k − a') of them.
                let o = update_ptr[j] + a * k - a * a.saturating_sub(1) / 2;
                for (t, &ib) in off[a..].iter().enumerate() {
                    let m = map[ib];
                    if m == u32::MAX {
                        return Err(missing());
                    }
                    update_target[o + t] = m;
                }
            }
            for &r in &rows[base..col_ptr[ia + 1]] {
                map[r] = u32::MAX;
            }
        }
        // Block (I, J) of H is found in column I of L by a cursor per column: the columns J
        // of H are visited in increasing order, and so are the rows of every column of L.
        let mut cursor = col_ptr[..nb].to_vec();
        let mut h_in_l = Vec::with_capacity(pattern.block_row_idx.len());
        for jb in 0..nb {
            for &ib in
                &pattern.block_row_idx[pattern.block_col_ptr[jb]..pattern.block_col_ptr[jb + 1]]
            {
                let end = col_ptr[ib + 1];
                let mut q = cursor[ib];
                while q < end && rows[q] < jb {
                    q += 1;
                }
                if q == end || rows[q] != jb {
                    return Err(missing());
                }
                cursor[ib] = q;
                h_in_l.push(q as u32);
            }
        }
        Ok(Self {
            h_col_ptr: pattern.block_col_ptr.clone(),
            h_row_idx: pattern.block_row_idx.clone(),
            col_ptr,
            rows,
            update_ptr,
            update_target,
            h_in_l,
        })
    }
}

impl BlockFactor {
    /// Symbolic analysis of `pattern` in its own (already fill-reducing) block order, given
    /// the block pattern of its factor (`ordering::factor_pattern(pattern, None)`).
    pub(crate) fn new(
        pattern: &BlockPattern,
        (col_ptr, rows): (Vec<usize>, Vec<usize>),
    ) -> Result<Self, SolverError> {
        let sym = BlockSymbolic::new(pattern, col_ptr, rows)?;
        Self::with_symbolic(pattern, Arc::new(sym))
    }

    /// The factor of `pattern` on a block symbolic factor computed for the same block graph
    /// (possibly with other block dimensions): only the layout of the panels and where each
    /// entry of `H` goes are computed, in one pass over `H`'s entries.
    pub(crate) fn with_symbolic(
        pattern: &BlockPattern,
        sym: Arc<BlockSymbolic>,
    ) -> Result<Self, SolverError> {
        if !sym.fits(pattern) {
            return Err(SolverError::Factorization(
                "block factor: the symbolic factor is of another block graph".into(),
            ));
        }
        let nb = pattern.num_blocks();
        let (dim, start) = (&pattern.block_dim, &pattern.block_start);
        // One block dimension with kernels of its own (`factor`, `solve`); any other takes
        // the general path, which reads the stored layout.
        let uniform = dim
            .first()
            .copied()
            .filter(|&d| matches!(d, 1 | 2 | 3 | 6) && dim.iter().all(|&e| e == d));
        let (col_ptr, rows) = (&sym.col_ptr, &sym.rows);
        // With one block dimension the layout is arithmetic ([`Self::panel`]) and is not
        // stored: a third of the start's fresh memory in the factor (M3500: 57 pages).
        let mut row_in_panel = Vec::new();
        let mut panel_base = Vec::new();
        let mut panel_rows = Vec::new();
        let mut len = 0;
        if let Some(d) = uniform {
            len = d * d * rows.len();
        } else {
            row_in_panel.reserve(rows.len());
            panel_base.reserve(nb + 1);
            panel_rows.reserve(nb);
            for j in 0..nb {
                let mut r = 0;
                for &i in &rows[col_ptr[j]..col_ptr[j + 1]] {
                    row_in_panel.push(r);
                    r += dim[i];
                }
                panel_base.push(len);
                panel_rows.push(r);
                len += r * dim[j];
            }
            panel_base.push(len);
        }
        // Where block column `ib`'s panel starts, its rows, and where its block `blk` (an
        // index into `rows`) starts in it.
        let base_of = |ib: usize| uniform.map_or_else(|| panel_base[ib], |d| d * d * col_ptr[ib]);
        let ld_of = |ib: usize| {
            uniform.map_or_else(|| panel_rows[ib], |d| d * (col_ptr[ib + 1] - col_ptr[ib]))
        };
        let row_of = |blk: usize, ib: usize| {
            uniform.map_or_else(|| row_in_panel[blk], |d| d * (blk - col_ptr[ib]))
        };
        if u32::try_from(len).is_err() {
            return Err(SolverError::Factorization(
                "block factor: 2^32 entries or more (the supernodal factorization applies)".into(),
            ));
        }
        // H's upper entry (r, c), r ≤ c, in blocks (I, J), I ≤ J, is L's lower entry (c, r):
        // block (J, I), local row c − start(J), local column r − start(I). The pattern holds,
        // in every scalar column of block column J, the rows of its blocks I in increasing
        // order, the diagonal block's up to the diagonal (`BlockPattern`'s layout): block by
        // block, each entry's place in H's value array is known without walking the rows
        // (a quarter of the cost per entry, and the 1 × 1 and 2 × 2 systems of the start have
        // few entries per block).
        let mut scatter = vec![0u32; pattern.nnz()];
        let layout =
            || SolverError::Factorization("block factor: pattern not in block layout".into());
        for jb in 0..nb {
            let (h0, h1) = (pattern.block_col_ptr[jb], pattern.block_col_ptr[jb + 1]);
            let (dj, sj) = (dim[jb], start[jb]);
            let mut above = 0;
            for (&ib, &blk) in pattern.block_row_idx[h0..h1]
                .iter()
                .zip(&sym.h_in_l[h0..h1])
            {
                let dest = base_of(ib) + row_of(blk as usize, ib);
                let ld = ld_of(ib);
                for lc in 0..dj {
                    let rows = if ib == jb { lc + 1 } else { dim[ib] };
                    let p0 = pattern.col_ptr[sj + lc] + above;
                    let (s, d) = (&mut scatter[p0..p0 + rows], dest + lc);
                    for (lr, q) in s.iter_mut().enumerate() {
                        // Below `len`, checked above.
                        *q = (d + lr * ld) as u32;
                    }
                }
                above += dim[ib];
            }
            // Each column holds exactly those rows.
            for lc in 0..dj {
                if pattern.col_ptr[sj + lc + 1] - pattern.col_ptr[sj + lc] != above - dj + lc + 1 {
                    return Err(layout());
                }
            }
        }
        let (dim, start) = if uniform.is_some() {
            (Vec::new(), Vec::new())
        } else {
            (dim.clone(), start.clone())
        };
        Ok(Self {
            dim,
            start,
            sym,
            row_in_panel,
            panel_base,
            panel_rows,
            scatter,
            values: vec![0.0; len],
            uniform,
        })
    }

    /// The block symbolic factor, to share with systems of the same block graph.
    pub(crate) fn symbolic(&self) -> &Arc<BlockSymbolic> {
        &self.sym
    }

    /// Scalar entries stored for `L` (whole diagonal blocks).
    pub(crate) fn len(&self) -> usize {
        self.values.len()
    }

    /// Factors the matrix with upper values `a` (in the analyzed pattern). A pivot at or below
    /// `epsilon`, or not finite, means `H` is not positive definite there.
    pub(crate) fn factor(&mut self, a: &[f64], epsilon: f64) -> Result<(), SolverError> {
        self.values.iter_mut().for_each(|v| *v = 0.0);
        for (&q, &v) in self.scatter.iter().zip(a) {
            self.values[q as usize] = v;
        }
        self.factor_in_place(epsilon)
    }

    /// Factors the matrix held in `values` (in `L`'s layout), in place.
    fn factor_in_place(&mut self, epsilon: f64) -> Result<(), SolverError> {
        match self.uniform {
            Some(1) => self.factor_scalar(epsilon),
            Some(2) => self.factor_uniform::<2>(epsilon),
            Some(3) => self.factor_uniform::<3>(epsilon),
            Some(6) => self.factor_uniform::<6>(epsilon),
            _ => self.factor_mixed(epsilon),
        }
    }

    /// [`factor`](Self::factor) when every block is `D × D`: the updates are fixed-size
    /// products on stack copies of the blocks, the diagonal block's factor and the panel's
    /// triangular solve are unrolled for `D`, and a block's row in its panel is `D` times its
    /// place in its column (no lookup; the same operations in the same order as the general
    /// code, so the same bits). For the start's 1 × 1 and 2 × 2 systems the per-block work
    /// is a few flops, and the lookups and calls around it were most of the cost.
    fn factor_uniform<const D: usize>(&mut self, epsilon: f64) -> Result<(), SolverError> {
        let sym = &*self.sym;
        let nb = sym.col_ptr.len() - 1;
        for j in 0..nb {
            let rj = D * (sym.col_ptr[j + 1] - sym.col_ptr[j]);
            let (left, right) = self.values.split_at_mut(D * D * sym.col_ptr[j + 1]);
            let panel = &mut left[D * D * sym.col_ptr[j]..];
            // Inlined with the constant `D`: unrolled.
            dense_llt(panel, rj, D, epsilon).map_err(|c| SolverError::NotPositiveDefinite {
                column: Some(D * j + c),
            })?;
            solve_lower_transpose_right(panel, rj, D);
            let panel = &*panel;
            let (c0, c1) = (sym.col_ptr[j], sym.col_ptr[j + 1]);
            let targets = &sym.update_target[sym.update_ptr[j]..sym.update_ptr[j + 1]];
            let mut u = 0;
            for a in c0 + 1..c1 {
                let ia = sym.rows[a];
                let la = load_block::<D>(panel, rj, D * (a - c0));
                let first_a = sym.col_ptr[ia];
                let base_a = D * D * (first_a - sym.col_ptr[j + 1]);
                let rows_a = D * (sym.col_ptr[ia + 1] - first_a);
                let target = &mut right[base_a..base_a + rows_a * D];
                for b in a..c1 {
                    let lb = load_block::<D>(panel, rj, D * (b - c0));
                    let t0 = D * (targets[u] as usize - first_a);
                    u += 1;
                    for c in 0..D {
                        let col = &mut target[t0 + c * rows_a..][..D];
                        for (r, x) in col.iter_mut().enumerate() {
                            let mut acc = 0.0;
                            for k in 0..D {
                                acc += lb[k][r] * la[k][c];
                            }
                            *x -= acc;
                        }
                    }
                }
            }
        }
        Ok(())
    }

    /// [`factor`](Self::factor) when every block is 1 × 1 (the global start's angle and
    /// position systems): a block of `L` is then one value, stored at its index in the block
    /// rows, and an update is one multiply-subtract at the target the symbolic factor holds.
    /// The same operations in the same order as [`factor_uniform`](Self::factor_uniform)
    /// (the same bits), without its per-block slices and copies: on M3500's start 36 → 9
    /// instructions per update (callgrind).
    fn factor_scalar(&mut self, epsilon: f64) -> Result<(), SolverError> {
        let sym = &*self.sym;
        let nb = sym.col_ptr.len() - 1;
        debug_assert_eq!(self.values.len(), sym.rows.len());
        for j in 0..nb {
            let (c0, c1) = (sym.col_ptr[j], sym.col_ptr[j + 1]);
            let (left, right) = self.values.split_at_mut(c1);
            let column = &mut left[c0..];
            let v = column[0];
            if v.is_nan() || v <= epsilon || v.is_infinite() {
                return Err(SolverError::NotPositiveDefinite { column: Some(j) });
            }
            let d = v.sqrt();
            column[0] = d;
            for x in &mut column[1..] {
                *x /= d;
            }
            let column = &column[1..];
            let mut targets = &sym.update_target[sym.update_ptr[j]..sym.update_ptr[j + 1]];
            for (a, &la) in column.iter().enumerate() {
                // Block a's updates: one per block b ≥ a, their targets consecutive.
                let (here, rest) = targets.split_at(column.len() - a);
                targets = rest;
                for (&lb, &t) in column[a..].iter().zip(here) {
                    // As the general kernel's one-term sum (`0.0 + l_b l_a`): the same bits.
                    let mut acc = 0.0;
                    acc += lb * la;
                    right[t as usize - c1] -= acc;
                }
            }
        }
        Ok(())
    }

    /// [`factor`](Self::factor) for blocks of different dimensions.
    fn factor_mixed(&mut self, epsilon: f64) -> Result<(), SolverError> {
        let nb = self.dim.len();
        for j in 0..nb {
            let (dj, rj) = (self.dim[j], self.panel_rows[j]);
            let (left, right) = self.values.split_at_mut(self.panel_base[j + 1]);
            let panel = &mut left[self.panel_base[j]..];
            dense_llt(panel, rj, dj, epsilon).map_err(|c| SolverError::NotPositiveDefinite {
                column: Some(self.start[j] + c),
            })?;
            // The off-diagonal rows: L_ij ← A_ij L_jj⁻ᵀ.
            solve_lower_transpose_right(panel, rj, dj);
            let panel = &*panel;
            // Outer-product updates of later columns: L_{b,a} −= L_bj L_ajᵀ.
            let (c0, c1) = (self.sym.col_ptr[j], self.sym.col_ptr[j + 1]);
            let mut u = self.sym.update_ptr[j];
            for a in c0 + 1..c1 {
                let ia = self.sym.rows[a];
                let (ra, da) = (self.row_in_panel[a], self.dim[ia]);
                let (base_a, rows_a) = (
                    self.panel_base[ia] - self.panel_base[j + 1],
                    self.panel_rows[ia],
                );
                for b in a..c1 {
                    let (rb, db) = (self.row_in_panel[b], self.dim[self.sym.rows[b]]);
                    let t = self.sym.update_target[u] as usize;
                    u += 1;
                    let t0 = base_a + self.row_in_panel[t];
                    for c in 0..da {
                        let col = &mut right[t0 + c * rows_a..][..db];
                        for k in 0..dj {
                            let l_ak = panel[k * rj + ra + c];
                            let lb = &panel[k * rj + rb..][..db];
                            for (x, &y) in col.iter_mut().zip(lb) {
                                *x -= y * l_ak;
                            }
                        }
                    }
                }
            }
        }
        Ok(())
    }

    /// Overwrites `x` with `(L Lᵀ)⁻¹ x`.
    pub(crate) fn solve(&self, x: &mut [f64]) {
        match self.uniform {
            Some(1) => self.solve_scalar(x),
            Some(2) => self.solve_uniform::<2>(x),
            Some(3) => self.solve_uniform::<3>(x),
            Some(6) => self.solve_uniform::<6>(x),
            _ => self.solve_mixed(x),
        }
    }

    /// [`solve`](Self::solve) when every block is `D × D`.
    fn solve_uniform<const D: usize>(&self, x: &mut [f64]) {
        let sym = &*self.sym;
        let nb = sym.col_ptr.len() - 1;
        let panel_of = |j: usize| {
            let (c0, c1) = (sym.col_ptr[j], sym.col_ptr[j + 1]);
            (D * (c1 - c0), &self.values[D * D * c0..D * D * c1])
        };
        for j in 0..nb {
            let ((rj, panel), s) = (panel_of(j), D * j);
            let mut v = [0.0; D];
            v.copy_from_slice(&x[s..s + D]);
            for c in 0..D {
                v[c] /= panel[c * rj + c];
                for r in c + 1..D {
                    v[r] -= panel[c * rj + r] * v[c];
                }
            }
            x[s..s + D].copy_from_slice(&v);
            // Every block is D × D: block row i starts at D i, and a block's row in its
            // panel is D times its place in the column (no lookups).
            let c0 = self.sym.col_ptr[j];
            for (k, &i) in self.sym.rows[c0 + 1..self.sym.col_ptr[j + 1]]
                .iter()
                .enumerate()
            {
                let (si, ri) = (D * i, D * (k + 1));
                let xi = &mut x[si..si + D];
                for (c, &vc) in v.iter().enumerate() {
                    let col = &panel[c * rj + ri..][..D];
                    for (xr, &l) in xi.iter_mut().zip(col) {
                        *xr -= l * vc;
                    }
                }
            }
        }
        for j in (0..nb).rev() {
            let ((rj, panel), s) = (panel_of(j), D * j);
            let mut v = [0.0; D];
            v.copy_from_slice(&x[s..s + D]);
            let c0 = self.sym.col_ptr[j];
            for (k, &i) in self.sym.rows[c0 + 1..self.sym.col_ptr[j + 1]]
                .iter()
                .enumerate()
            {
                let (si, ri) = (D * i, D * (k + 1));
                let xi = &x[si..si + D];
                for (c, vc) in v.iter_mut().enumerate() {
                    let col = &panel[c * rj + ri..][..D];
                    let mut acc = 0.0;
                    for (&l, &xr) in col.iter().zip(xi) {
                        acc += l * xr;
                    }
                    *vc -= acc;
                }
            }
            for c in (0..D).rev() {
                for r in c + 1..D {
                    v[c] -= panel[c * rj + r] * v[r];
                }
                v[c] /= panel[c * rj + c];
            }
            x[s..s + D].copy_from_slice(&v);
        }
    }

    /// [`solve`](Self::solve) when every block is 1 × 1 ([`factor_scalar`](Self::factor_scalar)'s
    /// layout): the same operations as [`solve_uniform`](Self::solve_uniform), the same bits.
    fn solve_scalar(&self, x: &mut [f64]) {
        let sym = &*self.sym;
        let nb = sym.col_ptr.len() - 1;
        for j in 0..nb {
            let (c0, c1) = (sym.col_ptr[j], sym.col_ptr[j + 1]);
            let v = x[j] / self.values[c0];
            x[j] = v;
            for (&i, &l) in sym.rows[c0 + 1..c1].iter().zip(&self.values[c0 + 1..c1]) {
                x[i] -= l * v;
            }
        }
        for j in (0..nb).rev() {
            let (c0, c1) = (sym.col_ptr[j], sym.col_ptr[j + 1]);
            let mut v = x[j];
            for (&i, &l) in sym.rows[c0 + 1..c1].iter().zip(&self.values[c0 + 1..c1]) {
                // As the general kernel's one-term sum (`0.0 + l x`): the same bits.
                let mut acc = 0.0;
                acc += l * x[i];
                v -= acc;
            }
            x[j] = v / self.values[c0];
        }
    }

    /// [`solve`](Self::solve) for blocks of different dimensions.
    fn solve_mixed(&self, x: &mut [f64]) {
        let nb = self.dim.len();
        // L y = x.
        for j in 0..nb {
            let (dj, rj, s) = (self.dim[j], self.panel_rows[j], self.start[j]);
            let panel = &self.values[self.panel_base[j]..self.panel_base[j + 1]];
            for c in 0..dj {
                let v = x[s + c] / panel[c * rj + c];
                x[s + c] = v;
                for r in c + 1..dj {
                    x[s + r] -= panel[c * rj + r] * v;
                }
            }
            for p in self.sym.col_ptr[j] + 1..self.sym.col_ptr[j + 1] {
                let i = self.sym.rows[p];
                let (si, di, ri) = (self.start[i], self.dim[i], self.row_in_panel[p]);
                for c in 0..dj {
                    let v = x[s + c];
                    for r in 0..di {
                        x[si + r] -= panel[c * rj + ri + r] * v;
                    }
                }
            }
        }
        // Lᵀ z = y.
        for j in (0..nb).rev() {
            let (dj, rj, s) = (self.dim[j], self.panel_rows[j], self.start[j]);
            let panel = &self.values[self.panel_base[j]..self.panel_base[j + 1]];
            for p in self.sym.col_ptr[j] + 1..self.sym.col_ptr[j + 1] {
                let i = self.sym.rows[p];
                let (si, di, ri) = (self.start[i], self.dim[i], self.row_in_panel[p]);
                for c in 0..dj {
                    let mut acc = 0.0;
                    for r in 0..di {
                        acc += panel[c * rj + ri + r] * x[si + r];
                    }
                    x[s + c] -= acc;
                }
            }
            for c in (0..dj).rev() {
                let mut v = x[s + c];
                for r in c + 1..dj {
                    v -= panel[c * rj + r] * x[s + r];
                }
                x[s + c] = v / panel[c * rj + c];
            }
        }
    }
}

/// A symmetric positive-definite system of `d × d` blocks assembled directly in the storage of
/// its block factor, on a block symbolic factor computed for another system of the same block
/// graph (the optimizer's): no pattern of `H`, no values of `H` and no map between the two.
/// The global start's linear solves use it; their fresh memory is what they cost on small
/// problems (each new 4 KiB page a fault of about 3 µs here).
///
/// ```
/// use std::sync::Arc;
/// use graphopt_core::solver::{BlockSystem, SupernodalChoice};
/// use graphopt_core::{BlockPattern, LinearSolver, SparseCholesky};
/// // A chain of three 3 × 3 blocks analyzed once; a 1 × 1 system on the same graph.
/// let mut p = BlockPattern::from_block_adjacency(vec![3; 3], vec![vec![], vec![0], vec![1]]).unwrap();
/// p.ordered = true; // numbered as it is (no ordering of its own)
/// let mut s = SparseCholesky::new(SupernodalChoice::Block);
/// s.analyze(&p).unwrap();
/// let mut h = BlockSystem::new(&s.block_symbolic().unwrap(), 1).unwrap();
/// for (i, j) in [(0, 1), (1, 2)] {
///     h.add(i, i, &[1.0]).unwrap();
///     h.add(j, j, &[1.0]).unwrap();
///     h.add(i, j, &[-1.0]).unwrap();
/// }
/// h.add(0, 0, &[1.0]).unwrap(); // anchors the chain
/// h.factor().unwrap();
/// let mut x = vec![1.0, 0.0, 0.0];
/// h.solve(&mut x).unwrap();
/// assert!((x[2] - 1.0).abs() < 1e-12);
/// ```
pub struct BlockSystem {
    factor: BlockFactor,
    d: usize,
    factored: bool,
}

impl BlockSystem {
    /// A zero system of `d × d` blocks on `symbolic`'s block graph and order; `d` is 1, 2, 3
    /// or 6 (the dimensions with kernels of their own).
    pub fn new(symbolic: &Arc<BlockSymbolic>, d: usize) -> Result<Self, SolverError> {
        if !matches!(d, 1 | 2 | 3 | 6) {
            return Err(SolverError::Factorization(format!(
                "block system: no kernels for {d} x {d} blocks (1, 2, 3 or 6)"
            )));
        }
        let len = d * d * symbolic.rows.len();
        if u32::try_from(len).is_err() {
            return Err(SolverError::Factorization(
                "block factor: 2^32 entries or more (the supernodal factorization applies)".into(),
            ));
        }
        Ok(Self {
            factor: BlockFactor {
                dim: Vec::new(),
                start: Vec::new(),
                sym: Arc::clone(symbolic),
                row_in_panel: Vec::new(),
                panel_base: Vec::new(),
                panel_rows: Vec::new(),
                scatter: Vec::new(),
                values: vec![0.0; len],
                uniform: Some(d),
            },
            d,
            factored: false,
        })
    }

    /// Number of blocks (rows and columns of blocks).
    pub fn num_blocks(&self) -> usize {
        self.factor.sym.col_ptr.len() - 1
    }

    /// The block dimension `d`.
    pub fn block_dim(&self) -> usize {
        self.d
    }

    /// Sets every entry to zero (a factorization is forgotten).
    pub fn clear(&mut self) {
        self.factor.values.iter_mut().for_each(|v| *v = 0.0);
        self.factored = false;
    }

    /// Adds `m` (`d × d`, column-major) to block `(i, j)` of the symmetric matrix, and so `mᵀ`
    /// to block `(j, i)`; on the diagonal (`i = j`) `m` must be symmetric and its upper
    /// triangle is used (as [`BlockPattern`]'s upper values: a product `Jᵀ W J` rounded
    /// asymmetrically then gives the same bits as assembling `H` and factoring it). Fails when the pair is not a block of the factor's pattern (not a
    /// block of the graph the symbolic factor was computed for, nor fill).
    pub fn add(&mut self, i: usize, j: usize, m: &[f64]) -> Result<(), SolverError> {
        let d = self.d;
        if m.len() != d * d {
            return Err(SolverError::Factorization(format!(
                "block system: {} values for a {d} x {d} block",
                m.len()
            )));
        }
        match d {
            1 => self.add_block(i, j, &SMatrix::<f64, 1, 1>::from_column_slice(m)),
            2 => self.add_block(i, j, &SMatrix::<f64, 2, 2>::from_column_slice(m)),
            3 => self.add_block(i, j, &SMatrix::<f64, 3, 3>::from_column_slice(m)),
            _ => self.add_block(i, j, &SMatrix::<f64, 6, 6>::from_column_slice(m)),
        }
    }

    /// [`add`](Self::add) of a fixed-size block (`D` must be the system's block dimension):
    /// unrolled, for assembly loops.
    #[inline]
    pub fn add_block<const D: usize>(
        &mut self,
        i: usize,
        j: usize,
        m: &SMatrix<f64, D, D>,
    ) -> Result<(), SolverError> {
        let sym = &*self.factor.sym;
        let nb = sym.col_ptr.len() - 1;
        if D != self.d || i >= nb || j >= nb {
            return Err(SolverError::Factorization(format!(
                "block system: block ({i}, {j}) of {D} x {D} in a {nb}-block system of {} x {}",
                self.d, self.d
            )));
        }
        // L holds the lower triangle: block (max, min) of H, m or mᵀ.
        let (row, col, transposed) = if i > j { (i, j, false) } else { (j, i, true) };
        let (c0, c1) = (sym.col_ptr[col], sym.col_ptr[col + 1]);
        let p = if row == col {
            c0
        } else {
            match sym.rows[c0 + 1..c1].binary_search(&row) {
                Ok(k) => c0 + 1 + k,
                Err(_) => {
                    return Err(SolverError::Factorization(format!(
                        "block system: block ({i}, {j}) is not in the factor's pattern"
                    )))
                }
            }
        };
        let ld = D * (c1 - c0);
        let base = D * D * c0 + D * (p - c0);
        let values = &mut self.factor.values[base..];
        for c in 0..D {
            let first = if row == col { c } else { 0 };
            let column = &mut values[c * ld..c * ld + D];
            for (r, x) in column.iter_mut().enumerate().skip(first) {
                // Entry (r, c) of L's block (row, col): m[r, c], or m[c, r] when transposed.
                *x += if transposed { m[(c, r)] } else { m[(r, c)] };
            }
        }
        self.factored = false;
        Ok(())
    }

    /// Factors the assembled matrix in place (its values are then the factor's). A pivot at or
    /// below [`PIVOT_TOLERANCE`](super::PIVOT_TOLERANCE) times the largest diagonal entry
    /// fails, as in [`SparseCholesky`](super::SparseCholesky).
    pub fn factor(&mut self) -> Result<(), SolverError> {
        let (d, sym) = (self.d, &*self.factor.sym);
        let mut max_diag = 0.0f64;
        for j in 0..sym.col_ptr.len() - 1 {
            let (c0, c1) = (sym.col_ptr[j], sym.col_ptr[j + 1]);
            let (base, ld) = (d * d * c0, d * (c1 - c0));
            for c in 0..d {
                max_diag = max_diag.max(self.factor.values[base + c * ld + c].abs());
            }
        }
        let epsilon = super::PIVOT_TOLERANCE * max_diag.max(f64::MIN_POSITIVE);
        self.factored = false;
        self.factor.factor_in_place(epsilon)?;
        self.factored = true;
        Ok(())
    }

    /// Overwrites `x` with `H⁻¹ x` (after [`factor`](Self::factor)).
    pub fn solve(&self, x: &mut [f64]) -> Result<(), SolverError> {
        if !self.factored {
            return Err(SolverError::NotFactored);
        }
        if x.len() != self.d * self.num_blocks() {
            return Err(SolverError::Factorization(format!(
                "block system: a right-hand side of {} entries for {} unknowns",
                x.len(),
                self.d * self.num_blocks()
            )));
        }
        self.factor.solve(x);
        Ok(())
    }
}

/// Block `(row0.., 0..D)` of a column-major panel with `ld` rows, as columns.
#[inline(always)]
fn load_block<const D: usize>(panel: &[f64], ld: usize, row0: usize) -> [[f64; D]; D] {
    let mut m = [[0.0; D]; D];
    for (k, col) in m.iter_mut().enumerate() {
        col.copy_from_slice(&panel[k * ld + row0..][..D]);
    }
    m
}

/// In-place Cholesky of the leading `d × d` block of a column-major panel with `ld` rows
/// (lower triangle). Returns the local column of a pivot at or below `epsilon` (or NaN).
#[inline(always)]
fn dense_llt(panel: &mut [f64], ld: usize, d: usize, epsilon: f64) -> Result<(), usize> {
    for c in 0..d {
        let mut v = panel[c * ld + c];
        for k in 0..c {
            v -= panel[k * ld + c] * panel[k * ld + c];
        }
        // NaN fails `v > epsilon` too.
        if v.is_nan() || v <= epsilon || v.is_infinite() {
            return Err(c);
        }
        let v = v.sqrt();
        panel[c * ld + c] = v;
        for r in c + 1..d {
            let mut x = panel[c * ld + r];
            for k in 0..c {
                x -= panel[k * ld + r] * panel[k * ld + c];
            }
            panel[c * ld + r] = x / v;
        }
    }
    Ok(())
}

/// `B ← B L⁻ᵀ` for the rows `d..ld` of the panel, `L` its factored leading `d × d` block.
#[inline(always)]
fn solve_lower_transpose_right(panel: &mut [f64], ld: usize, d: usize) {
    // Column c of X: X_c = (B_c − Σ_{k<c} X_k L_ck) / L_cc.
    for c in 0..d {
        let lcc = panel[c * ld + c];
        for k in 0..c {
            let lck = panel[k * ld + c];
            let (lo, hi) = panel.split_at_mut(c * ld);
            let xk = &lo[k * ld + d..k * ld + ld];
            for (x, &y) in hi[d..ld].iter_mut().zip(xk) {
                *x -= y * lck;
            }
        }
        for x in &mut panel[c * ld + d..c * ld + ld] {
            *x /= lcc;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::{ordering, DenseCholesky};

    /// A random sparse SPD matrix on a random block graph (a chain plus random links), in a
    /// fill-reducing block order, with the given block dimensions.
    fn random_system(dims: &[usize], links: usize, seed: u64) -> (BlockPattern, Vec<f64>) {
        let nb = dims.len();
        let mut state = seed;
        let mut next = move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut adj = vec![Vec::new(); nb];
        for j in 1..nb {
            adj[j].push(j - 1);
        }
        for _ in 0..links {
            let (a, b) = ((next() * nb as f64) as usize, (next() * nb as f64) as usize);
            if a != b {
                adj[a.max(b)].push(a.min(b));
            }
        }
        let p = BlockPattern::from_block_adjacency(dims.to_vec(), adj).unwrap();
        // Reorder the blocks by AMD, as the graph structure does.
        let order = ordering::amd_order(&p).unwrap();
        let mut inv = vec![0; nb];
        for (new, &old) in order.iter().enumerate() {
            inv[old] = new;
        }
        let mut adj = vec![Vec::new(); nb];
        for j in 0..nb {
            for &i in &p.block_row_idx[p.block_col_ptr[j]..p.block_col_ptr[j + 1]] {
                if i != j {
                    adj[inv[i].max(inv[j])].push(inv[i].min(inv[j]));
                }
            }
        }
        let dims = order.iter().map(|&o| dims[o]).collect();
        let mut p = BlockPattern::from_block_adjacency(dims, adj).unwrap();
        p.ordered = true;
        // Values: random off-diagonal entries, a dominant diagonal.
        let mut values: Vec<f64> = (0..p.nnz()).map(|_| next() - 0.5).collect();
        for j in 0..p.dim() {
            values[p.diag_index(j)] = 2.0 + p.dim() as f64 * 0.5;
        }
        (p, values)
    }

    fn check_against_dense(dims: &[usize], links: usize, seed: u64) {
        let (p, values) = random_system(dims, links, seed);
        let mut f = BlockFactor::new(&p, ordering::factor_pattern(&p, None).unwrap()).unwrap();
        f.factor(&values, 1e-12).unwrap();
        let rhs: Vec<f64> = (0..p.dim()).map(|i| (i as f64 * 0.37).sin()).collect();
        let mut x = rhs.clone();
        f.solve(&mut x);
        let h = DenseCholesky::densify(&p, &values);
        let residual = &h * nalgebra::DVector::from_column_slice(&x)
            - nalgebra::DVector::from_column_slice(&rhs);
        assert!(
            residual.norm() < 1e-10,
            "dims {dims:?}: residual {}",
            residual.norm()
        );
    }

    #[test]
    fn solves_like_dense_cholesky_for_every_specialized_dimension() {
        for d in [1, 2, 3, 6] {
            check_against_dense(&[d; 40], 30, d as u64);
        }
        // A dimension without a specialized kernel takes the general path.
        check_against_dense(&[4; 30], 25, 9);
    }

    #[test]
    fn the_scalar_kernels_give_the_bits_of_the_uniform_ones() {
        let (p, values) = random_system(&[1; 80], 120, 11);
        let pattern = ordering::factor_pattern(&p, None).unwrap();
        let mut scalar = BlockFactor::new(&p, pattern.clone()).unwrap();
        let mut uniform = BlockFactor::new(&p, pattern).unwrap();
        scalar.factor(&values, 1e-12).unwrap();
        uniform.factor(&values, 1e-12).unwrap();
        // `factor` took the scalar kernel; redo the other with the generic one.
        uniform.values.iter_mut().for_each(|v| *v = 0.0);
        for (&q, &v) in uniform.scatter.iter().zip(&values) {
            uniform.values[q as usize] = v;
        }
        uniform.factor_uniform::<1>(1e-12).unwrap();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&scalar.values), bits(&uniform.values));
        let rhs: Vec<f64> = (0..80).map(|i| (i as f64 * 0.37).sin()).collect();
        let (mut a, mut b) = (rhs.clone(), rhs);
        scalar.solve(&mut a);
        uniform.solve_uniform::<1>(&mut b);
        assert_eq!(bits(&a), bits(&b));
        // A non-positive pivot is reported at its column.
        let mut bad = values.clone();
        bad[p.diag_index(17)] = -1.0;
        match scalar.factor(&bad, 1e-12) {
            Err(SolverError::NotPositiveDefinite { column: Some(c) }) => assert!(c <= 17),
            other => panic!("expected a non-positive pivot, got {other:?}"),
        }
    }

    #[test]
    fn a_block_system_assembled_in_place_solves_like_dense_cholesky() {
        for d in [1, 2, 3, 6] {
            let (p, values) = random_system(&[d; 30], 40, 20 + d as u64);
            let f = BlockFactor::new(&p, ordering::factor_pattern(&p, None).unwrap()).unwrap();
            let h = DenseCholesky::densify(&p, &values);
            let mut sys = BlockSystem::new(f.symbolic(), d).unwrap();
            assert_eq!((sys.num_blocks(), sys.block_dim()), (30, d));
            let mut x = vec![1.0; 30 * d];
            assert!(matches!(sys.solve(&mut x), Err(SolverError::NotFactored)));
            // Every block of the pattern, each pair added as (J, I) or (I, J) in turn.
            for jb in 0..30 {
                for &ib in &p.block_row_idx[p.block_col_ptr[jb]..p.block_col_ptr[jb + 1]] {
                    let (r, c) = if (ib + jb) % 2 == 0 {
                        (ib, jb)
                    } else {
                        (jb, ib)
                    };
                    let m: Vec<f64> = (0..d * d)
                        .map(|k| h[(r * d + k % d, c * d + k / d)])
                        .collect();
                    sys.add(r, c, &m).unwrap();
                }
            }
            sys.factor().unwrap();
            let rhs: Vec<f64> = (0..30 * d).map(|i| (i as f64 * 0.37).sin()).collect();
            let mut x = rhs.clone();
            sys.solve(&mut x).unwrap();
            let r = &h * nalgebra::DVector::from_column_slice(&x)
                - nalgebra::DVector::from_column_slice(&rhs);
            assert!(r.norm() < 1e-10, "d = {d}: residual {}", r.norm());
            // Cleared, it holds zeros again: no positive pivot.
            sys.clear();
            assert!(sys.factor().is_err());
        }
    }

    #[test]
    fn a_block_system_refuses_what_its_pattern_lacks() {
        let (p, _) = random_system(&[2; 12], 0, 4);
        let f = BlockFactor::new(&p, ordering::factor_pattern(&p, None).unwrap()).unwrap();
        assert!(
            BlockSystem::new(f.symbolic(), 4).is_err(),
            "no 4 x 4 kernels"
        );
        let mut sys = BlockSystem::new(f.symbolic(), 2).unwrap();
        // A chain: blocks 0 and 11 are neither neighbours nor fill.
        let (a, b) = (p.block_row_idx[p.block_col_ptr[1]], 1);
        assert!(sys.add(a, b, &[1.0; 4]).is_ok());
        let far = (0..12)
            .find(|&k| {
                f.sym.rows[f.sym.col_ptr[0]..f.sym.col_ptr[1]]
                    .binary_search(&k)
                    .is_err()
            })
            .unwrap();
        assert!(sys.add(0, far, &[1.0; 4]).is_err());
        assert!(sys.add(0, 12, &[1.0; 4]).is_err(), "out of range");
        assert!(sys.add(0, 0, &[1.0; 3]).is_err(), "wrong block size");
    }

    #[test]
    fn solves_like_dense_cholesky_with_mixed_block_sizes() {
        // Poses and landmarks of 2D SLAM: 3 and 2.
        let dims: Vec<usize> = (0..60).map(|i| if i % 3 == 0 { 2 } else { 3 }).collect();
        check_against_dense(&dims, 50, 7);
    }

    /// `H⁻¹ 1` through the `LinearSolver` interface.
    fn solve_ones(s: &mut crate::SparseCholesky, p: &BlockPattern, v: &[f64]) -> Vec<f64> {
        use crate::LinearSolver;
        s.factor(p, v).unwrap();
        let mut x = vec![1.0; p.dim()];
        s.solve(&mut x).unwrap();
        x
    }

    #[test]
    fn a_system_of_the_same_block_graph_shares_the_symbolic_factor() {
        use crate::solver::SupernodalChoice;
        use crate::LinearSolver;
        let (p3, _) = random_system(&[3; 40], 60, 7);
        let (p1, v1) = random_system(&[1; 40], 60, 7);
        assert_eq!(p1.block_row_idx, p3.block_row_idx, "the same block graph");
        let mut s3 = crate::SparseCholesky::new(SupernodalChoice::Block);
        s3.analyze(&p3).unwrap();
        let sym = s3
            .block_symbolic()
            .expect("the block factorization was chosen");
        // 1 × 1 blocks on the 3 × 3 system's symbolic factor: the same solution as their own.
        let mut shared = crate::SparseCholesky::new(SupernodalChoice::Block);
        shared.analyze_sharing(&p1, &sym).unwrap();
        assert!(Arc::ptr_eq(&shared.block_symbolic().unwrap(), &sym));
        let mut own = crate::SparseCholesky::new(SupernodalChoice::Block);
        own.analyze(&p1).unwrap();
        let (a, b) = (
            solve_ones(&mut shared, &p1, &v1),
            solve_ones(&mut own, &p1, &v1),
        );
        for (a, b) in a.iter().zip(&b) {
            assert!((a - b).abs() <= 1e-12 * b.abs().max(1.0), "{a} vs {b}");
        }
        // Another block graph does not fit: it is analyzed afresh, and solved right.
        let (q, w) = random_system(&[1; 40], 60, 8);
        assert!(!sym.fits(&q));
        let mut other = crate::SparseCholesky::new(SupernodalChoice::Block);
        other.analyze_sharing(&q, &sym).unwrap();
        assert!(!Arc::ptr_eq(&other.block_symbolic().unwrap(), &sym));
        let x = solve_ones(&mut other, &q, &w);
        let h = DenseCholesky::densify(&q, &w);
        let r = &h * nalgebra::DVector::from_column_slice(&x)
            - nalgebra::DVector::from_element(q.dim(), 1.0);
        assert!(r.norm() < 1e-10);
        // And a factor built on a symbolic factor of another graph is refused.
        assert!(BlockFactor::with_symbolic(&q, Arc::clone(&sym)).is_err());
    }

    #[test]
    fn refactoring_with_new_values_reuses_the_analysis() {
        let (p, mut values) = random_system(&[3; 50], 40, 3);
        let mut f = BlockFactor::new(&p, ordering::factor_pattern(&p, None).unwrap()).unwrap();
        f.factor(&values, 1e-12).unwrap();
        for v in &mut values {
            *v *= 2.0;
        }
        f.factor(&values, 1e-12).unwrap();
        let mut x = vec![1.0; p.dim()];
        f.solve(&mut x);
        let h = DenseCholesky::densify(&p, &values);
        let r = &h * nalgebra::DVector::from_column_slice(&x)
            - nalgebra::DVector::from_element(p.dim(), 1.0);
        assert!(r.norm() < 1e-10);
    }

    #[test]
    fn a_singular_or_indefinite_matrix_is_reported_with_its_column() {
        let (p, mut values) = random_system(&[3; 20], 10, 5);
        // Make scalar column 31 (block 10) negative on the diagonal.
        values[p.diag_index(31)] = -1.0;
        let mut f = BlockFactor::new(&p, ordering::factor_pattern(&p, None).unwrap()).unwrap();
        match f.factor(&values, 1e-12) {
            Err(SolverError::NotPositiveDefinite { column: Some(c) }) => assert!(c <= 31),
            other => panic!("expected a non-positive pivot, got {other:?}"),
        }
        // A NaN never passes as a pivot.
        values[p.diag_index(31)] = f64::NAN;
        assert!(f.factor(&values, 1e-12).is_err());
    }
}
