//! The maximum of a swept response: a least-squares polynomial (degree 2 or 3) through the
//! points, its stationary point where the curve bends down, and that point's standard
//! uncertainty from the fit's covariance (the residual scatter, so misfit counts too).
//!
//! Used for the in-situ calibration of the sawtooth amplitude: the equivalent shift is largest at
//! a full 2π ramp and falls on both sides, not symmetrically (above it the leaked light goes to
//! order 2, below it to order 0), hence the cubic.

use serde::{Deserialize, Serialize};

use crate::error::{AnalysisError, Result};

/// A polynomial least-squares fit y = Σ c_k·(x - x0)^k with its covariance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolyFit {
    /// The centre the powers are taken about (the mean of x), for conditioning.
    pub x0: f64,
    /// Coefficients c_0..c_degree.
    pub coefficients: Vec<f64>,
    /// Covariance of the coefficients, row-major (degree+1)².
    pub covariance: Vec<f64>,
    /// Residual standard deviation (n - degree - 1 degrees of freedom).
    pub residual_std: f64,
}

impl PolyFit {
    /// The fitted curve at x.
    pub fn at(&self, x: f64) -> f64 {
        let u = x - self.x0;
        self.coefficients
            .iter()
            .rev()
            .fold(0.0, |acc, c| acc * u + c)
    }

    fn cov(&self, i: usize, j: usize) -> f64 {
        self.covariance[i * self.coefficients.len() + j]
    }
}

/// Fits a polynomial of `degree` (1 to 3) through (x, y): needs more points than coefficients.
pub fn poly_fit(x: &[f64], y: &[f64], degree: usize) -> Result<PolyFit> {
    let p = degree + 1;
    if !(1..=3).contains(&degree) {
        return Err(AnalysisError::BadParameter {
            name: "polynomial degree",
            value: degree as f64,
            reason: "must be 1, 2 or 3",
        });
    }
    if x.len() != y.len() {
        return Err(AnalysisError::LengthMismatch {
            n_time: x.len(),
            n_samples: y.len(),
        });
    }
    if x.len() <= p {
        return Err(AnalysisError::TooFew {
            what: "points of a polynomial fit (more than its coefficients)",
            needed: p + 1,
            got: x.len(),
        });
    }
    for (what, values) in [("x", x), ("y", y)] {
        if let Some((index, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(AnalysisError::NotFinite {
                what: if what == "x" {
                    "sweep setting"
                } else {
                    "sweep response"
                },
                index,
                value,
            });
        }
    }
    let n = x.len();
    let x0 = x.iter().sum::<f64>() / n as f64;
    // The centred powers (for conditioning), solved by QR.
    let columns: Vec<Vec<f64>> = (0..p)
        .map(|k| x.iter().map(|&xi| (xi - x0).powi(k as i32)).collect())
        .collect();
    let fit = crate::least_squares::linear_fit(&columns, y, "polynomial fit").map_err(|_| {
        AnalysisError::Fit {
            what: "polynomial fit",
            message: format!("the {n} settings do not determine a degree-{degree} curve"),
        }
    })?;
    Ok(PolyFit {
        x0,
        coefficients: fit.coefficients,
        covariance: fit.covariance,
        residual_std: fit.residual_std,
    })
}

/// The maximum of a swept response.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Peak {
    /// Setting at the maximum.
    pub x: f64,
    /// Its standard uncertainty (from the fit's covariance).
    pub u_x: f64,
    /// The fitted response there.
    pub y: f64,
    /// Second derivative of the fit there (negative).
    pub curvature: f64,
    /// The fit.
    pub fit: PolyFit,
}

/// The maximum of y(x) from a polynomial fit of `degree` (2 or 3): the stationary point where the
/// curve bends down, which must lie within the swept settings.
pub fn peak(x: &[f64], y: &[f64], degree: usize) -> Result<Peak> {
    if !(2..=3).contains(&degree) {
        return Err(AnalysisError::BadParameter {
            name: "peak fit degree",
            value: degree as f64,
            reason: "must be 2 or 3",
        });
    }
    let fit = poly_fit(x, y, degree)?;
    let c = |k: usize| fit.coefficients.get(k).copied().unwrap_or(0.0);
    let (c1, c2, c3) = (c(1), c(2), c(3));
    // Stationary points of c1 + 2c2·u + 3c3·u² = 0 (in u = x - x0).
    let candidates: Vec<f64> = if c3 == 0.0 {
        vec![-c1 / (2.0 * c2)]
    } else {
        let disc = 4.0 * c2 * c2 - 12.0 * c3 * c1;
        if disc < 0.0 {
            vec![]
        } else {
            let s = disc.sqrt();
            vec![(-2.0 * c2 + s) / (6.0 * c3), (-2.0 * c2 - s) / (6.0 * c3)]
        }
    };
    let lo = x.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let none = || AnalysisError::Fit {
        what: "peak fit",
        message: format!(
            "the fitted response has no maximum within the sweep {lo} to {hi} (widen or move it)"
        ),
    };
    let u = candidates
        .into_iter()
        .filter(|u| u.is_finite() && 2.0 * c2 + 6.0 * c3 * u < 0.0)
        .find(|u| (lo..=hi).contains(&(u + fit.x0)))
        .ok_or_else(none)?;
    let curvature = 2.0 * c2 + 6.0 * c3 * u;
    // Implicit function: dF/dc_k over dF/du, F = c1 + 2c2·u + 3c3·u².
    let dfdc = [0.0, 1.0, 2.0 * u, 3.0 * u * u];
    let p = fit.coefficients.len();
    let g: Vec<f64> = (0..p).map(|k| -dfdc[k] / curvature).collect();
    let var: f64 = (0..p)
        .flat_map(|i| (0..p).map(move |j| (i, j)))
        .map(|(i, j)| g[i] * g[j] * fit.cov(i, j))
        .sum();
    Ok(Peak {
        x: fit.x0 + u,
        u_x: var.max(0.0).sqrt(),
        y: fit.at(fit.x0 + u),
        curvature,
        fit,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_polynomials_are_recovered() {
        let x: Vec<f64> = (0..9).map(|i| 10.0 + 0.5 * i as f64).collect();
        // Cubic with its maximum at 12.0: y = 5 - 2(x-12)² + 0.3(x-12)³.
        let y: Vec<f64> = x
            .iter()
            .map(|&v| 5.0 - 2.0 * (v - 12.0).powi(2) + 0.3 * (v - 12.0).powi(3))
            .collect();
        let p = peak(&x, &y, 3).unwrap();
        assert!((p.x - 12.0).abs() < 1e-9, "{p:?}");
        assert!((p.y - 5.0).abs() < 1e-9);
        assert!((p.curvature + 4.0).abs() < 1e-8);
        assert!(p.u_x < 1e-9, "exact data: no scatter");
        // A parabola through the same cubic is biased by the cubic term; the cubic is not.
        let q = peak(&x, &y, 2).unwrap();
        assert!((q.x - 12.0).abs() > 0.05, "{q:?}");
    }

    #[test]
    fn uncertainty_matches_the_scatter_of_repeated_sweeps() {
        // Independent computation: the spread of the peak over many noisy sweeps (a fixed
        // pseudo-random sequence) against the stated u_x of each.
        let x: Vec<f64> = (0..9).map(|i| -1.0 + 0.25 * i as f64).collect();
        let mut state = 0x2545_F491_4F6C_DD1D_u64;
        let mut normal = || {
            // Box-Muller on a xorshift sequence.
            let mut uniform = || {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (state >> 11) as f64 / (1u64 << 53) as f64
            };
            let (u1, u2) = (uniform().max(1e-300), uniform());
            (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
        };
        let sigma = 0.01;
        let (mut peaks, mut stated) = (Vec::new(), Vec::new());
        for _ in 0..2000 {
            let y: Vec<f64> = x
                .iter()
                .map(|&v| 1.0 - (v - 0.1).powi(2) + sigma * normal())
                .collect();
            let p = peak(&x, &y, 2).unwrap();
            peaks.push(p.x);
            stated.push(p.u_x);
        }
        let mean = peaks.iter().sum::<f64>() / peaks.len() as f64;
        let sd = (peaks.iter().map(|p| (p - mean).powi(2)).sum::<f64>() / (peaks.len() - 1) as f64)
            .sqrt();
        let rms_stated = (stated.iter().map(|u| u * u).sum::<f64>() / stated.len() as f64).sqrt();
        assert!((mean - 0.1).abs() < 3.0 * sd / (peaks.len() as f64).sqrt() + 1e-4);
        assert!((rms_stated / sd - 1.0).abs() < 0.1, "{rms_stated} vs {sd}");
    }

    #[test]
    fn no_maximum_is_refused() {
        let x = [0.0, 1.0, 2.0, 3.0, 4.0];
        let valley: Vec<f64> = x.iter().map(|v| (v - 2.0) * (v - 2.0)).collect();
        assert!(peak(&x, &valley, 2).is_err());
        let beyond: Vec<f64> = x.iter().map(|v| -(v - 9.0) * (v - 9.0)).collect();
        assert!(peak(&x, &beyond, 2).is_err());
        assert!(peak(&x[..3], &valley[..3], 2).is_err(), "too few points");
    }
}
