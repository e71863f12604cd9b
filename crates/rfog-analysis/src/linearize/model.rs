//! The three families of inverse curves (output → rate) and their least-squares fits:
//! piecewise-linear on uniform knots (the paper's proposal), natural cubic regression spline on
//! uniform knots, and a polynomial (Legendre basis). All work in the scaled output
//! u = (x − centre)/half-width ∈ [−1, 1], so the bases stay well conditioned.

use serde::{Deserialize, Serialize};

use super::lsq;

/// A family of inverse curves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Family {
    /// Continuous piecewise-linear on uniform knots (the paper's piecewise-linear fit).
    PiecewiseLinear,
    /// Natural cubic regression spline on uniform knots (linear beyond the end knots).
    NaturalSpline,
    /// Polynomial of the given degree.
    Polynomial,
}

impl Family {
    /// Every family, in the order candidates are listed.
    pub const ALL: [Family; 3] = [
        Family::PiecewiseLinear,
        Family::NaturalSpline,
        Family::Polynomial,
    ];

    /// Human-readable name.
    pub fn name(self) -> &'static str {
        match self {
            Family::PiecewiseLinear => "piecewise-linear",
            Family::NaturalSpline => "natural cubic spline",
            Family::Polynomial => "polynomial",
        }
    }

    /// What `complexity` counts for this family.
    pub fn complexity_name(self) -> &'static str {
        match self {
            Family::PiecewiseLinear | Family::NaturalSpline => "knots",
            Family::Polynomial => "degree",
        }
    }

    /// Smallest complexity that makes sense.
    pub(crate) fn min_complexity(self) -> usize {
        match self {
            Family::PiecewiseLinear => 2,
            Family::NaturalSpline => 3,
            Family::Polynomial => 1,
        }
    }

    /// Largest complexity tried (beyond this the curves only follow the noise).
    pub(crate) fn max_complexity(self) -> usize {
        match self {
            Family::PiecewiseLinear => 51,
            Family::NaturalSpline => 25,
            Family::Polynomial => 11,
        }
    }

    /// Number of coefficients at a complexity.
    pub(crate) fn params(self, complexity: usize) -> usize {
        match self {
            Family::PiecewiseLinear | Family::NaturalSpline => complexity,
            Family::Polynomial => complexity + 1,
        }
    }
}

/// The shape of a curve: family, complexity and the output span its knots cover.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Basis {
    /// Family.
    pub family: Family,
    /// Knots (piecewise-linear, spline) or degree (polynomial).
    pub complexity: usize,
    /// Lowest output of the calibration, output units (the first knot).
    pub output_min: f64,
    /// Highest output of the calibration (the last knot).
    pub output_max: f64,
}

impl Basis {
    fn scaled(&self, x: f64) -> f64 {
        let centre = 0.5 * (self.output_max + self.output_min);
        let half = 0.5 * (self.output_max - self.output_min);
        (x - centre) / half
    }

    /// Knot `k` of `n` uniform knots in scaled units.
    fn knot(k: usize, n: usize) -> f64 {
        -1.0 + 2.0 * k as f64 / (n - 1) as f64
    }

    /// Number of coefficients.
    pub fn params(&self) -> usize {
        self.family.params(self.complexity)
    }

    /// Writes the basis functions at output `x` into `row` (length [`Basis::params`]).
    fn row(&self, x: f64, row: &mut [f64]) {
        let u = self.scaled(x);
        let n = self.complexity;
        match self.family {
            Family::PiecewiseLinear => {
                // Hat functions; beyond the ends the end segments continue linearly.
                row.iter_mut().for_each(|v| *v = 0.0);
                let h = 2.0 / (n - 1) as f64;
                let seg = (((u + 1.0) / h).floor().max(0.0) as usize).min(n - 2);
                let t = (u - Self::knot(seg, n)) / h;
                row[seg] = 1.0 - t;
                row[seg + 1] = t;
            }
            Family::NaturalSpline => {
                // Truncated-power basis of the natural cubic spline (Hastie, Tibshirani and
                // Friedman, Elements of Statistical Learning, eq. 5.4-5.5).
                let cube = |v: f64| if v > 0.0 { v * v * v } else { 0.0 };
                let last = Self::knot(n - 1, n);
                let d = |k: usize| {
                    let xi = Self::knot(k, n);
                    (cube(u - xi) - cube(u - last)) / (last - xi)
                };
                row[0] = 1.0;
                row[1] = u;
                let d_last = d(n - 2);
                for k in 0..n - 2 {
                    row[k + 2] = d(k) - d_last;
                }
            }
            Family::Polynomial => {
                // Legendre polynomials by their three-term recurrence.
                row[0] = 1.0;
                if n >= 1 {
                    row[1] = u;
                }
                for k in 2..=n {
                    let kf = k as f64;
                    row[k] = ((2.0 * kf - 1.0) * u * row[k - 1] - (kf - 1.0) * row[k - 2]) / kf;
                }
            }
        }
    }

    /// Least-squares fit of `rates` against `outputs`; `None` when the points cannot determine
    /// the coefficients (too few, or none between some knots).
    pub(crate) fn fit(&self, outputs: &[f64], rates: &[f64]) -> Option<Curve> {
        let p = self.params();
        let rows = outputs.len();
        if rows < p {
            return None;
        }
        let mut a = vec![0.0; rows * p];
        let mut row = vec![0.0; p];
        for (i, &x) in outputs.iter().enumerate() {
            self.row(x, &mut row);
            for (j, &v) in row.iter().enumerate() {
                a[j * rows + i] = v;
            }
        }
        let coefficients = lsq::solve(&a, rows, p, rates)?;
        Some(Curve {
            basis: *self,
            coefficients,
        })
    }
}

/// A fitted inverse curve: rate (°/s) as a function of output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Curve {
    /// The basis.
    pub basis: Basis,
    /// Its coefficients (for the piecewise-linear family: the rate at each knot).
    pub coefficients: Vec<f64>,
}

impl Curve {
    /// The rate, °/s, at output `x` (linear beyond the end knots for the piecewise-linear and
    /// spline families; the polynomial itself beyond the range).
    pub fn rate_deg_s(&self, x: f64) -> f64 {
        let mut row = vec![0.0; self.coefficients.len()];
        self.basis.row(x, &mut row);
        row.iter().zip(&self.coefficients).map(|(b, c)| b * c).sum()
    }

    /// The knot outputs of a piecewise-linear curve (`None` for the other families).
    pub fn knots_output(&self) -> Option<Vec<f64>> {
        (self.basis.family == Family::PiecewiseLinear).then(|| {
            let n = self.basis.complexity;
            let (lo, hi) = (self.basis.output_min, self.basis.output_max);
            (0..n)
                .map(|k| lo + (hi - lo) * k as f64 / (n - 1) as f64)
                .collect()
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn basis(family: Family, complexity: usize) -> Basis {
        Basis {
            family,
            complexity,
            output_min: -4.0,
            output_max: 6.0,
        }
    }

    #[test]
    fn each_family_reproduces_what_it_can_represent() {
        let x: Vec<f64> = (0..41).map(|i| -4.0 + 0.25 * i as f64).collect();
        // A cubic is a polynomial of degree 3 and, inside the end knots, not a natural spline;
        // a line is every family.
        let cubic: Vec<f64> = x.iter().map(|v| 0.5 - v + 0.1 * v * v * v).collect();
        let c = basis(Family::Polynomial, 3).fit(&x, &cubic).unwrap();
        assert!(x
            .iter()
            .zip(&cubic)
            .all(|(&v, y)| (c.rate_deg_s(v) - y).abs() < 1e-12));
        let line: Vec<f64> = x.iter().map(|v| 2.0 * v - 3.0).collect();
        for family in Family::ALL {
            let c = basis(family, family.min_complexity() + 2)
                .fit(&x, &line)
                .unwrap();
            // Extrapolation of a line stays the line in every family.
            for v in [-7.0, 0.1, 9.0] {
                assert!(
                    (c.rate_deg_s(v) - (2.0 * v - 3.0)).abs() < 1e-10,
                    "{family:?}"
                );
            }
        }
        // A kink at x = 1 (the middle of -4..6) is a piecewise-linear curve on 3 knots.
        let kink: Vec<f64> = x
            .iter()
            .map(|&v| if v < 1.0 { v } else { 3.0 * v - 2.0 })
            .collect();
        let c = basis(Family::PiecewiseLinear, 3).fit(&x, &kink).unwrap();
        assert!((c.rate_deg_s(1.0) - 1.0).abs() < 1e-12);
        assert!((c.rate_deg_s(5.5) - 14.5).abs() < 1e-12);
        assert_eq!(c.knots_output().unwrap(), vec![-4.0, 1.0, 6.0]);
    }

    #[test]
    fn natural_spline_is_linear_beyond_its_end_knots() {
        let x: Vec<f64> = (0..41).map(|i| -4.0 + 0.25 * i as f64).collect();
        let y: Vec<f64> = x.iter().map(|v| (0.3 * v).sin()).collect();
        let c = basis(Family::NaturalSpline, 6).fit(&x, &y).unwrap();
        // Second differences vanish beyond the end knots.
        let second =
            |v: f64, h: f64| c.rate_deg_s(v + h) - 2.0 * c.rate_deg_s(v) + c.rate_deg_s(v - h);
        assert!(second(8.0, 1.0).abs() < 1e-12 && second(-7.0, 1.0).abs() < 1e-12);
        assert!(second(1.0, 1.0).abs() > 1e-4, "curved inside");
    }
}
