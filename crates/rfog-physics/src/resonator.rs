//! The transmission-type fiber ring resonator: round-trip amplitude, finesse, Airy curve and the
//! quasi-static square-wave-FM discriminant (analytic references for the simulator).

use std::f64::consts::PI;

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
}

/// Square-wave FM deviation ±Φ·f_m/π of a triangle phase of peak-to-peak Φ (rad) at f_m.
pub fn triangle_fm_deviation_hz(phase_pp_rad: f64, frequency_hz: f64) -> f64 {
    phase_pp_rad * frequency_hz / PI
}

/// Triangle phase peak-to-peak, rad, that gives an FM deviation at f_m.
pub fn triangle_phase_pp_rad(deviation_hz: f64, frequency_hz: f64) -> f64 {
    deviation_hz * PI / frequency_hz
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
    fn triangle_deviation() {
        // Φ = π rad at 50 kHz gives ±50 kHz.
        assert!((triangle_fm_deviation_hz(PI, 50e3) - 50e3).abs() < 1e-9);
        assert!((triangle_phase_pp_rad(50e3, 50e3) - PI).abs() < 1e-12);
    }
}
