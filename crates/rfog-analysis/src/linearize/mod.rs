//! Output linearization of an open-loop RFOG (the paper's stated next step, §3): from a dense
//! grid of plateaus (equivalent input: no table vibration), fit the inverse output curve
//! rate = g(output) with three families (piecewise-linear, natural cubic spline, polynomial),
//! choose family and complexity by k-fold cross-validation, and tabulate the chosen curve as a
//! compensation table of breakpoints and slopes that a gyro's DSP interpolates, in floating
//! point or in integer fixed point of a stated word length.
//!
//! ```
//! use rfog_analysis::linearize::{fit_inverse, CalibrationPoint, CompensationTable, LinearizeOptions};
//! // A saturating output F = 9·tanh(Ω/60): its inverse is Ω = 60·atanh(F/9).
//! let points: Vec<CalibrationPoint> = (-25..=25)
//!     .map(|i| {
//!         let rate_deg_s = 2.0 * i as f64;
//!         CalibrationPoint { rate_deg_s, output: 9.0 * (rate_deg_s / 60.0).tanh() }
//!     })
//!     .collect();
//! let fit = fit_inverse(&points, &LinearizeOptions::default()).unwrap();
//! let table = CompensationTable::from_fit(&fit, 25.0, "example").unwrap();
//! let f = 9.0 * (37.3f64 / 60.0).tanh(); // off the grid
//! assert!((table.rate_deg_s(f) - 37.3).abs() < 1e-4);
//! ```

mod export;
mod fixed;
pub(crate) mod lsq;
mod model;
mod table;

pub use export::{to_c_header, to_csv};
pub use fixed::FixedPointTable;
pub use model::{Basis, Curve, Family};
pub use table::{CompensationTable, TemperatureCheck, DEFAULT_TEMPERATURE_TOLERANCE_C};

use serde::{Deserialize, Serialize};

use crate::error::{check_finite, AnalysisError, Result};
use crate::stats::fit_line;

/// One plateau of the calibration: the rate applied and the mean output there.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CalibrationPoint {
    /// Input rate, °/s.
    pub rate_deg_s: f64,
    /// Mean output, output units.
    pub output: f64,
}

/// Options of the inverse fit.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearizeOptions {
    /// Folds of the cross-validation (points sorted by output are dealt to the folds in turn).
    pub folds: usize,
    /// Families to try (all three by default).
    pub families: Vec<Family>,
}

impl Default for LinearizeOptions {
    fn default() -> Self {
        Self {
            folds: 5,
            families: Family::ALL.to_vec(),
        }
    }
}

/// One candidate curve and its cross-validation score.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    /// Family.
    pub family: Family,
    /// Knots or degree.
    pub complexity: usize,
    /// RMS of the held-out prediction errors over all folds, °/s.
    pub cv_rms_deg_s: f64,
}

/// One calibration point with the fitted inverse.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct InverseResidual {
    /// Applied rate, °/s.
    pub rate_deg_s: f64,
    /// Mean output.
    pub output: f64,
    /// g(output), °/s.
    pub fitted_rate_deg_s: f64,
    /// Applied minus fitted rate, °/s.
    pub residual_deg_s: f64,
}

/// The chosen inverse curve with its residuals, cross-validation and uncertainty.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InverseFit {
    /// The chosen curve, refitted on every point.
    pub curve: Curve,
    /// Folds used.
    pub folds: usize,
    /// Every candidate tried, in the order tried.
    pub candidates: Vec<Candidate>,
    /// The chosen candidate's cross-validated RMS prediction error, °/s.
    pub cv_rms_deg_s: f64,
    /// Per calibration point.
    pub residuals: Vec<InverseResidual>,
    /// RMS of the residuals, °/s.
    pub residual_rms_deg_s: f64,
    /// Largest |residual|, °/s.
    pub residual_max_deg_s: f64,
    /// Standard uncertainty of the fitted curve, RMS over the calibration points:
    /// s·√(p/n) with s² the residual variance over n − p degrees of freedom, °/s.
    pub uncertainty_deg_s: f64,
    /// Largest |rate| of the calibration, °/s: the reference of the ppm figures.
    pub full_scale_rate_deg_s: f64,
    /// Least-squares scale factor of the calibration (output per °/s): the linearized output
    /// is this times g(output), so it keeps the raw output's unit and size.
    pub scale_factor: f64,
}

impl InverseFit {
    /// `deg_s` in ppm of the full-scale rate.
    pub fn ppm(&self, deg_s: f64) -> f64 {
        deg_s / self.full_scale_rate_deg_s * 1e6
    }
}

/// Fits the inverse output curve to the calibration points and chooses family and complexity
/// by k-fold cross-validation (the smallest held-out RMS; the simpler curve on a tie).
pub fn fit_inverse(points: &[CalibrationPoint], options: &LinearizeOptions) -> Result<InverseFit> {
    let folds = options.folds;
    if folds < 2 {
        return Err(AnalysisError::BadParameter {
            name: "folds",
            value: folds as f64,
            reason: "cross-validation needs at least 2 folds",
        });
    }
    let needed = (2 * folds).max(5);
    if points.len() < needed {
        return Err(AnalysisError::TooFew {
            what: "calibration points (2 per fold, 5 at least)",
            needed,
            got: points.len(),
        });
    }
    let mut sorted = points.to_vec();
    sorted.sort_by(|a, b| a.output.total_cmp(&b.output));
    let outputs: Vec<f64> = sorted.iter().map(|p| p.output).collect();
    let rates: Vec<f64> = sorted.iter().map(|p| p.rate_deg_s).collect();
    check_finite("calibration output", &outputs)?;
    check_finite("calibration rate", &rates)?;
    // The output must be monotonic in rate for an inverse to exist (repeated rates, from
    // both sweep directions or several groups, are fine).
    let increasing = rates[rates.len() - 1] > rates[0];
    if let Some(i) = rates
        .windows(2)
        .position(|w| w[1] != w[0] && (w[1] > w[0]) != increasing)
    {
        return Err(AnalysisError::BadParameter {
            name: "calibration rate",
            value: rates[i + 1],
            reason: "the output is not monotonic in rate here: the curve is not invertible",
        });
    }
    let line = fit_line(&rates, &outputs).ok_or(AnalysisError::DegenerateRates {
        n: rates.len(),
        rate_deg_s: rates[0],
    })?;
    let (output_min, output_max) = (outputs[0], outputs[outputs.len() - 1]);
    let train_size = outputs.len() - outputs.len().div_ceil(folds);
    let mut candidates = Vec::new();
    for &family in &options.families {
        for complexity in family.min_complexity()..=family.max_complexity() {
            // At most half the training points as coefficients: beyond that the curve follows
            // the noise and the comparison is no longer fair.
            if family.params(complexity) > train_size / 2 {
                break;
            }
            let basis = Basis {
                family,
                complexity,
                output_min,
                output_max,
            };
            if let Some(cv_rms_deg_s) = cross_validate(&basis, &outputs, &rates, folds) {
                candidates.push(Candidate {
                    family,
                    complexity,
                    cv_rms_deg_s,
                });
            }
        }
    }
    let best = candidates
        .iter()
        .copied()
        .reduce(|best, c| {
            let simpler = c.family.params(c.complexity) < best.family.params(best.complexity);
            if c.cv_rms_deg_s < best.cv_rms_deg_s
                || (c.cv_rms_deg_s == best.cv_rms_deg_s && simpler)
            {
                c
            } else {
                best
            }
        })
        .ok_or(AnalysisError::TooFew {
            what: "calibration points for any candidate curve",
            needed: needed + 2,
            got: points.len(),
        })?;
    let basis = Basis {
        family: best.family,
        complexity: best.complexity,
        output_min,
        output_max,
    };
    let curve = basis
        .fit(&outputs, &rates)
        .expect("a candidate that cross-validated fits on all its points");
    let residuals: Vec<InverseResidual> = sorted
        .iter()
        .map(|p| {
            let fitted = curve.rate_deg_s(p.output);
            InverseResidual {
                rate_deg_s: p.rate_deg_s,
                output: p.output,
                fitted_rate_deg_s: fitted,
                residual_deg_s: p.rate_deg_s - fitted,
            }
        })
        .collect();
    let n = residuals.len() as f64;
    let ss: f64 = residuals.iter().map(|r| r.residual_deg_s.powi(2)).sum();
    let p = basis.params() as f64;
    let uncertainty_deg_s = if n > p {
        (ss / (n - p)).sqrt() * (p / n).sqrt()
    } else {
        0.0
    };
    Ok(InverseFit {
        curve,
        folds,
        candidates,
        cv_rms_deg_s: best.cv_rms_deg_s,
        residual_rms_deg_s: (ss / n).sqrt(),
        residual_max_deg_s: residuals
            .iter()
            .map(|r| r.residual_deg_s.abs())
            .fold(0.0, f64::max),
        residuals,
        uncertainty_deg_s,
        full_scale_rate_deg_s: rates.iter().map(|r| r.abs()).fold(0.0, f64::max),
        scale_factor: line.slope,
    })
}

/// RMS held-out error of `basis` over `folds` interleaved folds; `None` when a fold's training
/// points cannot determine it.
fn cross_validate(basis: &Basis, outputs: &[f64], rates: &[f64], folds: usize) -> Option<f64> {
    let mut ss = 0.0;
    for fold in 0..folds {
        let (train_x, train_y): (Vec<f64>, Vec<f64>) = outputs
            .iter()
            .zip(rates)
            .enumerate()
            .filter(|(i, _)| i % folds != fold)
            .map(|(_, (x, y))| (*x, *y))
            .unzip();
        let curve = basis.fit(&train_x, &train_y)?;
        ss += outputs
            .iter()
            .zip(rates)
            .enumerate()
            .filter(|(i, _)| i % folds == fold)
            .map(|(_, (&x, &y))| (y - curve.rate_deg_s(x)).powi(2))
            .sum::<f64>();
    }
    Some((ss / outputs.len() as f64).sqrt())
}
