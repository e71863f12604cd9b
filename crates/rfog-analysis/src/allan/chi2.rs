//! Chi-squared quantiles for the confidence intervals: the regularized incomplete gamma
//! function (series and continued fraction), inverted by safeguarded Newton steps.

use std::f64::consts::PI;

/// ln Γ(a) for a > 0: Stirling's series from a ≥ 10, shifted up by the recurrence below.
fn ln_gamma(a: f64) -> f64 {
    let mut shift = 0.0;
    let mut z = a;
    while z < 10.0 {
        shift += z.ln();
        z += 1.0;
    }
    (z - 0.5) * z.ln() - z + 0.5 * (2.0 * PI).ln() + stirling_correction(z) - shift
}

/// ln Γ(z) - [(z - 1/2) ln z - z + ln √(2π)] for z ≥ 10.
fn stirling_correction(z: f64) -> f64 {
    // Bernoulli terms B_2k / (2k (2k-1) z^(2k-1)), k = 1..7: truncation < 1e-16 at z = 10.
    const B: [f64; 7] = [
        1.0 / 12.0,
        -1.0 / 360.0,
        1.0 / 1260.0,
        -1.0 / 1680.0,
        1.0 / 1188.0,
        -691.0 / 360_360.0,
        1.0 / 156.0,
    ];
    let z2 = z * z;
    B.iter().rev().fold(0.0, |acc, b| acc / z2 + b) / z
}

/// ln of x^a e^(-x) / Γ(a), written so that large a near x = a keeps its digits.
fn ln_prefactor(a: f64, x: f64) -> f64 {
    if a >= 10.0 {
        let t = (x - a) / a;
        a * (t.ln_1p() - t) + 0.5 * a.ln() - 0.5 * (2.0 * PI).ln() - stirling_correction(a)
    } else {
        a * x.ln() - x - ln_gamma(a)
    }
}

/// Regularized lower incomplete gamma P(a, x).
fn gamma_p(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let pre = ln_prefactor(a, x).exp();
    if x < a + 1.0 {
        // Series: P = pre · Σ x^n / (a (a+1) ... (a+n)).
        let (mut term, mut sum, mut ap) = (1.0 / a, 1.0 / a, a);
        loop {
            ap += 1.0;
            term *= x / ap;
            sum += term;
            if term.abs() < sum.abs() * 1e-17 {
                return (pre * sum).min(1.0);
            }
        }
    } else {
        // Continued fraction for Q (modified Lentz).
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        let mut i = 1.0;
        loop {
            let an = -i * (i - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let delta = d * c;
            h *= delta;
            if (delta - 1.0).abs() < 1e-16 {
                return (1.0 - pre * h).max(0.0);
            }
            i += 1.0;
        }
    }
}

/// Standard normal quantile, Acklam's rational approximation (relative error ~1e-9): only the
/// starting point of the Newton iteration.
fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.38357751867269e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [
        7.784695709041462e-3,
        3.224671290700398e-1,
        2.445134137142996,
        3.754408661907416,
    ];
    let tail = |q: f64| {
        let r = (-2.0 * q.ln()).sqrt();
        (((((C[0] * r + C[1]) * r + C[2]) * r + C[3]) * r + C[4]) * r + C[5])
            / ((((D[0] * r + D[1]) * r + D[2]) * r + D[3]) * r + 1.0)
    };
    if p < 0.02425 {
        tail(p)
    } else if p > 1.0 - 0.02425 {
        -tail(1.0 - p)
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

/// The p-quantile of the chi-squared distribution with `dof` (> 0, may be fractional)
/// degrees of freedom, for 0 < p < 1.
pub fn chi2_quantile(p: f64, dof: f64) -> f64 {
    let a = dof / 2.0;
    // Wilson-Hilferty start, in the variable g = x/2 of the gamma distribution.
    let z = normal_quantile(p);
    let h = 2.0 / (9.0 * dof);
    let wh = dof * (1.0 - h + z * h.sqrt()).powi(3) / 2.0;
    let mut g = if wh > 0.0 { wh } else { a * 0.5 };
    let (mut lo, mut hi) = (0.0f64, f64::INFINITY);
    for _ in 0..200 {
        let f = gamma_p(a, g) - p;
        if f < 0.0 {
            lo = g;
        } else {
            hi = g;
        }
        let density = (ln_prefactor(a, g) - g.ln()).exp();
        let mut next = g - f / density;
        if !(next > lo && next < hi && next.is_finite()) {
            next = if hi.is_finite() {
                0.5 * (lo + hi)
            } else {
                2.0 * g
            };
        }
        if (next - g).abs() <= 1e-15 * g {
            return 2.0 * next;
        }
        g = next;
    }
    2.0 * g
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ln_gamma_at_known_points() {
        assert!((ln_gamma(1.0)).abs() < 1e-14);
        assert!((ln_gamma(0.5) - PI.sqrt().ln()).abs() < 1e-14);
        assert!((ln_gamma(10.0) - 362_880f64.ln()).abs() < 1e-13);
    }

    /// Published table values (e.g. NIST/SEMATECH e-Handbook, chi-square critical values).
    #[test]
    fn chi2_quantiles_of_the_tables() {
        let cases = [
            (0.025, 10.0, 3.246_973),
            (0.975, 10.0, 20.483_177),
            (0.05, 1.0, 0.003_932_14),
            (0.95, 1.0, 3.841_459),
            (0.5, 2.0, 1.386_294),
            (0.01, 100.0, 70.064_895),
            (0.99, 100.0, 135.806_723),
        ];
        for (p, k, want) in cases {
            let got = chi2_quantile(p, k);
            assert!(
                (got - want).abs() / want < 2e-6,
                "p={p} k={k}: {got} vs {want}"
            );
        }
    }

    #[test]
    fn huge_dof_is_normal() {
        // For k = 1e7 the quantile is k + z·√(2k) to about 1e-7 relative.
        let k = 1e7;
        let z = normal_quantile(0.84134474606854);
        let got = chi2_quantile(0.84134474606854, k);
        assert!((got - (k + z * (2.0 * k).sqrt())).abs() / k < 1e-6, "{got}");
        assert!((z - 1.0).abs() < 1e-8);
    }
}
