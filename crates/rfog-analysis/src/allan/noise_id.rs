//! Power-law noise identification by the lag-1 autocorrelation of the phase (Riley and
//! Greenhall 2004): decimate the phase by m, remove a quadratic, then difference until the
//! lag-1 autocorrelation ρ₁ gives δ = ρ₁/(1+ρ₁) < 0.25; α = 2 - 2d - round(2δ).
//!
//! Streaming: the decimated, detrended and differenced series are never stored; each is
//! computed on the fly from the phase in two passes, so identification needs no buffer.

/// Fewest decimated phase points for an identification.
pub const MIN_POINTS: usize = 30;

/// Result of identifying the noise at one averaging factor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseId {
    /// Power-law exponent of the frequency noise, S_y(f) ∝ f^α (2 white PM ... -2 random
    /// walk FM), rounded.
    pub alpha: i32,
    /// δ = ρ₁/(1+ρ₁) of the last series examined.
    pub delta: f64,
    /// Number of differences taken.
    pub differences: u32,
}

/// Quadratic least-squares fit of x[k·m], k = 0..n, in orthogonal polynomials of s ∈ [-1, 1].
struct Quadratic {
    c0: f64,
    c1: f64,
    c2: f64,
    mean_s2: f64,
    centre: f64,
    half: f64,
}

impl Quadratic {
    fn fit(x: &[f64], m: usize, n: usize) -> Self {
        let centre = (n - 1) as f64 / 2.0;
        let half = centre.max(1.0);
        let s = |k: usize| (k as f64 - centre) / half;
        let mean_s2 = (0..n).map(|k| s(k) * s(k)).sum::<f64>() / n as f64;
        let (mut sx0, mut sx1, mut sx2, mut p1, mut p2) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for k in 0..n {
            let (v, sk) = (x[k * m], s(k));
            let q = sk * sk - mean_s2;
            sx0 += v;
            sx1 += v * sk;
            sx2 += v * q;
            p1 += sk * sk;
            p2 += q * q;
        }
        Self {
            c0: sx0 / n as f64,
            c1: if p1 > 0.0 { sx1 / p1 } else { 0.0 },
            c2: if p2 > 0.0 { sx2 / p2 } else { 0.0 },
            mean_s2,
            centre,
            half,
        }
    }

    fn residual(&self, x: &[f64], m: usize, k: usize) -> f64 {
        let s = (k as f64 - self.centre) / self.half;
        x[k * m] - (self.c0 + self.c1 * s + self.c2 * (s * s - self.mean_s2))
    }
}

/// Lag-1 autocorrelation of the d-th difference of the residual series, two passes.
fn lag1(x: &[f64], m: usize, n: usize, q: &Quadratic, d: usize) -> f64 {
    // The d-th difference at k uses residuals k..=k+d.
    let len = n - d;
    let value = |k: usize| -> f64 {
        // Σ_j (-1)^(d-j) C(d, j) r[k+j]
        let mut weight = (-1f64).powi(d as i32);
        let mut v = 0.0;
        for j in 0..=d {
            v += weight * q.residual(x, m, k + j);
            weight *= -((d - j) as f64) / (j + 1) as f64;
        }
        v
    };
    let mu = (0..len).map(value).sum::<f64>() / len as f64;
    let (mut a, mut b) = (0.0, 0.0);
    let mut prev = value(0) - mu;
    b += prev * prev;
    for k in 1..len {
        let u = value(k) - mu;
        a += prev * u;
        b += u * u;
        prev = u;
    }
    a / b
}

/// Identifies the noise of phase `x` at averaging factor `m`, differencing at most `d_max`
/// times; `None` when the decimated phase has fewer than [`MIN_POINTS`] points.
pub fn identify(x: &[f64], m: usize, d_max: u32) -> Option<NoiseId> {
    let n = x.len().div_ceil(m);
    if n < MIN_POINTS {
        return None;
    }
    let q = Quadratic::fit(x, m, n);
    let mut d = 0;
    loop {
        let r1 = lag1(x, m, n, &q, d as usize);
        let delta = r1 / (1.0 + r1);
        if delta < 0.25 || d >= d_max {
            let alpha = 2 - 2 * d as i32 - (2.0 * delta).round_ties_even() as i32;
            return Some(NoiseId {
                alpha,
                delta,
                differences: d,
            });
        }
        d += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::allan::Phase;
    use crate::synthetic::Gaussian;

    fn phase_of(y: &[f64]) -> Vec<f64> {
        Phase::from_rate(y, 1.0).unwrap().values().to_vec()
    }

    #[test]
    fn white_and_random_walk_frequency_noise() {
        let mut g = Gaussian::new(7);
        let white: Vec<f64> = (0..4000).map(|_| g.next()).collect();
        let x = phase_of(&white);
        for m in [1, 4, 16] {
            assert_eq!(identify(&x, m, 2).unwrap().alpha, 0, "white FM at m={m}");
        }
        let mut acc = 0.0;
        let walk: Vec<f64> = white
            .iter()
            .map(|w| {
                acc += w;
                acc
            })
            .collect();
        assert_eq!(identify(&phase_of(&walk), 1, 2).unwrap().alpha, -2);
        // White PM: the rate is the difference of white noise.
        let wpm: Vec<f64> = white.windows(2).map(|w| w[1] - w[0]).collect();
        assert_eq!(identify(&phase_of(&wpm), 1, 2).unwrap().alpha, 2);
        assert_eq!(identify(&x, 200, 2), None, "4001/200 < 30 points");
    }
}
