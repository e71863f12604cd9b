//! The Sagnac relation of a fiber coil: rotation rate <-> resonance-frequency split.

use crate::units::{deg_s_to_rad_s, rad_s_to_deg_s, SPEED_OF_LIGHT_M_S};

/// Geometry and optics of the sensing coil (the fiber ring resonator's loop).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coil {
    /// Total fiber length of the resonator loop, m.
    pub fiber_length_m: f64,
    /// Mean coil diameter, m.
    pub diameter_m: f64,
    /// Index used in the Sagnac relation and the round-trip time (group index for real fiber).
    pub index: f64,
    /// Vacuum wavelength, m.
    pub wavelength_m: f64,
    /// Fraction of the fiber length that is wound on the coil (pigtails and couplers are not).
    pub wound_fraction: f64,
}

impl Coil {
    /// Effective diameter 4A/L: a coil of N = L_w/(πD) turns encloses A = N·πD²/4, so
    /// 4A/L = D·L_w/L.
    pub fn effective_diameter_m(&self) -> f64 {
        self.diameter_m * self.wound_fraction
    }

    /// Sagnac scale of eq. (3): resonance split Δf per unit rate, Hz per rad/s: D_eff/(n·λ).
    pub fn sagnac_hz_per_rad_s(&self) -> f64 {
        self.effective_diameter_m() / (self.index * self.wavelength_m)
    }

    /// Resonance split Δf (CCW minus CW), Hz, for a rate in °/s.
    pub fn split_hz(&self, rate_deg_s: f64) -> f64 {
        self.sagnac_hz_per_rad_s() * deg_s_to_rad_s(rate_deg_s)
    }

    /// Rate in °/s that produces a resonance split of `split_hz`.
    pub fn rate_deg_s(&self, split_hz: f64) -> f64 {
        rad_s_to_deg_s(split_hz / self.sagnac_hz_per_rad_s())
    }

    /// Round-trip time τ = n·L/c, s.
    pub fn round_trip_s(&self) -> f64 {
        self.index * self.fiber_length_m / SPEED_OF_LIGHT_M_S
    }

    /// Free spectral range 1/τ, Hz.
    pub fn fsr_hz(&self) -> f64 {
        1.0 / self.round_trip_s()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> Coil {
        Coil {
            fiber_length_m: 20.0,
            diameter_m: 0.105,
            index: 1.449,
            wavelength_m: 1550.12e-9,
            wound_fraction: 1.0,
        }
    }

    #[test]
    fn paper_coil_gives_table_1_step() {
        // 0.105 / (1.449 · 1550.12e-9) = 46 747.7 Hz per rad/s; 10 °/s = 0.174 533 rad/s.
        let split = paper().split_hz(10.0);
        assert!((split - 8159.0).abs() < 1.0, "{split}");
        assert!((paper().rate_deg_s(split) - 10.0).abs() < 1e-12);
    }

    #[test]
    fn other_geometry_by_hand() {
        // D = 0.2 m, 60 % wound, n = 1.468, λ = 1310 nm: D_eff = 0.12 m.
        // Δf = 0.12 · (5·π/180) / (1.468 · 1.31e-6) = 0.12 · 0.087 266 / 1.923 08e-6 = 5445.4 Hz.
        let c = Coil {
            fiber_length_m: 100.0,
            diameter_m: 0.2,
            index: 1.468,
            wavelength_m: 1.31e-6,
            wound_fraction: 0.6,
        };
        assert!(
            (c.split_hz(5.0) - 5445.4).abs() < 0.5,
            "{}",
            c.split_hz(5.0)
        );
        // τ = 1.468 · 100 / c = 489.67 ns
        assert!((c.round_trip_s() - 489.67e-9).abs() < 0.05e-9);
    }

    #[test]
    fn paper_round_trip_is_about_97_ns() {
        let tau = paper().round_trip_s();
        assert!((tau - 96.67e-9).abs() < 0.05e-9, "{tau}");
    }
}
