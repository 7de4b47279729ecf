//! Dense Cholesky of the whole system, for small problems and as a reference in tests.

use nalgebra::{Cholesky, DMatrix, DVector};

use super::LinearSolver;
use crate::error::SolverError;
use crate::structure::BlockPattern;

/// Dense `H = L Lᵀ` (nalgebra). `O(n³)`: meant for a few hundred unknowns.
#[derive(Default)]
pub struct DenseCholesky {
    factor: Option<Cholesky<f64, nalgebra::Dyn>>,
}

impl DenseCholesky {
    /// The dense symmetric matrix with the given upper-triangle values.
    pub fn densify(pattern: &BlockPattern, values: &[f64]) -> DMatrix<f64> {
        let n = pattern.dim();
        let mut m = DMatrix::zeros(n, n);
        for j in 0..n {
            for p in pattern.col_ptr[j]..pattern.col_ptr[j + 1] {
                let i = pattern.row_idx[p];
                m[(i, j)] = values[p];
                m[(j, i)] = values[p];
            }
        }
        m
    }
}

impl LinearSolver for DenseCholesky {
    fn name(&self) -> &str {
        "dense"
    }
    fn analyze(&mut self, _pattern: &BlockPattern) -> Result<(), SolverError> {
        self.factor = None;
        Ok(())
    }
    fn factor(&mut self, pattern: &BlockPattern, values: &[f64]) -> Result<(), SolverError> {
        let m = Self::densify(pattern, values);
        let max_diag = m.diagonal().iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let epsilon = super::cholesky::PIVOT_TOLERANCE * max_diag.max(f64::MIN_POSITIVE);
        // nalgebra's Cholesky does not check for a positive pivot on every column: do it here.
        self.factor = None;
        let chol = Cholesky::new(m).ok_or(SolverError::NotPositiveDefinite { column: None })?;
        if let Some(col) = chol
            .l_dirty()
            .diagonal()
            .iter()
            .position(|d| d.is_nan() || d * d <= epsilon || !d.is_finite())
        {
            return Err(SolverError::NotPositiveDefinite { column: Some(col) });
        }
        self.factor = Some(chol);
        Ok(())
    }
    fn solve(&mut self, rhs: &mut [f64]) -> Result<(), SolverError> {
        let f = self.factor.as_ref().ok_or(SolverError::NotFactored)?;
        let x = f.solve(&DVector::from_column_slice(rhs));
        if !x.iter().all(|v| v.is_finite()) {
            return Err(SolverError::NonFinite);
        }
        rhs.copy_from_slice(x.as_slice());
        Ok(())
    }
}
