//! In-place update of the factor by the rows of new edges (no refactorization).
//!
//! When an update only adds edges (nothing is relinearized) and each new edge has at most one
//! vertex that was already in the system, the new system is `H' = [H 0; 0 0] + Σ WₑᵀWₑ`
//! (the new vertices appended last), `Wₑ` a square root of the edge's `JᵀΩJ`. Its factor
//! follows from the old one by orthogonal (Householder) transformations of the rows `Wₑ`
//! into `Lᵀ`, column by column up the elimination tree from the old vertex of each edge (as
//! a QR factor is updated by new rows, iSAM1's approach), carrying the right-hand side along;
//! what is left of the rows at the end is the new vertices' Schur complement, factored
//! densely. The columns on those paths gain the new vertices as rows (the fill); nothing is
//! reordered. Its cost is `O(k m d)` per column on the paths (`k` rows), against the
//! `O(m³)` of eliminating the top of the tree again: at the top of a closure-dense graph
//! (a dense clique of a hundred poses) that is two orders of magnitude less.
//!
//! The update matrices cached at the supernode tops on the paths are not updated here (that
//! would cost `O(k s²)` each): they are marked stale and recomputed from the columns when a
//! later refactorization needs them ([`Incremental::ensure_fresh`]).

use nalgebra::{DMatrix, SymmetricEigen};

use super::{copy_block, front, Column, EdgeRef, Incremental, NONE};
use crate::error::SolverError;

/// The square root rows of one edge's local system, on its free vertices.
struct EdgeRows {
    /// The old vertex (in the system before this update), or `NONE`.
    origin: u32,
    /// `(vertex, offset in the local system's free columns)`.
    vertices: Vec<(u32, usize)>,
    /// `r × w` row-major: `WᵀW = JᵀΩJ` on the free columns.
    w: Vec<f64>,
    /// `r` entries: `Wᵀ z = −JᵀΩe`.
    z: Vec<f64>,
    rank: usize,
    width: usize,
}

impl Incremental {
    /// Whether the edges entering now can update the factor in place: nothing relinearized,
    /// each edge with at most one old vertex, and few new unknowns (their Schur complement
    /// is factored densely). `new` are the vertices that entered the system in this update.
    pub(super) fn can_update_rows(&self, entering: &[EdgeRef], new: &[u32]) -> bool {
        const MAX_NEW_DIMS: usize = 48;
        let new_dims: usize = new.iter().map(|&v| self.dim[v as usize]).sum();
        if new_dims > MAX_NEW_DIMS || self.needs_full || self.active.len() == new.len() {
            return false;
        }
        entering.iter().all(|&er| {
            let old = self.graph.families[er.fam as usize]
                .edge_vertices(er.e as usize)
                .iter()
                .filter(|&&(g, _)| self.is_free(g as usize) && !new.contains(&g))
                .count();
            old <= 1
        })
    }

    /// The square-root rows of an edge's cached local system; `None` when its gradient is
    /// not in the range of its `JᵀΩJ` (then the rows cannot carry it).
    fn edge_rows(&self, er: EdgeRef, new: &[u32]) -> Option<EdgeRows> {
        let fam = &self.graph.families[er.fam as usize];
        let width = fam.jacobian_width();
        let stride = width * width + width;
        let local = &self.cache[er.fam as usize][er.e as usize * stride..][..stride];
        let mut cols = Vec::new();
        let mut vertices = Vec::new();
        let mut origin = NONE;
        let mut off = 0;
        for &(g, _) in fam.edge_vertices(er.e as usize) {
            let d = self.dim[g as usize];
            if self.is_free(g as usize) {
                vertices.push((g, cols.len()));
                cols.extend(off..off + d);
                if !new.contains(&g) {
                    origin = g;
                }
            }
            off += d;
        }
        let wf = cols.len();
        let a = DMatrix::from_fn(wf, wf, |i, j| local[cols[i] * width + cols[j]]);
        let g: Vec<f64> = cols.iter().map(|&c| local[width * width + c]).collect();
        let eig = SymmetricEigen::new(a);
        let lmax = eig.eigenvalues.iter().fold(0.0f64, |m, &l| m.max(l));
        let mut w = Vec::new();
        let mut z = Vec::new();
        for (i, &l) in eig.eigenvalues.iter().enumerate() {
            if l <= 1e-12 * lmax || l <= 0.0 {
                continue;
            }
            let sl = l.sqrt();
            let v = eig.eigenvectors.column(i);
            w.extend(v.iter().map(|x| x * sl));
            let vg: f64 = v.iter().zip(&g).map(|(x, y)| x * y).sum();
            z.push(-vg / sl);
        }
        let rank = z.len();
        // Wᵀz must give back −g.
        let gn = g.iter().map(|x| x * x).sum::<f64>().sqrt();
        let mut res = 0.0f64;
        for c in 0..wf {
            let mut s = g[c];
            for r in 0..rank {
                s += w[r * wf + c] * z[r];
            }
            res = res.max(s.abs());
        }
        if res > 1e-7 * gn + f64::MIN_POSITIVE {
            return None;
        }
        Some(EdgeRows {
            origin,
            vertices,
            w,
            z,
            rank,
            width: wf,
        })
    }

    /// Updates the factor in place by the rows of the entering edges (see the module docs);
    /// `new` (the vertices entering the system) are appended to the elimination order.
    /// Returns the columns changed and new, in elimination order, all marked with `epoch`;
    /// `Ok(None)` when an edge's rows cannot carry its gradient (nothing was changed then).
    /// On an error (the new vertices' block is singular) the factor is left inconsistent and
    /// the caller refactors everything next.
    pub(super) fn update_rows(
        &mut self,
        entering: &[EdgeRef],
        new: &[u32],
        epoch: u32,
    ) -> Result<Option<Vec<u32>>, SolverError> {
        let mut rows = Vec::with_capacity(entering.len());
        for &er in entering {
            match self.edge_rows(er, new) {
                Some(r) => rows.push(r),
                None => return Ok(None),
            }
        }
        // The paths: every ancestor of an old vertex of a new edge.
        let mut path: Vec<u32> = Vec::new();
        for r in &rows {
            let mut v = r.origin;
            while v != NONE && self.mark[v as usize] != epoch {
                self.mark[v as usize] = epoch;
                path.push(v);
                v = self.parent[v as usize];
            }
        }
        path.sort_unstable_by_key(|&v| self.pos[v as usize]);
        for &v in new {
            self.mark[v as usize] = epoch;
        }
        // A run member below the paths keeps its structure while the path columns gain the
        // new rows: it becomes a supernode top of its own.
        if !new.is_empty() {
            for &a in &path {
                for ci in 0..self.children[a as usize].len() {
                    let c = self.children[a as usize][ci] as usize;
                    if self.mark[c] != epoch && !self.cols[c].top {
                        self.refreshed += self.ensure_fresh(c, true) - 1;
                        self.splits += 1;
                    }
                }
            }
        }
        // The work rows: `k × width`, row-major, over the path and new vertices' unknowns.
        let mut woff = std::mem::take(&mut self.rowmap);
        woff.resize(self.dim.len(), NONE);
        let mut width = 0;
        for &v in path.iter().chain(new) {
            woff[v as usize] = width as u32;
            width += self.dim[v as usize];
        }
        let k: usize = rows.iter().map(|r| r.rank).sum();
        let mut wk = vec![0.0; k * width];
        let mut zk = Vec::with_capacity(k);
        let mut row = 0;
        for r in &rows {
            for i in 0..r.rank {
                for &(v, o) in &r.vertices {
                    let d = self.dim[v as usize];
                    let dst = &mut wk[row * width + woff[v as usize] as usize..][..d];
                    dst.copy_from_slice(&r.w[i * r.width + o..][..d]);
                }
                row += 1;
            }
            zk.extend_from_slice(&r.z);
        }
        let new_dims: usize = new.iter().map(|&v| self.dim[v as usize]).sum();
        // Column by column, in elimination order.
        let mut b: Vec<f64> = Vec::new();
        let mut active: Vec<usize> = Vec::new();
        let mut runs: Vec<(usize, usize, usize)> = Vec::new();
        let mut fold_scratch = std::mem::take(&mut self.fold_scratch);
        let mut zs: Vec<f64> = Vec::new();
        for &j in &path {
            let j = j as usize;
            let d = self.dim[j];
            let oj = woff[j] as usize;
            active.clear();
            active.extend((0..k).filter(|&r| wk[r * width + oj..][..d].iter().any(|&x| x != 0.0)));
            let old = std::mem::take(&mut self.cols[j]);
            let old_len = old.panel.len();
            let m0 = old.m;
            let m = m0 + new_dims;
            // The panel with the new vertices' rows (zero) at the end, grown in place: the
            // columns on the paths gain rows at almost every update, and a fresh allocation
            // per column and update cost more than the folding on short columns. A quarter
            // of spare room bounds the reallocations (and the memory they leave unused).
            let mut panel = old.panel;
            if new_dims > 0 {
                if panel.capacity() < m * d {
                    panel.reserve_exact(m * d + m * d / 4 - panel.len());
                }
                panel.resize(m * d, 0.0);
                for c in (1..d).rev() {
                    panel.copy_within(c * m0..(c + 1) * m0, c * m);
                }
                for c in 0..d {
                    panel[c * m + m0..(c + 1) * m].fill(0.0);
                }
            }
            let mut col_rows = old.rows;
            col_rows.extend_from_slice(new);
            let yj = self.doff[j];
            if !active.is_empty() {
                // The row blocks' places in the work rows, as maximal contiguous runs
                // `(work offset, panel row, length)`: the work offsets follow the elimination
                // order, so at the dense top of the tree a column's rows are a few runs.
                runs.clear();
                let mut t = d;
                for &rv in &col_rows {
                    let dr = self.dim[rv as usize];
                    let o = woff[rv as usize] as usize;
                    match runs.last_mut() {
                        Some((ro, rt, len)) if *ro + *len == o && *rt + *len == t => *len += dr,
                        _ => runs.push((o, t, dr)),
                    }
                    t += dr;
                }
                // The active rows, laid out as the panel's rows: this vertex, then its rows.
                let na = active.len();
                // Every entry is written below (the diagonal block, then the runs, which
                // cover the column's rows): no zeroing.
                if b.len() < na * m {
                    b.resize(na * m, 0.0);
                }
                let b = &mut b[..na * m];
                for (ai, &r) in active.iter().enumerate() {
                    let src = &wk[r * width..(r + 1) * width];
                    let dst = &mut b[ai * m..(ai + 1) * m];
                    copy_block(&mut dst[..d], &src[oj..oj + d]);
                    for &(o, t, len) in &runs {
                        dst[t..t + len].copy_from_slice(&src[o..o + len]);
                    }
                }
                zs.clear();
                zs.extend(active.iter().map(|&r| zk[r]));
                front::fold_rows(
                    &mut panel,
                    m,
                    d,
                    b,
                    na,
                    &mut self.y[yj..yj + d],
                    &mut zs,
                    &mut fold_scratch,
                );
                // The rows, what is left of them, back (this vertex's part is eliminated).
                for (ai, &r) in active.iter().enumerate() {
                    let src = &b[ai * m..(ai + 1) * m];
                    let dst = &mut wk[r * width..(r + 1) * width];
                    dst[oj..oj + d].iter_mut().for_each(|x| *x = 0.0);
                    for &(o, t, len) in &runs {
                        dst[o..o + len].copy_from_slice(&src[t..t + len]);
                    }
                    zk[r] = zs[ai];
                }
            }
            self.factor_entries += panel.len();
            self.factor_entries -= old_len;
            let top = old.top;
            if top {
                self.update_entries -= old.update.len();
            }
            if self.parent[j] == NONE {
                if let Some(&n0) = new.first() {
                    self.parent[j] = n0;
                    self.children[n0 as usize].push(j as u32);
                }
            }
            self.cols[j] = Column {
                rows: col_rows,
                m,
                panel,
                update: Vec::new(),
                u: Vec::new(),
                top,
                stale: top,
            };
        }
        // The new vertices: their Schur complement, what is left of the rows on them.
        let mut order = path;
        if !new.is_empty() {
            let n = new_dims;
            let on = woff[new[0] as usize] as usize;
            let mut f = vec![0.0; n * n];
            let mut rhs = vec![0.0; n];
            for r in 0..k {
                let wr = &wk[r * width + on..r * width + on + n];
                for c in 0..n {
                    if wr[c] == 0.0 {
                        continue;
                    }
                    for i in c..n {
                        f[c * n + i] += wr[i] * wr[c];
                    }
                    rhs[c] += wr[c] * zk[r];
                }
            }
            let max_diag = (0..n).fold(0.0f64, |mx, c| mx.max(f[c * n + c].abs()));
            let epsilon = super::PIVOT_TOLERANCE * max_diag.max(f64::MIN_POSITIVE);
            let mut none = Vec::new();
            if let Err(c) = front::eliminate(&mut f, n, n, &mut none, epsilon) {
                self.rowmap = woff;
                for &v in order.iter().chain(new) {
                    self.rowmap[v as usize] = NONE;
                }
                let mut o = 0;
                let mut at = new[0];
                for &v in new {
                    if o + self.dim[v as usize] > c {
                        at = v;
                        break;
                    }
                    o += self.dim[v as usize];
                }
                return Err(SolverError::NotPositiveDefinite {
                    column: Some(at as usize),
                });
            }
            for c in 0..n {
                let col = &f[c * n..(c + 1) * n];
                let yc = rhs[c] / col[c];
                rhs[c] = yc;
                for (x, &l) in rhs[c + 1..].iter_mut().zip(&col[c + 1..]) {
                    *x -= l * yc;
                }
            }
            let mut o = 0;
            for (i, &v) in new.iter().enumerate() {
                let v = v as usize;
                let dv = self.dim[v];
                let mut panel = Vec::with_capacity((n - o) * dv);
                for c in 0..dv {
                    panel.extend_from_slice(&f[(o + c) * n + o..(o + c + 1) * n]);
                }
                self.factor_entries += panel.len();
                self.factor_entries -= self.cols[v].panel.len();
                self.y[self.doff[v]..][..dv].copy_from_slice(&rhs[o..o + dv]);
                self.cols[v] = Column {
                    rows: new[i + 1..].to_vec(),
                    m: n - o,
                    panel,
                    update: Vec::new(),
                    u: Vec::new(),
                    top: i + 1 == new.len(),
                    stale: false,
                };
                self.pos[v] = self.next_pos;
                self.next_pos += 1;
                self.parent[v] = new.get(i + 1).copied().unwrap_or(NONE);
                if let Some(&p) = new.get(i + 1) {
                    self.children[p as usize].push(v as u32);
                }
                o += dv;
            }
            order.extend_from_slice(new);
        }
        for &v in &order {
            woff[v as usize] = NONE;
        }
        self.rowmap = woff;
        self.fold_scratch = fold_scratch;
        Ok(Some(order))
    }

    /// Recomputes the update matrix of top `c` if a row update left it stale (or, with
    /// `force`, computes it: `c` becomes a top), and first those of the stale tops below it
    /// that it is made of (children before parents). Returns how many it computed.
    pub(super) fn ensure_fresh(&mut self, c: usize, force: bool) -> usize {
        if !force && !self.cols[c].stale {
            return 0;
        }
        let mut todo = vec![c];
        let mut post = Vec::new();
        while let Some(x) = todo.pop() {
            post.push(x);
            let mut a = x;
            loop {
                let mut next = None;
                for &ch in &self.children[a] {
                    let col = &self.cols[ch as usize];
                    if !col.top {
                        next = Some(ch as usize);
                    } else if col.stale {
                        todo.push(ch as usize);
                    }
                }
                match next {
                    Some(n) => a = n,
                    None => break,
                }
            }
        }
        for &x in post.iter().rev() {
            self.compute_update(x);
        }
        post.len()
    }
}
