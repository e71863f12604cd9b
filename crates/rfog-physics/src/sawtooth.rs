//! The serrodyne sawtooth: equivalent rotation rate <-> ramp frequency, amplitude and direction.
//!
//! A ramp of 2π phase per period on a modulator shifts that direction's light by f_saw (the phase
//! advances 2π per period whatever the slope, as long as the flyback is instantaneous). Eq. (7)
//! of the paper, V_saw·f_saw/(2Vπ), is only the ramp slope: with an amplitude error the shift
//! seen by the resonator stays close to f_saw and the power left in the other serrodyne orders
//! (carrier leakage) grows instead. How the shift depends on amplitude error and finite flyback
//! beyond that is computed by the field simulator from the waveform itself.

use serde::{Deserialize, Serialize};

use crate::sagnac::Coil;

/// How the sawtooth reaches the modulators.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Drive {
    /// A full 2π ramp on one direction's modulator: that direction's detuning moves by f_saw,
    /// so f_saw = Δf (the paper's eq. 8).
    Single,
    /// Equal and opposite ramps on PM1 and PM2 (the paper's Fig. 1 wiring): with the laser locked
    /// to CW, the CCW detuning moves by 2·f_saw, so f_saw = Δf/2.
    PushPull,
}

impl Drive {
    /// Equivalent resonance split per hertz of sawtooth frequency.
    pub fn split_per_saw_hz(self) -> f64 {
        match self {
            Drive::Single => 1.0,
            Drive::PushPull => 2.0,
        }
    }

    /// Name as written in configs and output.
    pub fn name(self) -> &'static str {
        match self {
            Drive::Single => "single",
            Drive::PushPull => "push_pull",
        }
    }
}

/// A propagation direction in the ring. The laser is locked to `Cw`; `Ccw` is read open loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    /// Clockwise: the direction the laser is locked to.
    Cw,
    /// Counter-clockwise: the sensing, open-loop direction.
    Ccw,
}

/// Direction of the ramp; the sign of the equivalent rate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Ramp {
    /// Slow rise, fast fall: symmetry 100 %, positive equivalent rate.
    Rising,
    /// Fast rise, slow fall: symmetry 0 %, negative equivalent rate.
    Falling,
    /// No sawtooth (zero rate): output off.
    Off,
}

impl Ramp {
    /// Signal-generator ramp symmetry, percent of the period spent rising.
    pub fn symmetry_percent(self) -> Option<f64> {
        match self {
            Ramp::Rising => Some(100.0),
            Ramp::Falling => Some(0.0),
            Ramp::Off => None,
        }
    }

    /// +1, -1 or 0.
    pub fn sign(self) -> f64 {
        match self {
            Ramp::Rising => 1.0,
            Ramp::Falling => -1.0,
            Ramp::Off => 0.0,
        }
    }

    /// Name as written in output.
    pub fn name(self) -> &'static str {
        match self {
            Ramp::Rising => "rising",
            Ramp::Falling => "falling",
            Ramp::Off => "off",
        }
    }
}

/// One signal-generator setting for the sawtooth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SawtoothSetting {
    /// Ramp repetition frequency, Hz (always ≥ 0; the sign is in `ramp`).
    pub frequency_hz: f64,
    /// Peak-to-peak voltage at the modulator (high-Z load), V.
    pub amplitude_vpp: f64,
    /// Ramp direction.
    pub ramp: Ramp,
}

/// The calculator of eq. (3)-(8) for one coil, modulator and drive configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SawtoothCalculator {
    /// Coil geometry for the Sagnac relation.
    pub coil: Coil,
    /// Modulator half-wave voltage Vπ, V.
    pub v_pi_v: f64,
    /// Drive configuration.
    pub drive: Drive,
}

impl SawtoothCalculator {
    /// Nominal peak-to-peak amplitude, 2·Vπ (a full 2π ramp), V.
    pub fn full_ramp_vpp(&self) -> f64 {
        2.0 * self.v_pi_v
    }

    /// Setting that emulates `rate_deg_s` with a ramp of `amplitude_vpp`.
    pub fn setting_for_rate(&self, rate_deg_s: f64, amplitude_vpp: f64) -> SawtoothSetting {
        let split_hz = self.coil.split_hz(rate_deg_s);
        let ramp = if split_hz > 0.0 {
            Ramp::Rising
        } else if split_hz < 0.0 {
            Ramp::Falling
        } else {
            Ramp::Off
        };
        SawtoothSetting {
            frequency_hz: split_hz.abs() / self.drive.split_per_saw_hz(),
            amplitude_vpp,
            ramp,
        }
    }

    /// Equivalent rate, °/s, of an ideal serrodyne setting (instantaneous flyback).
    pub fn rate_for_setting(&self, setting: &SawtoothSetting) -> f64 {
        let split_hz = setting.ramp.sign() * setting.frequency_hz * self.drive.split_per_saw_hz();
        self.coil.rate_deg_s(split_hz)
    }

    /// Ramp amplitude as a fraction of a full 2π ramp, a = V_saw/(2Vπ).
    pub fn amplitude_ratio(&self, amplitude_vpp: f64) -> f64 {
        amplitude_vpp / self.full_ramp_vpp()
    }

    /// What a setting does: its equivalent rate, ramp and serrodyne figures (a row of
    /// `rfog saw`).
    pub fn describe(&self, setting: &SawtoothSetting) -> SettingRow {
        let a = self.amplitude_ratio(setting.amplitude_vpp);
        SettingRow {
            rate_deg_s: self.rate_for_setting(setting),
            frequency_hz: setting.frequency_hz,
            amplitude_vpp: setting.amplitude_vpp,
            ramp: setting.ramp.name(),
            symmetry_percent: setting.ramp.symmetry_percent(),
            amplitude_ratio: a,
            carrier_leakage: serrodyne_order_power(a, 0),
        }
    }
}

impl SawtoothSetting {
    /// The setting for a signed ramp frequency: positive a rising ramp, negative a falling one,
    /// zero off.
    pub fn from_signed_frequency(frequency_hz: f64, amplitude_vpp: f64) -> Self {
        Self {
            frequency_hz: frequency_hz.abs(),
            amplitude_vpp,
            ramp: if frequency_hz > 0.0 {
                Ramp::Rising
            } else if frequency_hz < 0.0 {
                Ramp::Falling
            } else {
                Ramp::Off
            },
        }
    }
}

/// A sawtooth setting described: what `rfog saw` prints for it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SettingRow {
    /// Equivalent rate, °/s.
    pub rate_deg_s: f64,
    /// Ramp frequency, Hz.
    pub frequency_hz: f64,
    /// Peak-to-peak amplitude into high-Z, V.
    pub amplitude_vpp: f64,
    /// "rising", "falling" or "off".
    pub ramp: &'static str,
    /// The generator's ramp symmetry, % (None when off).
    pub symmetry_percent: Option<f64>,
    /// V_saw/(2Vπ).
    pub amplitude_ratio: f64,
    /// Optical power left at the unshifted carrier, sinc²(a): what backscatter suppression sees.
    pub carrier_leakage: f64,
}

/// Serrodyne spectrum of an ideal sawtooth of `amplitude_ratio` a (instantaneous flyback): the
/// fraction of optical power in order `n` (shifted by n·f_saw) is sinc²(a - n).
pub fn serrodyne_order_power(amplitude_ratio: f64, order: i32) -> f64 {
    let x = amplitude_ratio - order as f64;
    if x != 0.0 && x.fract() == 0.0 {
        return 0.0; // an exact zero of sinc, not sin(kπ) rounding
    }
    sinc(x).powi(2)
}

/// The normalized sinc, sin(πx)/(πx) (1 at 0).
pub(crate) fn sinc(x: f64) -> f64 {
    if x.abs() < 1e-12 {
        1.0
    } else {
        let px = std::f64::consts::PI * x;
        px.sin() / px
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn calc(drive: Drive) -> SawtoothCalculator {
        SawtoothCalculator {
            coil: Coil {
                fiber_length_m: 20.0,
                diameter_m: 0.105,
                index: 1.449,
                wavelength_m: 1550.12e-9,
                wound_fraction: 1.0,
            },
            v_pi_v: 6.84,
            drive,
        }
    }

    #[test]
    fn table_1_single_drive() {
        let c = calc(Drive::Single);
        for (rate, khz) in [
            (10.0, 8.16),
            (20.0, 16.32),
            (30.0, 24.48),
            (40.0, 32.64),
            (50.0, 40.80),
        ] {
            for sign in [1.0, -1.0] {
                let s = c.setting_for_rate(sign * rate, c.full_ramp_vpp());
                assert!(
                    (s.frequency_hz / 1e3 - khz).abs() / khz < 1e-3,
                    "{rate}: {s:?}"
                );
                assert_eq!(s.amplitude_vpp, 13.68);
                assert_eq!(
                    s.ramp,
                    if sign > 0.0 {
                        Ramp::Rising
                    } else {
                        Ramp::Falling
                    }
                );
            }
        }
    }

    #[test]
    fn push_pull_halves_the_frequency() {
        let single = calc(Drive::Single).setting_for_rate(30.0, 13.68);
        let pp = calc(Drive::PushPull).setting_for_rate(30.0, 13.68);
        assert!((pp.frequency_hz - single.frequency_hz / 2.0).abs() < 1e-9);
    }

    #[test]
    fn inverse_round_trips_and_keeps_sign() {
        for drive in [Drive::Single, Drive::PushPull] {
            let c = calc(drive);
            for rate in [-47.5, -1.0, 0.0, 3.25, 50.0] {
                let s = c.setting_for_rate(rate, 13.68);
                assert!(
                    (c.rate_for_setting(&s) - rate).abs() < 1e-12,
                    "{drive:?} {rate}"
                );
            }
        }
        let zero = calc(Drive::Single).setting_for_rate(0.0, 13.68);
        assert_eq!((zero.ramp, zero.frequency_hz), (Ramp::Off, 0.0));
    }

    #[test]
    fn serrodyne_orders() {
        // Full ramp: all power in order 1.
        assert!((serrodyne_order_power(1.0, 1) - 1.0).abs() < 1e-15);
        assert_eq!(serrodyne_order_power(1.0, 0), 0.0);
        // a = 0.95: order 1 keeps sinc²(0.05) = 0.99179, carrier sinc²(0.95) = 0.002 742.
        assert!((serrodyne_order_power(0.95, 1) - 0.991_802).abs() < 1e-5);
        assert!((serrodyne_order_power(0.95, 0) - 0.002_747).abs() < 1e-5);
        // Parseval: the orders sum to one.
        let total: f64 = (-2000..=2000).map(|n| serrodyne_order_power(0.95, n)).sum();
        assert!((total - 1.0).abs() < 1e-4, "{total}");
    }
}
