//! Edge families: all edges of one type in one `Vec`, linearized by a monomorphized loop.
//!
//! One dynamic call per family per pass ([`EdgeFamily`]); inside, every error, Jacobian and
//! information matrix is a fixed-size nalgebra matrix on the stack. Accumulation is
//! `H_kl += J_kᵀ Ω J_l` and `b_k += J_kᵀ Ω e` into the slots the [`Structure`] computed.
//!
//! With several threads the per-edge products are computed in parallel and added to `H` in edge
//! order afterwards, so `H`, `b` and chi2 are bit-for-bit the same for any thread count.
//!
//! [`Structure`]: crate::structure::Structure

use std::any::Any;

use nalgebra::{SMatrix, SVector};
use rayon::prelude::*;

use crate::edge::Edge;
use crate::graph::VertexStores;
use crate::structure::{FamilyLayout, PairSlot, NOT_IN_SYSTEM};
use crate::vertex::VertexSet;

/// Edges per parallel task: large enough to amortize scheduling, small enough to balance.
const CHUNK: usize = 256;

/// Where the accumulation writes: the value array of `H` (upper triangle, CSC) and `b`.
pub struct Accumulator<'a> {
    /// Column pointers of the scalar pattern of `H`.
    pub col_ptr: &'a [usize],
    /// Values of `H`.
    pub h: &'a mut [f64],
    /// The gradient `b = Σ Jᵀ Ω e`.
    pub b: &'a mut [f64],
}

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
    /// Sum of `eᵀ Ω e` over the family.
    fn chi2(&self, stores: &VertexStores, parallel: bool) -> f64;
    /// Linearizes every edge and accumulates into `acc`; returns the family's chi2.
    fn linearize(
        &mut self,
        stores: &VertexStores,
        layout: &FamilyLayout,
        acc: &mut Accumulator<'_>,
        parallel: bool,
    ) -> f64;
    /// Downcasting support.
    fn as_any(&self) -> &dyn Any;
    /// Downcasting support.
    fn as_any_mut(&mut self) -> &mut dyn Any;
}

/// Per-edge result of a parallel linearization, added to `H` afterwards in edge order.
struct Local<const D: usize> {
    h: SMatrix<f64, D, D>,
    b: SVector<f64, D>,
    chi2: f64,
}

/// All edges of type `Ed`.
pub(crate) struct Family<Ed, const E: usize, const D: usize> {
    edges: Vec<Ed>,
    /// `(global, local)` index of each vertex of each edge, `N` per edge.
    vertices: Vec<(u32, u32)>,
    scratch: Vec<Local<D>>,
}

impl<Ed: Edge<E, D>, const E: usize, const D: usize> Family<Ed, E, D> {
    pub(crate) fn new() -> Self {
        Self {
            edges: Vec::new(),
            vertices: Vec::new(),
            scratch: Vec::new(),
        }
    }
    pub(crate) fn push(&mut self, edge: Ed, idx: &[(u32, u32)]) {
        self.edges.push(edge);
        self.vertices.extend_from_slice(idx);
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
    e: &SVector<f64, E>,
    jac: &SMatrix<f64, E, D>,
    info: &SMatrix<f64, E, E>,
) -> Local<D> {
    let oj = info * jac;
    let oe = info * e;
    Local {
        h: jac.transpose() * oj,
        b: jac.transpose() * oe,
        chi2: e.dot(&oe),
    }
}

/// Adds one edge's local system into `H` and `b` through its slots.
#[inline]
fn scatter<S: VertexSet, const D: usize>(
    local: &Local<D>,
    b_offset: &[u32],
    pairs: &[PairSlot],
    acc: &mut Accumulator<'_>,
) {
    let n = S::N;
    let mut p = 0;
    for k in 0..n {
        let (ok, dk) = (S::offset(k), S::dim(k));
        let bo = b_offset[k];
        if bo != NOT_IN_SYSTEM {
            let bo = bo as usize;
            for r in 0..dk {
                acc.b[bo + r] += local.b[ok + r];
            }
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
                for c in 0..dk {
                    let start = acc.col_ptr[col0 + c] + base;
                    for r in 0..=c {
                        acc.h[start + r] += local.h[(ok + r, ok + c)];
                    }
                }
            } else if !slot.transposed {
                // Stored block is H_kl: rows of k, columns of l.
                for c in 0..dl {
                    let start = acc.col_ptr[col0 + c] + base;
                    for r in 0..dk {
                        acc.h[start + r] += local.h[(ok + r, ol + c)];
                    }
                }
            } else {
                // Stored block is H_lk: rows of l, columns of k.
                for c in 0..dk {
                    let start = acc.col_ptr[col0 + c] + base;
                    for r in 0..dl {
                        acc.h[start + r] += local.h[(ol + r, ok + c)];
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
        let st = <Ed::Vertices as VertexSet>::stores(stores);
        let one = |e: usize| {
            let mut buf = [0u32; 8];
            let n = self.locals(e, &mut buf);
            let x = <Ed::Vertices as VertexSet>::fetch(st, &buf[..n]);
            let err = self.edges[e].error(x);
            err.dot(&(self.edges[e].information() * err))
        };
        if parallel {
            // Sum per fixed-size chunk, then the chunk sums in order: independent of threads.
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

    fn linearize(
        &mut self,
        stores: &VertexStores,
        layout: &FamilyLayout,
        acc: &mut Accumulator<'_>,
        parallel: bool,
    ) -> f64 {
        let n = Self::n();
        let np = n * (n + 1) / 2;
        let st = <Ed::Vertices as VertexSet>::stores(stores);
        let compute = |e: usize, edges: &[Ed], vertices: &[(u32, u32)]| {
            let mut buf = [0u32; 8];
            for (k, &(_, l)) in vertices[e * n..(e + 1) * n].iter().enumerate() {
                buf[k] = l;
            }
            let x = <Ed::Vertices as VertexSet>::fetch(st, &buf[..n]);
            let edge = &edges[e];
            let (err, jac) = edge.linearize(x);
            local_system(&err, &jac, edge.information())
        };
        let mut chi2 = 0.0;
        let mut chunk_chi2 = 0.0;
        if parallel {
            let (edges, vertices) = (&self.edges, &self.vertices);
            let mut scratch = std::mem::take(&mut self.scratch);
            (0..edges.len())
                .into_par_iter()
                .with_min_len(CHUNK / 4)
                .map(|e| compute(e, edges, vertices))
                .collect_into_vec(&mut scratch);
            for (e, local) in scratch.iter().enumerate() {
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
            }
            self.scratch = scratch;
        } else {
            for e in 0..self.edges.len() {
                let local = compute(e, &self.edges, &self.vertices);
                scatter::<Ed::Vertices, D>(
                    &local,
                    &layout.b_offset[e * n..(e + 1) * n],
                    &layout.pairs[e * np..(e + 1) * np],
                    acc,
                );
                chunk_chi2 += local.chi2;
                if (e + 1) % CHUNK == 0 {
                    chi2 += chunk_chi2;
                    chunk_chi2 = 0.0;
                }
            }
        }
        chi2 + chunk_chi2
    }

    fn as_any(&self) -> &dyn Any {
        self
    }
    fn as_any_mut(&mut self) -> &mut dyn Any {
        self
    }
}
