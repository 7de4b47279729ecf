//! Sparse Cholesky with faer: ordering and symbolic analysis once, numeric refactor per call.
//!
//! Measured choices (see `../shared/PERF-NOTES.md`):
//! - the fill-reducing ordering is AMD on the *block* graph, expanded to scalars: faster to
//!   compute than scalar AMD and with the same or less fill; when the factorization is
//!   expensive, AMD is restarted a few times and the cheapest ordering kept ([`ordering`]);
//! - faer's automatic simplicial/supernodal choice is wrong on some pose graphs, so by default
//!   both are analyzed and the first factorization times both, keeping the faster;
//! - the factor's value buffer and the workspace are kept across factorizations;
//! - factorization is sequential (a second thread never helped on two cores).

use std::time::Instant;

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LltRef, SymbolicCholesky,
    SymbolicCholeskyRaw, SymmetricOrdering,
};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

use super::block_cholesky::BlockFactor;
use super::ordering;
use super::LinearSolver;
use crate::error::SolverError;
use crate::structure::BlockPattern;

/// A pivot below this fraction of the largest diagonal entry marks a singular direction:
/// beyond a condition number of about 1e14 a double-precision step is meaningless.
pub const PIVOT_TOLERANCE: f64 = 1e-14;

/// Average number of entries per column of `L` above which the supernodal factorization is
/// used ([`SupernodalChoice::ByFill`]). From the measurements in `../shared/PERF-NOTES.md`:
/// Intel (9 per column) is faster simplicial; M3500 (18), parking-garage (42), sphere2500 (107)
/// and the BA reduced systems are faster supernodal.
pub const SUPERNODAL_FILL_PER_COLUMN: f64 = 14.0;

/// Average number of entries per column of `L` up to which a pattern already in a
/// fill-reducing block order is factored by the block factorization of
/// [`block_cholesky`](super::block_cholesky) (dense blocks, precomputed updates), faster than
/// faer's scalar simplicial and supernodal codes on sparse factors (measured on the shared
/// datasets, see `benches/phases.rs`).
pub const BLOCK_FILL_PER_COLUMN: f64 = 60.0;

/// How to choose between the block, simplicial and supernodal factorizations.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SupernodalChoice {
    /// By the number of entries per column of `L` (known exactly from the ordering): up to
    /// [`BLOCK_FILL_PER_COLUMN`] the block factorization (for ordered patterns), above
    /// [`SUPERNODAL_FILL_PER_COLUMN`] supernodal, simplicial in between.
    #[default]
    ByFill,
    /// Analyze all; time one factorization of each on the first values; keep the fastest.
    Measure,
    /// faer's own heuristic.
    FaerAuto,
    /// Always simplicial (best for very sparse 2D graphs).
    Simplicial,
    /// Always supernodal (best for 3D graphs and dense fronts).
    Supernodal,
    /// Always the block factorization (for a pattern already in a fill-reducing order;
    /// others fall back to simplicial).
    Block,
}

/// One factorization method, analyzed for the pattern.
enum Candidate {
    Faer(Factor),
    Block(BlockFactor),
}

impl Candidate {
    fn factor(
        &mut self,
        a: SparseColMatRef<'_, usize, f64>,
        epsilon: f64,
    ) -> Result<(), SolverError> {
        match self {
            Candidate::Faer(f) => f.factor(a, epsilon),
            Candidate::Block(b) => b.factor(a.val(), epsilon),
        }
    }
    fn solve(&mut self, rhs: &mut [f64]) {
        match self {
            Candidate::Faer(f) => f.solve(rhs),
            Candidate::Block(b) => b.solve(rhs),
        }
    }
    fn kind(&self) -> &'static str {
        match self {
            Candidate::Faer(f) if f.is_supernodal() => "supernodal",
            Candidate::Faer(_) => "simplicial",
            Candidate::Block(_) => "block",
        }
    }
    fn nnz(&self) -> usize {
        match self {
            Candidate::Faer(f) => f.symbolic.len_val(),
            Candidate::Block(b) => b.len(),
        }
    }
}

struct Factor {
    symbolic: SymbolicCholesky<usize>,
    l_values: Vec<f64>,
    mem: MemBuffer,
    /// Position of every diagonal entry of `L` in `l_values`: a replaced (infinite) or NaN
    /// pivot always shows there, so checking them is enough.
    diag: Vec<usize>,
    /// For a supernodal factor of an already ordered matrix: its lower triangle, gathered from
    /// the upper one through a precomputed map. faer's supernodal code reads the lower
    /// triangle and would otherwise transpose `H` at every factorization (9% of an iteration
    /// on parking-garage).
    lower: Option<LowerCopy>,
}

/// The lower triangle (CSC) of a symmetric matrix stored as its upper triangle.
struct LowerCopy {
    pattern: SymbolicSparseColMat<usize>,
    /// Position in the upper value array of each lower entry.
    source: Vec<usize>,
    values: Vec<f64>,
}

impl LowerCopy {
    fn new(upper: SymbolicSparseColMatRef<'_, usize>) -> Self {
        let n = upper.ncols();
        let (col_ptr, row_idx) = (upper.col_ptr(), upper.row_idx());
        let mut count = vec![0usize; n];
        for &i in row_idx {
            count[i] += 1;
        }
        let mut lower_ptr = Vec::with_capacity(n + 1);
        lower_ptr.push(0);
        for c in &count {
            lower_ptr.push(lower_ptr.last().unwrap() + c);
        }
        let mut fill = lower_ptr[..n].to_vec();
        let nnz = row_idx.len();
        let mut lower_rows = vec![0usize; nnz];
        let mut source = vec![0usize; nnz];
        // Upper column j, row i becomes lower column i, row j; visiting j in increasing order
        // keeps the rows of every lower column sorted.
        for j in 0..n {
            for p in col_ptr[j]..col_ptr[j + 1] {
                let i = row_idx[p];
                lower_rows[fill[i]] = j;
                source[fill[i]] = p;
                fill[i] += 1;
            }
        }
        Self {
            pattern: SymbolicSparseColMat::new_checked(n, n, lower_ptr, None, lower_rows),
            source,
            values: vec![0.0; nnz],
        }
    }

    fn gather(&mut self, upper_values: &[f64]) -> SparseColMatRef<'_, usize, f64> {
        for (v, &p) in self.values.iter_mut().zip(&self.source) {
            *v = upper_values[p];
        }
        SparseColMatRef::new(self.pattern.as_ref(), &self.values)
    }
}

/// Positions of the diagonal of `L` in its value array.
fn diagonal_positions(symbolic: &SymbolicCholesky<usize>) -> Vec<usize> {
    match symbolic.raw() {
        SymbolicCholeskyRaw::Simplicial(s) => {
            // Lower CSC with sorted rows: the diagonal is the first entry of each column.
            s.col_ptr()[..s.ncols()].to_vec()
        }
        SymbolicCholeskyRaw::Supernodal(s) => {
            let mut out = Vec::with_capacity(s.ncols());
            for k in 0..s.n_supernodes() {
                let (begin, end) = (s.supernode_begin()[k], s.supernode_end()[k]);
                let width = end - begin;
                let below = s.col_ptr_for_row_idx()[k + 1] - s.col_ptr_for_row_idx()[k];
                let nrows = width + below;
                let base = s.col_ptr_for_val()[k];
                out.extend((0..width).map(|c| base + c * nrows + c));
            }
            out
        }
    }
}

impl Factor {
    /// `order`: a fill-reducing permutation (forward, inverse), or `None` when the matrix is
    /// already in such an order (then nothing is permuted at each factorization).
    fn new(
        a: SymbolicSparseColMatRef<'_, usize>,
        order: Option<(&[usize], &[usize])>,
        threshold: SupernodalThreshold,
    ) -> Result<Self, SolverError> {
        let ordering =
            match order {
                Some((perm, perm_inv)) => SymmetricOrdering::Custom(
                    faer::perm::PermRef::new_checked(perm, perm_inv, a.nrows()),
                ),
                None => SymmetricOrdering::Identity,
            };
        let params = CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: threshold,
            ..Default::default()
        };
        let symbolic = factorize_symbolic_cholesky(a, Side::Upper, ordering, params)
            .map_err(|e| SolverError::Factorization(format!("{e:?}")))?;
        let req = StackReq::any_of(&[
            symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
            symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
        ]);
        let mem = MemBuffer::try_new(req)
            .map_err(|_| SolverError::Factorization("out of memory".into()))?;
        let l_values = vec![0.0; symbolic.len_val()];
        let diag = diagonal_positions(&symbolic);
        let lower = (order.is_none()
            && matches!(symbolic.raw(), SymbolicCholeskyRaw::Supernodal(_)))
        .then(|| LowerCopy::new(a));
        Ok(Self {
            symbolic,
            l_values,
            mem,
            diag,
            lower,
        })
    }

    /// Factors `a`. A pivot at or below `epsilon` (including every negative one) is replaced by
    /// infinity, which zeroes that direction; finding one afterwards means `a` is singular or
    /// indefinite, reported as an error rather than a huge or NaN step.
    fn factor(
        &mut self,
        a: SparseColMatRef<'_, usize, f64>,
        epsilon: f64,
    ) -> Result<(), SolverError> {
        let regularization = LltRegularization {
            dynamic_regularization_delta: f64::INFINITY,
            dynamic_regularization_epsilon: epsilon,
        };
        let (a, side) = match &mut self.lower {
            Some(lower) => (lower.gather(a.val()), Side::Lower),
            None => (a, Side::Upper),
        };
        self.symbolic
            .factorize_numeric_llt(
                &mut self.l_values,
                a,
                side,
                regularization,
                Par::Seq,
                MemStack::new(&mut self.mem),
                Default::default(),
            )
            .map(|_| ())
            .map_err(|e| match e {
                faer::linalg::cholesky::llt::factor::LltError::NonPositivePivot { index } => {
                    SolverError::NotPositiveDefinite {
                        column: Some(index),
                    }
                }
            })?;
        if self.diag.iter().any(|&d| !self.l_values[d].is_finite()) {
            return Err(SolverError::NotPositiveDefinite { column: None });
        }
        Ok(())
    }

    fn solve(&mut self, rhs: &mut [f64]) {
        let n = rhs.len();
        let llt = LltRef::new(&self.symbolic, &self.l_values);
        llt.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(rhs, n, 1),
            Par::Seq,
            MemStack::new(&mut self.mem),
        );
    }

    fn is_supernodal(&self) -> bool {
        matches!(self.symbolic.raw(), SymbolicCholeskyRaw::Supernodal(_))
    }
}

/// Sparse Cholesky `H = L Lᵀ` (faer), with a block-AMD ordering computed once per pattern.
#[derive(Default)]
pub struct SparseCholesky {
    /// How to choose simplicial or supernodal.
    pub choice: SupernodalChoice,
    pattern: Option<SymbolicSparseColMat<usize>>,
    candidates: Vec<Candidate>,
    chosen: Option<usize>,
    factored: bool,
    /// How many block orderings were compared to pick the one in use.
    orderings_tried: usize,
}

impl SparseCholesky {
    /// A solver with the given simplicial/supernodal policy.
    pub fn new(choice: SupernodalChoice) -> Self {
        Self {
            choice,
            ..Default::default()
        }
    }

    /// Whether the factorization in use is supernodal (after the first `factor`).
    pub fn is_supernodal(&self) -> Option<bool> {
        self.kind().map(|k| k == "supernodal")
    }

    /// The factorization in use: "block", "simplicial" or "supernodal".
    pub fn kind(&self) -> Option<&'static str> {
        self.chosen.map(|c| self.candidates[c].kind())
    }

    /// Number of stored entries of the factor `L` in use.
    pub fn factor_nnz(&self) -> Option<usize> {
        self.chosen.map(|c| self.candidates[c].nnz())
    }
}

/// A block order expanded to a scalar permutation (forward, inverse).
fn scalar_permutation(pattern: &BlockPattern, block_order: &[usize]) -> (Vec<usize>, Vec<usize>) {
    let n = pattern.dim();
    let mut perm = Vec::with_capacity(n);
    for &b in block_order {
        perm.extend(pattern.block_start[b]..pattern.block_start[b + 1]);
    }
    let mut inv = vec![0usize; n];
    for (new, &old) in perm.iter().enumerate() {
        inv[old] = new;
    }
    (perm, inv)
}

impl LinearSolver for SparseCholesky {
    fn name(&self) -> &str {
        "cholesky"
    }

    fn analyze(&mut self, pattern: &BlockPattern) -> Result<(), SolverError> {
        let n = pattern.dim();
        let sym = SymbolicSparseColMat::new_checked(
            n,
            n,
            pattern.col_ptr.clone(),
            None,
            pattern.row_idx.clone(),
        );
        // The structure of a graph already orders its blocks: then nothing is permuted at
        // each factorization. Other patterns (a reduced camera system) are ordered here.
        let (owned_order, cost) = if pattern.ordered {
            let identity: Vec<usize> = (0..pattern.num_blocks()).collect();
            self.orderings_tried = pattern.orderings_tried;
            (None, ordering::factor_cost(pattern, &identity)?)
        } else {
            let best = ordering::best(pattern)?;
            self.orderings_tried = best.tried;
            (Some(scalar_permutation(pattern, &best.order)), best.cost)
        };
        let order = owned_order
            .as_ref()
            .map(|(p, i)| (p.as_slice(), i.as_slice()));
        let faer = |t| Factor::new(sym.as_ref(), order, t).map(Candidate::Faer);
        let block = || BlockFactor::new(pattern).map(Candidate::Block);
        const SIMPLICIAL: SupernodalThreshold = SupernodalThreshold::FORCE_SIMPLICIAL;
        const SUPERNODAL: SupernodalThreshold = SupernodalThreshold::FORCE_SUPERNODAL;
        self.candidates = match self.choice {
            SupernodalChoice::ByFill => {
                // nnz(L) is known exactly from the block ordering's cost: no need for a
                // simplicial analysis first (23 ms on sphere2500) to decide.
                let fill = cost.nnz / n.max(1) as f64;
                vec![if fill <= BLOCK_FILL_PER_COLUMN && pattern.ordered {
                    block()?
                } else if fill > SUPERNODAL_FILL_PER_COLUMN {
                    faer(SUPERNODAL)?
                } else {
                    faer(SIMPLICIAL)?
                }]
            }
            SupernodalChoice::Measure => {
                let mut c = vec![faer(SIMPLICIAL)?, faer(SUPERNODAL)?];
                if pattern.ordered {
                    c.push(block()?);
                }
                c
            }
            SupernodalChoice::FaerAuto => vec![faer(SupernodalThreshold::AUTO)?],
            SupernodalChoice::Simplicial => vec![faer(SIMPLICIAL)?],
            SupernodalChoice::Supernodal => vec![faer(SUPERNODAL)?],
            SupernodalChoice::Block if pattern.ordered => vec![block()?],
            SupernodalChoice::Block => vec![faer(SIMPLICIAL)?],
        };
        self.chosen = (self.candidates.len() == 1).then_some(0);
        self.pattern = Some(sym);
        self.factored = false;
        Ok(())
    }

    fn factor(&mut self, pattern: &BlockPattern, values: &[f64]) -> Result<(), SolverError> {
        self.factored = false;
        let max_diag =
            (0..pattern.dim()).fold(0.0f64, |m, j| m.max(values[pattern.diag_index(j)].abs()));
        let epsilon = PIVOT_TOLERANCE * max_diag.max(f64::MIN_POSITIVE);
        let sym = self.pattern.as_ref().ok_or(SolverError::NotFactored)?;
        let a = SparseColMatRef::new(sym.as_ref(), values);
        match self.chosen {
            Some(c) => self.candidates[c].factor(a, epsilon)?,
            None => {
                // First values: time every candidate, keep the fastest that succeeds.
                let mut best: Option<(usize, f64)> = None;
                let mut last_err = None;
                for (i, f) in self.candidates.iter_mut().enumerate() {
                    let t = Instant::now();
                    match f.factor(a, epsilon) {
                        Ok(()) => {
                            let s = t.elapsed().as_secs_f64();
                            if best.is_none_or(|(_, b)| s < b) {
                                best = Some((i, s));
                            }
                        }
                        Err(e) => last_err = Some(e),
                    }
                }
                match best {
                    Some((i, _)) => {
                        // Keep only the winner; its factor holds the current values.
                        let winner = self.candidates.swap_remove(i);
                        self.candidates = vec![winner];
                        self.chosen = Some(0);
                    }
                    None => return Err(last_err.expect("at least one candidate")),
                }
            }
        }
        self.factored = true;
        Ok(())
    }

    fn details(&self) -> String {
        match (self.kind(), self.factor_nnz()) {
            (Some(kind), Some(nnz)) => format!(
                "{kind} LLT, block-AMD ordering (best of {}), nnz(L) = {nnz}",
                self.orderings_tried.max(1)
            ),
            _ => String::from("not factored yet"),
        }
    }

    fn solve(&mut self, rhs: &mut [f64]) -> Result<(), SolverError> {
        if !self.factored {
            return Err(SolverError::NotFactored);
        }
        let c = self.chosen.ok_or(SolverError::NotFactored)?;
        self.candidates[c].solve(rhs);
        if rhs.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(SolverError::NonFinite)
        }
    }
}
