//! The transmission-type fiber ring resonator: round-trip amplitude, finesse, Airy curve and the
//! quasi-static square-wave-FM discriminant (analytic references for the simulator).

use std::f64::consts::PI;

use num_complex::Complex64;

/// A ring resonator with input coupler C1 and output coupler C2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Resonator {
    /// Round-trip field amplitude R (couplers' through paths and all losses).
    pub round_trip_amplitude: f64,
    /// Power coupling of C1 into the ring, k1.
    pub coupling_in: f64,
    /// Power coupling of C2 out of the ring, k2.
    pub coupling_out: f64,
    /// Free spectral range 1/τ, Hz.
    pub fsr_hz: f64,
}

impl Resonator {
    /// Round-trip field amplitude from couplers and losses:
    /// R² = (1-k1)(1-k2)·10^(-(excess C1 + excess C2 + fiber + splices)/10).
    pub fn round_trip_amplitude_from_losses(
        coupling_in: f64,
        coupling_out: f64,
        total_loss_db: f64,
    ) -> f64 {
        ((1.0 - coupling_in) * (1.0 - coupling_out) * 10f64.powf(-total_loss_db / 10.0)).sqrt()
    }

    /// Round-trip field amplitude that gives finesse F = π√R/(1-R).
    pub fn round_trip_amplitude_from_finesse(finesse: f64) -> f64 {
        // F·x² + π·x - F = 0 with x = √R.
        let x = (-PI + (PI * PI + 4.0 * finesse * finesse).sqrt()) / (2.0 * finesse);
        x * x
    }

    /// Finesse F = π√R/(1-R).
    pub fn finesse(&self) -> f64 {
        let r = self.round_trip_amplitude;
        PI * r.sqrt() / (1.0 - r)
    }

    /// Full width at half maximum of the resonance, Hz (exact for the Airy curve).
    pub fn fwhm_hz(&self) -> f64 {
        let r = self.round_trip_amplitude;
        let half_phase = 2.0 * ((1.0 - r) / (2.0 * r.sqrt())).asin();
        2.0 * half_phase / (2.0 * PI) * self.fsr_hz
    }

    /// Power transmission C1 -> ring -> C2 at a detuning, Hz, from resonance (Airy function):
    /// k1·k2 / ((1-R)² + 4R·sin²(π·δ/FSR)). Couplers' excess loss is inside R.
    pub fn transmission(&self, detuning_hz: f64) -> f64 {
        let r = self.round_trip_amplitude;
        let s = (PI * detuning_hz / self.fsr_hz).sin();
        self.coupling_in * self.coupling_out / ((1.0 - r).powi(2) + 4.0 * r * s * s)
    }

    /// Peak transmission on resonance.
    pub fn peak_transmission(&self) -> f64 {
        self.transmission(0.0)
    }

    /// Quasi-static discriminant of square-wave FM of ±`deviation_hz`: the demodulated
    /// difference T(δ + d) - T(δ - d), normalized to the peak transmission. Positive for a laser
    /// below resonance (δ < 0 means the laser sits below the resonance).
    pub fn discriminant(&self, detuning_hz: f64, deviation_hz: f64) -> f64 {
        (self.transmission(detuning_hz + deviation_hz)
            - self.transmission(detuning_hz - deviation_hz))
            / self.peak_transmission()
    }

    /// The same demodulated error for the exact round-trip recursion sampled once per round
    /// trip, in the periodic steady state of square-wave FM: `half_period_round_trips` round
    /// trips at δ + d, then as many at δ - d, and so on. Normalized like [`Self::discriminant`],
    /// to which it tends as the half period grows; the difference is the cavity's transient after
    /// each frequency switch (closed form: within a half the field relaxes geometrically towards
    /// its new steady state, and the two halves' end fields close the period).
    pub fn square_fm_demod_periodic(
        &self,
        detuning_hz: f64,
        deviation_hz: f64,
        half_period_round_trips: u32,
    ) -> f64 {
        let r = self.round_trip_amplitude;
        let n = half_period_round_trips as i32;
        let multiplier = |d: f64| Complex64::from_polar(r, -2.0 * PI * d / self.fsr_hz);
        let m_a = multiplier(detuning_hz + deviation_hz);
        let m_b = multiplier(detuning_hz - deviation_hz);
        let (ss_a, ss_b) = (1.0 / (1.0 - m_a), 1.0 / (1.0 - m_b));
        let (ma_n, mb_n) = (m_a.powi(n), m_b.powi(n));
        let end_a = (ss_a + ma_n * (ss_b - mb_n * ss_b - ss_a)) / (1.0 - ma_n * mb_n);
        let end_b = ss_b + mb_n * (end_a - ss_b);
        // Σ_{k=1..N} |ss + m^k·Δ|² for a half that starts from `start`.
        let half_sum = |m: Complex64, m_n: Complex64, ss: Complex64, start: Complex64| {
            let delta = start - ss;
            let geometric = m * (1.0 - m_n) / (1.0 - m);
            let r2 = r * r;
            let power_geometric = r2 * (1.0 - r2.powi(n)) / (1.0 - r2);
            f64::from(n) * ss.norm_sqr()
                + 2.0 * (ss.conj() * delta * geometric).re
                + delta.norm_sqr() * power_geometric
        };
        let s_a = half_sum(m_a, ma_n, ss_a, end_b);
        let s_b = half_sum(m_b, mb_n, ss_b, end_a);
        (s_a - s_b) * (1.0 - r).powi(2) / f64::from(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ring() -> Resonator {
        Resonator {
            round_trip_amplitude: Resonator::round_trip_amplitude_from_finesse(50.0),
            coupling_in: 0.05,
            coupling_out: 0.05,
            fsr_hz: 10.344e6,
        }
    }

    #[test]
    fn finesse_inverts() {
        for f in [5.0, 50.0, 500.0] {
            let r = Resonator::round_trip_amplitude_from_finesse(f);
            let ring = Resonator {
                round_trip_amplitude: r,
                ..ring()
            };
            assert!((ring.finesse() - f).abs() < 1e-9 * f);
        }
    }

    #[test]
    fn fwhm_is_half_power_and_about_fsr_over_finesse() {
        let ring = ring();
        let w = ring.fwhm_hz();
        let half = ring.transmission(w / 2.0) / ring.peak_transmission();
        assert!((half - 0.5).abs() < 1e-12, "{half}");
        assert!((w - ring.fsr_hz / 50.0).abs() / w < 2e-3, "{w}");
    }

    #[test]
    fn losses_to_amplitude_by_hand() {
        // k1 = k2 = 0.05, 0.3 dB in all: R² = 0.9025 · 0.933 254 = 0.842 262, R = 0.917 748.
        let r = Resonator::round_trip_amplitude_from_losses(0.05, 0.05, 0.3);
        assert!((r - 0.917_748).abs() < 1e-5, "{r}");
    }

    #[test]
    fn discriminant_slope_peaks_at_fwhm_over_2_sqrt_3() {
        let ring = ring();
        let w = ring.fwhm_hz();
        let slope = |d: f64| (ring.discriminant(1.0, d) - ring.discriminant(-1.0, d)) / 2.0;
        let best = w / (2.0 * 3f64.sqrt());
        assert!(slope(best).abs() > slope(best * 0.9).abs());
        assert!(slope(best).abs() > slope(best * 1.1).abs());
        // Below resonance (δ < 0) the upper tone is nearer the peak: positive output.
        assert!(ring.discriminant(-0.1 * w, best) > 0.0);
    }

    #[test]
    fn periodic_demod_tends_to_the_quasi_static_one() {
        let ring = ring();
        let w = ring.fwhm_hz();
        for delta in [-0.3 * w, -0.05 * w, 0.2 * w] {
            let qs = ring.discriminant(delta, 0.4 * w);
            let slow = ring.square_fm_demod_periodic(delta, 0.4 * w, 100_000);
            assert!((slow - qs).abs() < 1e-3 * qs.abs(), "{delta}: {slow} {qs}");
            // A short half period departs from it: the transient is physics.
            let fast = ring.square_fm_demod_periodic(delta, 0.4 * w, 20);
            assert!((fast - qs).abs() > 1e-3 * qs.abs());
        }
        // Symmetric: zero on resonance, odd in the detuning.
        assert!(ring.square_fm_demod_periodic(0.0, 0.4 * w, 103).abs() < 1e-12);
        let p = ring.square_fm_demod_periodic(0.1 * w, 0.4 * w, 103);
        let m = ring.square_fm_demod_periodic(-0.1 * w, 0.4 * w, 103);
        assert!((p + m).abs() < 1e-12 && m > 0.0, "{p} {m}");
    }
}
