//! Linear least squares by Householder QR (no normal equations: the spline and polynomial bases
//! are badly enough conditioned that squaring the condition number would cost digits).

/// Solves min ‖A·c − y‖ for the column-major `a` (`rows` × `cols`), returning the coefficients,
/// or `None` when A is rank-deficient (a column in the span of the others).
pub(crate) fn solve(a: &[f64], rows: usize, cols: usize, y: &[f64]) -> Option<Vec<f64>> {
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
    Some(c)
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
        // Two equal columns: rank-deficient.
        assert!(solve(&[1.0, 2.0, 3.0, 1.0, 2.0, 3.0], 3, 2, &[1.0, 2.0, 3.0]).is_none());
    }
}
