//! The block structure of the normal equations, built once per topology.
//!
//! Every free vertex becomes one block row/column of `H` (fixed vertices are left out:
//! they fix the gauge). `H` is stored as the upper triangle in compressed sparse columns,
//! the pattern being the graph's adjacency. For each edge the structure records where each
//! of its Hessian blocks lives in the value array (the safe form of g2o's
//! `mapHessianMemory`), so that accumulation writes `H_kl += J_kᵀ Ω J_l` straight into place.
//!
//! Within block column `J`, every scalar column holds first the rows of the off-diagonal
//! blocks `I < J` (in increasing `I`), then the diagonal block's rows up to the diagonal.
//! So block `(I, J)` starts at the same offset `base(I, J)` in every column of block `J`.

use crate::error::OptimizeError;
use crate::Graph;

/// Marks a vertex (or a pair slot) that is not part of the linear system.
pub const NOT_IN_SYSTEM: u32 = u32::MAX;

/// Where an edge's Hessian block `(k, l)` (positions in the edge, `k ≤ l`) lives in `H`.
#[derive(Clone, Copy, Debug, Default)]
pub struct PairSlot {
    /// Offset of the block's first row within each column of its block column, or
    /// [`NOT_IN_SYSTEM`] when either vertex is fixed.
    pub base: u32,
    /// First scalar column of the block column.
    pub col0: u32,
    /// True when vertex `k`'s block comes after vertex `l`'s, so the stored block is the
    /// transpose of `H_kl`.
    pub transposed: bool,
}

/// The slots of every edge of one family.
#[derive(Clone, Debug, Default)]
pub struct FamilyLayout {
    /// Per edge and vertex position: first row of the vertex in `b`, or [`NOT_IN_SYSTEM`].
    pub b_offset: Vec<u32>,
    /// Per edge, the `N(N+1)/2` pairs `(k, l)` with `k ≤ l`, in row-major order.
    pub pairs: Vec<PairSlot>,
}

/// The pattern of the (upper triangle of the) system matrix, at block and scalar level.
#[derive(Clone, Debug, Default)]
pub struct BlockPattern {
    /// Size of each block.
    pub block_dim: Vec<usize>,
    /// First scalar row/column of each block (length `blocks + 1`).
    pub block_start: Vec<usize>,
    /// Block upper pattern, compressed by column: rows `I ≤ J` of block column `J`.
    pub block_col_ptr: Vec<usize>,
    /// Block row indices, sorted within each block column; the last one is the diagonal.
    pub block_row_idx: Vec<usize>,
    /// Scalar upper pattern, compressed by column.
    pub col_ptr: Vec<usize>,
    /// Scalar row indices, sorted within each column; the last one is the diagonal. Empty in a
    /// pattern built for a solver that does not read them
    /// ([`LinearSolver::reads_scalar_rows`](crate::LinearSolver::reads_scalar_rows)).
    pub row_idx: Vec<usize>,
    /// Number of leading blocks that are not marginalized (cameras/poses); the rest are
    /// eliminated by a Schur complement when the solver asks for it.
    pub num_kept_blocks: usize,
    /// Whether the blocks are already in a fill-reducing order (the graph structure orders its
    /// kept blocks by AMD on the block graph), so a factorization needs no permutation.
    pub ordered: bool,
    /// How many orderings were compared to choose that order (0 when not ordered).
    pub orderings_tried: usize,
}

impl BlockPattern {
    /// The pattern with the given block sizes and, per block column `j`, the block rows
    /// `i < j` it holds (any order, duplicates allowed; the diagonal is added).
    pub fn from_block_adjacency(
        block_dim: Vec<usize>,
        adj: Vec<Vec<usize>>,
    ) -> Result<Self, OptimizeError> {
        Self::from_block_adjacency_with(block_dim, adj, true)
    }

    /// As [`from_block_adjacency`](Self::from_block_adjacency), with `row_idx` left empty
    /// unless `scalar_rows`: for a solver that reads only the block level and the column
    /// pointers (the Schur complement, whose inner solver gets a full pattern of its own). The
    /// scalar row indices are one `usize` per entry of `H`, 1.1 GB on a bundle adjustment of
    /// 4.85 M observations.
    pub fn from_block_adjacency_with(
        block_dim: Vec<usize>,
        adj: Vec<Vec<usize>>,
        scalar_rows: bool,
    ) -> Result<Self, OptimizeError> {
        let mut p = Self::blocks_only(block_dim, adj);
        p.expand_scalars(scalar_rows)?;
        Ok(p)
    }

    /// Fills the scalar arrays from the block level (`row_idx` only with `rows`).
    fn expand_scalars(&mut self, rows: bool) -> Result<(), OptimizeError> {
        let nb = self.num_blocks();
        let (block_dim, block_start) = (&self.block_dim, &self.block_start);
        let (block_col_ptr, block_row_idx) = (&self.block_col_ptr, &self.block_row_idx);
        let n = block_start[nb];
        // The exact size: each block column's rows, repeated over its columns, less the
        // diagonal block's strict lower triangle.
        let nnz: usize = (0..nb)
            .map(|j| {
                let rows: usize = block_row_idx[block_col_ptr[j]..block_col_ptr[j + 1]]
                    .iter()
                    .map(|&i| block_dim[i])
                    .sum();
                let d = block_dim[j];
                rows * d - d * (d.saturating_sub(1)) / 2
            })
            .sum();
        if nnz > u32::MAX as usize {
            return Err(OptimizeError::TooLarge);
        }
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::with_capacity(if rows { nnz } else { 0 });
        col_ptr.push(0);
        for j in 0..nb {
            let block_rows = &block_row_idx[block_col_ptr[j]..block_col_ptr[j + 1]];
            let above: usize = block_rows[..block_rows.len() - 1]
                .iter()
                .map(|&i| block_dim[i])
                .sum();
            for c in 0..block_dim[j] {
                if rows {
                    for &i in &block_rows[..block_rows.len() - 1] {
                        row_idx.extend(block_start[i]..block_start[i] + block_dim[i]);
                    }
                    row_idx.extend(block_start[j]..=block_start[j] + c);
                }
                col_ptr.push(col_ptr.last().unwrap() + above + c + 1);
            }
        }
        debug_assert!(!rows || row_idx.len() == *col_ptr.last().unwrap());
        self.col_ptr = col_ptr;
        self.row_idx = row_idx;
        Ok(())
    }

    /// The block level of [`from_block_adjacency`](Self::from_block_adjacency) only (the scalar
    /// arrays left empty): enough to order the blocks and count the cost of a factorization.
    fn blocks_only(block_dim: Vec<usize>, mut adj: Vec<Vec<usize>>) -> Self {
        let mut block_col_ptr = Vec::with_capacity(block_dim.len() + 1);
        let mut block_row_idx = Vec::new();
        block_col_ptr.push(0);
        for (j, rows) in adj.iter_mut().enumerate() {
            rows.push(j);
            rows.sort_unstable();
            rows.dedup();
            block_row_idx.extend_from_slice(rows);
            block_col_ptr.push(block_row_idx.len());
        }
        let nb = block_dim.len();
        let mut block_start = Vec::with_capacity(nb + 1);
        block_start.push(0);
        for &d in &block_dim {
            block_start.push(block_start.last().unwrap() + d);
        }
        Self {
            block_dim,
            block_start,
            block_col_ptr,
            block_row_idx,
            col_ptr: Vec::new(),
            row_idx: Vec::new(),
            num_kept_blocks: nb,
            ordered: false,
            orderings_tried: 0,
        }
    }

    /// Number of scalar unknowns.
    pub fn dim(&self) -> usize {
        *self.block_start.last().unwrap_or(&0)
    }
    /// Number of blocks.
    pub fn num_blocks(&self) -> usize {
        self.block_dim.len()
    }
    /// Number of stored (upper-triangle) scalar entries.
    pub fn nnz(&self) -> usize {
        self.col_ptr.last().copied().unwrap_or(0)
    }
    /// Index in the value array of the diagonal entry of scalar column `j`.
    pub fn diag_index(&self, j: usize) -> usize {
        self.col_ptr[j + 1] - 1
    }
    /// Offset of block row `i` within each column of block column `j` (`i ≤ j`), if stored.
    pub fn block_base(&self, i: usize, j: usize) -> Option<usize> {
        let rows = &self.block_row_idx[self.block_col_ptr[j]..self.block_col_ptr[j + 1]];
        let pos = rows.binary_search(&i).ok()?;
        Some(rows[..pos].iter().map(|&r| self.block_dim[r]).sum())
    }
    /// `y = H x` for the symmetric matrix whose upper triangle has the given values.
    /// The rows come from the block level (`row_idx` is not read: it may be empty).
    pub fn sym_matvec(&self, values: &[f64], x: &[f64], y: &mut [f64]) {
        y.iter_mut().for_each(|v| *v = 0.0);
        for jb in 0..self.num_blocks() {
            let block_rows =
                &self.block_row_idx[self.block_col_ptr[jb]..self.block_col_ptr[jb + 1]];
            for j in self.block_start[jb]..self.block_start[jb + 1] {
                let xj = x[j];
                let mut acc = 0.0;
                let rows = block_rows.iter().flat_map(|&ib| {
                    let end = if ib == jb {
                        j + 1
                    } else {
                        self.block_start[ib + 1]
                    };
                    self.block_start[ib]..end
                });
                for (i, &v) in rows.zip(&values[self.col_ptr[j]..self.col_ptr[j + 1]]) {
                    y[i] += v * xj;
                    if i != j {
                        acc += v * x[i];
                    }
                }
                y[j] += acc;
            }
        }
    }
}

/// Upper block adjacency from every edge's free vertices, keeping the pairs `keep` accepts.
fn block_adjacency(
    graph: &Graph,
    block_of: &[u32],
    nb: usize,
    keep: impl Fn(usize, usize) -> bool,
) -> Vec<Vec<usize>> {
    let mut adj: Vec<Vec<usize>> = (0..nb).map(|_| Vec::new()).collect();
    for fam in &graph.families {
        for e in 0..fam.len() {
            let vs = fam.edge_vertices(e);
            for (a, &(ga, _)) in vs.iter().enumerate() {
                for &(gb, _) in &vs[a + 1..] {
                    let (ba, bb) = (block_of[ga as usize], block_of[gb as usize]);
                    if ba != NOT_IN_SYSTEM && bb != NOT_IN_SYSTEM {
                        let (i, j) = (ba.min(bb) as usize, ba.max(bb) as usize);
                        if keep(i, j) {
                            adj[j].push(i);
                        }
                    }
                }
            }
        }
    }
    adj
}

/// Renumbers the marginalized blocks (the trailing ones, from `nk`) by their first kept
/// neighbour (a point by the first camera that sees it), stably, those with none last.
///
/// The Schur complement visits the points in that order, so that consecutive points add into
/// the same blocks of `S` while those are in cache; with `H`'s point columns (and the
/// complement's `T = W V⁻¹`) laid out in the same order it also reads them front to back,
/// where a file's point order (a simulated street's is by point, random along the street)
/// made every point a jump in memory.
fn order_marginalized(
    graph: &Graph,
    block_of: &mut [u32],
    vertex_of_block: &mut [u32],
    block_dim: &mut [usize],
    nk: usize,
) {
    let nb = block_dim.len();
    if nk >= nb {
        return;
    }
    let mut first = vec![u32::MAX; nb];
    for fam in &graph.families {
        for e in 0..fam.len() {
            let vs = fam.edge_vertices(e);
            for &(ga, _) in vs {
                for &(gb, _) in vs {
                    let (ba, bb) = (block_of[ga as usize], block_of[gb as usize]);
                    if ba != NOT_IN_SYSTEM && (ba as usize) >= nk && (bb as usize) < nk {
                        first[ba as usize] = first[ba as usize].min(bb);
                    }
                }
            }
        }
    }
    let mut marginalized: Vec<usize> = (nk..nb).collect();
    marginalized.sort_by_key(|&b| first[b]);
    let mut new_of_old: Vec<u32> = (0..nb as u32).collect();
    for (pos, &old) in marginalized.iter().enumerate() {
        new_of_old[old] = (nk + pos) as u32;
    }
    renumber(&new_of_old, block_of, vertex_of_block, block_dim);
}

/// Moves every block `old` to `new_of_old[old]` (a permutation): its vertex, its dimension,
/// and the block index of its vertex.
fn renumber(
    new_of_old: &[u32],
    block_of: &mut [u32],
    vertex_of_block: &mut [u32],
    block_dim: &mut [usize],
) {
    let (old_vertex, old_dim) = (vertex_of_block.to_vec(), block_dim.to_vec());
    for (old, &new) in new_of_old.iter().enumerate() {
        vertex_of_block[new as usize] = old_vertex[old];
        block_dim[new as usize] = old_dim[old];
    }
    for b in block_of.iter_mut().filter(|b| **b != NOT_IN_SYSTEM) {
        *b = new_of_old[*b as usize];
    }
}

/// The structure of the normal equations for one topology of a graph.
#[derive(Clone, Debug, Default)]
pub struct Structure {
    /// Block of each vertex (by insertion index), or [`NOT_IN_SYSTEM`] for fixed vertices.
    pub block_of: Vec<u32>,
    /// Vertex (insertion index) of each block.
    pub vertex_of_block: Vec<u32>,
    /// The pattern of `H`.
    pub pattern: BlockPattern,
    /// Per edge family (in the graph's family order), the slots of its edges.
    pub layouts: Vec<FamilyLayout>,
    pub(crate) topology_version: u64,
}

impl Structure {
    /// Builds the structure of `H` for the graph as it is now.
    ///
    /// Free, non-marginalized vertices come first (in insertion order), then marginalized
    /// ones, so that a Schur complement can eliminate a trailing block-diagonal part.
    pub fn build(graph: &Graph) -> Result<Self, OptimizeError> {
        Self::build_with(graph, true)
    }

    /// [`build`](Self::build), with the pattern's scalar row indices only when `scalar_rows`
    /// (see [`BlockPattern::from_block_adjacency_with`]).
    pub fn build_with(graph: &Graph, scalar_rows: bool) -> Result<Self, OptimizeError> {
        let nv = graph.num_vertices();
        let mut block_of = vec![NOT_IN_SYSTEM; nv];
        let mut vertex_of_block = Vec::new();
        let mut block_dim = Vec::new();
        for pass_marg in [false, true] {
            for v in 0..nv {
                let e = graph.entry(v);
                if !e.fixed && e.marginalized == pass_marg {
                    block_of[v] = vertex_of_block.len() as u32;
                    vertex_of_block.push(v as u32);
                    block_dim.push(graph.vertex_dim(crate::AnyVertexId(v as u32)));
                }
            }
        }
        let num_kept_blocks = (0..nv)
            .filter(|&v| !graph.entry(v).fixed && !graph.entry(v).marginalized)
            .count();
        let nb = block_dim.len();
        if nb == 0 {
            return Err(OptimizeError::NothingToOptimize);
        }
        // Fill-reducing order of the kept blocks (AMD on their block graph, see `ordering`); marginalized blocks
        // stay last, for the Schur complement. Ordering here, once, spares every factorization
        // a permutation of H.
        let kept_adj = block_adjacency(graph, &block_of, nb, |i, j| {
            i < num_kept_blocks && j < num_kept_blocks
        });
        let kept = BlockPattern::blocks_only(
            block_dim[..num_kept_blocks].to_vec(),
            kept_adj[..num_kept_blocks].to_vec(),
        );
        let best = crate::solver::ordering::best(&kept).map_err(OptimizeError::Solver)?;
        let order = best.order;
        let mut new_of_old: Vec<u32> = (0..nb as u32).collect();
        for (new, &old) in order.iter().enumerate() {
            new_of_old[old] = new as u32;
        }
        renumber(
            &new_of_old,
            &mut block_of,
            &mut vertex_of_block,
            &mut block_dim,
        );
        order_marginalized(
            graph,
            &mut block_of,
            &mut vertex_of_block,
            &mut block_dim,
            num_kept_blocks,
        );
        let adj = block_adjacency(graph, &block_of, nb, |_, _| true);
        let mut pattern = BlockPattern::from_block_adjacency_with(block_dim, adj, scalar_rows)?;
        pattern.num_kept_blocks = num_kept_blocks;
        pattern.ordered = true;
        pattern.orderings_tried = best.tried;

        let mut layouts = Vec::with_capacity(graph.families.len());
        for fam in &graph.families {
            let n_v = fam.arity();
            let mut layout = FamilyLayout {
                b_offset: Vec::with_capacity(fam.len() * n_v),
                pairs: Vec::with_capacity(fam.len() * n_v * (n_v + 1) / 2),
            };
            for e in 0..fam.len() {
                let vs = fam.edge_vertices(e);
                for &(g, _) in vs {
                    let b = block_of[g as usize];
                    layout.b_offset.push(if b == NOT_IN_SYSTEM {
                        NOT_IN_SYSTEM
                    } else {
                        pattern.block_start[b as usize] as u32
                    });
                }
                for k in 0..n_v {
                    for l in k..n_v {
                        let (bk, bl) = (block_of[vs[k].0 as usize], block_of[vs[l].0 as usize]);
                        if bk == NOT_IN_SYSTEM || bl == NOT_IN_SYSTEM {
                            layout.pairs.push(PairSlot {
                                base: NOT_IN_SYSTEM,
                                col0: 0,
                                transposed: false,
                            });
                            continue;
                        }
                        let (i, j) = (bk.min(bl) as usize, bk.max(bl) as usize);
                        let base = pattern.block_base(i, j).expect("edge block in pattern");
                        layout.pairs.push(PairSlot {
                            base: base as u32,
                            col0: pattern.block_start[j] as u32,
                            transposed: bk > bl,
                        });
                    }
                }
            }
            layouts.push(layout);
        }
        Ok(Self {
            block_of,
            vertex_of_block,
            pattern,
            layouts,
            topology_version: graph.topology_version,
        })
    }

    /// Whether this structure still describes the graph's topology.
    pub fn is_current(&self, graph: &Graph) -> bool {
        self.topology_version == graph.topology_version
    }
}
