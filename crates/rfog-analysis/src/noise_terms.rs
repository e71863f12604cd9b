//! IEEE Std 952 noise terms read from an Allan deviation curve of a rate in °/s: angle random
//! walk from the -1/2 slope, bias instability from the minimum, rate random walk from the +1/2
//! slope.
//!
//! Reading rule: only points with at least [`MIN_EDF`] degrees of freedom are used. A slope
//! region is a maximal run of consecutive segments whose log-log slope is within
//! [`SLOPE_TOLERANCE`] of the target; a line of exactly the target slope is fitted through its
//! points (geometric mean) and read at τ = 1 s (ARW) or τ = 3 s (RRW). Of several runs the one
//! containing that τ, else the one nearest to it, is used. Bias instability is σ_min/0.664 at
//! the lowest point, reported only when that point is not the last one (the curve turns up).

use serde::Serialize;

use crate::allan::{AllanResult, Kind};
use crate::error::{AnalysisError, Result};

/// Fewest degrees of freedom of a point used for reading terms.
pub const MIN_EDF: f64 = 10.0;
/// Largest distance of a segment's log-log slope from ±1/2.
pub const SLOPE_TOLERANCE: f64 = 0.2;

/// One term with the τ range it was read from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Term {
    /// The value, in the unit the field name gives.
    pub value: f64,
    /// Shortest τ used, s.
    pub tau_from_s: f64,
    /// Longest τ used, s.
    pub tau_to_s: f64,
}

/// The IEEE 952 terms (`None` where the curve shows no such region).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct NoiseTerms {
    /// Angle random walk N, °/√h (σ(τ) = N/√τ read at τ = 1 s).
    pub angle_random_walk_deg_sqrt_h: Option<Term>,
    /// Bias instability σ_min/0.664, °/h.
    pub bias_instability_deg_h: Option<Term>,
    /// Rate random walk K, °/h/√h (σ(τ) = K·√(τ/3) read at τ = 3 s).
    pub rate_random_walk_deg_h_sqrt_h: Option<Term>,
}

/// Fits a line of slope `target` through the run of points `from..=to` and reads it at `at_s`.
fn read_line(taus: &[f64], sigma: &[f64], from: usize, to: usize, target: f64, at_s: f64) -> Term {
    let n = (to - from + 1) as f64;
    let ln_c = (from..=to)
        .map(|i| sigma[i].ln() - target * taus[i].ln())
        .sum::<f64>()
        / n;
    Term {
        value: (ln_c + target * at_s.ln()).exp(),
        tau_from_s: taus[from],
        tau_to_s: taus[to],
    }
}

/// The slope region nearest to `at_s` (log distance), as point indices `(from, to)`.
fn region(taus: &[f64], sigma: &[f64], target: f64, at_s: f64) -> Option<(usize, usize)> {
    let mut runs: Vec<(usize, usize)> = Vec::new();
    for i in 0..taus.len().saturating_sub(1) {
        let slope = (sigma[i + 1] / sigma[i]).ln() / (taus[i + 1] / taus[i]).ln();
        if (slope - target).abs() <= SLOPE_TOLERANCE {
            match runs.last_mut() {
                Some(run) if run.1 == i => run.1 = i + 1,
                _ => runs.push((i, i + 1)),
            }
        }
    }
    let distance = |&(a, b): &(usize, usize)| {
        if taus[a] <= at_s && at_s <= taus[b] {
            0.0
        } else {
            (taus[a] / at_s).ln().abs().min((taus[b] / at_s).ln().abs())
        }
    };
    runs.into_iter()
        .min_by(|x, y| distance(x).total_cmp(&distance(y)))
}

/// Reads the noise terms from an Allan or total deviation of a rate in °/s.
pub fn noise_terms(curve: &AllanResult) -> Result<NoiseTerms> {
    if !matches!(curve.kind, Kind::Adev | Kind::Totdev) {
        return Err(AnalysisError::WrongKind {
            what: "noise terms",
            needed: "an Allan (adev) or total (totdev) deviation",
            kind: curve.kind.name(),
        });
    }
    let (taus, sigma): (Vec<f64>, Vec<f64>) = (0..curve.taus_s.len())
        .filter(|&i| curve.edf[i] >= MIN_EDF && curve.deviation[i] > 0.0)
        .map(|i| (curve.taus_s[i], curve.deviation[i]))
        .unzip();
    let arw = region(&taus, &sigma, -0.5, 1.0).map(|(a, b)| {
        let t = read_line(&taus, &sigma, a, b, -0.5, 1.0);
        // °/s at τ = 1 s is °/√s; ×60 gives °/√h.
        Term {
            value: t.value * 60.0,
            ..t
        }
    });
    let rrw = region(&taus, &sigma, 0.5, 3.0).map(|(a, b)| {
        let t = read_line(&taus, &sigma, a, b, 0.5, 3.0);
        // °/s/√s ×3600^1.5 gives °/h/√h.
        Term {
            value: t.value * 216_000.0,
            ..t
        }
    });
    let bias = sigma
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .filter(|&(i, _)| i + 1 < sigma.len())
        .map(|(i, &s)| Term {
            value: s / 0.664 * 3600.0,
            tau_from_s: taus[i],
            tau_to_s: taus[i],
        });
    Ok(NoiseTerms {
        angle_random_walk_deg_sqrt_h: arw,
        bias_instability_deg_h: bias,
        rate_random_walk_deg_h_sqrt_h: rrw,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::allan::{allan, AllanOptions};
    use crate::synthetic::Gaussian;

    /// A curve drawn from the three terms: N = 0.01 °/√h, B = 0.05 °/h, K = 0.02 °/h/√h.
    fn model_curve() -> AllanResult {
        let (n, b, k): (f64, f64, f64) = (0.01 / 60.0, 0.05 / 3600.0, 0.02 / 216_000.0);
        let taus: Vec<f64> = (0..30).map(|i| 0.01 * 2f64.powi(i)).collect();
        let dev: Vec<f64> = taus
            .iter()
            .map(|&t| (n * n / t + (0.664 * b).powi(2) + k * k * t / 3.0).sqrt())
            .collect();
        let len = taus.len();
        AllanResult {
            kind: Kind::Adev,
            sample_rate_hz: 100.0,
            n_samples: 1 << 32,
            mean: 0.0,
            m: taus.iter().map(|t| (t * 100.0) as usize).collect(),
            taus_s: taus,
            deviation: dev,
            n_terms: vec![1000; len],
            noise_alpha: vec![0; len],
            noise_identified: vec![true; len],
            edf: vec![1000.0; len],
            confidence: 0.68,
            ci_low: vec![0.0; len],
            ci_high: vec![0.0; len],
        }
    }

    #[test]
    fn terms_of_a_model_curve() {
        let t = noise_terms(&model_curve()).unwrap();
        let arw = t.angle_random_walk_deg_sqrt_h.unwrap();
        assert!((arw.value / 0.01 - 1.0).abs() < 0.03, "{arw:?}");
        assert!(arw.tau_from_s <= 1.0 && 1.0 <= arw.tau_to_s, "{arw:?}");
        let bi = t.bias_instability_deg_h.unwrap();
        // The sum of the three terms sits a little above the floor at the minimum.
        assert!(bi.value / 0.05 > 1.0 && bi.value / 0.05 < 1.3, "{bi:?}");
        let rrw = t.rate_random_walk_deg_h_sqrt_h.unwrap();
        assert!((rrw.value / 0.02 - 1.0).abs() < 0.1, "{rrw:?}");
        assert!(rrw.tau_from_s > 1000.0, "{rrw:?}");
    }

    /// White rate noise of 0.01 °/s at 100 Hz: N = 0.01/√100 °/√s = 0.06 °/√h, and no floor.
    #[test]
    fn white_noise_gives_its_arw_and_no_rrw() {
        let y = Gaussian::new(9).white(200_000, 0.1, 0.01);
        let r = allan(&y, 100.0, &AllanOptions::new(Kind::Adev)).unwrap();
        let t = noise_terms(&r).unwrap();
        let arw = t.angle_random_walk_deg_sqrt_h.unwrap();
        assert!((arw.value / 0.06 - 1.0).abs() < 0.03, "{arw:?}");
        assert_eq!(t.rate_random_walk_deg_h_sqrt_h, None);
        let md = allan(&y, 100.0, &AllanOptions::new(Kind::Mdev)).unwrap();
        assert_eq!(
            noise_terms(&md).unwrap_err().to_string(),
            "noise terms need an Allan (adev) or total (totdev) deviation, not mdev"
        );
    }

    /// A random-walk rate with increments q per sample at f_s has K = q·√f_s.
    #[test]
    fn random_walk_rate_gives_its_rrw() {
        let (fs, q) = (10.0, 1e-5);
        let mut g = Gaussian::new(4);
        let mut acc = 0.0;
        let y: Vec<f64> = (0..200_000)
            .map(|_| {
                acc += q * g.next();
                acc
            })
            .collect();
        let r = allan(&y, fs, &AllanOptions::new(Kind::Adev)).unwrap();
        let rrw = noise_terms(&r)
            .unwrap()
            .rate_random_walk_deg_h_sqrt_h
            .unwrap();
        let want = q * fs.sqrt() * 216_000.0;
        assert!((rrw.value / want - 1.0).abs() < 0.25, "{rrw:?} vs {want}");
    }
}
