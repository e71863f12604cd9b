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

use serde::{Deserialize, Serialize};

use crate::allan::{AllanResult, Kind};
use crate::error::{AnalysisError, Result};

/// Fewest degrees of freedom of a point used for reading terms.
pub const MIN_EDF: f64 = 10.0;
/// Largest distance of a segment's log-log slope from ±1/2.
pub const SLOPE_TOLERANCE: f64 = 0.2;

pub use rfog_physics::units::{SECONDS_PER_HOUR, SECONDS_PER_HOUR_POW_1_5, SQRT_SECONDS_PER_HOUR};
/// The flat part of σ(τ) that a bias instability B makes, as a multiple of B: √(2·ln2/π)
/// (IEEE Std 952, Annex C).
pub const BIAS_INSTABILITY_FACTOR: f64 = 0.664;

/// σ(τ) of an angle random walk N (°/√h), °/h: N/√τ with τ in hours.
pub fn arw_sigma_deg_h(n_deg_sqrt_h: f64, tau_s: f64) -> f64 {
    SQRT_SECONDS_PER_HOUR * n_deg_sqrt_h / tau_s.sqrt()
}

/// σ(τ) of a bias instability B (°/h), °/h: the flat 0.664·B.
pub fn bias_instability_sigma_deg_h(b_deg_h: f64) -> f64 {
    BIAS_INSTABILITY_FACTOR * b_deg_h
}

/// σ(τ) of a rate random walk K (°/h/√h), °/h: K·√(τ/3) with τ in hours.
pub fn rrw_sigma_deg_h(k_deg_h_sqrt_h: f64, tau_s: f64) -> f64 {
    k_deg_h_sqrt_h * (tau_s / 3.0).sqrt() / SQRT_SECONDS_PER_HOUR
}

/// One term with the τ range it was read from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Term {
    /// The value, in the unit the field name gives.
    pub value: f64,
    /// Shortest τ used, s.
    pub tau_from_s: f64,
    /// Longest τ used, s.
    pub tau_to_s: f64,
}

/// The IEEE 952 terms (`None` where the curve shows no such region).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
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
            value: t.value * SQRT_SECONDS_PER_HOUR,
            ..t
        }
    });
    let rrw = region(&taus, &sigma, 0.5, 3.0).map(|(a, b)| {
        let t = read_line(&taus, &sigma, a, b, 0.5, 3.0);
        // °/s/√s ×3600^1.5 gives °/h/√h.
        Term {
            value: t.value * SECONDS_PER_HOUR_POW_1_5,
            ..t
        }
    });
    let bias = sigma
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .filter(|&(i, _)| i + 1 < sigma.len())
        .map(|(i, &s)| Term {
            value: s / BIAS_INSTABILITY_FACTOR * SECONDS_PER_HOUR,
            tau_from_s: taus[i],
            tau_to_s: taus[i],
        });
    Ok(NoiseTerms {
        angle_random_walk_deg_sqrt_h: arw,
        bias_instability_deg_h: bias,
        rate_random_walk_deg_h_sqrt_h: rrw,
    })
}

/// What a curve says about a term it does not show: why the term is absent and the largest
/// value the curve allows (the term's own curve, N/√τ, 0.664·B or K·√(τ/3), can nowhere lie
/// above the measured σ(τ)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AbsentTerm {
    /// Why the term could not be read, in words, with the τ range the curve covers.
    pub reason: String,
    /// Upper bound, in the term's unit (°/√h, °/h, °/h/√h); `None` without usable points.
    pub upper_bound: Option<f64>,
}

/// The absent terms of a curve, each explained (`None`: the term was read).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct AbsentTerms {
    /// Why there is no angle random walk.
    pub angle_random_walk: Option<AbsentTerm>,
    /// Why there is no bias instability.
    pub bias_instability: Option<AbsentTerm>,
    /// Why there is no rate random walk.
    pub rate_random_walk: Option<AbsentTerm>,
}

/// Explains each term that `terms` (read from `curve` by [`noise_terms`]) lacks: which slope
/// the curve shows instead over which τ, or that the record is too short to reach the region,
/// with the bound the curve sets on the term.
pub fn absent_terms(curve: &AllanResult, terms: &NoiseTerms) -> AbsentTerms {
    let (taus, sigma): (Vec<f64>, Vec<f64>) = (0..curve.taus_s.len())
        .filter(|&i| curve.edf[i] >= MIN_EDF && curve.deviation[i] > 0.0)
        .map(|i| (curve.taus_s[i], curve.deviation[i]))
        .unzip();
    let record_s = curve.n_samples as f64 / curve.sample_rate_hz;
    if taus.len() < 2 {
        let absent = || AbsentTerm {
            reason: format!(
                "record too short: fewer than 2 averaging times with at least {MIN_EDF} \
                 degrees of freedom in {record_s:.1} s"
            ),
            upper_bound: None,
        };
        return AbsentTerms {
            angle_random_walk: terms.angle_random_walk_deg_sqrt_h.is_none().then(absent),
            bias_instability: terms.bias_instability_deg_h.is_none().then(absent),
            rate_random_walk: terms.rate_random_walk_deg_h_sqrt_h.is_none().then(absent),
        };
    }
    let last = taus.len() - 1;
    let (first_s, last_s) = (taus[0], taus[last]);
    // The overall log-log slope of the usable points (least squares).
    let lx: Vec<f64> = taus.iter().map(|t| t.ln()).collect();
    let ly: Vec<f64> = sigma.iter().map(|s| s.ln()).collect();
    let mx = lx.iter().sum::<f64>() / lx.len() as f64;
    let my = ly.iter().sum::<f64>() / ly.len() as f64;
    let slope = lx
        .iter()
        .zip(&ly)
        .map(|(x, y)| (x - mx) * (y - my))
        .sum::<f64>()
        / lx.iter().map(|x| (x - mx).powi(2)).sum::<f64>();
    let span = format!("τ = {}–{} s", short(first_s), short(last_s));
    let shape = if slope < -0.75 {
        " (white angle or quantization noise dominates)"
    } else {
        ""
    };
    // The smallest value of f(τ, σ) over the usable points: the tightest bound.
    let bound = |f: &dyn Fn(f64, f64) -> f64| {
        taus.iter()
            .zip(&sigma)
            .map(|(&t, &s)| f(t, s))
            .fold(f64::INFINITY, f64::min)
    };
    let (min_index, _) = sigma
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .expect("two points");
    let still_falling = min_index == last;
    let too_short = |what: &str| {
        format!(
            "record too short: σ(τ) still falls at τ = {} s, the longest τ a {record_s:.1} s \
             record resolves, and {what} lies beyond",
            short(last_s)
        )
    };
    let arw = terms
        .angle_random_walk_deg_sqrt_h
        .is_none()
        .then(|| AbsentTerm {
            reason: format!(
                "no τ^−1/2 region: σ(τ) falls as τ^{} over {span}{shape}",
                format!("{slope:.1}").replace('-', "−")
            ),
            upper_bound: Some(bound(&|t, s| s * t.sqrt() * SQRT_SECONDS_PER_HOUR)),
        });
    let bias = terms.bias_instability_deg_h.is_none().then(|| AbsentTerm {
        reason: if still_falling {
            too_short("the flat minimum")
        } else {
            format!("no minimum of σ(τ) before the last usable τ over {span}")
        },
        upper_bound: Some(bound(&|_, s| {
            s / BIAS_INSTABILITY_FACTOR * SECONDS_PER_HOUR
        })),
    });
    let rrw = terms
        .rate_random_walk_deg_h_sqrt_h
        .is_none()
        .then(|| AbsentTerm {
            reason: if still_falling {
                too_short("the τ^+1/2 rise after the minimum")
            } else {
                format!("no τ^+1/2 region after the minimum over {span}")
            },
            upper_bound: Some(bound(&|t, s| {
                s * (3.0 / t).sqrt() * SECONDS_PER_HOUR_POW_1_5
            })),
        });
    AbsentTerms {
        angle_random_walk: arw,
        bias_instability: bias,
        rate_random_walk: rrw,
    }
}

/// A τ for messages: three significant digits, trailing zeros dropped (`0.01`, `2.56`).
fn short(tau_s: f64) -> String {
    let digits = (2 - tau_s.abs().log10().floor() as i32).max(0) as usize;
    let text = format!("{tau_s:.digits$}");
    if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        text
    }
}

/// Bias stability of a static reading: the sample standard deviation of its non-overlapping
/// averages over `averaging_s` (IEEE Std 952's "bias stability" with a stated averaging time).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BiasStability {
    /// The standard deviation of the averages, in the unit of the rate given (°/s gives °/s).
    pub value: f64,
    /// Averaging time actually used (a whole number of samples), s.
    pub averaging_s: f64,
    /// Number of averages.
    pub averages: usize,
}

/// The bias stability of `rate` (sampled at `sample_rate_hz`) over averages of `averaging_s`,
/// shortened to a quarter of the record when the record is shorter than four averages.
pub fn bias_stability(
    rate: &[f64],
    sample_rate_hz: f64,
    averaging_s: f64,
) -> Result<BiasStability> {
    if !(sample_rate_hz.is_finite() && sample_rate_hz > 0.0) {
        return Err(AnalysisError::BadParameter {
            name: "sample_rate_hz",
            value: sample_rate_hz,
            reason: "must be positive",
        });
    }
    if !(averaging_s.is_finite() && averaging_s > 0.0) {
        return Err(AnalysisError::BadParameter {
            name: "averaging_s",
            value: averaging_s,
            reason: "must be positive",
        });
    }
    crate::error::check_finite("rate sample", rate)?;
    let wanted = (averaging_s * sample_rate_hz).round().max(1.0) as usize;
    let m = wanted.min(rate.len() / 4).max(1);
    let averages: Vec<f64> = rate.chunks_exact(m).map(crate::stats::mean).collect();
    if averages.len() < 2 {
        return Err(AnalysisError::TooFew {
            what: "bias-stability averages",
            needed: 2,
            got: averages.len(),
        });
    }
    let mean = crate::stats::mean(&averages);
    Ok(BiasStability {
        value: crate::stats::std_dev(&averages, mean),
        averaging_s: m as f64 / sample_rate_hz,
        averages: averages.len(),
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
            .map(|&t| {
                // The three terms in °/s (N in °/√s, B in °/s, K in °/s/√s).
                let h = SECONDS_PER_HOUR;
                let arw = arw_sigma_deg_h(n * SQRT_SECONDS_PER_HOUR, t) / h;
                let bi = bias_instability_sigma_deg_h(b * h) / h;
                let rrw = rrw_sigma_deg_h(k * SECONDS_PER_HOUR_POW_1_5, t) / h;
                (arw * arw + bi * bi + rrw * rrw).sqrt()
            })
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
        // Averages of 1 s (100 samples) of white noise scatter by 0.01/√100 °/s.
        let b = bias_stability(&y, 100.0, 1.0).unwrap();
        assert_eq!((b.averaging_s, b.averages), (1.0, 2000));
        assert!((b.value / 0.001 - 1.0).abs() < 0.05, "{b:?}");
        // A short record is averaged over a quarter of its length.
        let short = bias_stability(&y[..200], 100.0, 1.0).unwrap();
        assert_eq!((short.averaging_s, short.averages), (0.5, 4));
        assert!(bias_stability(&y[..1], 100.0, 1.0).is_err());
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

    /// 10 s of white angle noise (the rate is the difference of white angle samples of θ per
    /// interval): σ(τ) = √3·θ/τ, slope −1, so no term can be read. Each absence is explained
    /// and bounded: N ≤ σ(τ)·√τ at the longest usable τ (60 °/√h per °/√s).
    #[test]
    fn a_short_record_of_angle_noise_explains_each_absent_term() {
        let (fs, theta_deg) = (100.0, 1e-4);
        let angle = Gaussian::new(3).white(1001, 0.0, theta_deg);
        let y: Vec<f64> = angle.windows(2).map(|w| (w[1] - w[0]) * fs).collect();
        let r = allan(&y, fs, &AllanOptions::new(Kind::Adev)).unwrap();
        let terms = noise_terms(&r).unwrap();
        assert_eq!(terms.angle_random_walk_deg_sqrt_h, None);
        assert_eq!(terms.bias_instability_deg_h, None);
        assert_eq!(terms.rate_random_walk_deg_h_sqrt_h, None);
        let absent = absent_terms(&r, &terms);
        let arw = absent.angle_random_walk.unwrap();
        assert!(
            arw.reason
                .starts_with("no τ^−1/2 region: σ(τ) falls as τ^−1.0 over τ = 0.01–"),
            "{arw:?}"
        );
        let usable: Vec<usize> = (0..r.taus_s.len())
            .filter(|&i| r.edf[i] >= MIN_EDF)
            .collect();
        let longest = r.taus_s[*usable.last().unwrap()];
        let want = 3f64.sqrt() * theta_deg / longest.sqrt() * 60.0;
        let got = arw.upper_bound.unwrap();
        assert!((got / want - 1.0).abs() < 0.15, "{got} vs {want}");
        let rrw = absent.rate_random_walk.unwrap();
        assert_eq!(
            rrw.reason,
            format!(
                "record too short: σ(τ) still falls at τ = {longest:.2} s, the longest τ a 10.0 s \
                 record resolves, and the τ^+1/2 rise after the minimum lies beyond"
            )
        );
        let bias = absent.bias_instability.unwrap();
        assert!(
            bias.reason.ends_with("and the flat minimum lies beyond"),
            "{bias:?}"
        );
        // B ≤ σ_min/0.664, in °/h.
        let sigma_min = usable
            .iter()
            .map(|&i| r.deviation[i])
            .fold(f64::INFINITY, f64::min);
        assert!((bias.upper_bound.unwrap() - sigma_min / 0.664 * 3600.0).abs() < 1e-9);
        // A term that was read has no explanation.
        let white = Gaussian::new(9).white(200_000, 0.1, 0.01);
        let w = allan(&white, 100.0, &AllanOptions::new(Kind::Adev)).unwrap();
        let wt = noise_terms(&w).unwrap();
        assert!(absent_terms(&w, &wt).angle_random_walk.is_none());
    }
}
