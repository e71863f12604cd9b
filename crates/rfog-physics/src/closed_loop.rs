//! The closed-loop RFOG: a second loop locks the CCW light to its resonance with a serrodyne
//! frequency shift f on PM2, and f is the output. Continuous-time transfer functions of both
//! inputs (rotation, and the external sawtooth of the equivalent method), as eq. (1)/(2) are for
//! the open loop, with closed-form step responses, bandwidth and response times.
//!
//! Two loops of the paper's structure ([`LockLoop`]: accumulation filter, PI controller), each
//! with its tracking response T(s) = G(1+τ1 s)/den(s), T(0) = 1:
//! - the CW loop moves the laser ν onto the CW resonance: ν = T_cw·(ν_cw + CW light shift);
//! - the CCW loop moves its shift f so that the CCW light ν + f + (CCW light shift) sits on the
//!   CCW resonance: f = T_ccw·(ν_ccw - ν - CCW light shift).
//!
//! A rotation moves the resonances by ∓Δf/2 (CW down, CCW up), Δf = D·Ω/(n·λ) (eq. 3), so
//! `F(s)/Δf(s) = ½·(1 + T_cw(s))·T_ccw(s)`: half the split reaches the CCW loop at once, half
//! through the laser. A sawtooth at f_saw shifts the CW light by g_cw·f_saw and the CCW light by
//! g_ccw·f_saw (the wiring's direction gains: single on CCW [0, -1], single on CW [1, 0],
//! push-pull [1, -1]), so `F(s)/f_saw(s) = (g_cw·T_cw(s) - g_ccw)·T_ccw(s)`. With the paper's
//! push-pull wiring this is (1 + T_cw)·T_ccw, the rotation's response up to the gain (2 against
//! ½ per Hz, the closed-loop form of eq. 1 vs 2); with a single ramp on the CCW modulator it is
//! T_ccw alone, faster than a rotation: the two inputs agree at DC only.
//!
//! At DC both are 1: the loop's shift equals the split, so the scale factor is the Sagnac
//! coefficient D/(n·λ) times the output gain (counts per Hz), whatever the discriminant.

use num_complex::Complex64;

use crate::LockLoop;

/// The CW laser lock and the CCW serrodyne loop together.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosedLoopRfog {
    /// The laser lock to the CW resonance.
    pub cw: LockLoop,
    /// The CCW loop (its "proportional gain" is the serrodyne's shift per unit filtered error).
    pub ccw: LockLoop,
}

/// ∫₀ᵗ e^{qu}·e^{p(t-u)} du = (e^{qt} - e^{pt})/(q - p), by its series when p and q nearly
/// coincide (x = (q-p)·t small: t·e^{pt}·(1 + x/2 + x²/6 + x³/24), the first term left out
/// being x⁴/120, below 1e-22 here).
fn exp_convolution(p: Complex64, q: Complex64, t_s: f64) -> Complex64 {
    let x = (q - p) * t_s;
    if x.norm() > 1e-5 {
        ((q * t_s).exp() - (p * t_s).exp()) / (q - p)
    } else {
        t_s * (p * t_s).exp() * (1.0 + x / 2.0 + x * x / 6.0 + x * x * x / 24.0)
    }
}

impl ClosedLoopRfog {
    /// Loop shift per Hz of Sagnac split at `f_hz`: ½·(1 + T_cw)·T_ccw.
    pub fn rotation_response(&self, f_hz: f64) -> Complex64 {
        0.5 * (1.0 + self.cw.tracking_response(f_hz)) * self.ccw.tracking_response(f_hz)
    }

    /// Loop shift per Hz of sawtooth frequency at `f_hz` for the wiring's direction gains
    /// [CW, CCW]: (g_cw·T_cw - g_ccw)·T_ccw.
    pub fn sawtooth_response(&self, f_hz: f64, direction_gain: [f64; 2]) -> Complex64 {
        (direction_gain[0] * self.cw.tracking_response(f_hz) - direction_gain[1])
            * self.ccw.tracking_response(f_hz)
    }

    /// Fraction of a rate step the loop's shift has followed `t_s` after it.
    pub fn rotation_step(&self, t_s: f64) -> f64 {
        0.5 * (self.ccw.tracking_step(t_s) + self.product_step(t_s))
    }

    /// Loop shift `t_s` after a unit step of the sawtooth frequency (Hz per Hz).
    pub fn sawtooth_step(&self, t_s: f64, direction_gain: [f64; 2]) -> f64 {
        direction_gain[0] * self.product_step(t_s) - direction_gain[1] * self.ccw.tracking_step(t_s)
    }

    /// Step response of T_cw·T_ccw, the convolution of T_ccw's impulse response
    /// h(t) = Σ_q r_q·e^{qt} with T_cw's step s(t) = 1 + Σ_p (R_p/p)·e^{pt}, in closed form:
    /// Σ_q r_q·[(e^{qt} - 1)/q + Σ_p (R_p/p)·φ(p, q, t)] with φ = ∫₀ᵗ e^{qu}·e^{p(t-u)} du (exact
    /// also when the loops share a pole, where partial fractions of the product would not be).
    fn product_step(&self, t_s: f64) -> f64 {
        if t_s < 0.0 {
            return 0.0;
        }
        let cw_poles = self.cw.poles();
        let mut sum = Complex64::new(0.0, 0.0);
        for q in self.ccw.poles() {
            let mut inner = ((q * t_s).exp() - 1.0) / q;
            for &p in &cw_poles {
                inner += self.cw.tracking_residue(p) / p * exp_convolution(p, q, t_s);
            }
            sum += self.ccw.tracking_residue(q) * inner;
        }
        sum.re
    }

    /// -3 dB bandwidth of the rotation response, Hz (see [`bandwidth_hz`]).
    pub fn rotation_bandwidth_hz(&self) -> Option<f64> {
        bandwidth_hz(|f| self.rotation_response(f).norm())
    }
}

/// -3 dB bandwidth of a response whose magnitude at DC is 1, Hz: the lowest frequency where
/// `magnitude(f)` falls below 1/√2 (searched from 1 mHz up to 1 GHz; `None` if it never does).
pub fn bandwidth_hz(magnitude: impl Fn(f64) -> f64) -> Option<f64> {
    let threshold = std::f64::consts::FRAC_1_SQRT_2;
    let below = |f: f64| magnitude(f) < threshold;
    let mut f = 1e-3;
    while !below(f) {
        f *= 1.05;
        if f > 1e9 {
            return None;
        }
    }
    let (mut lo, mut hi) = (f / 1.05, f);
    for _ in 0..60 {
        let mid = (lo * hi).sqrt();
        if below(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(hi)
}

/// Times of a step response: when it first reaches 90 % of its final value (1), and when it
/// last leaves the band 1 ± `band` (settling), s, scanned on a grid of `dt_s` up to `t_max_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepTimes {
    /// First time the response reaches 0.9, s.
    pub rise_90_s: f64,
    /// Time after which the response stays within 1 ± band, s.
    pub settling_s: f64,
}

impl StepTimes {
    /// Scans a unit step response `step(t)` (final value 1) over (0, `t_max_s`] in steps of
    /// `dt_s`; `None` if it does not reach 0.9 or does not settle within the band by the end.
    pub fn of(step: impl Fn(f64) -> f64, band: f64, dt_s: f64, t_max_s: f64) -> Option<Self> {
        let count = (t_max_s / dt_s).ceil() as usize;
        let mut rise = None;
        let mut last_outside = 0.0;
        for i in 1..=count {
            let t = i as f64 * dt_s;
            let y = step(t);
            if rise.is_none() && y >= 0.9 {
                rise = Some(t);
            }
            if (y - 1.0).abs() > band {
                last_outside = t;
            }
        }
        let settling = last_outside + dt_s;
        (settling <= t_max_s).then_some(())?;
        Some(Self {
            rise_90_s: rise?,
            settling_s: settling,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lp(g: f64, tau: f64, tau1: f64) -> LockLoop {
        LockLoop {
            discriminant_per_hz: 5e-6,
            proportional_gain_hz: g / 5e-6,
            accumulation_time_s: tau,
            integral_time_s: tau1,
        }
    }

    fn rfog(cw: LockLoop, ccw: LockLoop) -> ClosedLoopRfog {
        ClosedLoopRfog { cw, ccw }
    }

    /// Both loops integrated in their state-space form (an independent route): each loop
    /// y' = (e - y)/τ, x' = y/τ1, output K3Kp·(y + x), e = K2·(target - output). Returns the
    /// CCW loop's shift at `t_end` after unit steps of the resonances [CW, CCW] and of the CW
    /// and CCW light shifts [s_cw, s_ccw].
    fn integrate(r: &ClosedLoopRfog, res: [f64; 2], light: [f64; 2], t_end: f64) -> f64 {
        let dt = 5e-9;
        let (mut y1, mut x1, mut nu) = (0.0, 0.0, 0.0);
        let (mut y2, mut x2, mut f) = (0.0, 0.0, 0.0);
        let steps = (t_end / dt).round() as usize;
        for _ in 0..steps {
            let e1 = r.cw.discriminant_per_hz * (res[0] - (nu + light[0]));
            let e2 = r.ccw.discriminant_per_hz * (res[1] - (nu + light[1] + f));
            y1 += dt * (e1 - y1) / r.cw.accumulation_time_s;
            x1 += dt * y1 / r.cw.integral_time_s;
            y2 += dt * (e2 - y2) / r.ccw.accumulation_time_s;
            x2 += dt * y2 / r.ccw.integral_time_s;
            nu = r.cw.proportional_gain_hz * (y1 + x1);
            f = r.ccw.proportional_gain_hz * (y2 + x2);
        }
        f
    }

    const WIRINGS: [[f64; 2]; 3] = [[0.0, -1.0], [1.0, 0.0], [1.0, -1.0]];

    #[test]
    fn step_responses_match_a_direct_integration_of_both_loops() {
        let cases = [
            rfog(lp(2.0, 4e-4, 4e-4), lp(4.0, 2e-4, 4e-4)),
            rfog(lp(0.7, 2e-4, 1e-3), lp(30.0, 1e-4, 2e-4)),
            // Identical loops: double poles of the product.
            rfog(lp(2.0, 4e-4, 4e-4), lp(2.0, 4e-4, 4e-4)),
        ];
        for r in cases {
            for t in [1e-4, 6e-4, 2e-3] {
                // A rotation: CW resonance -1/2, CCW +1/2 per Hz of split.
                let direct = integrate(&r, [-0.5, 0.5], [0.0, 0.0], t);
                let model = r.rotation_step(t);
                assert!((direct - model).abs() < 2e-5, "{r:?} {t}: {direct} {model}");
                for g in WIRINGS {
                    // A unit sawtooth shifts the lights by the direction gains.
                    let direct = integrate(&r, [0.0, 0.0], g, t);
                    let model = r.sawtooth_step(t, g);
                    assert!((direct - model).abs() < 2e-5, "{g:?} {t}: {direct} {model}");
                }
            }
        }
    }

    #[test]
    fn dc_gain_is_one_and_push_pull_is_twice_the_rotation_per_hz() {
        let r = rfog(lp(2.0, 4e-4, 4e-4), lp(4.0, 2e-4, 4e-4));
        assert!((r.rotation_response(1e-6) - 1.0).norm() < 1e-8);
        assert!((r.rotation_step(1.0) - 1.0).abs() < 1e-9);
        assert!(r.rotation_step(0.0).abs() < 1e-12);
        for g in WIRINGS {
            let dc = g[0] - g[1];
            assert!((r.sawtooth_response(1e-6, g) - dc).norm() < 1e-8);
            assert!((r.sawtooth_step(1.0, g) - dc).abs() < 1e-9);
        }
        // Push-pull: the rotation's response per Hz times 2 at every frequency (eq. 1 vs 2).
        for f in [10.0, 300.0, 3e3] {
            let a = r.sawtooth_response(f, [1.0, -1.0]);
            let b = r.rotation_response(f);
            assert!((a - 2.0 * b).norm() < 1e-12, "{f}");
        }
        // A single ramp on the CCW modulator is T_ccw alone: not the rotation's shape.
        let single = r.sawtooth_response(300.0, [0.0, -1.0]);
        assert!((single - r.ccw.tracking_response(300.0)).norm() < 1e-15);
        assert!((single - r.rotation_response(300.0)).norm() > 0.01);
    }

    #[test]
    fn bandwidth_is_where_the_magnitude_crosses_minus_3_db() {
        let r = rfog(lp(2.0, 4e-4, 4e-4), lp(4.0, 2e-4, 4e-4));
        let bw = r.rotation_bandwidth_hz().expect("a finite bandwidth");
        let m = |f: f64| r.rotation_response(f).norm();
        assert!((m(bw) - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-9);
        assert!(m(bw * 0.99) > std::f64::consts::FRAC_1_SQRT_2);
        // Both loops have poles near 2.5-5e3 rad/s: the bandwidth is some hundreds of Hz.
        assert!(bw > 100.0 && bw < 2000.0, "{bw}");
    }

    #[test]
    fn step_times_of_a_first_order_lag() {
        // 1 - e^{-t/T}: 90 % at T·ln 10, within 1 % from T·ln 100.
        let tc = 1e-3;
        let times = StepTimes::of(|t| 1.0 - (-t / tc).exp(), 0.01, 1e-7, 0.02).unwrap();
        assert!((times.rise_90_s - tc * 10f64.ln()).abs() < 2e-7);
        assert!((times.settling_s - tc * 100f64.ln()).abs() < 2e-7);
        assert!(StepTimes::of(|t| 1.0 - (-t / tc).exp(), 0.01, 1e-6, 3e-3).is_none());
    }
}
