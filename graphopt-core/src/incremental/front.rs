//! Dense kernels of one frontal matrix: the partial Cholesky that eliminates a supernode.
//!
//! A front of `m` rows eliminates its first `d` columns: `F₁₁ = L₁₁ L₁₁ᵀ`, `L₂₁ = F₂₁ L₁₁⁻ᵀ`,
//! and the update matrix `U = F₂₂ − L₂₁ L₂₁ᵀ` (`s = m − d` rows) goes to the parent. Near the
//! leaves `d` is one vertex (2, 3 or 6 columns) and `s` a few blocks: there plain loops with the
//! dimension fixed at compile time are fastest (no call set-up, the products unroll). At the top
//! of the tree of a closure-dense graph the fronts have hundreds of rows and `d` is a long chain
//! of vertices, and the `O(d² m + d s²)` work is the whole update's cost: there the kernels
//! are faer's blocked ones (cache-blocked, register-tiled `gemm`-class), which run several
//! times faster than the loops once the blocks are a dozen wide (measured, elimination of a
//! whole front: 12 of 100 rows 14 µs against 30, 24 of 200 65 against 213, 100 of 600 1.4 ms
//! against 7.3, 600 of 650 3.9 ms against 23). Row folding ([`fold_rows`]) gains little from
//! the blocked form (24 against 27 µs for 6 rows into a 600 × 6 block column): its inner
//! dimension is the handful of rows.
//!
//! Storage: the panel (`m × d`) and the update matrix (`s × s`) are separate column-major
//! arrays; only their lower triangles are meaningful (the upper parts may hold anything).

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{cholesky_in_place, cholesky_in_place_scratch, LltError};
use faer::linalg::matmul::triangular::{matmul, BlockStructure};
use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::reborrow::{Reborrow, ReborrowMut};
use faer::{Accum, MatMut, MatRef, Par};

/// Panels with at least this many columns are factored by faer (blocked Cholesky of `F₁₁`,
/// blocked triangular solve of `F₂₁`); narrower ones by [`panel_llt`].
pub(crate) const BLOCKED_PANEL_COLUMNS: usize = 12;

/// The update `U − L₂₁ L₂₁ᵀ` goes through faer's blocked triangular product when `L₂₁` has at
/// least this many columns and `U` at least [`BLOCKED_UPDATE_ROWS`] rows.
pub(crate) const BLOCKED_UPDATE_COLUMNS: usize = 8;
/// See [`BLOCKED_UPDATE_COLUMNS`].
pub(crate) const BLOCKED_UPDATE_ROWS: usize = 32;

/// Eliminates the first `d` columns of the front: on return `panel` (`m × d`) holds `L₁₁` and
/// `L₂₁`, and `update` (`s × s`, `s = m − d`, lower triangle) has had `L₂₁ L₂₁ᵀ` subtracted.
/// Returns the local column of the first pivot at or below `epsilon` (or not finite); the
/// front is then garbage.
pub(crate) fn eliminate(
    panel: &mut [f64],
    m: usize,
    d: usize,
    update: &mut [f64],
    epsilon: f64,
) -> Result<(), usize> {
    let s = m - d;
    debug_assert_eq!(panel.len(), m * d);
    debug_assert_eq!(update.len(), s * s);
    if d >= BLOCKED_PANEL_COLUMNS {
        panel_llt_blocked(panel, m, d, epsilon)?;
    } else {
        panel_llt(panel, m, d, epsilon)?;
    }
    if s == 0 {
        return Ok(());
    }
    if d >= BLOCKED_UPDATE_COLUMNS && s >= BLOCKED_UPDATE_ROWS {
        update_lower_blocked(panel, m, d, update);
    } else {
        match d {
            2 => update_lower::<2>(panel, m, s, update),
            3 => update_lower::<3>(panel, m, s, update),
            6 => update_lower::<6>(panel, m, s, update),
            _ => update_lower_dyn(panel, m, d, s, update),
        }
    }
    Ok(())
}

/// Whether a pivot (a diagonal entry before its square root) is acceptable. NaN fails too.
#[inline]
fn pivot_ok(v: f64, epsilon: f64) -> bool {
    v > epsilon && v.is_finite()
}

/// Cholesky of the leading `d × d` block of an `m × d` column-major panel and the solve of
/// the rows below it (`L₂₁ = F₂₁ L₁₁⁻ᵀ`), together, right-looking: each step scales one column
/// and subtracts it from the later ones, contiguous over rows.
pub(crate) fn panel_llt(panel: &mut [f64], m: usize, d: usize, epsilon: f64) -> Result<(), usize> {
    for c in 0..d {
        let v = panel[c * m + c];
        if !pivot_ok(v, epsilon) {
            return Err(c);
        }
        let p = v.sqrt();
        let (left, right) = panel.split_at_mut((c + 1) * m);
        let col = &mut left[c * m + c..];
        col[0] = p;
        let inv = 1.0 / p;
        for x in &mut col[1..] {
            *x *= inv;
        }
        let col = &*col;
        for j in c + 1..d {
            let ljc = col[j - c];
            if ljc == 0.0 {
                continue;
            }
            let dst = &mut right[(j - c - 1) * m + j..(j - c) * m];
            for (x, &l) in dst.iter_mut().zip(&col[j - c..]) {
                *x -= l * ljc;
            }
        }
    }
    Ok(())
}

/// [`panel_llt`] by faer's blocked kernels: Cholesky of `F₁₁` in place, then `L₂₁ᵀ = L₁₁⁻¹ F₂₁ᵀ`.
/// The pivots are checked on the factor's diagonal (`L_cc²` is the pivot the unblocked
/// elimination would have met at column `c`).
pub(crate) fn panel_llt_blocked(
    panel: &mut [f64],
    m: usize,
    d: usize,
    epsilon: f64,
) -> Result<(), usize> {
    let a = MatMut::from_column_major_slice_mut(panel, m, d);
    let (mut l11, l21) = a.split_at_row_mut(d);
    let mut buf = MemBuffer::new(cholesky_in_place_scratch::<f64>(
        d,
        Par::Seq,
        Default::default(),
    ));
    let factored = cholesky_in_place(
        l11.rb_mut(),
        Default::default(),
        Par::Seq,
        MemStack::new(&mut buf),
        Default::default(),
    );
    // faer stops at a non-positive pivot (the columns after it are not factored); the
    // tolerance is ours, checked in column order up to there.
    let done = match factored {
        Ok(_) => d,
        Err(LltError::NonPositivePivot { index }) => index,
    };
    if let Some(c) = (0..done).find(|&c| {
        let l = l11[(c, c)];
        !pivot_ok(l * l, epsilon)
    }) {
        return Err(c);
    }
    if done < d {
        return Err(done);
    }
    solve_lower_triangular_in_place(l11.rb(), l21.transpose_mut(), Par::Seq);
    Ok(())
}

/// `U ← U − L₂₁ L₂₁ᵀ` on the lower triangle of the `s × s` column-major `update`, `L₂₁` the
/// rows below the diagonal block of the `m × D` panel: fixed `D`, so the `D` products of each
/// entry unroll and the loop over rows vectorizes.
pub(crate) fn update_lower<const D: usize>(panel: &[f64], m: usize, s: usize, update: &mut [f64]) {
    for j in 0..s {
        let mut lj = [0.0; D];
        for (t, l) in lj.iter_mut().enumerate() {
            *l = panel[t * m + D + j];
        }
        let cols: [&[f64]; D] = std::array::from_fn(|t| &panel[t * m + D + j..t * m + m]);
        let out = &mut update[j * s + j..(j + 1) * s];
        for (i, x) in out.iter_mut().enumerate() {
            let mut acc = 0.0;
            for t in 0..D {
                acc += cols[t][i] * lj[t];
            }
            *x -= acc;
        }
    }
}

/// [`update_lower`] for any number `d` of factored columns.
pub(crate) fn update_lower_dyn(panel: &[f64], m: usize, d: usize, s: usize, update: &mut [f64]) {
    for j in 0..s {
        let out = &mut update[j * s + j..(j + 1) * s];
        for t in 0..d {
            let l = &panel[t * m + d + j..t * m + m];
            let ljt = l[0];
            for (x, &li) in out.iter_mut().zip(l) {
                *x -= li * ljt;
            }
        }
    }
}

/// [`update_lower`] by faer's blocked triangular product (only the lower triangle of `U` is
/// computed: half the work of a full product).
pub(crate) fn update_lower_blocked(panel: &[f64], m: usize, d: usize, update: &mut [f64]) {
    let s = m - d;
    let l21 = MatRef::from_column_major_slice(panel, m, d).subrows(d, s);
    let u = MatMut::from_column_major_slice_mut(update, s, s);
    matmul(
        u,
        BlockStructure::TriangularLower,
        Accum::Add,
        l21,
        BlockStructure::Rectangular,
        l21.transpose(),
        BlockStructure::Rectangular,
        -1.0,
        Par::Seq,
    );
}

/// `U ← U − G Gᵀ` on the lower triangle of the `s × s` column-major `update`, `G` an `s × k`
/// column-major matrix: blocked at the sizes where [`eliminate`] uses the blocked update.
pub(crate) fn subtract_gram(g: &[f64], s: usize, k: usize, update: &mut [f64]) {
    debug_assert_eq!(g.len(), s * k);
    debug_assert_eq!(update.len(), s * s);
    if s == 0 || k == 0 {
        return;
    }
    if k >= BLOCKED_UPDATE_COLUMNS && s >= BLOCKED_UPDATE_ROWS {
        let g = MatRef::from_column_major_slice(g, s, k);
        matmul(
            MatMut::from_column_major_slice_mut(update, s, s),
            BlockStructure::TriangularLower,
            Accum::Add,
            g,
            BlockStructure::Rectangular,
            g.transpose(),
            BlockStructure::Rectangular,
            -1.0,
            Par::Seq,
        );
    } else {
        for j in 0..s {
            let out = &mut update[j * s + j..(j + 1) * s];
            for t in 0..k {
                let l = &g[t * s + j..(t + 1) * s];
                let ljt = l[0];
                for (x, &li) in out.iter_mut().zip(l) {
                    *x -= li * ljt;
                }
            }
        }
    }
}

/// Buffers of [`fold_rows`], kept between calls: a row update folds into a few hundred
/// columns, and six small allocations per column cost as much as the folding of short ones.
/// Their contents on entry do not matter.
#[derive(Default)]
pub(crate) struct FoldScratch {
    /// `Tᵀ W` (`d × (m − d)`).
    w: Vec<f64>,
    /// The reflectors' parts on the rows (`na × d`).
    vb: Vec<f64>,
    taus: Vec<f64>,
    /// One reflector's part on the rows (`na`).
    v: Vec<f64>,
    /// `T` (`d × d`) and `Vᵀ v` (`d`).
    tm: Vec<f64>,
    vtv: Vec<f64>,
    /// `P = Tᵀ V_Bᵀ` (`d × na`).
    pm: Vec<f64>,
    /// One reflected row of `Lᵀ` (`m`).
    s: Vec<f64>,
}

/// Clears `v` and fills it with `n` zeros (no allocation once it is large enough).
fn zeroed(v: &mut Vec<f64>, n: usize) -> &mut [f64] {
    v.clear();
    v.resize(n, 0.0);
    v
}

/// [`fold_rows`] applies its reflections to the factor's rows below the diagonal block
/// (`m − d` of them) by faer's matrix products when there are at least this many.
pub(crate) const BLOCKED_FOLD_ROWS: usize = 48;

/// Folds `na` rows into a block column of the factor by Householder reflections: the block
/// column is the `m × d` column-major `panel` (`L`'s diagonal block and rows below it; its
/// columns are the rows of `Lᵀ`), the rows the `na × m` row-major `b` laid out like the
/// panel's rows, and `y`, `z` their right-hand sides. On return `[Lᵀ y; B z]` has been
/// multiplied by an orthogonal matrix (so `L Lᵀ + BᵀB` and `L y + Bᵀz` are unchanged), the
/// first `d` columns of `b` are zero, and `L`'s diagonal is positive: `panel` is the
/// factor with the rows added, and `b`, `z` what is left of them for the later columns.
#[allow(clippy::too_many_arguments)]
pub(crate) fn fold_rows(
    panel: &mut [f64],
    m: usize,
    d: usize,
    b: &mut [f64],
    na: usize,
    y: &mut [f64],
    z: &mut [f64],
    scratch: &mut FoldScratch,
) {
    if m - d >= BLOCKED_FOLD_ROWS {
        fold_rows_blocked(panel, m, d, b, na, y, z, scratch);
    } else {
        fold_rows_plain(panel, m, d, b, na, y, z, scratch);
    }
}

/// One Householder reflection: the reflector of entry `alpha` (row `t` of `Lᵀ`) against
/// column `t` of the rows. Returns `(τ, v₀)`, the rows' part of the vector being
/// `b[a][t] / v₀`; `None` when that column is already zero.
#[inline]
fn reflector(alpha: f64, b: &[f64], na: usize, m: usize, t: usize) -> Option<(f64, f64)> {
    let sq: f64 = (0..na).map(|a| b[a * m + t] * b[a * m + t]).sum();
    if sq == 0.0 {
        return None;
    }
    let norm = (alpha * alpha + sq).sqrt();
    let beta = if alpha >= 0.0 { -norm } else { norm };
    Some(((beta - alpha) / beta, alpha - beta))
}

/// [`fold_rows`] one reflection at a time over whole rows (for short columns).
#[allow(clippy::too_many_arguments)]
pub(crate) fn fold_rows_plain(
    panel: &mut [f64],
    m: usize,
    d: usize,
    b: &mut [f64],
    na: usize,
    y: &mut [f64],
    z: &mut [f64],
    scratch: &mut FoldScratch,
) {
    let FoldScratch { v, s, .. } = scratch;
    let v = zeroed(v, na);
    for t in 0..d {
        let Some((tau, v0)) = reflector(panel[t * m + t], b, na, m, t) else {
            continue;
        };
        for (a, va) in v.iter_mut().enumerate() {
            *va = b[a * m + t] / v0;
        }
        s.clear();
        s.extend_from_slice(&panel[t * m + t..(t + 1) * m]);
        for (a, &va) in v.iter().enumerate() {
            for (x, &bb) in s.iter_mut().zip(&b[a * m + t..(a + 1) * m]) {
                *x += va * bb;
            }
        }
        s.iter_mut().for_each(|x| *x *= tau);
        for (x, &sv) in panel[t * m + t..(t + 1) * m].iter_mut().zip(s.iter()) {
            *x -= sv;
        }
        for (a, &va) in v.iter().enumerate() {
            for (x, &sv) in b[a * m + t..(a + 1) * m].iter_mut().zip(s.iter()) {
                *x -= va * sv;
            }
        }
        apply_to_rhs(tau, v, t, y, z);
    }
    positive_diagonal(panel, m, d, y);
}

/// The reflection `(τ, (1, v))` on the right-hand sides (`y[t]` and `z`).
#[inline]
fn apply_to_rhs(tau: f64, v: &[f64], t: usize, y: &mut [f64], z: &mut [f64]) {
    let mut sr = y[t];
    for (&va, &za) in v.iter().zip(z.iter()) {
        sr += va * za;
    }
    sr *= tau;
    y[t] -= sr;
    for (za, &va) in z.iter_mut().zip(v) {
        *za -= va * sr;
    }
}

/// Negates the rows of `Lᵀ` with a negative diagonal (and their right-hand sides): `RᵀR`
/// is unchanged, and `L` is the Cholesky factor.
fn positive_diagonal(panel: &mut [f64], m: usize, d: usize, y: &mut [f64]) {
    for t in 0..d {
        if panel[t * m + t] < 0.0 {
            panel[t * m + t..(t + 1) * m]
                .iter_mut()
                .for_each(|x| *x = -*x);
            y[t] = -y[t];
        }
    }
}

/// [`fold_rows`] with the reflections found on the diagonal block one by one and applied to
/// the rows below it together, in the compact form `Q = I − V T Vᵀ` (LAPACK's `larft`):
/// `X ← X − V Tᵀ (Vᵀ X)`, two matrix products by faer's kernels. `V`'s part on `Lᵀ` is the
/// identity (reflection `t` involves only row `t` of `Lᵀ`), so `Vᵀ X = X_L + V_Bᵀ X_B`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn fold_rows_blocked(
    panel: &mut [f64],
    m: usize,
    d: usize,
    b: &mut [f64],
    na: usize,
    y: &mut [f64],
    z: &mut [f64],
    scratch: &mut FoldScratch,
) {
    let r = m - d;
    let FoldScratch {
        w,
        vb,
        taus,
        v,
        tm,
        vtv,
        pm,
        ..
    } = scratch;
    let vb = zeroed(vb, na * d);
    let taus = zeroed(taus, d);
    let v = zeroed(v, na);
    for t in 0..d {
        let Some((tau, v0)) = reflector(panel[t * m + t], b, na, m, t) else {
            continue;
        };
        taus[t] = tau;
        for (a, va) in v.iter_mut().enumerate() {
            *va = b[a * m + t] / v0;
            vb[a * d + t] = *va;
        }
        // The diagonal block's columns t..d.
        for i in t..d {
            let mut s = panel[t * m + i];
            for (a, &va) in v.iter().enumerate() {
                s += va * b[a * m + i];
            }
            s *= tau;
            panel[t * m + i] -= s;
            for (a, &va) in v.iter().enumerate() {
                b[a * m + i] -= va * s;
            }
        }
        apply_to_rhs(tau, v, t, y, z);
    }
    // T (upper triangular, row-major): T[i][i] = τᵢ, T[0..i, i] = −τᵢ T[0..i, 0..i] Vᵀ vᵢ.
    let tm = zeroed(tm, d * d);
    let vtv = zeroed(vtv, d);
    for i in 0..d {
        tm[i * d + i] = taus[i];
        if taus[i] == 0.0 {
            continue;
        }
        for (l, x) in vtv.iter_mut().enumerate().take(i) {
            *x = (0..na).map(|a| vb[a * d + l] * vb[a * d + i]).sum();
        }
        for j in 0..i {
            let acc: f64 = (j..i).map(|l| tm[j * d + l] * vtv[l]).sum();
            tm[j * d + i] = -taus[i] * acc;
        }
    }
    // Tᵀ W = Tᵀ (X_L + V_Bᵀ X_B) = Tᵀ X_L + P X_B with P = Tᵀ V_Bᵀ (d × na, row-major): no
    // copy of X_L. Into the scratch (d × r, row-major).
    let pm = zeroed(pm, d * na);
    for t in 0..d {
        for a in 0..na {
            pm[t * na + a] = (0..=t).map(|j| tm[j * d + t] * vb[a * d + j]).sum();
        }
    }
    if w.len() < d * r {
        w.resize(d * r, 0.0);
    }
    let w2 = &mut w[..d * r];
    faer::linalg::matmul::matmul(
        MatMut::from_row_major_slice_mut(w2, d, r),
        Accum::Replace,
        MatRef::from_row_major_slice(tm, d, d).transpose(),
        MatRef::from_row_major_slice_with_stride(&panel[d..], d, r, m),
        1.0,
        Par::Seq,
    );
    faer::linalg::matmul::matmul(
        MatMut::from_row_major_slice_mut(w2, d, r),
        Accum::Add,
        MatRef::from_row_major_slice(pm, d, na),
        MatRef::from_row_major_slice(b, na, m).subcols(d, r),
        1.0,
        Par::Seq,
    );
    let vbm = MatRef::from_row_major_slice(vb, na, d);
    // X_L −= W, X_B −= V_B W.
    for t in 0..d {
        for (x, &wv) in panel[t * m + d..(t + 1) * m]
            .iter_mut()
            .zip(&w2[t * r..(t + 1) * r])
        {
            *x -= wv;
        }
    }
    faer::linalg::matmul::matmul(
        MatMut::from_row_major_slice_mut(b, na, m).subcols_mut(d, r),
        Accum::Add,
        vbm,
        MatRef::from_row_major_slice(w2, d, r),
        -1.0,
        Par::Seq,
    );
    positive_diagonal(panel, m, d, y);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic pseudo-random stream in [-1, 1).
    fn rng(seed: u64) -> impl FnMut() -> f64 {
        let mut x = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        }
    }

    /// A random SPD front `B Bᵀ + m I` (`m × m`): its first `d` columns as the panel, its
    /// trailing block as the update matrix (full, column-major).
    fn random_front(m: usize, d: usize, seed: u64) -> (Vec<f64>, Vec<f64>) {
        let mut r = rng(seed);
        let k = m + 3;
        let b: Vec<f64> = (0..m * k).map(|_| r()).collect();
        let f = |i: usize, j: usize| {
            let mut v: f64 = (0..k).map(|t| b[i * k + t] * b[j * k + t]).sum();
            if i == j {
                v += m as f64;
            }
            v
        };
        // The upper triangles are NaN: a kernel that reads them fails the comparisons.
        let g = |i: usize, j: usize| if i < j { f64::NAN } else { f(i, j) };
        let s = m - d;
        let panel = (0..m * d).map(|x| g(x % m, x / m)).collect();
        let update = (0..s * s).map(|x| g(d + x % s, d + x / s)).collect();
        (panel, update)
    }

    fn max_lower_diff(a: &[f64], b: &[f64], rows: usize, cols: usize) -> f64 {
        let mut big = 0.0f64;
        for j in 0..cols {
            for i in j..rows {
                big = big.max((a[j * rows + i] - b[j * rows + i]).abs());
            }
        }
        big
    }

    /// Every kernel path against the plain loops, on fronts small and large, with panels below
    /// and above each cut-off.
    #[test]
    fn blocked_and_unblocked_fronts_agree() {
        for (m, d) in [
            (40, 2),
            (50, 3),
            (70, 6),
            (90, 8),
            (64, 12),
            (300, 24),
            (260, 96),
            (500, 420),
            (130, 130),
        ] {
            let (p0, u0) = random_front(m, d, (m * 31 + d) as u64);
            let s = m - d;
            let (mut pa, mut ua) = (p0.clone(), u0.clone());
            panel_llt(&mut pa, m, d, 1e-12).unwrap();
            update_lower_dyn(&pa, m, d, s, &mut ua);
            let (mut pb, mut ub) = (p0.clone(), u0.clone());
            panel_llt_blocked(&mut pb, m, d, 1e-12).unwrap();
            update_lower_blocked(&pb, m, d, &mut ub);
            let (mut pc, mut uc) = (p0, u0);
            eliminate(&mut pc, m, d, &mut uc, 1e-12).unwrap();
            let scale = m as f64;
            assert!(
                max_lower_diff(&pa, &pb, m, d) < 1e-10 * scale,
                "panel {m}x{d}"
            );
            assert!(
                max_lower_diff(&ua, &ub, s, s) < 1e-10 * scale,
                "update {m}x{d}"
            );
            assert!(
                max_lower_diff(&pa, &pc, m, d) < 1e-10 * scale,
                "panel {m}x{d}"
            );
            assert!(
                max_lower_diff(&ua, &uc, s, s) < 1e-10 * scale,
                "update {m}x{d}"
            );
            // And the result is the factor: L₁₁ L₁₁ᵀ reproduces the input block.
            let (p0, _) = random_front(m, d, (m * 31 + d) as u64);
            for j in 0..d.min(10) {
                for i in j..m {
                    let v: f64 = (0..=j).map(|t| pb[t * m + i] * pb[t * m + j]).sum();
                    assert!(
                        (v - p0[j * m + i]).abs() < 1e-9 * scale,
                        "{m}x{d} ({i},{j})"
                    );
                }
            }
        }
    }

    /// Both paths of `subtract_gram` against each other.
    #[test]
    fn gram_updates_agree() {
        for (s, k) in [(10, 4), (40, 30), (100, 7), (64, 200)] {
            let mut r = rng((s * k) as u64);
            let g: Vec<f64> = (0..s * k).map(|_| r()).collect();
            let u0: Vec<f64> = (0..s * s).map(|_| r()).collect();
            let mut ua = u0.clone();
            subtract_gram(&g, s, k, &mut ua);
            for j in 0..s {
                for i in j..s {
                    let v: f64 = (0..k).map(|t| g[t * s + i] * g[t * s + j]).sum();
                    assert!(
                        (ua[j * s + i] - (u0[j * s + i] - v)).abs() < 1e-10,
                        "{s}x{k}"
                    );
                }
            }
        }
    }

    /// Both ways of folding rows into a block column agree, keep `L Lᵀ + BᵀB` and
    /// `L y + Bᵀ z`, and leave the factor lower triangular with a positive diagonal and the
    /// rows zero on it.
    #[test]
    fn folding_rows_keeps_the_normal_equations() {
        for (m, d, na) in [
            (20, 6, 6),
            (70, 6, 12),
            (300, 6, 6),
            (120, 3, 5),
            (64, 2, 1),
            (200, 12, 9),
        ] {
            let mut r = rng((m * 7 + d * 3 + na) as u64);
            let mut panel: Vec<f64> = (0..m * d).map(|_| r()).collect();
            for t in 0..d {
                panel[t * m + t] = 2.0 + r().abs();
                for i in 0..t {
                    panel[t * m + i] = f64::NAN; // the upper triangle is never read
                }
            }
            let b: Vec<f64> = (0..na * m).map(|_| r()).collect();
            let y: Vec<f64> = (0..d).map(|_| r()).collect();
            let z: Vec<f64> = (0..na).map(|_| r()).collect();
            // Gram matrix of the stacked rows [Lᵀ y; B z], on the lower part of L.
            let gram = |p: &[f64], b: &[f64], y: &[f64], z: &[f64]| {
                let e = |row: usize, i: usize| -> f64 {
                    if row < d {
                        if i == m {
                            y[row]
                        } else if i < row {
                            0.0
                        } else {
                            p[row * m + i]
                        }
                    } else if i == m {
                        z[row - d]
                    } else {
                        b[(row - d) * m + i]
                    }
                };
                let mut g = vec![0.0; (m + 1) * (m + 1)];
                for i in 0..=m {
                    for j in 0..=m {
                        g[i * (m + 1) + j] = (0..d + na).map(|row| e(row, i) * e(row, j)).sum();
                    }
                }
                g
            };
            let g0 = gram(&panel, &b, &y, &z);
            let mut out = Vec::new();
            // A dirty scratch, as between calls.
            let mut scratch = FoldScratch {
                w: vec![f64::NAN; 7],
                v: vec![f64::NAN; 3],
                s: vec![f64::NAN; 5],
                ..Default::default()
            };
            for blocked in [false, true] {
                let (mut p, mut bb, mut yy, mut zz) =
                    (panel.clone(), b.clone(), y.clone(), z.clone());
                if blocked {
                    fold_rows_blocked(&mut p, m, d, &mut bb, na, &mut yy, &mut zz, &mut scratch);
                } else {
                    fold_rows_plain(&mut p, m, d, &mut bb, na, &mut yy, &mut zz, &mut scratch);
                }
                let g1 = gram(&p, &bb, &yy, &zz);
                let worst = g0
                    .iter()
                    .zip(&g1)
                    .fold(0.0f64, |w, (a, b)| w.max((a - b).abs()));
                assert!(
                    worst < 1e-10 * m as f64,
                    "{m}x{d}, {na} rows, blocked {blocked}: {worst:e}"
                );
                for t in 0..d {
                    assert!(p[t * m + t] > 0.0);
                    for a in 0..na {
                        assert!(
                            bb[a * m + t].abs() < 1e-12,
                            "row {a} not zero on column {t}"
                        );
                    }
                }
                out.push((p, bb, yy, zz));
            }
            // The same reflections: the same results, to rounding.
            let (a, b2) = (&out[0], &out[1]);
            let diff = |x: &[f64], y: &[f64]| {
                x.iter()
                    .zip(y)
                    .filter(|(p, _)| !p.is_nan())
                    .fold(0.0f64, |w, (p, q)| w.max((p - q).abs()))
            };
            assert!(
                diff(&a.0, &b2.0) < 1e-10 && diff(&a.1, &b2.1) < 1e-10,
                "{m}x{d}"
            );
            assert!(
                diff(&a.2, &b2.2) < 1e-10 && diff(&a.3, &b2.3) < 1e-10,
                "{m}x{d}"
            );
        }
    }

    /// The fixed-width loops against the general one.
    #[test]
    fn fixed_width_updates_match_the_general_loop() {
        for d in [2, 3, 6] {
            let m = 37 + d;
            let s = m - d;
            let (mut p, u0) = random_front(m, d, d as u64);
            panel_llt(&mut p, m, d, 1e-12).unwrap();
            let mut ua = u0.clone();
            update_lower_dyn(&p, m, d, s, &mut ua);
            let mut ub = u0;
            match d {
                2 => update_lower::<2>(&p, m, s, &mut ub),
                3 => update_lower::<3>(&p, m, s, &mut ub),
                _ => update_lower::<6>(&p, m, s, &mut ub),
            }
            assert!(max_lower_diff(&ua, &ub, s, s) < 1e-12 * m as f64);
        }
    }

    /// An indefinite block is reported at the same column by both panel kernels.
    #[test]
    fn both_panel_kernels_report_the_first_bad_pivot() {
        for (m, d, bad) in [(60, 30, 17), (60, 10, 4), (200, 150, 149), (40, 40, 0)] {
            let (mut p, _) = random_front(m, d, 7);
            // Make column `bad` a combination of the earlier ones minus a bit: its pivot goes
            // negative once those are eliminated.
            for i in 0..m {
                p[bad * m + i] = if bad > 0 { p[(bad - 1) * m + i] } else { 0.0 };
            }
            for j in 0..d {
                let v = if bad > 0 { p[j * m + bad - 1] } else { 0.0 };
                p[j * m + bad] = v;
            }
            p[bad * m + bad] -= 1.0;
            let mut pa = p.clone();
            let mut pb = p;
            assert_eq!(panel_llt(&mut pa, m, d, 1e-12), Err(bad), "{m}x{d}");
            assert_eq!(panel_llt_blocked(&mut pb, m, d, 1e-12), Err(bad), "{m}x{d}");
        }
    }
}
