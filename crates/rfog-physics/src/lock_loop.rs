//! The laser-lock loop of the paper's Fig. 2 in continuous time: eq. (1)/(2) and the tracking
//! response, as frequency responses and closed-form step responses.
//!
//! Loop: the CW demodulated error e = K2·(ν_res - ν_light) (K2 > 0: positive when the light sits
//! below the resonance), the accumulation filter y = e/(1+τs), the PI controller and laser
//! Δν = K3·Kp·(1 + 1/(τ1·s))·y. With G = K2·K3·Kp the loop gain is G(1+τ1 s)/(τ1 s (1+τ s)) and
//! every closed-loop response shares the denominator
//! `den(s) = G(1+τ1 s) + τ1 s (1+τ s)` of eq. (1)/(2).
//!
//! - Eq. (1)/(2), the filtered error per unit input, `K1·K2·τ1·s/den(s)`: it has H(0) = 0, because
//!   the integrator nulls the error. It describes the CW loop's filtered error, not a rate output.
//!   The two equations differ only in the input gain (K1 for the table, K1' for the sawtooth).
//! - The tracking response, laser frequency per unit resonance shift, `G(1+τ1 s)/den(s)`, with
//!   T(0) = 1: how the laser follows the CW resonance. The open-loop CCW output follows from it
//!   (see [`LockLoop::tracking_step`]).

use num_complex::Complex64;

/// Parameters of the lock loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LockLoop {
    /// Discriminant slope at the lock point, K2: error units per Hz of detuning (> 0).
    pub discriminant_per_hz: f64,
    /// Laser tuning per unit of filtered error, K3·Kp, Hz (the proportional path).
    pub proportional_gain_hz: f64,
    /// Accumulation filter time constant τ, s.
    pub accumulation_time_s: f64,
    /// Integral time τ1 of the PI controller, s.
    pub integral_time_s: f64,
}

impl LockLoop {
    /// Dimensionless loop gain G = K2·K3·Kp.
    pub fn loop_gain(&self) -> f64 {
        self.discriminant_per_hz * self.proportional_gain_hz
    }

    fn den(&self, s: Complex64) -> Complex64 {
        let (g, tau, tau1) = self.constants();
        g * (1.0 + tau1 * s) + tau1 * s * (1.0 + tau * s)
    }

    fn den_derivative(&self, s: Complex64) -> Complex64 {
        let (g, tau, tau1) = self.constants();
        Complex64::new(g * tau1 + tau1, 0.0) + 2.0 * tau * tau1 * s
    }

    fn constants(&self) -> (f64, f64, f64) {
        (
            self.loop_gain(),
            self.accumulation_time_s,
            self.integral_time_s,
        )
    }

    /// The two closed-loop poles, rad/s (roots of τ·τ1·s² + τ1(1+G)s + G). An exactly double
    /// root is split by one part in 10⁹ so the residue formulas below stay valid.
    pub fn poles(&self) -> [Complex64; 2] {
        let (g, tau, tau1) = self.constants();
        let a = tau * tau1;
        let b = tau1 * (1.0 + g);
        let disc = Complex64::new(b * b - 4.0 * a * g, 0.0).sqrt();
        let disc = if disc.norm() < 1e-9 * b {
            Complex64::new(1e-9 * b, 0.0)
        } else {
            disc
        };
        [(-b + disc) / (2.0 * a), (-b - disc) / (2.0 * a)]
    }

    /// Eq. (1)/(2) at frequency `f_hz`: filtered CW error per unit input, for an input that shifts
    /// the CW resonance against the light by `input_gain_hz` Hz per unit (K1 or K1').
    pub fn filtered_error_response(&self, f_hz: f64, input_gain_hz: f64) -> Complex64 {
        let s = Complex64::new(0.0, 2.0 * std::f64::consts::PI * f_hz);
        input_gain_hz * self.discriminant_per_hz * self.integral_time_s * s / self.den(s)
    }

    /// Tracking response at `f_hz`: laser frequency change per unit change of the frequency it
    /// is locked to.
    pub fn tracking_response(&self, f_hz: f64) -> Complex64 {
        let s = Complex64::new(0.0, 2.0 * std::f64::consts::PI * f_hz);
        let (g, _, tau1) = self.constants();
        g * (1.0 + tau1 * s) / self.den(s)
    }

    /// Residue of the tracking response at its pole `p`: G(1+τ1 p)/den'(p).
    pub(crate) fn tracking_residue(&self, p: Complex64) -> Complex64 {
        let (g, _, tau1) = self.constants();
        g * (1.0 + tau1 * p) / self.den_derivative(p)
    }

    /// Step response of eq. (1)/(2): filtered CW error at `t_s` after a unit input step at t = 0,
    /// `K1·K2·τ1·Σ_p e^{p t}/den'(p)`. Rises at once (through the filter), then decays to zero.
    pub fn filtered_error_step(&self, t_s: f64, input_gain_hz: f64) -> f64 {
        if t_s < 0.0 {
            return 0.0;
        }
        let sum: Complex64 = self
            .poles()
            .iter()
            .map(|&p| (p * t_s).exp() / self.den_derivative(p))
            .sum();
        input_gain_hz * self.discriminant_per_hz * self.integral_time_s * sum.re
    }

    /// Step response of the tracking: fraction of a resonance step the laser has followed at
    /// `t_s`, `1 + Σ_p G(1+τ1 p) e^{p t}/(p·den'(p))`.
    ///
    /// The open-loop CCW output follows from it. A table rate step moves the CW resonance by
    /// -Δf/2 and the CCW one by +Δf/2; the laser follows CW, so the CCW detuning is
    /// -Δf/2·(1 + tracking_step(t)): half at once, half with the loop. A single-drive sawtooth on
    /// the CW modulator is seen by the CCW output only through the laser: -f·tracking_step(t).
    /// A sawtooth on the CCW modulator acts at once.
    pub fn tracking_step(&self, t_s: f64) -> f64 {
        if t_s < 0.0 {
            return 0.0;
        }
        let (g, _, tau1) = self.constants();
        let sum: Complex64 = self
            .poles()
            .iter()
            .map(|&p| g * (1.0 + tau1 * p) * (p * t_s).exp() / (p * self.den_derivative(p)))
            .sum();
        1.0 + sum.re
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lp(g: f64) -> LockLoop {
        LockLoop {
            discriminant_per_hz: 1e-5,
            proportional_gain_hz: g / 1e-5,
            accumulation_time_s: 2e-4,
            integral_time_s: 1e-3,
        }
    }

    /// Numerical inverse of the step responses by integrating the state-space form of the loop
    /// (an independent route to the same physics): y' = (e - y)/τ, x' = y/τ1, ν = K3Kp(y + x).
    fn simulate(l: &LockLoop, t_end: f64) -> (f64, f64) {
        let dt = 1e-8;
        let (mut y, mut x, mut nu) = (0.0, 0.0, 0.0);
        let input = 1.0; // resonance steps by 1 Hz
        let mut t = 0.0;
        while t < t_end {
            let e = l.discriminant_per_hz * (input - nu);
            y += dt * (e - y) / l.accumulation_time_s;
            x += dt * y / l.integral_time_s;
            nu = l.proportional_gain_hz * (y + x);
            t += dt;
        }
        (y, nu)
    }

    #[test]
    fn step_responses_match_a_direct_integration() {
        for g in [0.5, 3.0, 40.0] {
            let l = lp(g);
            for t in [1e-4, 5e-4, 2e-3] {
                let (y, nu) = simulate(&l, t);
                let ye = l.filtered_error_step(t, 1.0);
                let te = l.tracking_step(t);
                assert!(
                    (y - ye).abs() < 1e-3 * 1e-5 + 1e-4 * ye.abs(),
                    "{g} {t}: {y} {ye}"
                );
                assert!((nu - te).abs() < 2e-4, "{g} {t}: {nu} {te}");
            }
        }
    }

    #[test]
    fn dc_and_high_frequency_limits() {
        let l = lp(3.0);
        assert!(l.filtered_error_response(1e-6, 1.0).norm() < 1e-8);
        assert!((l.tracking_response(1e-6) - 1.0).norm() < 1e-8);
        // Far above the loop: the filtered error falls as 1/(τs); the loop does not follow.
        let f = 1e7;
        let expect = 1e-5 / (2.0 * std::f64::consts::PI * f * 2e-4);
        assert!((l.filtered_error_response(f, 1.0).norm() - expect).abs() < 1e-3 * expect);
        assert!(l.tracking_response(f).norm() < 1e-2);
        // The step limits: tracking from 0 to 1, the filtered error back to 0.
        assert!(l.tracking_step(0.0).abs() < 1e-12);
        assert!((l.tracking_step(1.0) - 1.0).abs() < 1e-9);
        assert!(l.filtered_error_step(0.0, 1.0).abs() < 1e-15);
        assert!(l.filtered_error_step(1.0, 1.0).abs() < 1e-12);
    }

    #[test]
    fn eq_1_and_2_differ_only_by_the_input_gain() {
        let l = lp(3.0);
        let a = l.filtered_error_response(300.0, 816.0);
        let b = l.filtered_error_response(300.0, 408.0);
        assert!((a - 2.0 * b).norm() < 1e-15);
    }
}
