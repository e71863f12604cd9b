//! Linear least squares with the coefficients' covariance, by Householder QR (the linearization's
//! solver, [`crate::linearize`]): the polynomial of [`mod@crate::peak`] and the flyback calibration's
//! model fit go through it.

use crate::error::{AnalysisError, Result};

/// A least-squares fit y ≈ Σ c_k·column_k with its covariance.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearFit {
    /// Coefficients, one per column.
    pub coefficients: Vec<f64>,
    /// Their covariance, row-major (columns²): (AᵀA)⁻¹ times the residual variance.
    pub covariance: Vec<f64>,
    /// Residual standard deviation (n - columns degrees of freedom).
    pub residual_std: f64,
}

impl LinearFit {
    /// Covariance of coefficients `i` and `j`.
    pub fn cov(&self, i: usize, j: usize) -> f64 {
        self.covariance[i * self.coefficients.len() + j]
    }

    /// Standard uncertainty of coefficient `i`.
    pub fn u(&self, i: usize) -> f64 {
        self.cov(i, i).max(0.0).sqrt()
    }
}

/// Fits y by the `columns` (each as long as y; `what` names the fit in errors): needs more
/// points than columns, finite values, and columns that are not in each other's span.
pub fn linear_fit(columns: &[Vec<f64>], y: &[f64], what: &'static str) -> Result<LinearFit> {
    let (rows, cols) = (y.len(), columns.len());
    if let Some(c) = columns.iter().find(|c| c.len() != rows) {
        return Err(AnalysisError::LengthMismatch {
            n_time: c.len(),
            n_samples: rows,
        });
    }
    if rows <= cols {
        return Err(AnalysisError::TooFew {
            what,
            needed: cols + 1,
            got: rows,
        });
    }
    let a: Vec<f64> = columns.concat();
    if let Some(index) = a.iter().chain(y).position(|v| !v.is_finite()) {
        return Err(AnalysisError::Fit {
            what,
            message: format!("value {index} of the design or the data is not finite"),
        });
    }
    let s = crate::linearize::lsq::least_squares(&a, rows, cols, y).ok_or(AnalysisError::Fit {
        what,
        message: format!("the {rows} points do not determine the {cols} coefficients"),
    })?;
    let variance = s.residual_ss / (rows - cols) as f64;
    Ok(LinearFit {
        coefficients: s.coefficients,
        covariance: s.unscaled_covariance.iter().map(|v| v * variance).collect(),
        residual_std: variance.sqrt(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_with_its_textbook_uncertainties() {
        // y = a + b·x through (0,0), (1,1), (2,3): b = 1.5, a = -1/6, residual variance
        // (1/6)/(3-2), var(b) = s²/Sxx = (1/6)/2, var(a) = s²·Σx²/(n·Sxx) = (1/6)·5/6.
        let x = vec![0.0, 1.0, 2.0];
        let fit = linear_fit(&[vec![1.0; 3], x], &[0.0, 1.0, 3.0], "line").unwrap();
        assert!((fit.coefficients[1] - 1.5).abs() < 1e-12);
        assert!((fit.coefficients[0] + 1.0 / 6.0).abs() < 1e-12);
        assert!((fit.cov(1, 1) - 1.0 / 12.0).abs() < 1e-12);
        assert!((fit.cov(0, 0) - 5.0 / 36.0).abs() < 1e-12);
        assert!((fit.cov(0, 1) + 1.0 / 12.0).abs() < 1e-12);
        assert!((fit.residual_std - (1.0f64 / 6.0).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn bad_designs_are_errors() {
        let one = vec![1.0; 3];
        assert!(linear_fit(&[one.clone(), one.clone()], &[1.0, 2.0, 3.0], "t").is_err());
        assert!(linear_fit(std::slice::from_ref(&one), &[1.0, 2.0], "t").is_err());
        assert!(linear_fit(&[one.clone(), vec![0.0, 1.0]], &[1.0, 2.0, 3.0], "t").is_err());
        assert!(linear_fit(&[one, vec![0.0, 1.0, 2.0]], &[1.0, f64::NAN, 3.0], "t").is_err());
        assert!(linear_fit(&[vec![0.0, 1.0, 2.0]], &[1.0, 2.0, 3.0], "t").is_ok());
    }
}
