//! Edge families: all edges of one type in one `Vec`, linearized by a monomorphized loop.
//!
//! One dynamic call per family per pass ([`EdgeFamily`]); inside, every error, Jacobian and
//! information matrix is a fixed-size nalgebra matrix on the stack. Accumulation is
//! `H_kl += J_kᵀ Ω J_l` and `b_k += J_kᵀ Ω e` into the slots the [`Structure`] computed.
//!
//! With a robust kernel ([`crate::robust`]) on an edge, its information is reweighted to
//! `ρ'(s)·Ω` with `s = eᵀ Ω e` (g2o's `robustInformation`, first order: no `ρ''` term) and it
//! adds `ρ(s)` to the returned cost. A family without any kernel runs the plain loop: the
//! choice is made once per family, not per edge.
//!
//! A per-edge weight `w` (set for graduated non-convexity, [`crate::gnc`]) scales the information
//! of an edge once more, `w·ρ'(s)·Ω`, and its cost to `w·ρ(s)`; `w = 0` takes the edge out of
//! the objective without changing the structure of `H`.
//!
//! With several threads the per-edge products are computed in parallel and added to `H` in edge
//! order afterwards, so `H`, `b` and chi2 are bit-for-bit the same for any thread count.
//!
//! [`Structure`]: crate::structure::Structure

use std::any::Any;
use std::sync::Arc;

use nalgebra::{SMatrix, SVector};
use rayon::prelude::*;

use crate::edge::Edge;
use crate::graph::VertexStores;
use crate::robust::RobustKernel;
use crate::structure::{FamilyLayout, PairSlot, NOT_IN_SYSTEM};
use crate::vertex::VertexSet;

/// Edges per parallel task: large enough to amortize scheduling, small enough to balance.
const CHUNK: usize = 256;
/// Edges per batch of the parallel linearization: local systems computed while the previous
/// batch's are added into `H`. The adding thread reads what another core computed: for BA
/// edges a batch of 256 is 330 KB, within that core's L2 (512 KB here); batches of 1,024
/// (1.3 MB) made a two-thread BA linearization 1.2× slower (1,000-camera street, 5 pairs).
const BATCH: usize = CHUNK;

/// Where the accumulation writes: the value array of `H` (upper triangle, CSC) and `b`.
pub struct Accumulator<'a> {
    /// Column pointers of the scalar pattern of `H`.
    pub col_ptr: &'a [usize],
    /// Values of `H`.
    pub h: &'a mut [f64],
    /// The gradient `b = Σ Jᵀ Ω e`.
    pub b: &'a mut [f64],
}

/// A predicate over the `(global, local)` vertex indices of an edge.
pub type EdgePredicate<'a> = dyn FnMut(&[(u32, u32)]) -> bool + 'a;

/// The type-erased interface of one edge family. One dynamic call per pass.
pub trait EdgeFamily: Send + Sync {
    /// Rust type name of the edge.
    fn type_name(&self) -> &'static str;
    /// Number of edges.
    fn len(&self) -> usize;
    /// Whether the family is empty.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Number of vertices per edge.
    fn arity(&self) -> usize;
    /// Error dimension.
    fn error_dim(&self) -> usize;
    /// `(global, local)` vertex indices of edge `e`.
    fn edge_vertices(&self, e: usize) -> &[(u32, u32)];
    /// The cost of the family: `Σ ρ(eᵀ Ω e)` over its edges, `ρ(s) = s` for an edge without a
    /// robust kernel.
    fn chi2(&self, stores: &VertexStores, parallel: bool) -> f64;
    /// Sum of `eᵀ Ω e` over the family, ignoring any robust kernel.
    fn plain_chi2(&self, stores: &VertexStores, parallel: bool) -> f64;
    /// Whether any edge of the family has a robust kernel.
    fn has_robust_kernels(&self) -> bool;
    /// Sets the weight of every edge (`None`: all 1). `weights.len()` must be [`len`](Self::len).
    fn set_weights(&mut self, weights: Option<&[f64]>);
    /// Whether the edges carry weights ([`set_weights`](Self::set_weights)).
    fn has_weights(&self) -> bool;
    /// `eᵀ Ω e` of each edge, ignoring kernels and weights, into `out` (`len()` entries).
    fn squared_errors(&self, stores: &VertexStores, out: &mut [f64], parallel: bool);
    /// Keeps the edges `e` with `keep[e]` (`len()` entries), in order; drops the others.
    fn retain_edges(&mut self, keep: &[bool]);
    /// Sets the robust kernel of every edge whose `(global, local)` vertex indices satisfy
    /// `pred` (`None` removes it); returns the number of edges set.
    fn set_robust_kernel_where(
        &mut self,
        kernel: Option<Arc<dyn RobustKernel>>,
        pred: &mut EdgePredicate<'_>,
    ) -> usize;
    /// Linearizes every edge and accumulates into `acc`; returns the family's chi2.
    fn linearize(
        &mut self,
        stores: &VertexStores,
        layout: &FamilyLayout,
        acc: &mut Accumulator<'_>,
        parallel: bool,
    ) -> f64;
    /// As [`linearize`](Self::linearize), sequentially and without mutable access.
    fn linearize_shared(
        &self,
        stores: &VertexStores,
        layout: &FamilyLayout,
        acc: &mut Accumulator<'_>,
    ) -> f64;
    /// Width `D` of the edge Jacobian: the sum of its vertices' tangent dimensions.
    fn jacobian_width(&self) -> usize;
    /// Linearizes the edges listed in `edges` (indices in this family) and writes each one's
    /// local system into `cache`, grown to `len() · (D² + D)` entries if shorter: at
    /// `e · (D² + D)`, `Jᵀ Ω' J` (`D × D`, both triangles, column-major), then `Jᵀ Ω' e`, with
    /// `Ω'` the information reweighted by the edge's robust kernel and weight as in
    /// [`linearize`](Self::linearize). The incremental optimizer keeps these local systems
    /// between updates and relinearizes only the edges whose vertices moved.
    fn linearize_into(&self, stores: &VertexStores, edges: &[u32], cache: &mut Vec<f64>);
    /// Downcasting support.
    fn as_any(&self) -> &dyn Any;
    /// Downcasting support.
    fn as_any_mut(&mut self) -> &mut dyn Any;
}

/// Per-edge result of a linearization, added to `H` afterwards in edge order. Computed in
/// place into a reused buffer (one per edge in parallel runs, one in all in sequential ones):
/// at `D = 12` it is 1.2 KB, which returned by value per edge cost a copy and a zeroing.
/// Only the upper triangle of `h` is meaningful; the strict lower one holds whatever an
/// earlier edge left.
#[derive(Clone)]
struct Local<const D: usize> {
    h: SMatrix<f64, D, D>,
    b: SVector<f64, D>,
    chi2: f64,
}

impl<const D: usize> Local<D> {
    fn zeros() -> Self {
        Self {
            h: SMatrix::zeros(),
            b: SVector::zeros(),
            chi2: 0.0,
        }
    }
}

/// All edges of type `Ed`.
pub(crate) struct Family<Ed, const E: usize, const D: usize> {
    edges: Vec<Ed>,
    /// `(global, local)` index of each vertex of each edge, `N` per edge.
    vertices: Vec<(u32, u32)>,
    scratch: Vec<Local<D>>,
    /// Robust kernel of each edge; empty when no edge has one (the plain loop runs).
    kernels: Vec<Option<Arc<dyn RobustKernel>>>,
    /// Kernel given to edges added later.
    default_kernel: Option<Arc<dyn RobustKernel>>,
    /// Weight of each edge; empty when every weight is 1.
    weights: Vec<f64>,
}

impl<Ed: Edge<E, D>, const E: usize, const D: usize> Family<Ed, E, D> {
    pub(crate) fn new() -> Self {
        Self {
            edges: Vec::new(),
            vertices: Vec::new(),
            scratch: Vec::new(),
            kernels: Vec::new(),
            default_kernel: None,
            weights: Vec::new(),
        }
    }
    pub(crate) fn push(&mut self, edge: Ed, idx: &[(u32, u32)]) {
        self.edges.push(edge);
        self.vertices.extend_from_slice(idx);
        if self.default_kernel.is_some() || !self.kernels.is_empty() {
            self.kernels.resize(self.edges.len() - 1, None);
            self.kernels.push(self.default_kernel.clone());
        }
        if !self.weights.is_empty() {
            self.weights.push(1.0);
        }
    }
    /// Sets the kernel of every edge, and of edges added later.
    pub(crate) fn set_kernel(&mut self, kernel: Option<Arc<dyn RobustKernel>>) {
        self.kernels.clear();
        if kernel.is_some() {
            self.kernels.resize(self.edges.len(), kernel.clone());
        }
        self.default_kernel = kernel;
    }
    /// Sets the kernel of edge `e`. Panics if `e` is out of range.
    pub(crate) fn set_edge_kernel(&mut self, e: usize, kernel: Option<Arc<dyn RobustKernel>>) {
        assert!(
            e < self.edges.len(),
            "edge index {e} out of range ({} edges of type {})",
            self.edges.len(),
            std::any::type_name::<Ed>()
        );
        if kernel.is_none() && self.kernels.is_empty() {
            return;
        }
        self.kernels.resize(self.edges.len(), None);
        self.kernels[e] = kernel;
        self.compact_kernels();
    }
    /// The kernel of edge `e`, if any.
    pub(crate) fn edge_kernel(&self, e: usize) -> Option<&Arc<dyn RobustKernel>> {
        self.kernels.get(e).and_then(|k| k.as_ref())
    }
    /// Back to the plain loop when no edge has a kernel.
    fn compact_kernels(&mut self) {
        if self.kernels.iter().all(|k| k.is_none()) {
            self.kernels.clear();
        }
    }
    pub(crate) fn edges(&self) -> &[Ed] {
        &self.edges
    }
    fn n() -> usize {
        <Ed::Vertices as VertexSet>::N
    }
    #[inline]
    fn locals(&self, e: usize, buf: &mut [u32; 8]) -> usize {
        let n = Self::n();
        for (k, &(_, l)) in self.vertices[e * n..(e + 1) * n].iter().enumerate() {
            buf[k] = l;
        }
        n
    }
}

/// `J ᵀ Ω J`, `Jᵀ Ω e` and `eᵀ Ω e` of one edge.
#[inline]
fn local_system<const E: usize, const D: usize>(
    out: &mut Local<D>,
    e: &SVector<f64, E>,
    jac: &SMatrix<f64, E, D>,
    info: &SMatrix<f64, E, E>,
) {
    // Unit information (BAL's reprojections, in pixels): `Ω J` is `J` itself, exactly.
    if *info == SMatrix::<f64, E, E>::identity() {
        upper_tr_mul(&mut out.h, jac, jac);
        out.b = jac.tr_mul(e);
        out.chi2 = e.dot(e);
        return;
    }
    let oj = info * jac;
    let oe = info * e;
    upper_tr_mul(&mut out.h, jac, &oj);
    out.b = jac.tr_mul(&oe);
    out.chi2 = e.dot(&oe);
}

/// The upper triangle (rows ≤ columns) of `Jᵀ X` into `h`; the strict lower triangle is left
/// as it was.
/// `H` is symmetric and [`scatter`] reads only that triangle, so this halves the work of the
/// largest product of a linearization. Each entry is a dot product of two contiguous columns.
#[inline]
fn upper_tr_mul<const E: usize, const D: usize>(
    h: &mut SMatrix<f64, D, D>,
    jac: &SMatrix<f64, E, D>,
    x: &SMatrix<f64, E, D>,
) {
    let (j, xs) = (jac.as_slice(), x.as_slice());
    for (c, (hc, xc)) in h
        .as_mut_slice()
        .chunks_exact_mut(D)
        .zip(xs.chunks_exact(E))
        .enumerate()
    {
        for (o, jr) in hc[..=c].iter_mut().zip(j.chunks_exact(E)) {
            let mut s = jr[0] * xc[0];
            for e in 1..E {
                s += jr[e] * xc[e];
            }
            *o = s;
        }
    }
}

/// [`local_system`] with the IRLS weighting of a robust kernel and the edge's weight `c`:
/// `Ω' = c·ρ'(s)·Ω`, cost `c·ρ(s)`.
#[inline]
fn robust_local_system<const E: usize, const D: usize>(
    out: &mut Local<D>,
    e: &SVector<f64, E>,
    jac: &SMatrix<f64, E, D>,
    info: &SMatrix<f64, E, E>,
    kernel: Option<&dyn RobustKernel>,
    weight: f64,
) {
    let oe = info * e;
    let (rho, w) = match kernel {
        None if weight == 1.0 => return local_system(out, e, jac, info),
        None => {
            let s = e.dot(&oe);
            (weight * s, weight)
        }
        Some(k) => {
            let [rho, w, _] = k.robustify(e.dot(&oe));
            (weight * rho, weight * w)
        }
    };
    let oj = (info * jac) * w;
    upper_tr_mul(&mut out.h, jac, &oj);
    out.b = jac.tr_mul(&(oe * w));
    out.chi2 = rho;
}

/// `dst[..len] += src[..len]`, at a compile-time length for the lengths vertex blocks have
/// (up to 9: a BAL camera), so that the adds are whole vectors behind one bounds check: the
/// runtime-length loops were a third of a bundle adjustment's linearization.
#[inline(always)]
fn add_run(dst: &mut [f64], src: &[f64], len: usize) {
    #[inline(always)]
    fn fixed<const L: usize>(dst: &mut [f64], src: &[f64]) {
        // The source copied first: then nothing can alias and the adds become vectors
        // (reading it in place, they stayed one scalar at a time).
        let src: [f64; L] = src[..L].try_into().expect("L entries");
        let dst: &mut [f64; L] = (&mut dst[..L]).try_into().expect("L entries");
        for (d, s) in dst.iter_mut().zip(src) {
            *d += s;
        }
    }
    match len {
        1 => fixed::<1>(dst, src),
        2 => fixed::<2>(dst, src),
        3 => fixed::<3>(dst, src),
        4 => fixed::<4>(dst, src),
        5 => fixed::<5>(dst, src),
        6 => fixed::<6>(dst, src),
        7 => fixed::<7>(dst, src),
        8 => fixed::<8>(dst, src),
        9 => fixed::<9>(dst, src),
        _ => {
            for (d, s) in dst[..len].iter_mut().zip(&src[..len]) {
                *d += s;
            }
        }
    }
}

/// Adds a block of `cols.len()` columns into `h`, column `c` at `cols[c] + base`, from `src`
/// (column `c` at `c * stride`): `rows` entries per column, or with `UPPER` (a diagonal block,
/// `rows` columns) its upper triangle, `c + 1` entries in column `c`. One dispatch on `rows`
/// per block, then fixed-length runs (see [`add_run`]); a diagonal block's columns unrolled.
#[inline(always)]
fn add_block<const UPPER: bool>(
    h: &mut [f64],
    cols: &[usize],
    base: usize,
    src: &[f64],
    stride: usize,
    rows: usize,
) {
    #[inline(always)]
    fn fixed<const R: usize, const UPPER: bool>(
        h: &mut [f64],
        cols: &[usize],
        base: usize,
        src: &[f64],
        stride: usize,
    ) {
        let add = |h: &mut [f64], c: usize, col: usize| {
            // Copied first, so nothing aliases and the adds are vectors (see `add_run`).
            let s: [f64; R] = src[c * stride..][..R].try_into().expect("R entries");
            let len = if UPPER { c + 1 } else { R };
            for (d, s) in h[col + base..][..len].iter_mut().zip(s) {
                *d += s;
            }
        };
        if UPPER {
            let cols: &[usize; R] = cols.try_into().expect("R columns");
            for (c, &col) in cols.iter().enumerate() {
                add(h, c, col);
            }
        } else {
            for (c, &col) in cols.iter().enumerate() {
                add(h, c, col);
            }
        }
    }
    match rows {
        1 => fixed::<1, UPPER>(h, cols, base, src, stride),
        2 => fixed::<2, UPPER>(h, cols, base, src, stride),
        3 => fixed::<3, UPPER>(h, cols, base, src, stride),
        4 => fixed::<4, UPPER>(h, cols, base, src, stride),
        5 => fixed::<5, UPPER>(h, cols, base, src, stride),
        6 => fixed::<6, UPPER>(h, cols, base, src, stride),
        7 => fixed::<7, UPPER>(h, cols, base, src, stride),
        8 => fixed::<8, UPPER>(h, cols, base, src, stride),
        9 => fixed::<9, UPPER>(h, cols, base, src, stride),
        _ => {
            for (c, &col) in cols.iter().enumerate() {
                let len = if UPPER { c + 1 } else { rows };
                add_run(&mut h[col + base..], &src[c * stride..], len);
            }
        }
    }
}

/// Adds one edge's local system into `H` and `b` through its slots.
///
/// Every column of a block is added as one slice of the local system's column-major upper
/// triangle (the rows of a block column are contiguous in both), so the adds carry no
/// per-entry index arithmetic or bounds checks; only a block stored transposed reads a row.
#[inline]
fn scatter<S: VertexSet, const D: usize>(
    local: &Local<D>,
    b_offset: &[u32],
    pairs: &[PairSlot],
    acc: &mut Accumulator<'_>,
) {
    let n = S::N;
    let hs = local.h.as_slice();
    let mut p = 0;
    for k in 0..n {
        let (ok, dk) = (S::offset(k), S::dim(k));
        let bo = b_offset[k];
        if bo != NOT_IN_SYSTEM {
            let bo = bo as usize;
            add_run(&mut acc.b[bo..], &local.b.as_slice()[ok..], dk);
        }
        for l in k..n {
            let slot = pairs[p];
            p += 1;
            if slot.base == NOT_IN_SYSTEM {
                continue;
            }
            let (base, col0) = (slot.base as usize, slot.col0 as usize);
            let (ol, dl) = (S::offset(l), S::dim(l));
            if k == l {
                let cols = &acc.col_ptr[col0..col0 + dk];
                add_block::<true>(acc.h, cols, base, &hs[ok * D + ok..], D, dk);
            } else if !slot.transposed {
                // Stored block is H_kl: rows of k, columns of l.
                let cols = &acc.col_ptr[col0..col0 + dl];
                add_block::<false>(acc.h, cols, base, &hs[ol * D + ok..], D, dk);
            } else {
                // Stored block is H_lk = H_klᵀ: rows of l, columns of k (read from the upper
                // triangle of the local system, which is all that is computed).
                for c in 0..dk {
                    let start = acc.col_ptr[col0 + c] + base;
                    let src = hs[ol * D + ok + c..].iter().step_by(D);
                    for (d, s) in acc.h[start..start + dl].iter_mut().zip(src) {
                        *d += s;
                    }
                }
            }
        }
    }
}

impl<Ed: Edge<E, D>, const E: usize, const D: usize> EdgeFamily for Family<Ed, E, D> {
    fn type_name(&self) -> &'static str {
        std::any::type_name::<Ed>()
    }
    fn len(&self) -> usize {
        self.edges.len()
    }
    fn arity(&self) -> usize {
        Self::n()
    }
    fn error_dim(&self) -> usize {
        E
    }
    fn edge_vertices(&self, e: usize) -> &[(u32, u32)] {
        let n = Self::n();
        &self.vertices[e * n..(e + 1) * n]
    }

    fn chi2(&self, stores: &VertexStores, parallel: bool) -> f64 {
        match (self.kernels.is_empty(), self.weights.is_empty()) {
            (true, true) => self.cost(stores, parallel, |_| (None, 1.0)),
            (false, true) => self.cost(stores, parallel, |e| (self.kernels[e].as_deref(), 1.0)),
            (true, false) => self.cost(stores, parallel, |e| (None, self.weights[e])),
            (false, false) => self.cost(stores, parallel, |e| {
                (self.kernels[e].as_deref(), self.weights[e])
            }),
        }
    }

    fn plain_chi2(&self, stores: &VertexStores, parallel: bool) -> f64 {
        self.cost(stores, parallel, |_| (None, 1.0))
    }

    fn has_robust_kernels(&self) -> bool {
        !self.kernels.is_empty()
    }

    fn set_weights(&mut self, weights: Option<&[f64]>) {
        self.weights.clear();
        if let Some(w) = weights {
            assert_eq!(
                w.len(),
                self.edges.len(),
                "one weight per edge of type {}",
                std::any::type_name::<Ed>()
            );
            if w.iter().any(|&w| w != 1.0) {
                self.weights.extend_from_slice(w);
            }
        }
    }

    fn has_weights(&self) -> bool {
        !self.weights.is_empty()
    }

    fn squared_errors(&self, stores: &VertexStores, out: &mut [f64], parallel: bool) {
        let st = <Ed::Vertices as VertexSet>::stores(stores);
        let one = |(e, s): (usize, &mut f64)| {
            let mut buf = [0u32; 8];
            let n = self.locals(e, &mut buf);
            let x = <Ed::Vertices as VertexSet>::fetch(st, &buf[..n]);
            let err = self.edges[e].error(x);
            *s = err.dot(&(self.edges[e].information() * err));
        };
        let out = &mut out[..self.edges.len()];
        if parallel {
            out.par_iter_mut()
                .enumerate()
                .with_min_len(CHUNK)
                .for_each(one);
        } else {
            out.iter_mut().enumerate().for_each(one);
        }
    }

    fn retain_edges(&mut self, keep: &[bool]) {
        assert_eq!(keep.len(), self.edges.len(), "one flag per edge");
        let n = Self::n();
        let mut k = keep.iter();
        self.edges.retain(|_| *k.next().expect("one flag per edge"));
        let mut vertices = Vec::with_capacity(self.edges.len() * n);
        for (e, &kept) in keep.iter().enumerate() {
            if kept {
                vertices.extend_from_slice(&self.vertices[e * n..(e + 1) * n]);
            }
        }
        self.vertices = vertices;
        if !self.kernels.is_empty() {
            let mut k = keep.iter();
            self.kernels
                .retain(|_| *k.next().expect("one flag per edge"));
            self.compact_kernels();
        }
        if !self.weights.is_empty() {
            let mut k = keep.iter();
            self.weights
                .retain(|_| *k.next().expect("one flag per edge"));
        }
    }

    fn set_robust_kernel_where(
        &mut self,
        kernel: Option<Arc<dyn RobustKernel>>,
        pred: &mut EdgePredicate<'_>,
    ) -> usize {
        let n = Self::n();
        let mut count = 0;
        for e in 0..self.edges.len() {
            if pred(&self.vertices[e * n..(e + 1) * n]) {
                if self.kernels.is_empty() {
                    if kernel.is_none() {
                        count += 1;
                        continue;
                    }
                    self.kernels.resize(self.edges.len(), None);
                }
                self.kernels[e] = kernel.clone();
                count += 1;
            }
        }
        self.compact_kernels();
        count
    }

    fn linearize(
        &mut self,
        stores: &VertexStores,
        layout: &FamilyLayout,
        acc: &mut Accumulator<'_>,
        parallel: bool,
    ) -> f64 {
        let mut scratch = std::mem::take(&mut self.scratch);
        let s = parallel.then_some(&mut scratch);
        let chi2 = self.accumulate_any(stores, layout, acc, s);
        self.scratch = scratch;
        chi2
    }

    fn linearize_shared(
        &self,
        stores: &VertexStores,
        layout: &FamilyLayout,
        acc: &mut Accumulator<'_>,
    ) -> f64 {
        self.accumulate_any(stores, layout, acc, None)
    }

    fn jacobian_width(&self) -> usize {
        D
    }

    fn linearize_into(&self, stores: &VertexStores, edges: &[u32], cache: &mut Vec<f64>) {
        let stride = D * D + D;
        if cache.len() < self.edges.len() * stride {
            cache.resize(self.edges.len() * stride, 0.0);
        }
        let st = <Ed::Vertices as VertexSet>::stores(stores);
        let mut local = Local::zeros();
        for &e in edges {
            let e = e as usize;
            let mut buf = [0u32; 8];
            let n = self.locals(e, &mut buf);
            let x = <Ed::Vertices as VertexSet>::fetch(st, &buf[..n]);
            let edge = &self.edges[e];
            let (err, jac) = edge.linearize(x);
            let kernel = self.kernels.get(e).and_then(|k| k.as_deref());
            let weight = self.weights.get(e).copied().unwrap_or(1.0);
            robust_local_system(&mut local, &err, &jac, edge.information(), kernel, weight);
            let out = &mut cache[e * stride..(e + 1) * stride];
            for c in 0..D {
                for r in 0..D {
                    // Only the upper triangle of the local system is computed.
                    out[c * D + r] = if r <= c {
                        local.h[(r, c)]
                    } else {
                        local.h[(c, r)]
                    };
                }
            }
            out[D * D..].copy_from_slice(local.b.as_slice());
        }
    }

    fn as_any(&self) -> &dyn Any {
        self
    }
    fn as_any_mut(&mut self) -> &mut dyn Any {
        self
    }
}

impl<Ed: Edge<E, D>, const E: usize, const D: usize> Family<Ed, E, D> {
    /// [`Self::accumulate`] with the loop chosen once for the family: plain, kernels,
    /// weights, or both.
    fn accumulate_any(
        &self,
        stores: &VertexStores,
        layout: &FamilyLayout,
        acc: &mut Accumulator<'_>,
        scratch: Option<&mut Vec<Local<D>>>,
    ) -> f64 {
        match (self.kernels.is_empty(), self.weights.is_empty()) {
            (true, true) => self.accumulate(stores, layout, acc, scratch, |_| (None, 1.0)),
            (false, true) => self.accumulate(stores, layout, acc, scratch, |e| {
                (self.kernels[e].as_deref(), 1.0)
            }),
            (true, false) => {
                self.accumulate(stores, layout, acc, scratch, |e| (None, self.weights[e]))
            }
            (false, false) => self.accumulate(stores, layout, acc, scratch, |e| {
                (self.kernels[e].as_deref(), self.weights[e])
            }),
        }
    }

    /// `Σ c·ρ(eᵀ Ω e)` with the kernel and weight `c` of each edge given by `kernel_of`
    /// (`ρ(s) = s` for `None`), summed per fixed-size chunk and then the chunk sums in order:
    /// independent of the number of threads.
    fn cost<'k, K>(&self, stores: &VertexStores, parallel: bool, kernel_of: K) -> f64
    where
        K: Fn(usize) -> (Option<&'k dyn RobustKernel>, f64) + Sync,
    {
        let st = <Ed::Vertices as VertexSet>::stores(stores);
        let one = |e: usize| {
            let mut buf = [0u32; 8];
            let n = self.locals(e, &mut buf);
            let x = <Ed::Vertices as VertexSet>::fetch(st, &buf[..n]);
            let err = self.edges[e].error(x);
            let s = err.dot(&(self.edges[e].information() * err));
            match kernel_of(e) {
                (None, w) => w * s,
                (Some(k), w) => w * k.robustify(s)[0],
            }
        };
        if parallel {
            let parts: Vec<f64> = (0..self.edges.len().div_ceil(CHUNK))
                .into_par_iter()
                .map(|c| {
                    (c * CHUNK..((c + 1) * CHUNK).min(self.edges.len()))
                        .map(one)
                        .sum()
                })
                .collect();
            parts.into_iter().sum()
        } else {
            (0..self.edges.len().div_ceil(CHUNK))
                .map(|c| {
                    (c * CHUNK..((c + 1) * CHUNK).min(self.edges.len()))
                        .map(one)
                        .sum::<f64>()
                })
                .sum()
        }
    }

    /// Linearizes every edge (in parallel into `scratch` when given, else sequentially) with
    /// the kernel and weight of each edge given by `kernel_of`, adds the local systems to `H` and `b` in
    /// edge order and returns the cost `Σ ρ(eᵀ Ω e)`, summed per chunk as in [`Self::cost`].
    fn accumulate<'k, K>(
        &self,
        stores: &VertexStores,
        layout: &FamilyLayout,
        acc: &mut Accumulator<'_>,
        scratch: Option<&mut Vec<Local<D>>>,
        kernel_of: K,
    ) -> f64
    where
        K: Fn(usize) -> (Option<&'k dyn RobustKernel>, f64) + Sync,
    {
        let n = Self::n();
        let np = n * (n + 1) / 2;
        let st = <Ed::Vertices as VertexSet>::stores(stores);
        let (edges, vertices) = (&self.edges, &self.vertices);
        let compute = |e: usize, local: &mut Local<D>| {
            let mut buf = [0u32; 8];
            for (k, &(_, l)) in vertices[e * n..(e + 1) * n].iter().enumerate() {
                buf[k] = l;
            }
            let x = <Ed::Vertices as VertexSet>::fetch(st, &buf[..n]);
            let edge = &edges[e];
            let (err, jac) = edge.linearize(x);
            let (kernel, weight) = kernel_of(e);
            robust_local_system(local, &err, &jac, edge.information(), kernel, weight)
        };
        let mut chi2 = 0.0;
        let mut chunk_chi2 = 0.0;
        // Adds edge `e`'s local system into `H` and `b`, its cost into the chunk's.
        let mut add_edge = |e: usize, local: &Local<D>| {
            scatter::<Ed::Vertices, D>(
                local,
                &layout.b_offset[e * n..(e + 1) * n],
                &layout.pairs[e * np..(e + 1) * np],
                acc,
            );
            chunk_chi2 += local.chi2;
            if (e + 1) % CHUNK == 0 {
                chi2 += chunk_chi2;
                chunk_chi2 = 0.0;
            }
        };
        if let Some(scratch) = scratch {
            // Pipelined in batches: the next batch's local systems are computed (over the
            // threads) while this batch's are added into `H` in edge order, so the sums are
            // the sequential ones. (Computing all of them first wrote and read back 1.3 KB
            // per BA edge, 121 MB on a 200-camera street: two threads linearized slower
            // than one.)
            let m = edges.len();
            let batch = BATCH.min(m.max(1));
            scratch.resize(2 * batch, Local::zeros());
            let (mut current, mut next) = scratch.split_at_mut(batch);
            let fill = |start: usize, buf: &mut [Local<D>]| {
                let end = (start + batch).min(m);
                buf[..end - start]
                    .par_iter_mut()
                    .with_min_len(CHUNK / 4)
                    .enumerate()
                    .for_each(|(i, local)| compute(start + i, local));
            };
            fill(0, current);
            let mut start = 0;
            while start < m {
                let end = (start + batch).min(m);
                let mut add = || {
                    for (e, local) in (start..end).zip(current.iter()) {
                        add_edge(e, local);
                    }
                };
                if end < m {
                    rayon::join(|| fill(end, next), add);
                } else {
                    add();
                }
                std::mem::swap(&mut current, &mut next);
                start = end;
            }
        } else {
            let mut local = Local::zeros();
            for e in 0..edges.len() {
                compute(e, &mut local);
                add_edge(e, &local);
            }
        }
        chi2 + chunk_chi2
    }
}
