//! Sparse Cholesky: ordering and symbolic analysis once, numeric refactor per call.
//!
//! Measured choices (see `../shared/PERF-NOTES.md` and the README):
//! - the fill-reducing ordering is AMD on the *block* graph, expanded to scalars: faster to
//!   compute than scalar AMD and with the same or less fill; when the factorization is
//!   expensive, AMD is restarted a few times and the cheapest ordering kept ([`ordering`]);
//! - the factorization is chosen by the fill of `L` (known exactly from the ordering): our
//!   block factorization (`solver/block_cholesky.rs`) for sparse factors, faer's supernodal one
//!   for dense fronts, faer's simplicial one otherwise ([`SupernodalChoice`]);
//! - the supernodal factor is computed in single precision and the step refined in double
//!   ([`Precision`]);
//! - value buffers and workspaces are kept across factorizations;
//! - factorization is sequential (a second thread never helped on two cores).

use std::sync::Arc;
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

use super::block_cholesky::{BlockFactor, BlockSymbolic};
use super::ordering;
use super::LinearSolver;
use crate::error::SolverError;
use crate::structure::BlockPattern;

/// A pivot below this fraction of the largest diagonal entry marks a singular direction:
/// beyond a condition number of about 1e14 a double-precision step is meaningless.
pub const PIVOT_TOLERANCE: f64 = 1e-14;

/// Average number of entries per column of `L` above which faer's supernodal factorization is
/// used rather than its simplicial one ([`SupernodalChoice::ByFill`]), for patterns the block
/// factorization does not take (not in a fill-reducing block order, such as a reduced camera
/// system, or above [`BLOCK_FACTOR_BLOCKS_PER_COLUMN`]). Between the two faer codes, measured in
/// `../shared/PERF-NOTES.md`: Intel (9 per column) is faster simplicial; M3500 (18),
/// parking-garage (42), sphere2500 (92) and the BA reduced systems are faster supernodal.
pub const SUPERNODAL_FILL_PER_COLUMN: f64 = 14.0;

/// Average number of *blocks* per block column of `L` (entries per column over the mean block
/// dimension) up to which a pattern already in a fill-reducing block order is factored by the
/// block factorization of `solver/block_cholesky.rs` (dense blocks, precomputed updates), faster
/// than faer's scalar simplicial and supernodal codes on sparse factors. Its cost grows with
/// the square of the blocks per column (one small dense update per pair), the supernodal
/// code's with the flops, done in larger dense kernels: the crossover is in blocks, not in
/// entries. Measured (`benches/phases.rs`, and the whole optimization pinned, alternating):
/// Intel (3 blocks per column) 0.25 ms against 0.54 simplicial; M3500 (6) 1.7 against 3.7 ms
/// supernodal; parking-garage (7 blocks of 6) 4.4 against 6.1 ms; the simulated 2D worlds of
/// 3,000 poses (10 blocks) even, of 10,000 (13) and 20,000 poses (14) 0.67 and 0.58 of the
/// block time supernodal (mixed precision); sphere2500 (15 blocks of 6) 40 against 33 ms.
pub const BLOCK_FACTOR_BLOCKS_PER_COLUMN: f64 = 10.0;

/// Whether a factor of `nnz` entries for `pattern` is sparse enough for the block factorization
/// (at most [`BLOCK_FACTOR_BLOCKS_PER_COLUMN`] blocks per block column, on average).
fn block_factor_fits(pattern: &BlockPattern, nnz: f64) -> bool {
    let n = pattern.dim().max(1) as f64;
    let mean_dim = n / pattern.num_blocks().max(1) as f64;
    // Its scatter map holds positions in L as u32.
    nnz / n <= BLOCK_FACTOR_BLOCKS_PER_COLUMN * mean_dim && nnz < u32::MAX as f64
}

/// How to choose between the block, simplicial and supernodal factorizations.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SupernodalChoice {
    /// By the fill of `L` (known exactly from the ordering): up to
    /// [`BLOCK_FACTOR_BLOCKS_PER_COLUMN`] blocks per block column the block factorization (for
    /// ordered patterns); otherwise, by entries per column, above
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
    Faer(Box<Factor>),
    Block(Box<BlockFactor>),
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
    fn solve(&mut self, rhs: &mut [f64], tolerance: f64) -> Result<(), SolverError> {
        match self {
            Candidate::Faer(f) => f.solve(rhs, tolerance),
            Candidate::Block(b) => {
                b.solve(rhs);
                Ok(())
            }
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
    /// The single-precision factor with iterative refinement ([`Precision::Mixed`]); only with
    /// `lower`, whose double values serve for the residuals.
    mixed: Option<Mixed>,
    /// Whether the last factorization is the single-precision one.
    single: bool,
    /// Pivot tolerance of the last factorization (for a fallback to double precision).
    epsilon: f64,
}

/// Refinement solves at most per right-hand side before falling back to double precision.
pub const MAX_REFINEMENTS: usize = 5;

/// Relative residual `‖H x − b‖∞ ≤ tol · ‖b‖∞` at which refinement stops: about what a
/// double-precision factorization achieves.
pub const REFINEMENT_TOLERANCE: f64 = 1e-6;

/// A pivot below this fraction of the largest diagonal entry is too small to trust in single
/// precision: the factorization is redone in double precision.
pub const SINGLE_PIVOT_TOLERANCE: f64 = 1e-6;

/// How the supernodal factorization (the one that dominates 3D pose graphs) computes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Precision {
    /// Factor `H` in `f32`, then refine the solution with `f64` residuals until
    /// [`REFINEMENT_TOLERANCE`] (as Ceres' `use_mixed_precision_solves`): on sphere2500 the
    /// factorization takes 23 ms instead of 32, one or two refinement solves are needed. A
    /// pivot below [`SINGLE_PIVOT_TOLERANCE`], or a refinement that does not converge within
    /// [`MAX_REFINEMENTS`] solves (`H` too ill-conditioned for `f32`), falls back to `f64`,
    /// and the factor stays in `f64` from then on.
    #[default]
    Mixed,
    /// Factor in `f64`.
    Double,
}

/// The single-precision factor and the buffers of its refinement.
struct Mixed {
    l_values: Vec<f32>,
    a_values: Vec<f32>,
    mem: MemBuffer,
    x: Vec<f64>,
    r: Vec<f64>,
    z: Vec<f64>,
    p: Vec<f64>,
    q: Vec<f64>,
    d: Vec<f32>,
    /// Set when refinement failed once: then only double precision is used.
    disabled: bool,
    /// Refinement solves so far (for reports).
    solves: usize,
    rhs: usize,
}

/// `y = H x` for the symmetric `H` whose lower triangle (CSC) is given.
fn lower_sym_matvec(
    pattern: SymbolicSparseColMatRef<'_, usize>,
    values: &[f64],
    x: &[f64],
    y: &mut [f64],
) {
    y.iter_mut().for_each(|v| *v = 0.0);
    let (col_ptr, row_idx) = (pattern.col_ptr(), pattern.row_idx());
    for j in 0..pattern.ncols() {
        let xj = x[j];
        let mut acc = 0.0;
        for p in col_ptr[j]..col_ptr[j + 1] {
            let (i, v) = (row_idx[p], values[p]);
            y[i] += v * xj;
            if i != j {
                acc += v * x[i];
            }
        }
        y[j] += acc;
    }
}

/// `z = M⁻¹ r` with the single-precision factor `M`.
fn precondition(
    llt: &LltRef<'_, usize, f32>,
    d: &mut [f32],
    mem: &mut MemBuffer,
    r: &[f64],
    z: &mut [f64],
) {
    for (d, &r) in d.iter_mut().zip(r) {
        *d = r as f32;
    }
    let n = d.len();
    llt.solve_in_place_with_conj(
        Conj::No,
        MatMut::from_column_major_slice_mut(d, n, 1),
        Par::Seq,
        MemStack::new(mem),
    );
    for (z, &d) in z.iter_mut().zip(d.iter()) {
        *z = d as f64;
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

/// The double-precision numeric factorization of `a` (given by its `side` triangle) into
/// `l_values`; see [`Factor::factor`] for the pivot rule.
fn factor_double(
    symbolic: &SymbolicCholesky<usize>,
    l_values: &mut [f64],
    mem: &mut MemBuffer,
    diag: &[usize],
    a: SparseColMatRef<'_, usize, f64>,
    side: Side,
    epsilon: f64,
) -> Result<(), SolverError> {
    let regularization = LltRegularization {
        dynamic_regularization_delta: f64::INFINITY,
        dynamic_regularization_epsilon: epsilon,
    };
    symbolic
        .factorize_numeric_llt(
            l_values,
            a,
            side,
            regularization,
            Par::Seq,
            MemStack::new(mem),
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
    if diag.iter().any(|&d| !l_values[d].is_finite()) {
        return Err(SolverError::NotPositiveDefinite { column: None });
    }
    Ok(())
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

    fn gather(&mut self, upper_values: &[f64]) {
        for (v, &p) in self.values.iter_mut().zip(&self.source) {
            *v = upper_values[p];
        }
    }

    fn matrix(&self) -> SparseColMatRef<'_, usize, f64> {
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
        precision: Precision,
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
        // The lower copy spares faer a transpose of an already ordered upper triangle, and is
        // what the single-precision factor and its refinement work on: a permuted pattern (the
        // Schur complement's reduced camera system) gets one too when the factor is mixed, so
        // that the precision asked for reaches every supernodal factorization.
        let lower = ((order.is_none() || precision == Precision::Mixed)
            && matches!(symbolic.raw(), SymbolicCholeskyRaw::Supernodal(_)))
        .then(|| LowerCopy::new(a));
        let mixed = match (&lower, precision) {
            (Some(lower), Precision::Mixed) => {
                let req = StackReq::any_of(&[
                    symbolic.factorize_numeric_llt_scratch::<f32>(Par::Seq, Default::default()),
                    symbolic.solve_in_place_scratch::<f32>(1, Par::Seq),
                ]);
                let n = a.ncols();
                Some(Mixed {
                    l_values: vec![0.0; symbolic.len_val()],
                    a_values: vec![0.0; lower.values.len()],
                    mem: MemBuffer::try_new(req)
                        .map_err(|_| SolverError::Factorization("out of memory".into()))?,
                    x: vec![0.0; n],
                    r: vec![0.0; n],
                    z: vec![0.0; n],
                    p: vec![0.0; n],
                    q: vec![0.0; n],
                    d: vec![0.0; n],
                    disabled: false,
                    solves: 0,
                    rhs: 0,
                })
            }
            _ => None,
        };
        Ok(Self {
            symbolic,
            l_values,
            mem,
            diag,
            lower,
            mixed,
            single: false,
            epsilon: 0.0,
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
        self.epsilon = epsilon;
        self.single = false;
        let Some(lower) = &mut self.lower else {
            return factor_double(
                &self.symbolic,
                &mut self.l_values,
                &mut self.mem,
                &self.diag,
                a,
                Side::Upper,
                epsilon,
            );
        };
        lower.gather(a.val());
        let lower = &*lower;
        let a = lower.matrix();
        if let Some(m) = self.mixed.as_mut().filter(|m| !m.disabled) {
            for (s, &v) in m.a_values.iter_mut().zip(a.val()) {
                *s = v as f32;
            }
            // Relative to the largest diagonal entry, unscaled: a system whose unknowns differ
            // in scale by many orders (a BAL camera's focal length and distortion) fails here,
            // as it should: a residual test could not see how inaccurate its f32 step is.
            let single_epsilon = (epsilon / PIVOT_TOLERANCE * SINGLE_PIVOT_TOLERANCE) as f32;
            let a32 = SparseColMatRef::new(lower.pattern.as_ref(), &m.a_values);
            let ok = self
                .symbolic
                .factorize_numeric_llt(
                    &mut m.l_values,
                    a32,
                    Side::Lower,
                    LltRegularization {
                        dynamic_regularization_delta: f32::INFINITY,
                        dynamic_regularization_epsilon: single_epsilon,
                    },
                    Par::Seq,
                    MemStack::new(&mut m.mem),
                    Default::default(),
                )
                .is_ok()
                && self.diag.iter().all(|&d| m.l_values[d].is_finite());
            if ok {
                self.single = true;
                return Ok(());
            }
            // A pivot too small for single precision: double from now on (the values change
            // little between iterations, so an f32 attempt would fail again).
            m.disabled = true;
        }
        self.factor_lower_double(epsilon)
    }

    /// Solves with the last factor; the single-precision one refined until the relative
    /// residual is at most `tolerance` (at least [`REFINEMENT_TOLERANCE`]).
    fn solve(&mut self, rhs: &mut [f64], tolerance: f64) -> Result<(), SolverError> {
        let tolerance = tolerance.max(REFINEMENT_TOLERANCE);
        if self.single {
            let (Some(m), Some(lower)) = (self.mixed.as_mut(), self.lower.as_ref()) else {
                unreachable!("single precision needs the lower copy");
            };
            let b_norm = inf_norm(rhs);
            m.rhs += 1;
            // Conjugate gradients on H x = b preconditioned by the single-precision factor:
            // the first iterate is the single-precision solution, each further one costs a
            // solve and a product with H, as a step of plain refinement would, but converges
            // faster when λ is small and H less well conditioned.
            let llt = LltRef::new(&self.symbolic, &m.l_values);
            let pattern = lower.pattern.as_ref();
            m.x.iter_mut().for_each(|v| *v = 0.0);
            m.r.copy_from_slice(rhs);
            precondition(&llt, &mut m.d, &mut m.mem, &m.r, &mut m.z);
            m.p.copy_from_slice(&m.z);
            let mut rz = dot(&m.r, &m.z);
            for _ in 0..MAX_REFINEMENTS {
                m.solves += 1;
                lower_sym_matvec(pattern, &lower.values, &m.p, &mut m.q);
                let pq = dot(&m.p, &m.q);
                if !(pq > 0.0 && rz.is_finite()) {
                    break;
                }
                let alpha = rz / pq;
                for (x, &p) in m.x.iter_mut().zip(&m.p) {
                    *x += alpha * p;
                }
                for (r, &q) in m.r.iter_mut().zip(&m.q) {
                    *r -= alpha * q;
                }
                if inf_norm(&m.r) <= tolerance * b_norm {
                    rhs.copy_from_slice(&m.x);
                    return Ok(());
                }
                precondition(&llt, &mut m.d, &mut m.mem, &m.r, &mut m.z);
                let rz_new = dot(&m.r, &m.z);
                let beta = rz_new / rz;
                rz = rz_new;
                for (p, &z) in m.p.iter_mut().zip(&m.z) {
                    *p = z + beta * *p;
                }
            }
            // `H` is too ill-conditioned for single precision: double from now on.
            m.disabled = true;
            self.single = false;
            self.factor_lower_double(self.epsilon)?;
        }
        let n = rhs.len();
        let llt = LltRef::new(&self.symbolic, &self.l_values);
        llt.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(rhs, n, 1),
            Par::Seq,
            MemStack::new(&mut self.mem),
        );
        Ok(())
    }

    /// The double-precision factorization of the gathered lower triangle.
    fn factor_lower_double(&mut self, epsilon: f64) -> Result<(), SolverError> {
        let lower = self.lower.as_ref().ok_or(SolverError::NotFactored)?;
        factor_double(
            &self.symbolic,
            &mut self.l_values,
            &mut self.mem,
            &self.diag,
            lower.matrix(),
            Side::Lower,
            epsilon,
        )
    }

    /// What precision the factor computes in, for reports.
    fn precision_note(&self) -> String {
        match &self.mixed {
            Some(m) if !m.disabled => format!(
                " (f32 factor, f64 conjugate-gradient refinement: {:.2} products with H per solve)",
                m.solves as f64 / m.rhs.max(1) as f64
            ),
            Some(_) => " (f64: too ill-conditioned for the f32 factor)".to_string(),
            None => String::new(),
        }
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
    /// Precision of the supernodal factorization.
    pub precision: Precision,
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

impl SparseCholesky {
    /// [`analyze`](LinearSolver::analyze), reusing `symbolic`, the block symbolic factor of
    /// another system over the same block graph in the same order
    /// ([`LinearSolver::block_symbolic`]; other block dimensions allowed), when the block
    /// factorization is the one chosen for `pattern`: then only the panels' layout and where
    /// each entry of `H` goes are computed, one pass over `H` (the global start's 1 × 1 and
    /// 2 × 2 systems on the optimizer's 3 × 3 analysis). Otherwise (another block graph, a
    /// fill for which another factorization is chosen) it analyzes as `analyze` does.
    pub fn analyze_sharing(
        &mut self,
        pattern: &BlockPattern,
        symbolic: &Arc<BlockSymbolic>,
    ) -> Result<(), SolverError> {
        let shareable = pattern.ordered
            && matches!(
                self.choice,
                SupernodalChoice::ByFill | SupernodalChoice::Block
            )
            && symbolic.fits(pattern);
        if !shareable {
            return self.analyze(pattern);
        }
        if self.choice == SupernodalChoice::ByFill
            && !block_factor_fits(pattern, symbolic.nnz(&pattern.block_dim) as f64)
        {
            return self.analyze(pattern);
        }
        let block = BlockFactor::with_symbolic(pattern, Arc::clone(symbolic))?;
        self.orderings_tried = pattern.orderings_tried;
        self.candidates = vec![Candidate::Block(Box::new(block))];
        self.chosen = Some(0);
        // The block factorization reads only the values: no scalar pattern is copied (on
        // parking-garage's start, half a megabyte of fresh memory, 140 page faults).
        self.pattern = None;
        self.factored = false;
        Ok(())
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

    fn block_symbolic(&self) -> Option<Arc<BlockSymbolic>> {
        self.candidates.iter().find_map(|c| match c {
            Candidate::Block(b) => Some(Arc::clone(b.symbolic())),
            Candidate::Faer(_) => None,
        })
    }

    fn analyze(&mut self, pattern: &BlockPattern) -> Result<(), SolverError> {
        let n = pattern.dim();
        // The scalar pattern, copied only for a faer factorization: the block one reads only
        // the values (parking-garage: 2 MB of fresh memory, 510 page faults, 1.4 ms).
        let sym = std::cell::OnceCell::new();
        let scalar = || {
            sym.get_or_init(|| {
                SymbolicSparseColMat::new_checked(
                    n,
                    n,
                    pattern.col_ptr.clone(),
                    None,
                    pattern.row_idx.clone(),
                )
            })
        };
        // The structure of a graph already orders its blocks: then nothing is permuted at
        // each factorization. Other patterns (a reduced camera system) are ordered here.
        let (owned_order, cost) = if pattern.ordered {
            self.orderings_tried = pattern.orderings_tried;
            (None, ordering::cost_by_counts(pattern, None))
        } else {
            let best = ordering::best(pattern)?;
            self.orderings_tried = best.tried;
            (Some(scalar_permutation(pattern, &best.order)), best.cost)
        };
        let order = owned_order
            .as_ref()
            .map(|(p, i)| (p.as_slice(), i.as_slice()));
        let precision = self.precision;
        let faer = |t| {
            Factor::new(scalar().as_ref(), order, t, precision)
                .map(|f| Candidate::Faer(Box::new(f)))
        };
        // The block pattern of L (in the structure's order) is formed only for the block
        // factorization, which needs it; the cost above is counted without it.
        let block = || {
            if pattern.ordered {
                let l = ordering::factor_pattern(pattern, None)?;
                BlockFactor::new(pattern, l).map(|b| Candidate::Block(Box::new(b)))
            } else {
                Err(SolverError::Factorization(
                    "the block factorization needs a pattern in a fill-reducing order".into(),
                ))
            }
        };
        const SIMPLICIAL: SupernodalThreshold = SupernodalThreshold::FORCE_SIMPLICIAL;
        const SUPERNODAL: SupernodalThreshold = SupernodalThreshold::FORCE_SUPERNODAL;
        self.candidates = match self.choice {
            SupernodalChoice::ByFill => {
                // nnz(L) is known exactly from the block ordering's cost: no need for a
                // simplicial analysis first (23 ms on sphere2500) to decide.
                let fill = cost.nnz / n.max(1) as f64;
                vec![if pattern.ordered && block_factor_fits(pattern, cost.nnz) {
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
        self.pattern = sym.into_inner();
        self.factored = false;
        Ok(())
    }

    fn factor(&mut self, pattern: &BlockPattern, values: &[f64]) -> Result<(), SolverError> {
        self.factored = false;
        if values.len() != pattern.nnz() {
            return Err(SolverError::Factorization(format!(
                "{} values for a pattern of {} entries",
                values.len(),
                pattern.nnz()
            )));
        }
        let max_diag =
            (0..pattern.dim()).fold(0.0f64, |m, j| m.max(values[pattern.diag_index(j)].abs()));
        let epsilon = PIVOT_TOLERANCE * max_diag.max(f64::MIN_POSITIVE);
        // The block factorization reads only the values: it needs no scalar pattern, which
        // is not kept when it is the only candidate.
        if let Some(c) = self.chosen {
            if let Candidate::Block(b) = &mut self.candidates[c] {
                b.factor(values, epsilon)?;
                self.factored = true;
                return Ok(());
            }
        }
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
                "{kind} LLT{}, block-AMD ordering (best of {}), nnz(L) = {nnz}",
                self.chosen
                    .map(|c| match &self.candidates[c] {
                        Candidate::Faer(f) => f.precision_note(),
                        Candidate::Block(_) => String::new(),
                    })
                    .unwrap_or_default(),
                self.orderings_tried.max(1)
            ),
            _ => String::from("not factored yet"),
        }
    }

    fn solve(&mut self, rhs: &mut [f64]) -> Result<(), SolverError> {
        self.solve_to(rhs, REFINEMENT_TOLERANCE)
    }

    fn solve_to(&mut self, rhs: &mut [f64], tolerance: f64) -> Result<(), SolverError> {
        if !self.factored {
            return Err(SolverError::NotFactored);
        }
        let c = self.chosen.ok_or(SolverError::NotFactored)?;
        self.candidates[c].solve(rhs, tolerance)?;
        if rhs.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(SolverError::NonFinite)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::DenseCholesky;

    /// A `k × k` grid of `d × d` blocks in natural order, SPD: a graph Laplacian plus
    /// `shift` on the diagonal; `scale[i]` scales block `i` (bad scaling = ill-conditioning).
    fn grid_system(
        k: usize,
        d: usize,
        shift: f64,
        scale: impl Fn(usize) -> f64,
    ) -> (BlockPattern, Vec<f64>) {
        let nb = k * k;
        let adj = crate::solver::ordering::grid_adjacency(k, true);
        let mut p = BlockPattern::from_block_adjacency(vec![d; nb], adj).unwrap();
        p.ordered = true;
        let n = p.dim();
        let block = |s: usize| s / d;
        let mut values = vec![0.0; p.nnz()];
        let mut degree = vec![0.0; n];
        for j in 0..n {
            for q in p.col_ptr[j]..p.col_ptr[j + 1] {
                let i = p.row_idx[q];
                if block(i) != block(j) && i % d == j % d {
                    let w = -(scale(block(i)) * scale(block(j))).sqrt();
                    values[q] = w;
                    degree[i] -= w;
                    degree[j] -= w;
                }
            }
        }
        for j in 0..n {
            values[p.diag_index(j)] = degree[j] + shift * scale(block(j));
        }
        (p, values)
    }

    fn residual(p: &BlockPattern, values: &[f64], x: &[f64], b: &[f64]) -> f64 {
        let h = DenseCholesky::densify(p, values);
        let r =
            &h * nalgebra::DVector::from_column_slice(x) - nalgebra::DVector::from_column_slice(b);
        r.amax() / nalgebra::DVector::from_column_slice(b).amax()
    }

    fn solve(
        precision: Precision,
        p: &BlockPattern,
        values: &[f64],
    ) -> (Vec<f64>, Vec<f64>, String) {
        let mut s = SparseCholesky::new(SupernodalChoice::Supernodal);
        s.precision = precision;
        s.analyze(p).unwrap();
        s.factor(p, values).unwrap();
        let b: Vec<f64> = (0..p.dim()).map(|i| ((i * 7) % 11) as f64 - 5.0).collect();
        let mut x = b.clone();
        s.solve(&mut x).unwrap();
        (x, b, s.details())
    }

    #[test]
    fn mixed_precision_reaches_the_refinement_tolerance() {
        let (p, values) = grid_system(12, 6, 0.5, |_| 1.0);
        let (x, b, details) = solve(Precision::Mixed, &p, &values);
        assert!(details.contains("f32 factor"), "{details}");
        assert!(residual(&p, &values, &x, &b) <= REFINEMENT_TOLERANCE);
        // And agrees with the double-precision solve.
        let (x64, _, details64) = solve(Precision::Double, &p, &values);
        assert!(!details64.contains("f32"), "{details64}");
        let diff = x
            .iter()
            .zip(&x64)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        let size = x64.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(diff <= 1e-4 * size, "diff {diff} of {size}");
    }

    #[test]
    fn an_ill_conditioned_system_falls_back_to_double_precision() {
        // A nearly singular Laplacian (shift 1e-9) with blocks scaled over eight decades:
        // far beyond what single precision can refine.
        let (p, values) = grid_system(12, 6, 1e-9, |i| 10f64.powi((i % 9) as i32 - 4));
        let (x, b, details) = solve(Precision::Mixed, &p, &values);
        assert!(details.contains("f64"), "{details}");
        // As accurate as a double-precision solve from the start.
        let (x64, _, _) = solve(Precision::Double, &p, &values);
        let (mixed, double) = (
            residual(&p, &values, &x, &b),
            residual(&p, &values, &x64, &b),
        );
        assert!(mixed <= 2.0 * double, "mixed {mixed:e}, double {double:e}");
    }
}
