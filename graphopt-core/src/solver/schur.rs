//! Schur complement on the marginalized vertices (landmarks, BA points).
//!
//! With the kept vertices `c` (cameras, poses) first and the marginalized ones `p` last,
//!
//! ```text
//! H = [ Hcc  W ]      S = Hcc − W V⁻¹ Wᵀ           (reduced camera system)
//!     [ Wᵀ   V ]      S x_c = r_c − W V⁻¹ r_p
//!                     x_p = V⁻¹ (r_p − Wᵀ x_c)
//! ```
//!
//! `V` must be block diagonal: no edge may join two marginalized vertices. `S` has a block
//! entry for every pair of kept vertices that share a marginalized neighbour; its pattern and
//! the map from `H`'s slots are built once in `analyze`. `S` is solved by an inner solver
//! (sparse Cholesky, PCG or dense). LM damping applied to `H` reaches both `S` and `V`.

use super::{LinearSolver, SolverKind};
use crate::error::SolverError;
use crate::structure::BlockPattern;

/// The solver used for the reduced camera system.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SchurInner {
    /// Sparse Cholesky (faer).
    Cholesky,
    /// Block-Jacobi preconditioned conjugate gradients.
    Pcg,
    /// Dense Cholesky.
    Dense,
}

/// One marginalized block and where its `W` blocks live.
#[derive(Clone, Debug)]
struct Point {
    /// First scalar index of the point in `H`.
    start: usize,
    dim: usize,
    /// Camera neighbours: (camera block, offset of the `W` block within each point column).
    cameras: Vec<(usize, usize)>,
    /// Offset of `V` (upper) within each point column.
    v_base: usize,
    /// Offset of the point's `T = W V⁻¹` in `Schur::t_values`: with fixed-size kernels one
    /// `C × P` block per camera, column-major; otherwise row-major, one row per camera row,
    /// `dim` columns.
    t_base: usize,
    /// Index in `Schur::pair_base` of this point's first camera pair.
    pair_start: usize,
}

/// Schur complement solver. Needs marginalized vertices (see `Graph::set_marginalized`);
/// without any it simply delegates to the inner solver.
pub struct Schur {
    inner_kind: SchurInner,
    inner: Box<dyn LinearSolver>,
    /// Largest factor of the reduced system the sparse Cholesky inner solver may build, in
    /// stored entries of `L` (default [`Schur::DEFAULT_FACTOR_LIMIT`]). Above it, `analyze`
    /// switches the inner solver to preconditioned conjugate gradients on the formed `S`
    /// (Ceres' `ITERATIVE_SCHUR` with its `SCHUR_JACOBI` preconditioner: the block diagonal of
    /// `S`), whose memory is that of `S` itself, and says why in the details.
    pub factor_limit: usize,
    /// Why the inner solver was switched to conjugate gradients, if it was.
    switched: Option<String>,
    /// The precision the direct inner solver is built with.
    precision: super::Precision,
    /// Where the kept blocks (cameras) start in `H` and their dimensions: all the solve needs
    /// of `H`'s pattern (a copy of the whole pattern was 8 MB on Ladybug-49, copied per analysis).
    h: KeptBlocks,
    s: BlockPattern,
    points: Vec<Point>,
    /// For each pair `x ≤ y` of each point's cameras `a_x ≤ a_y`, in point order, then by `y`,
    /// then by `x` (pair `(x, y)` at `pair_start + y(y+1)/2 + x`): the offset of block
    /// `(a_x, a_y)` of `S` within each column of block column `a_y`.
    pair_base: Vec<usize>,
    /// With fixed-size kernels (`uniform`): for the same pairs, the index of block
    /// `(a_x, a_y)` in `S`'s `block_row_idx`, i.e. of its `C × C` block in `s_blocks`
    /// (`pair_base` is then left empty).
    pair_block: Vec<u32>,
    /// The points in the order the products visit them: by their first camera (stable), so
    /// that consecutive points add into the same blocks of `S` while those are in cache (on a
    /// 1,000-camera street `s_blocks` is 10 MB): 2.0 s to 1.6 s per forming there. `H` built
    /// by [`Structure`](crate::Structure) already lays its points out in this order, so that
    /// its point columns and `T` are also read front to back; the sort keeps any pattern
    /// right. (Summing each block over its products instead, `S` never leaving the stack, was
    /// 3x slower: the products then read `T` and `W` from all over memory.)
    product_order: Vec<u32>,
    /// The products `Σ_p T_a W_bᵀ` of each block of `S`'s upper pattern, each block a
    /// contiguous column-major `C × C` array (diagonal blocks whole), in `block_row_idx`
    /// order: a product then touches one contiguous run of memory, where `S`'s own columns
    /// would put its `C` columns in `C` places. Subtracted into `s_values` at the end.
    s_blocks: Vec<f64>,
    /// Per block column of `S`: how many camera-pair products land in it (to split the
    /// columns over threads by equal work).
    col_work: Vec<usize>,
    /// Position in `S`'s values of each value of `H`'s kept columns (a prefix of `H`).
    hcc_to_s: Vec<usize>,
    s_values: Vec<f64>,
    /// V⁻¹ of every point, column-major, concatenated (dim² each).
    v_inv: Vec<f64>,
    /// `T = W V⁻¹` of every point, which is all the solve needs besides `V⁻¹`:
    /// `r_c −= T r_p`, then `x_p = V⁻¹ r_p − Tᵀ x_c`.
    t_values: Vec<f64>,
    n_kept: usize,
    factored: bool,
    /// `(camera, point)` dimensions when all kept blocks share one and all points another.
    uniform: Option<(usize, usize)>,
}

impl Schur {
    /// A Schur solver with the given inner solver for the reduced system, with default
    /// settings.
    pub fn new(inner: SchurInner) -> Self {
        Self::with_precision(inner, super::Precision::default())
    }

    /// A Schur solver whose inner solver factors the reduced system in `precision` (the
    /// sparse Cholesky's supernodal factor; the other inner solvers do not use it), so that
    /// the precision asked of the Schur solver reaches the factorization that does the work.
    pub fn with_precision(inner: SchurInner, precision: super::Precision) -> Self {
        let kind = match inner {
            SchurInner::Cholesky => SolverKind::Cholesky,
            SchurInner::Pcg => SolverKind::Pcg,
            SchurInner::Dense => SolverKind::Dense,
        };
        Self {
            inner_kind: inner,
            inner: kind.build_with(precision),
            factor_limit: Self::DEFAULT_FACTOR_LIMIT,
            switched: None,
            precision,
            h: KeptBlocks::default(),
            s: BlockPattern::default(),
            points: Vec::new(),
            pair_base: Vec::new(),
            col_work: Vec::new(),
            pair_block: Vec::new(),
            product_order: Vec::new(),
            s_blocks: Vec::new(),
            hcc_to_s: Vec::new(),
            s_values: Vec::new(),
            v_inv: Vec::new(),
            t_values: Vec::new(),
            n_kept: 0,
            factored: false,
            uniform: None,
        }
    }

    /// The default [`Schur::factor_limit`]: 250 M entries of `L`, 2 GB in `f64` (a reduced
    /// system of 22,000 dense unknowns, e.g. 2,500 cameras that all see each other).
    pub const DEFAULT_FACTOR_LIMIT: usize = 250_000_000;

    /// The pattern of the reduced camera system (after `analyze`).
    pub fn reduced_pattern(&self) -> &BlockPattern {
        &self.s
    }

    /// The inner solver kind.
    pub fn inner_kind(&self) -> SchurInner {
        self.inner_kind
    }
}

impl Default for Schur {
    fn default() -> Self {
        Self::new(SchurInner::Cholesky)
    }
}

/// The kept (not marginalized) blocks of `H`: first scalar of each and its dimension.
#[derive(Clone, Debug, Default)]
struct KeptBlocks {
    block_start: Vec<usize>,
    block_dim: Vec<usize>,
}

/// Inverse of a small SPD matrix given by its upper triangle in `H` layout.
fn invert_block(
    values: &[f64],
    col_offsets: &[usize],
    v_base: usize,
    d: usize,
    out: &mut [f64],
) -> bool {
    let mut m = [0.0f64; 64];
    let mut full = if d <= 8 { None } else { Some(vec![0.0; d * d]) };
    let buf: &mut [f64] = match full.as_mut() {
        Some(f) => f,
        None => &mut m[..d * d],
    };
    for c in 0..d {
        for r in 0..=c {
            let v = values[col_offsets[c] + v_base + r];
            buf[c * d + r] = v;
            buf[r * d + c] = v;
        }
    }
    // In-place Cholesky then inverse via solves (d is tiny: 3 for points).
    let mut l = buf.to_vec();
    for j in 0..d {
        let mut s = l[j * d + j];
        for k in 0..j {
            s -= l[k * d + j] * l[k * d + j];
        }
        if s.is_nan() || s <= 0.0 || !s.is_finite() {
            return false;
        }
        let ljj = s.sqrt();
        l[j * d + j] = ljj;
        for i in j + 1..d {
            let mut s = l[j * d + i];
            for k in 0..j {
                s -= l[k * d + i] * l[k * d + j];
            }
            l[j * d + i] = s / ljj;
        }
    }
    // l[k*d + i] holds L(i, k) for i >= k (column-major lower). Solve L Lᵀ X = I.
    for col in 0..d {
        let mut y = vec![0.0; d];
        for i in 0..d {
            let mut s = if i == col { 1.0 } else { 0.0 };
            for k in 0..i {
                s -= l[k * d + i] * y[k];
            }
            y[i] = s / l[i * d + i];
        }
        for i in (0..d).rev() {
            let mut s = y[i];
            for k in i + 1..d {
                s -= l[i * d + k] * y[k];
            }
            y[i] = s / l[i * d + i];
        }
        out[col * d..(col + 1) * d].copy_from_slice(&y);
    }
    true
}

impl Schur {
    /// `S −= Σ_p W_p V_p⁻¹ W_pᵀ` when every kept block is `C`-dimensional and every point
    /// `P`-dimensional (BAL cameras and points: 9 and 3): fixed-size kernels on the stack.
    ///
    /// Two passes, both split over rayon's threads: `V⁻¹` and `T = W V⁻¹` of every point
    /// (independent per point), then the products `S_ab −= T_a W_bᵀ` (`a ≤ b`), with each
    /// thread owning a range of `S`'s block columns and visiting the points in order. Every
    /// entry of `S` thus receives its terms in point order whatever the number of threads, so
    /// the result is bit-for-bit the same for any thread count.
    fn eliminate_uniform<const C: usize, const P: usize>(
        &mut self,
        pattern: &BlockPattern,
        values: &[f64],
    ) -> Result<(), SolverError> {
        let threads = rayon::current_num_threads().min(self.points.len().max(1));
        // Pass 1: V⁻¹ and T per point, over chunks of points.
        let bounds = split_even(self.points.len(), threads);
        let mut jobs = Vec::with_capacity(threads);
        {
            let (mut vinv, mut t) = (&mut self.v_inv[..], &mut self.t_values[..]);
            for w in bounds.windows(2) {
                let pts = &self.points[w[0]..w[1]];
                let t_len: usize = pts.iter().map(|p| p.cameras.len() * C * P).sum();
                let (v_here, v_rest) = std::mem::take(&mut vinv).split_at_mut(pts.len() * P * P);
                let (t_here, t_rest) = std::mem::take(&mut t).split_at_mut(t_len);
                (vinv, t) = (v_rest, t_rest);
                jobs.push((pts, v_here, t_here));
            }
        }
        let invert = |(pts, vinv, t): (&[Point], &mut [f64], &mut [f64])| {
            // Compiled for AVX2 where present (no fused products here: same bits either way).
            #[cfg(target_arch = "x86_64")]
            if let Some(simd) = pulp::x86::V3::try_new() {
                return simd.vectorize(
                    #[inline(always)]
                    || invert_points::<C, P>(pts, pattern, values, vinv, t),
                );
            }
            invert_points::<C, P>(pts, pattern, values, vinv, t)
        };
        let failed = if threads > 1 {
            use rayon::prelude::*;
            jobs.into_par_iter().map(invert).collect::<Vec<_>>()
        } else {
            jobs.into_iter().map(invert).collect()
        };
        if let Some(column) = failed.into_iter().flatten().next() {
            return Err(SolverError::NotPositiveDefinite {
                column: Some(column),
            });
        }
        // Pass 2: the camera-pair products, over ranges of S's block columns of equal work.
        let splits = split_by_work(&self.col_work, threads);
        let mut jobs = Vec::with_capacity(threads);
        {
            let mut rest = &mut self.s_blocks[..];
            let mut taken = 0;
            for w in splits.windows(2) {
                let end = self.s.block_col_ptr[w[1]];
                let (here, tail) = std::mem::take(&mut rest).split_at_mut((end - taken) * C * C);
                jobs.push((w[0]..w[1], taken, here));
                rest = tail;
                taken = end;
            }
        }
        let (points, pair_block, t_values) = (&self.points, &self.pair_block, &self.t_values);
        let order = &self.product_order;
        let products = |(blocks, offset, out): (std::ops::Range<usize>, usize, &mut [f64])| {
            // The whole loop is inlined into the target-feature context (`vectorize`), so
            // that the AVX2 intrinsics inline too. (The call is written out twice on purpose:
            // a struct of these arguments with an `#[inline(always)]` method, called from the
            // closure, was not inlined there, and the intrinsics became calls: 8x slower.)
            #[cfg(target_arch = "x86_64")]
            if let Some(simd) = pulp::x86::V3::try_new() {
                return simd.vectorize(
                    #[inline(always)]
                    || {
                        pair_products::<C, P>(
                            Kernel::Fma(simd),
                            points,
                            order,
                            pair_block,
                            t_values,
                            pattern,
                            values,
                            blocks,
                            offset,
                            out,
                        )
                    },
                );
            }
            pair_products::<C, P>(
                Kernel::Plain,
                points,
                order,
                pair_block,
                t_values,
                pattern,
                values,
                blocks,
                offset,
                out,
            )
        };
        if threads > 1 {
            use rayon::prelude::*;
            jobs.into_par_iter().for_each(products);
        } else {
            jobs.into_iter().for_each(products);
        }
        // S −= the products, block by block (the upper triangle of diagonal blocks).
        let s = &self.s;
        for b in 0..s.num_blocks() {
            let bstart = s.block_start[b];
            for (pos, id) in (s.block_col_ptr[b]..s.block_col_ptr[b + 1]).enumerate() {
                let diagonal = id + 1 == s.block_col_ptr[b + 1];
                let block = &self.s_blocks[id * C * C..(id + 1) * C * C];
                let (top, rest) = block.split_at(BlockLayout::<C>::Q * C);
                for cb in 0..C {
                    let start = s.col_ptr[bstart + cb] + pos * C;
                    let rows = if diagonal { cb + 1 } else { C };
                    let column = &mut self.s_values[start..start + rows];
                    let q = rows.min(BlockLayout::<C>::Q);
                    for (o, v) in column[..q].iter_mut().zip(&top[cb * BlockLayout::<C>::Q..]) {
                        *o -= v;
                    }
                    for (o, v) in column[q..].iter_mut().zip(rest[cb..].iter().step_by(C)) {
                        *o -= v;
                    }
                }
            }
        }
        Ok(())
    }

    /// [`LinearSolver::solve`] with `C`-dimensional cameras and `P`-dimensional points:
    /// `r_c −= T r_p`, the reduced system, then `x_p = V⁻¹ r_p − Tᵀ x_c`, on fixed-size
    /// arrays.
    fn solve_uniform<const C: usize, const P: usize>(
        &mut self,
        rhs: &mut [f64],
    ) -> Result<(), SolverError> {
        let h = &self.h;
        for p in &self.points {
            let rp: [f64; P] = std::array::from_fn(|k| rhs[p.start + k]);
            let ts = self.t_values[p.t_base..].chunks_exact(C * P);
            for (&(a, _), t) in p.cameras.iter().zip(ts) {
                // T_a r_p on the stack first (reads only), then one subtraction: with the
                // stores to `rhs` between the reads of `T` the products stayed scalar.
                let acc: [f64; C] = std::array::from_fn(|r| {
                    let mut acc = t[r] * rp[0];
                    for k in 1..P {
                        acc += t[k * C + r] * rp[k];
                    }
                    acc
                });
                let rc = &mut rhs[h.block_start[a]..h.block_start[a] + C];
                for (o, acc) in rc.iter_mut().zip(acc) {
                    *o -= acc;
                }
            }
        }
        let (xc, xp) = rhs.split_at_mut(self.n_kept);
        self.inner.solve(xc)?;
        for (p, vinv) in self.points.iter().zip(self.v_inv.chunks_exact(P * P)) {
            let off = p.start - self.n_kept;
            let mut z: [f64; P] = [0.0; P];
            for (k, col) in vinv.chunks_exact(P).enumerate() {
                for (zi, v) in z.iter_mut().zip(col) {
                    *zi += v * xp[off + k];
                }
            }
            let ts = self.t_values[p.t_base..].chunks_exact(C * P);
            for (&(a, _), t) in p.cameras.iter().zip(ts) {
                let x = &xc[h.block_start[a]..h.block_start[a] + C];
                for (r, &xr) in x.iter().enumerate() {
                    for k in 0..P {
                        z[k] -= t[k * C + r] * xr;
                    }
                }
            }
            xp[off..off + P].copy_from_slice(&z);
        }
        if rhs.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(SolverError::NonFinite)
        }
    }

    /// `S −= Σ_p W_p V_p⁻¹ W_pᵀ` for blocks of any dimensions.
    fn eliminate_mixed(
        &mut self,
        pattern: &BlockPattern,
        values: &[f64],
    ) -> Result<(), SolverError> {
        let mut vinv_off = 0;
        let mut pair = 0;
        // Per point: W gathered row-major into `w` (Σ d_a rows × d), then T = W V⁻¹.
        let mut w: Vec<f64> = Vec::new();
        let mut t: Vec<f64> = Vec::new();
        let mut cols = Vec::new();
        let mut row_off = Vec::new();
        for p in &self.points {
            let d = p.dim;
            cols.clear();
            cols.extend((0..d).map(|c| pattern.col_ptr[p.start + c]));
            let vinv = &mut self.v_inv[vinv_off..vinv_off + d * d];
            if !invert_block(values, &cols, p.v_base, d, vinv) {
                return Err(SolverError::NotPositiveDefinite {
                    column: Some(p.start),
                });
            }
            let vinv = &*vinv;
            row_off.clear();
            w.clear();
            for &(a, wb) in &p.cameras {
                row_off.push(w.len() / d);
                for r in 0..pattern.block_dim[a] {
                    for &c in &cols {
                        w.push(values[c + wb + r]);
                    }
                }
            }
            let rows = w.len() / d;
            t.clear();
            t.resize(w.len(), 0.0);
            for r in 0..rows {
                let wr = &w[r * d..(r + 1) * d];
                let tr = &mut t[r * d..(r + 1) * d];
                for (c, out) in tr.iter_mut().enumerate() {
                    let vc = &vinv[c * d..(c + 1) * d];
                    *out = wr.iter().zip(vc).map(|(x, y)| x * y).sum();
                }
            }
            self.t_values[p.t_base..p.t_base + t.len()].copy_from_slice(&t);
            // S_ab −= T_a W_bᵀ for a ≤ b (cameras are listed in increasing block order), in
            // `pair_base`'s order.
            for (y, &(b, _)) in p.cameras.iter().enumerate() {
                let db = pattern.block_dim[b];
                let wbm = &w[row_off[y] * d..(row_off[y] + db) * d];
                for (x, &(a, _)) in p.cameras[..=y].iter().enumerate() {
                    let da = pattern.block_dim[a];
                    let ta = &t[row_off[x] * d..(row_off[x] + da) * d];
                    let base = self.pair_base[pair];
                    pair += 1;
                    let bstart = self.s.block_start[b];
                    for cb in 0..db {
                        let start = self.s.col_ptr[bstart + cb] + base;
                        let rmax = if a == b { cb + 1 } else { da };
                        let wrow = &wbm[cb * d..(cb + 1) * d];
                        let out = &mut self.s_values[start..start + rmax];
                        for (ra, o) in out.iter_mut().enumerate() {
                            let trow = &ta[ra * d..(ra + 1) * d];
                            *o -= trow.iter().zip(wrow).map(|(x, y)| x * y).sum::<f64>();
                        }
                    }
                }
            }
            vinv_off += d * d;
        }
        Ok(())
    }
}

impl LinearSolver for Schur {
    /// `H`'s blocks and column pointers only: the reduced system it builds for its inner
    /// solver has row indices of its own.
    fn reads_scalar_rows(&self) -> bool {
        false
    }
    fn name(&self) -> &str {
        "schur"
    }

    fn details(&self) -> String {
        format!(
            "{} marginalized blocks eliminated; reduced system of {} unknowns: {}{} {}",
            self.points.len(),
            self.s.dim(),
            self.switched
                .as_ref()
                .map(|why| format!("({why}) "))
                .unwrap_or_default(),
            self.inner.name(),
            self.inner.details()
        )
    }

    fn analyze(&mut self, pattern: &BlockPattern) -> Result<(), SolverError> {
        self.h = KeptBlocks {
            block_start: pattern.block_start[..=pattern.num_kept_blocks].to_vec(),
            block_dim: pattern.block_dim[..pattern.num_kept_blocks].to_vec(),
        };
        let nk = pattern.num_kept_blocks;
        let nb = pattern.num_blocks();
        self.n_kept = pattern.block_start[nk];
        // Points, and the camera adjacency they induce.
        let mut adj: Vec<Vec<usize>> = (0..nk)
            .map(|j| {
                let rows =
                    &pattern.block_row_idx[pattern.block_col_ptr[j]..pattern.block_col_ptr[j + 1]];
                rows[..rows.len() - 1].to_vec()
            })
            .collect();
        self.points.clear();
        let mut t_len = 0;
        for j in nk..nb {
            let rows =
                &pattern.block_row_idx[pattern.block_col_ptr[j]..pattern.block_col_ptr[j + 1]];
            let mut cameras = Vec::with_capacity(rows.len() - 1);
            let mut base = 0;
            for &i in &rows[..rows.len() - 1] {
                if i >= nk {
                    return Err(SolverError::Factorization(format!(
                        "Schur complement: marginalized blocks {i} and {j} are connected by an edge; the marginalized part must be block diagonal"
                    )));
                }
                cameras.push((i, base));
                base += pattern.block_dim[i];
            }
            for (x, &(a, _)) in cameras.iter().enumerate() {
                for &(b, _) in &cameras[x + 1..] {
                    adj[b.max(a)].push(a.min(b));
                }
            }
            self.points.push(Point {
                start: pattern.block_start[j],
                dim: pattern.block_dim[j],
                cameras,
                v_base: base,
                t_base: t_len,
                pair_start: 0,
            });
            t_len += base * pattern.block_dim[j];
        }
        let s = BlockPattern::from_block_adjacency(pattern.block_dim[..nk].to_vec(), adj)
            .map_err(|e| SolverError::Factorization(e.to_string()))?;
        let dims = |r: std::ops::Range<usize>| {
            let d = pattern.block_dim.get(r.start).copied();
            d.filter(|&d| pattern.block_dim[r].iter().all(|&e| e == d))
        };
        self.uniform = dims(0..nk).zip(dims(nk..nb));
        let fixed = fixed_kernel(self.uniform);
        // Slots of every camera pair of every point in S.
        self.pair_base.clear();
        self.pair_block.clear();
        self.col_work = vec![0; nk];
        let mut pairs = 0;
        for p in &mut self.points {
            p.pair_start = pairs;
            for (y, &(b, _)) in p.cameras.iter().enumerate() {
                self.col_work[b] += y + 1;
                pairs += y + 1;
                let rows = &s.block_row_idx[s.block_col_ptr[b]..s.block_col_ptr[b + 1]];
                for &(a, _) in &p.cameras[..=y] {
                    let pos = rows.binary_search(&a).expect("pair in S pattern");
                    if fixed {
                        let block = u32::try_from(s.block_col_ptr[b] + pos).map_err(|_| {
                            SolverError::Factorization(
                                "Schur complement: more than 2^32 blocks in the reduced system"
                                    .into(),
                            )
                        })?;
                        self.pair_block.push(block);
                    } else {
                        self.pair_base
                            .push(rows[..pos].iter().map(|&r| s.block_dim[r]).sum());
                    }
                }
            }
        }
        // Only the fixed-size products visit the points in this order.
        self.product_order.clear();
        if fixed {
            self.product_order.extend(0..self.points.len() as u32);
            let first_camera = |i: &u32| self.points[*i as usize].cameras.first().map(|c| c.0);
            self.product_order.sort_by_key(first_camera);
        }
        self.s_blocks = match self.uniform {
            Some((c, _)) if fixed => vec![0.0; s.block_row_idx.len() * c * c],
            _ => Vec::new(),
        };
        // Map H's kept prefix to S.
        self.hcc_to_s = vec![0; pattern.col_ptr[self.n_kept]];
        for j in 0..nk {
            let rows =
                &pattern.block_row_idx[pattern.block_col_ptr[j]..pattern.block_col_ptr[j + 1]];
            for &i in rows {
                let hb = pattern.block_base(i, j).expect("in H");
                let sb = s.block_base(i, j).expect("H pattern within S");
                for c in 0..pattern.block_dim[j] {
                    let col = pattern.block_start[j] + c;
                    let len = if i == j { c + 1 } else { pattern.block_dim[i] };
                    for r in 0..len {
                        self.hcc_to_s[pattern.col_ptr[col] + hb + r] = s.col_ptr[col] + sb + r;
                    }
                }
            }
        }
        self.s_values = vec![0.0; s.nnz()];
        self.v_inv = vec![0.0; self.points.iter().map(|p| p.dim * p.dim).sum()];
        self.t_values = vec![0.0; t_len];
        self.switched = None;
        if self.inner_kind == SchurInner::Cholesky {
            // Only a reduced system that could exceed the limit even dense is measured: the
            // exact size of its factor under the block AMD order the Cholesky would use.
            let n = s.dim() as f64;
            if n * (n + 1.0) / 2.0 > self.factor_limit as f64 {
                let order = super::ordering::amd_order(&s)?;
                let cost = super::ordering::factor_cost(&s, &order)?;
                if cost.nnz > self.factor_limit as f64 {
                    self.switched = Some(format!(
                        "iterative: the factor would hold {:.3e} entries, more than the limit of {:.3e}",
                        cost.nnz, self.factor_limit as f64
                    ));
                }
            }
            let is_pcg = self.inner.name() == "pcg";
            if self.switched.is_some() && !is_pcg {
                self.inner = SolverKind::Pcg.build();
            } else if self.switched.is_none() && is_pcg {
                // A previous, larger topology switched it: back to the direct solver.
                self.inner = SolverKind::Cholesky.build_with(self.precision);
            }
        }
        self.inner.analyze(&s)?;
        self.s = s;
        self.factored = false;
        Ok(())
    }

    fn factor(&mut self, pattern: &BlockPattern, values: &[f64]) -> Result<(), SolverError> {
        self.factored = false;
        self.s_values.iter_mut().for_each(|v| *v = 0.0);
        for (k, &pos) in self.hcc_to_s.iter().enumerate() {
            self.s_values[pos] = values[k];
        }
        match self.uniform {
            Some((9, 3)) => self.eliminate_uniform::<9, 3>(pattern, values)?,
            Some((6, 3)) => self.eliminate_uniform::<6, 3>(pattern, values)?,
            Some((3, 2)) => self.eliminate_uniform::<3, 2>(pattern, values)?,
            _ => self.eliminate_mixed(pattern, values)?,
        }
        self.inner.factor(&self.s, &self.s_values)?;
        self.factored = true;
        Ok(())
    }

    fn solve(&mut self, rhs: &mut [f64]) -> Result<(), SolverError> {
        if !self.factored {
            return Err(SolverError::NotFactored);
        }
        match self.uniform {
            Some((9, 3)) => return self.solve_uniform::<9, 3>(rhs),
            Some((6, 3)) => return self.solve_uniform::<6, 3>(rhs),
            Some((3, 2)) => return self.solve_uniform::<3, 2>(rhs),
            _ => {}
        }
        let h = &self.h;
        // One scratch of the largest point dimension (2 or 3 in practice).
        let mut buf = vec![0.0; self.points.iter().map(|p| p.dim).max().unwrap_or(0)];
        // r_c −= T r_p
        for p in &self.points {
            let d = p.dim;
            let acc = &mut buf[..d];
            acc.copy_from_slice(&rhs[p.start..p.start + d]);
            let mut row = p.t_base;
            for &(a, _) in &p.cameras {
                let (sa, da) = (h.block_start[a], h.block_dim[a]);
                for r in 0..da {
                    let t = &self.t_values[row..row + d];
                    rhs[sa + r] -= t.iter().zip(acc.iter()).map(|(x, y)| x * y).sum::<f64>();
                    row += d;
                }
            }
        }
        let (xc, xp) = rhs.split_at_mut(self.n_kept);
        self.inner.solve(xc)?;
        // x_p = V⁻¹ r_p − Tᵀ x_c
        let mut vinv_off = 0;
        for p in &self.points {
            let d = p.dim;
            let off = p.start - self.n_kept;
            let vinv = &self.v_inv[vinv_off..vinv_off + d * d];
            let z = &mut buf[..d];
            for i in 0..d {
                z[i] = (0..d).map(|k| vinv[k * d + i] * xp[off + k]).sum();
            }
            let mut row = p.t_base;
            for &(a, _) in &p.cameras {
                let (sa, da) = (h.block_start[a], h.block_dim[a]);
                for r in 0..da {
                    let xr = xc[sa + r];
                    for (zk, &t) in z.iter_mut().zip(&self.t_values[row..row + d]) {
                        *zk -= t * xr;
                    }
                    row += d;
                }
            }
            xp[off..off + d].copy_from_slice(z);
            vinv_off += d * d;
        }
        if rhs.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(SolverError::NonFinite)
        }
    }
}

/// `k + 1` boundaries splitting `0..n` into `k` ranges of (nearly) equal length.
fn split_even(n: usize, k: usize) -> Vec<usize> {
    (0..=k).map(|i| i * n / k.max(1)).collect()
}

/// `k + 1` block-column boundaries splitting `0..work.len()` into `k` ranges of about equal
/// total work (some may be empty).
fn split_by_work(work: &[usize], k: usize) -> Vec<usize> {
    let total: usize = work.iter().sum();
    let mut bounds = vec![0];
    let mut acc = 0;
    for (b, &w) in work.iter().enumerate() {
        // Close range i once its share of the work is reached.
        while bounds.len() < k && acc >= total * bounds.len() / k.max(1) && acc > 0 {
            bounds.push(b);
        }
        acc += w;
    }
    while bounds.len() < k {
        bounds.push(work.len());
    }
    bounds.push(work.len());
    bounds
}

/// `V⁻¹` (column-major) and `T = W V⁻¹` (a `C × P` block per camera, column-major) of each
/// point of `points`, into `v_inv` and `t_values` (this run of points' parts of them).
/// Returns the first column of a point whose `V` is not positive definite.
#[inline(always)]
fn invert_points<const C: usize, const P: usize>(
    points: &[Point],
    pattern: &BlockPattern,
    values: &[f64],
    v_inv: &mut [f64],
    t_values: &mut [f64],
) -> Option<usize> {
    let mut t_off = 0;
    for (p, out) in points.iter().zip(v_inv.chunks_exact_mut(P * P)) {
        let cols: [usize; P] = std::array::from_fn(|c| pattern.col_ptr[p.start + c]);
        // V from its upper triangle.
        let mut v = [[0.0; P]; P];
        for (c, &col) in cols.iter().enumerate() {
            for r in 0..=c {
                v[r][c] = values[col + p.v_base + r];
                v[c][r] = v[r][c];
            }
        }
        let Some(inv) = spd_inverse::<P>(&v) else {
            return Some(p.start);
        };
        for (o, column) in out.chunks_exact_mut(P).zip(&inv) {
            o.copy_from_slice(column);
        }
        // W_a (C × P): column k of the point holds camera a's rows at offset wb; column j of
        // T is Σ_k V⁻¹[k][j] W[:, k].
        for &(_, wb) in &p.cameras {
            // W_a's columns copied to the stack and T_a built there: nothing aliases, and
            // the products are whole vectors.
            let w: [[f64; C]; P] = std::array::from_fn(|k| {
                values[cols[k] + wb..cols[k] + wb + C]
                    .try_into()
                    .expect("C rows")
            });
            let mut t = [[0.0; C]; P];
            for (j, tj) in t.iter_mut().enumerate() {
                for (o, &x) in tj.iter_mut().zip(&w[0]) {
                    *o = x * inv[0][j];
                }
                for k in 1..P {
                    for (o, &x) in tj.iter_mut().zip(&w[k]) {
                        *o += x * inv[k][j];
                    }
                }
            }
            for (o, tj) in t_values[t_off..t_off + C * P].chunks_exact_mut(C).zip(&t) {
                o.copy_from_slice(tj);
            }
            t_off += C * P;
        }
    }
    None
}

/// The inverse of a small symmetric positive definite matrix, by Cholesky `V = L Lᵀ` and
/// `V⁻¹ = L⁻ᵀ L⁻¹` on the stack; `None` when a pivot is not positive or a result not finite.
#[inline(always)]
fn spd_inverse<const P: usize>(v: &[[f64; P]; P]) -> Option<[[f64; P]; P]> {
    let mut l = [[0.0; P]; P];
    for j in 0..P {
        let mut d = v[j][j];
        for k in 0..j {
            d -= l[j][k] * l[j][k];
        }
        if !(d > 0.0 && d.is_finite()) {
            return None;
        }
        let ljj = d.sqrt();
        l[j][j] = ljj;
        for i in j + 1..P {
            let mut s = v[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            l[i][j] = s / ljj;
        }
    }
    // M = L⁻¹, lower triangular.
    let mut m = [[0.0; P]; P];
    for j in 0..P {
        m[j][j] = 1.0 / l[j][j];
        for i in j + 1..P {
            let mut s = 0.0;
            for k in j..i {
                s -= l[i][k] * m[k][j];
            }
            m[i][j] = s / l[i][i];
        }
    }
    // V⁻¹ = Mᵀ M.
    let mut inv = [[0.0; P]; P];
    for i in 0..P {
        for j in 0..=i {
            let mut s = 0.0;
            for k in i..P {
                s += m[k][i] * m[k][j];
            }
            inv[i][j] = s;
            inv[j][i] = s;
        }
    }
    inv.iter().flatten().all(|x| x.is_finite()).then_some(inv)
}

/// `T_a W_bᵀ` summed into the `C × C` block `(a, b)` of `out` for every camera pair `a ≤ b`
/// of every point whose block column `b` is in `blocks`; `out` holds the blocks of those
/// block columns, the first being block `first` of `S`'s pattern. `out` is zeroed first.
///
/// Each column of a product is one fixed-size `C`-vector `T_a W_b[cb, :]ᵀ` computed in
/// registers and added once (rather than one pass over the column per point dimension).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn pair_products<const C: usize, const P: usize>(
    kernel: Kernel,
    points: &[Point],
    order: &[u32],
    pair_block: &[u32],
    t_values: &[f64],
    pattern: &BlockPattern,
    values: &[f64],
    blocks: std::ops::Range<usize>,
    first: usize,
    out: &mut [f64],
) {
    out.iter_mut().for_each(|v| *v = 0.0);
    for p in order.iter().map(|&i| &points[i as usize]) {
        let cameras = &p.cameras;
        let y0 = cameras.partition_point(|&(a, _)| a < blocks.start);
        let y1 = cameras.partition_point(|&(a, _)| a < blocks.end);
        if y0 == y1 {
            continue;
        }
        let cols: [usize; P] = std::array::from_fn(|c| pattern.col_ptr[p.start + c]);
        // T of the point's cameras, each C × P by columns: a column of a product is a sum
        // of `P` scaled columns, vectorized over its rows.
        let ts = t_values[p.t_base..p.t_base + y1 * C * P].chunks_exact(C * P);
        for (y, &(_, wb)) in cameras.iter().enumerate().take(y1).skip(y0) {
            // W_b by columns: column k of the point holds camera b's C rows at offset wb.
            let w: [&[f64]; P] = std::array::from_fn(|k| &values[cols[k] + wb..cols[k] + wb + C]);
            let pair0 = p.pair_start + y * (y + 1) / 2;
            for (x, t) in ts.clone().enumerate().take(y + 1) {
                let block = (pair_block[pair0 + x] as usize - first) * C * C;
                let block = &mut out[block..block + C * C];
                // The last pair is camera b with itself: a diagonal block of S, of which
                // only the upper triangle is used.
                kernel.add_block::<C, P>(block, t, &w, x == y);
            }
        }
    }
}

/// The layout of a `C × C` block of `s_blocks`: its first `Q = 4⌊C/4⌋` rows by columns
/// (`Q` entries per column, whole AVX2 vectors), then the other `C − Q` rows by rows
/// (vectors along the row). Every entry of a product then lives in a vector lane: with plain
/// column-major blocks, the last row of a 9 × 9 block took a third of the fused products,
/// one lane each.
struct BlockLayout<const C: usize>;

impl<const C: usize> BlockLayout<C> {
    const Q: usize = C / 4 * 4;
}

/// The kernel of the Schur complement's forming: `block += T Wᵀ` for `C × P` matrices `T`
/// (by columns: `t[k * C + r]`) and `W` (its `P` columns), `block` in [`BlockLayout`].
#[derive(Clone, Copy)]
enum Kernel {
    /// Products and sums as written, in the vector width the build targets (SSE2 on x86-64).
    Plain,
    /// AVX2 with fused multiply-adds, four entries at a time (pulp's runtime detection: chosen
    /// once per process by the processor, never by the thread count, so results stay
    /// independent of it; a fused product rounds once, so they differ from `Plain`'s in the
    /// last bits).
    #[cfg(target_arch = "x86_64")]
    Fma(pulp::x86::V3),
}

impl Kernel {
    /// `block += T Wᵀ`; of a `diagonal` block only the upper triangle is needed (entries
    /// below it may be left unchanged or not).
    #[inline(always)]
    fn add_block<const C: usize, const P: usize>(
        self,
        block: &mut [f64],
        t: &[f64],
        w: &[&[f64]; P],
        diagonal: bool,
    ) {
        match self {
            Self::Plain => add_block_plain::<C, P>(block, t, w, diagonal),
            #[cfg(target_arch = "x86_64")]
            Self::Fma(simd) => add_block_fma::<C, P>(simd, block, t, w, diagonal),
        }
    }
}

/// [`Kernel::add_block`] with products and sums as written: each entry `Σ_k T[r,k] W[c,k]`,
/// then added once.
#[inline(always)]
fn add_block_plain<const C: usize, const P: usize>(
    block: &mut [f64],
    t: &[f64],
    w: &[&[f64]; P],
    diagonal: bool,
) {
    let q = BlockLayout::<C>::Q;
    let entry = |r: usize, c: usize| {
        let mut acc = t[r] * w[0][c];
        for k in 1..P {
            acc += t[k * C + r] * w[k][c];
        }
        acc
    };
    let (top, rest) = block.split_at_mut(q * C);
    for (c, column) in top.chunks_exact_mut(q.max(1)).enumerate().take(C) {
        let rows = if diagonal { (c + 1).min(q) } else { q };
        for (r, o) in column[..rows].iter_mut().enumerate() {
            *o += entry(r, c);
        }
    }
    for (i, row) in rest.chunks_exact_mut(C).enumerate() {
        let r = q + i;
        let c0 = if diagonal { r } else { 0 };
        for (c, o) in row.iter_mut().enumerate().skip(c0) {
            *o += entry(r, c);
        }
    }
}

/// [`Kernel::add_block`] with AVX2 fused multiply-adds: the first `Q` rows four at a time
/// down each column (`T`'s rows in registers for the whole block), the other rows four at a
/// time along the row, the remainder one by one. Each entry is the same chain of fused
/// products over `k` whichever way it is reached.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn add_block_fma<const C: usize, const P: usize>(
    simd: pulp::x86::V3,
    block: &mut [f64],
    t: &[f64],
    w: &[&[f64]; P],
    diagonal: bool,
) {
    use pulp::f64x4;
    let quad = |a: &[f64]| f64x4(a[0], a[1], a[2], a[3]);
    let q = BlockLayout::<C>::Q;
    let (top, rest) = block.split_at_mut(q * C);
    if q > 0 {
        for c in 0..C {
            let column = &mut top[c * q..(c + 1) * q];
            let wc: [f64x4; P] = std::array::from_fn(|k| simd.splat_f64x4(w[k][c]));
            let quads = if diagonal {
                (c / 4 + 1).min(q / 4)
            } else {
                q / 4
            };
            for i in 0..quads {
                let mut s = quad(&column[4 * i..]);
                for (k, wk) in wc.iter().enumerate() {
                    s = simd.mul_add_f64x4(quad(&t[k * C + 4 * i..]), *wk, s);
                }
                column[4 * i..4 * i + 4].copy_from_slice(&[s.0, s.1, s.2, s.3]);
            }
        }
    }
    for (i, row) in rest.chunks_exact_mut(C).enumerate() {
        let r = q + i;
        let tr: [f64x4; P] = std::array::from_fn(|k| simd.splat_f64x4(t[k * C + r]));
        let mut c = if diagonal { r } else { 0 };
        while c + 4 <= C {
            let mut s = quad(&row[c..]);
            for (k, tk) in tr.iter().enumerate() {
                s = simd.mul_add_f64x4(quad(&w[k][c..]), *tk, s);
            }
            row[c..c + 4].copy_from_slice(&[s.0, s.1, s.2, s.3]);
            c += 4;
        }
        while c < C {
            let mut s = row[c];
            for k in 0..P {
                s = t[k * C + r].mul_add(w[k][c], s);
            }
            row[c] = s;
            c += 1;
        }
    }
}

/// Whether `(camera, point)` dimensions have a fixed-size kernel (see `Schur::factor`).
fn fixed_kernel(uniform: Option<(usize, usize)>) -> bool {
    matches!(uniform, Some((9, 3) | (6, 3) | (3, 2)))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Both kernels (the AVX2 one where the processor has it) add `T Wᵀ` at the entries the
    /// block layout says, to rounding, on the three fixed sizes, whole and upper-triangular.
    #[test]
    fn block_kernels_add_the_product_in_the_block_layout() {
        fn check<const C: usize, const P: usize>() {
            let t: Vec<f64> = (0..C * P)
                .map(|i| ((i % C) as f64 - 3.3) * ((i / C) as f64 + 0.7))
                .collect();
            let wcols: Vec<Vec<f64>> = (0..P)
                .map(|k| {
                    (0..C)
                        .map(|c| 1.0 / (k as f64 + 1.3) - 0.1 * c as f64)
                        .collect()
                })
                .collect();
            let w: [&[f64]; P] = std::array::from_fn(|k| &wcols[k][..]);
            let q = BlockLayout::<C>::Q;
            let at = |r: usize, c: usize| {
                if r < q {
                    c * q + r
                } else {
                    q * C + (r - q) * C + c
                }
            };
            let start: Vec<f64> = (0..C * C).map(|i| i as f64 * 0.25).collect();
            let mut kernels = vec![Kernel::Plain];
            #[cfg(target_arch = "x86_64")]
            if let Some(simd) = pulp::x86::V3::try_new() {
                kernels.push(Kernel::Fma(simd));
            }
            for kernel in kernels {
                for diagonal in [false, true] {
                    let mut block = start.clone();
                    #[cfg(target_arch = "x86_64")]
                    if let Kernel::Fma(simd) = kernel {
                        simd.vectorize(|| kernel.add_block::<C, P>(&mut block, &t, &w, diagonal));
                    } else {
                        kernel.add_block::<C, P>(&mut block, &t, &w, diagonal);
                    }
                    #[cfg(not(target_arch = "x86_64"))]
                    kernel.add_block::<C, P>(&mut block, &t, &w, diagonal);
                    for c in 0..C {
                        for r in 0..if diagonal { c + 1 } else { C } {
                            let product: f64 = (0..P).map(|k| t[k * C + r] * wcols[k][c]).sum();
                            let (want, got) = (start[at(r, c)] + product, block[at(r, c)]);
                            assert!(
                                (want - got).abs() <= 1e-13 * want.abs().max(1.0),
                                "C={C} P={P} diagonal={diagonal} ({r},{c}): {got} vs {want}"
                            );
                        }
                    }
                }
            }
        }
        check::<9, 3>();
        check::<6, 3>();
        check::<3, 2>();
    }

    /// The stack inverse of a point's `V` against nalgebra's, and `None` for a matrix that is
    /// not positive definite.
    #[test]
    fn spd_inverse_inverts_and_refuses_indefinite() {
        let v = [[4.0, 1.0, 0.5], [1.0, 3.0, -0.25], [0.5, -0.25, 2.0]];
        let inv = spd_inverse::<3>(&v).unwrap();
        let n = nalgebra::Matrix3::from_fn(|r, c| v[r][c])
            .try_inverse()
            .unwrap();
        for r in 0..3 {
            for c in 0..3 {
                assert!((inv[r][c] - n[(r, c)]).abs() < 1e-15, "{r} {c}");
            }
        }
        assert!(spd_inverse::<2>(&[[1.0, 2.0], [2.0, 1.0]]).is_none());
        assert!(spd_inverse::<2>(&[[0.0, 0.0], [0.0, 1.0]]).is_none());
        assert!(spd_inverse::<2>(&[[f64::NAN, 0.0], [0.0, 1.0]]).is_none());
    }
}
