//! Small numerically careful statistics shared by the modules.

/// Neumaier-compensated running sum: the error stays at a few ulps of the largest partial sum
/// instead of growing with the number of terms.
#[derive(Debug, Clone, Copy, Default)]
pub struct CompensatedSum {
    sum: f64,
    compensation: f64,
}

impl CompensatedSum {
    /// Adds one term.
    #[inline]
    pub fn add(&mut self, value: f64) {
        let t = self.sum + value;
        if self.sum.abs() >= value.abs() {
            self.compensation += (self.sum - t) + value;
        } else {
            self.compensation += (value - t) + self.sum;
        }
        self.sum = t;
    }

    /// The sum so far.
    #[inline]
    pub fn value(&self) -> f64 {
        self.sum + self.compensation
    }
}

/// Running mean and sample standard deviation of a stream (Welford's update: stable for long
/// streams with a large mean, one pass, no storage).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RunningStats {
    n: usize,
    mean: f64,
    m2: f64,
}

impl RunningStats {
    /// Adds one value.
    #[inline]
    pub fn push(&mut self, value: f64) {
        self.n += 1;
        let d = value - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (value - self.mean);
    }

    /// Values so far.
    pub fn count(&self) -> usize {
        self.n
    }

    /// Mean so far (0 before any value).
    pub fn mean(&self) -> f64 {
        self.mean
    }

    /// Sample standard deviation (n - 1; 0 for fewer than two values).
    pub fn std(&self) -> f64 {
        if self.n > 1 {
            (self.m2 / (self.n - 1) as f64).sqrt()
        } else {
            0.0
        }
    }
}

/// Compensated mean of a slice (NaN for an empty slice).
pub fn mean(values: &[f64]) -> f64 {
    let mut s = CompensatedSum::default();
    values.iter().for_each(|&v| s.add(v));
    s.value() / values.len() as f64
}

/// Sample standard deviation (n - 1 in the denominator; 0 for fewer than two values).
pub fn std_dev(values: &[f64], mean: f64) -> f64 {
    if values.len() < 2 {
        return 0.0;
    }
    let ss: f64 = values.iter().map(|v| (v - mean) * (v - mean)).sum();
    (ss / (values.len() - 1) as f64).sqrt()
}

/// Ordinary least-squares line y = slope·x + intercept, computed about the means.
#[derive(Debug, Clone, PartialEq)]
pub struct Line {
    /// Slope.
    pub slope: f64,
    /// Intercept at x = 0.
    pub intercept: f64,
    /// Standard uncertainty of the slope, from the residual scatter (None with two points).
    pub slope_std: Option<f64>,
}

impl Line {
    /// Value of the line at `x`.
    pub fn at(&self, x: f64) -> f64 {
        self.slope * x + self.intercept
    }
}

/// Fits a line to (x, y); `None` if fewer than two points or all x are equal.
pub fn fit_line(x: &[f64], y: &[f64]) -> Option<Line> {
    let n = x.len();
    if n < 2 || n != y.len() {
        return None;
    }
    let (mx, my) = (mean(x), mean(y));
    let sxx: f64 = x.iter().map(|v| (v - mx) * (v - mx)).sum();
    if sxx == 0.0 {
        return None;
    }
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let slope = sxy / sxx;
    let intercept = my - slope * mx;
    let slope_std = (n > 2).then(|| {
        let ssr: f64 = x
            .iter()
            .zip(y)
            .map(|(a, b)| {
                let r = b - (slope * a + intercept);
                r * r
            })
            .sum();
        (ssr / (n - 2) as f64 / sxx).sqrt()
    });
    Some(Line {
        slope,
        intercept,
        slope_std,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compensated_sum_keeps_small_terms_beside_a_large_one() {
        let mut s = CompensatedSum::default();
        s.add(1e16);
        for _ in 0..1000 {
            s.add(1.0);
        }
        s.add(-1e16);
        assert_eq!(s.value(), 1000.0);
    }

    #[test]
    fn line_through_three_points_by_hand() {
        // (0,1), (1,3), (2,4): slope 1.5, intercept 7/6, residuals -1/6, 1/3, -1/6,
        // SSR = 1/6, s² = 1/6, Sxx = 2 -> se = sqrt(1/12).
        let l = fit_line(&[0.0, 1.0, 2.0], &[1.0, 3.0, 4.0]).unwrap();
        assert!((l.slope - 1.5).abs() < 1e-15);
        assert!((l.intercept - 7.0 / 6.0).abs() < 1e-15);
        assert!((l.slope_std.unwrap() - (1.0f64 / 12.0).sqrt()).abs() < 1e-15);
        assert_eq!(fit_line(&[1.0, 1.0], &[1.0, 2.0]), None);
        assert_eq!(fit_line(&[0.0, 1.0], &[1.0, 2.0]).unwrap().slope_std, None);
    }

    #[test]
    fn std_dev_by_hand() {
        let v = [2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0];
        let m = mean(&v);
        assert_eq!(m, 5.0);
        assert!((std_dev(&v, m) - (32.0f64 / 7.0).sqrt()).abs() < 1e-15);
    }
}
