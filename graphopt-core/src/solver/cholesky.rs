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

/// How to choose between simplicial and supernodal factorization.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SupernodalChoice {
    /// Simplicial symbolic analysis first; if `L` has more than
    /// [`SUPERNODAL_FILL_PER_COLUMN`] entries per column, supernodal instead.
    #[default]
    ByFill,
    /// Analyze both; time one factorization of each on the first values; keep the faster.
    Measure,
    /// faer's own heuristic.
    FaerAuto,
    /// Always simplicial (best for very sparse 2D graphs).
    Simplicial,
    /// Always supernodal (best for 3D graphs and dense fronts).
    Supernodal,
}

struct Factor {
    symbolic: SymbolicCholesky<usize>,
    l_values: Vec<f64>,
    mem: MemBuffer,
    /// Position of every diagonal entry of `L` in `l_values`: a replaced (infinite) or NaN
    /// pivot always shows there, so checking them is enough.
    diag: Vec<usize>,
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
        Ok(Self {
            symbolic,
            l_values,
            mem,
            diag,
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
        self.symbolic
            .factorize_numeric_llt(
                &mut self.l_values,
                a,
                Side::Upper,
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
    candidates: Vec<Factor>,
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
        self.chosen.map(|c| self.candidates[c].is_supernodal())
    }

    /// Number of stored entries of the factor `L` in use.
    pub fn factor_nnz(&self) -> Option<usize> {
        self.chosen.map(|c| self.candidates[c].symbolic.len_val())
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
        let thresholds: &[SupernodalThreshold] = match self.choice {
            SupernodalChoice::ByFill => {
                // nnz(L) is known exactly from the block ordering's cost: no need for a
                // simplicial analysis first (23 ms on sphere2500) to decide.
                let fill = cost.nnz / n.max(1) as f64;
                let threshold = if fill > SUPERNODAL_FILL_PER_COLUMN {
                    SupernodalThreshold::FORCE_SUPERNODAL
                } else {
                    SupernodalThreshold::FORCE_SIMPLICIAL
                };
                self.candidates = vec![Factor::new(sym.as_ref(), order, threshold)?];
                self.chosen = Some(0);
                self.pattern = Some(sym);
                self.factored = false;
                return Ok(());
            }
            SupernodalChoice::Measure => &[
                SupernodalThreshold::FORCE_SIMPLICIAL,
                SupernodalThreshold::FORCE_SUPERNODAL,
            ],
            SupernodalChoice::FaerAuto => &[SupernodalThreshold::AUTO],
            SupernodalChoice::Simplicial => &[SupernodalThreshold::FORCE_SIMPLICIAL],
            SupernodalChoice::Supernodal => &[SupernodalThreshold::FORCE_SUPERNODAL],
        };
        self.candidates = thresholds
            .iter()
            .map(|&t| Factor::new(sym.as_ref(), order, t))
            .collect::<Result<_, _>>()?;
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
        match (self.is_supernodal(), self.factor_nnz()) {
            (Some(sn), Some(nnz)) => format!(
                "{} LLT, block-AMD ordering (best of {}), nnz(L) = {nnz}",
                if sn { "supernodal" } else { "simplicial" },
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
