//! The rate table and what it does to the gyro besides turning it: rate error, ripple once per
//! revolution, Earth's rate on the input axis, and table vibration that grows with rate and
//! couples into the resonator as a jitter of its resonance frequency.
//!
//! The vibration is a named, configurable disturbance (`turntable.vibration_*`): a sinusoidal
//! jitter of both resonances (fiber strain moves the round-trip length) of rms
//! `vibration_jitter_hz_per_deg_s · |rate|` at `vibration_frequency_hz`. Above the lock's
//! bandwidth it reaches the open-loop CCW detuning, where the discriminant's curvature rectifies
//! it into a rate-dependent error.

use std::f64::consts::PI;

use rfog_config::GyroConfig;
use rfog_physics::units::earth_rate_vertical_deg_s;

/// What the table imposes on the gyro during one period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TableState {
    /// Rate about the input axis: table rate with its errors and ripple, plus Earth's, °/s.
    pub rate_deg_s: f64,
    /// Common shift of both resonances from vibration, Hz.
    pub jitter_hz: f64,
}

/// A rate table carrying the gyro.
#[derive(Debug, Clone)]
pub struct Turntable {
    commanded_deg_s: f64,
    table_deg_s: f64,
    max_acceleration_deg_s2: f64,
    scale: f64,
    ripple_fraction: f64,
    angle_deg: f64,
    earth_deg_s: f64,
    jitter_hz_per_deg_s: f64,
    vibration_rad_s: f64,
    time_s: f64,
}

impl Turntable {
    /// A table at rest.
    pub fn new(config: &GyroConfig) -> Self {
        let t = &config.turntable;
        Self {
            commanded_deg_s: 0.0,
            table_deg_s: 0.0,
            max_acceleration_deg_s2: t.max_acceleration_deg_s2,
            scale: 1.0 + t.rate_error_ppm * 1e-6,
            ripple_fraction: t.ripple_fraction,
            angle_deg: 0.0,
            earth_deg_s: earth_rate_vertical_deg_s(t.latitude_deg),
            jitter_hz_per_deg_s: t.vibration_jitter_hz_per_deg_s,
            vibration_rad_s: 2.0 * PI * t.vibration_frequency_hz,
            time_s: 0.0,
        }
    }

    /// Commands a rate; the table gets there at its acceleration limit.
    pub fn command(&mut self, rate_deg_s: f64) {
        self.commanded_deg_s = rate_deg_s;
    }

    /// The table's rate now (before its errors), °/s.
    pub fn table_rate_deg_s(&self) -> f64 {
        self.table_deg_s
    }

    /// Whether the table holds its commanded rate with nothing varying (no ripple, no
    /// vibration): what the gyro sees is then the same in every period.
    pub fn is_steady(&self) -> bool {
        self.table_deg_s == self.commanded_deg_s
            && self.ripple_fraction == 0.0
            && (self.jitter_hz_per_deg_s == 0.0 || self.table_deg_s == 0.0)
    }

    /// Advances by `dt_s` and returns what the gyro sees over that interval.
    pub fn advance(&mut self, dt_s: f64) -> TableState {
        let max_step = self.max_acceleration_deg_s2 * dt_s;
        let gap = self.commanded_deg_s - self.table_deg_s;
        self.table_deg_s += gap.clamp(-max_step, max_step);
        let actual = self.table_deg_s * self.scale;
        let ripple = if self.ripple_fraction != 0.0 {
            self.ripple_fraction * actual * (self.angle_deg.to_radians()).sin()
        } else {
            0.0
        };
        let jitter_hz = if self.jitter_hz_per_deg_s != 0.0 && actual != 0.0 {
            let amplitude = std::f64::consts::SQRT_2 * self.jitter_hz_per_deg_s * actual.abs();
            amplitude * (self.vibration_rad_s * self.time_s).sin()
        } else {
            0.0
        };
        self.angle_deg += (actual + ripple) * dt_s;
        if !(0.0..360.0).contains(&self.angle_deg) {
            self.angle_deg = self.angle_deg.rem_euclid(360.0);
        }
        self.time_s += dt_s;
        TableState {
            rate_deg_s: actual + ripple + self.earth_deg_s,
            jitter_hz,
        }
    }
}
