//! Linear least squares by Householder QR (no normal equations: the spline and polynomial bases
//! are badly enough conditioned that squaring the condition number would cost digits).

/// Solves min ‖A·c − y‖ for the column-major `a` (`rows` × `cols`), returning the coefficients,
/// or `None` when A is rank-deficient (a column in the span of the others).
pub(crate) fn solve(a: &[f64], rows: usize, cols: usize, y: &[f64]) -> Option<Vec<f64>> {
    least_squares(a, rows, cols, y).map(|s| s.coefficients)
}

/// A least-squares solution with what its uncertainty needs.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Solution {
    /// The coefficients c minimizing ‖A·c − y‖.
    pub coefficients: Vec<f64>,
    /// (AᵀA)⁻¹ = R⁻¹·R⁻ᵀ, row-major `cols`²: the coefficients' covariance per unit variance of y.
    pub unscaled_covariance: Vec<f64>,
    /// ‖A·c − y‖², the residual sum of squares (the tail of Qᵀy).
    pub residual_ss: f64,
}

/// [`solve`] with the coefficients' unscaled covariance and the residual sum of squares, from
/// the same QR factorization.
pub(crate) fn least_squares(a: &[f64], rows: usize, cols: usize, y: &[f64]) -> Option<Solution> {
    debug_assert_eq!(a.len(), rows * cols);
    debug_assert_eq!(y.len(), rows);
    if rows < cols {
        return None;
    }
    let mut a = a.to_vec();
    let mut y = y.to_vec();
    let scale = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if scale == 0.0 {
        return None;
    }
    for k in 0..cols {
        let col = k * rows;
        let norm = a[col + k..col + rows]
            .iter()
            .map(|v| v * v)
            .sum::<f64>()
            .sqrt();
        if norm <= 1e-13 * scale {
            return None;
        }
        let alpha = if a[col + k] > 0.0 { -norm } else { norm };
        // v = x - alpha·e1, stored in place of the column.
        a[col + k] -= alpha;
        let vnorm2: f64 = a[col + k..col + rows].iter().map(|v| v * v).sum();
        let reflect = |target: &mut [f64], v: &[f64]| {
            let dot: f64 = target.iter().zip(v).map(|(t, v)| t * v).sum();
            let f = 2.0 * dot / vnorm2;
            target.iter_mut().zip(v).for_each(|(t, v)| *t -= f * v);
        };
        let v: Vec<f64> = a[col + k..col + rows].to_vec();
        for j in k + 1..cols {
            let cj = j * rows;
            reflect(&mut a[cj + k..cj + rows], &v);
        }
        reflect(&mut y[k..rows], &v);
        // The column becomes alpha·e1: keep R's diagonal.
        a[col + k] = alpha;
    }
    // Back substitution with R (upper triangle of the reflected A).
    let mut c = vec![0.0; cols];
    for k in (0..cols).rev() {
        let mut s = y[k];
        for j in k + 1..cols {
            s -= a[j * rows + k] * c[j];
        }
        c[k] = s / a[k * rows + k];
    }
    // R⁻¹ (upper triangular) by back substitution, column by column; then R⁻¹·R⁻ᵀ.
    let r = |i: usize, j: usize| a[j * rows + i];
    let mut r_inv = vec![0.0; cols * cols]; // row-major
    for j in 0..cols {
        r_inv[j * cols + j] = 1.0 / r(j, j);
        for i in (0..j).rev() {
            let s: f64 = (i + 1..=j).map(|k| r(i, k) * r_inv[k * cols + j]).sum();
            r_inv[i * cols + j] = -s / r(i, i);
        }
    }
    let unscaled_covariance = (0..cols * cols)
        .map(|ij| {
            let (i, j) = (ij / cols, ij % cols);
            (i.max(j)..cols)
                .map(|k| r_inv[i * cols + k] * r_inv[j * cols + k])
                .sum()
        })
        .collect();
    let residual_ss = y[cols..rows].iter().map(|v| v * v).sum();
    Some(Solution {
        coefficients: c,
        unscaled_covariance,
        residual_ss,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_and_overdetermined() {
        // y = 1 + 2x + 3x² on x = -2..2 (column-major Vandermonde): exact fit.
        let x = [-2.0, -1.0, 0.0, 1.0, 2.0];
        let mut a = Vec::new();
        for p in 0..3 {
            a.extend(x.iter().map(|v: &f64| v.powi(p)));
        }
        let y: Vec<f64> = x.iter().map(|v| 1.0 + 2.0 * v + 3.0 * v * v).collect();
        let c = solve(&a, 5, 3, &y).unwrap();
        for (got, want) in c.iter().zip([1.0, 2.0, 3.0]) {
            assert!((got - want).abs() < 1e-12, "{c:?}");
        }
        // A line through (0,0), (1,1), (2,3): slope 1.5, intercept -1/6 by hand.
        let a = [1.0, 1.0, 1.0, 0.0, 1.0, 2.0];
        let c = solve(&a, 3, 2, &[0.0, 1.0, 3.0]).unwrap();
        assert!((c[1] - 1.5).abs() < 1e-12 && (c[0] + 1.0 / 6.0).abs() < 1e-12);
        // Its covariance per unit variance, (AᵀA)⁻¹ with AᵀA = [[3, 3], [3, 5]] (det 6), and
        // the residuals (1/6, -1/3, 1/6) by hand.
        let s = least_squares(&a, 3, 2, &[0.0, 1.0, 3.0]).unwrap();
        for (got, want) in s
            .unscaled_covariance
            .iter()
            .zip([5.0 / 6.0, -0.5, -0.5, 0.5])
        {
            assert!((got - want).abs() < 1e-12, "{:?}", s.unscaled_covariance);
        }
        assert!(
            (s.residual_ss - 1.0 / 6.0).abs() < 1e-12,
            "{}",
            s.residual_ss
        );
        // Two equal columns: rank-deficient.
        assert!(solve(&[1.0, 2.0, 3.0, 1.0, 2.0, 3.0], 3, 2, &[1.0, 2.0, 3.0]).is_none());
    }
}
