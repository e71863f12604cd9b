//! The rate table and what it does to the gyro besides turning it, each a disturbance a rate
//! table's datasheet and a fixture's survey can specify (`[turntable]`):
//! - rate error (`rate_error_ppm`, a scale error of the table's rate);
//! - wobble: rate ripple once per revolution (`ripple_fraction`), which averages out over
//!   whole revolutions;
//! - Earth's rate on the input axis (`latitude_deg`, vertical axis);
//! - rate stability: white noise of the rate about the input axis, relative to the rate, per √Hz
//!   (`rate_noise_per_rthz`); the gyro senses it like any rate, so it adds output noise that
//!   grows with speed;
//! - vibration at the coil while the table turns: broadband excitation shaped by a fixture
//!   resonance (`vibration_resonance_hz`, `vibration_q`: a damped oscillator driven by white
//!   noise), rms acceleration growing with speed (`vibration_g_rms_per_deg_s`), reaching the coil
//!   as a reciprocal strain (`vibration_strain_per_g`): both resonances move by -ν·strain (ν the
//!   optical frequency, 193 THz at 1550 nm). Above the lock's bandwidth the jitter reaches the
//!   open-loop CCW detuning, where the discriminant's curvature rectifies it into a
//!   rate-dependent error (a nonlinearity), and its random envelope adds output noise.
//!
//! The paper's preset values are inferred, not measured: they are chosen so the twin shows
//! what the paper saw on its table (see `examples/paper.toml`).

use std::f64::consts::PI;

use rfog_config::GyroConfig;
use rfog_physics::units::{earth_rate_vertical_deg_s, SPEED_OF_LIGHT_M_S};

use crate::noise::NoiseSource;

/// What the table imposes on the gyro during one period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TableState {
    /// Rate about the input axis: table rate with its errors and ripple, plus Earth's, °/s.
    pub rate_deg_s: f64,
    /// Common shift of both resonances from vibration, Hz.
    pub jitter_hz: f64,
}

/// The fixture resonance's response to white excitation, sampled once per modulation period:
/// x_k = a1·x_{k-1} + a2·x_{k-2} + w_k (the damped oscillator's impulse-invariant poles
/// r·e^{±iθ}, r = e^{-ζω0·T}, θ = ω0·T·√(1-ζ²), ζ = 1/(2Q)), scaled to unit variance.
#[derive(Debug, Clone)]
struct Resonance {
    a1: f64,
    a2: f64,
    /// Unit-variance scale of the state.
    scale: f64,
    state: [f64; 2],
}

impl Resonance {
    fn new(frequency_hz: f64, q: f64, step_s: f64) -> Self {
        let zeta = 1.0 / (2.0 * q);
        let w0 = 2.0 * PI * frequency_hz * step_s;
        let r = (-zeta * w0).exp();
        let theta = w0 * (1.0 - zeta * zeta).max(0.0).sqrt();
        let (a1, a2) = (2.0 * r * theta.cos(), -r * r);
        // Stationary variance of the AR(2) process for unit-variance input.
        let variance = (1.0 - a2) / ((1.0 + a2) * ((1.0 - a2).powi(2) - a1 * a1));
        Self {
            a1,
            a2,
            scale: 1.0 / variance.sqrt(),
            state: [0.0; 2],
        }
    }

    /// The next unit-variance value for a unit normal excitation.
    fn next(&mut self, excitation: f64) -> f64 {
        let x = self.a1 * self.state[0] + self.a2 * self.state[1] + excitation;
        self.state = [x, self.state[0]];
        x * self.scale
    }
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
    /// Rate noise density relative to the rate, 1/√Hz.
    rate_noise_per_rthz: f64,
    /// Resonance jitter per °/s of speed, Hz rms: ν·strain per g·g rms per °/s.
    jitter_hz_per_deg_s: f64,
    /// The fixture resonance, advanced once per [`Turntable::advance`] (a modulation period).
    resonance: Resonance,
    rng: NoiseSource,
}

impl Turntable {
    /// A table at rest, its disturbances sampled every `step_s` (the modulation period).
    pub fn new(config: &GyroConfig, step_s: f64, seed: u64) -> Self {
        let t = &config.turntable;
        let optical_hz = SPEED_OF_LIGHT_M_S / (config.coil.wavelength_nm * 1e-9);
        Self {
            commanded_deg_s: 0.0,
            table_deg_s: 0.0,
            max_acceleration_deg_s2: t.max_acceleration_deg_s2,
            scale: 1.0 + t.rate_error_ppm * 1e-6,
            ripple_fraction: t.ripple_fraction,
            angle_deg: 0.0,
            earth_deg_s: earth_rate_vertical_deg_s(t.latitude_deg),
            rate_noise_per_rthz: t.rate_noise_per_rthz,
            jitter_hz_per_deg_s: optical_hz
                * t.vibration_strain_per_g
                * t.vibration_g_rms_per_deg_s,
            resonance: Resonance::new(t.vibration_resonance_hz, t.vibration_q, step_s),
            rng: NoiseSource::new(seed, "turntable"),
        }
    }

    /// Negates the noise draws from now on (the antithetic twin, see
    /// [`crate::Gyro::new_mirrored`]).
    pub fn mirror_noise(&mut self) {
        self.rng.mirror();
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
            && ((self.jitter_hz_per_deg_s == 0.0 && self.rate_noise_per_rthz == 0.0)
                || self.table_deg_s == 0.0)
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
            // Reciprocal strain: the resonances move down as the fiber stretches.
            -self.jitter_hz_per_deg_s * actual.abs() * self.resonance.next(self.rng.normal())
        } else {
            0.0
        };
        // White rate noise of one-sided density S averaged over dt: standard deviation S/√(2dt).
        let noise = if self.rate_noise_per_rthz != 0.0 && actual != 0.0 {
            let density = self.rate_noise_per_rthz * actual.abs();
            density / (2.0 * dt_s).sqrt() * self.rng.normal()
        } else {
            0.0
        };
        self.angle_deg += (actual + ripple) * dt_s;
        if !(0.0..360.0).contains(&self.angle_deg) {
            self.angle_deg = self.angle_deg.rem_euclid(360.0);
        }
        TableState {
            rate_deg_s: actual + ripple + noise + self.earth_deg_s,
            jitter_hz,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fixture_resonance_has_unit_variance_and_rings_at_its_frequency() {
        // 2 kHz, Q 5, sampled at 50 kHz: unit variance; the correlation a quarter period
        // apart (6.25 samples ≈ 6) is near zero and half a period apart (12.5) negative.
        let mut r = Resonance::new(2000.0, 5.0, 2e-5);
        let mut rng = NoiseSource::new(4, "test");
        let x: Vec<f64> = (0..400_000).map(|_| r.next(rng.normal())).collect();
        let n = x.len() as f64;
        let var = x.iter().map(|v| v * v).sum::<f64>() / n;
        assert!((var - 1.0).abs() < 0.03, "{var}");
        let corr = |lag: usize| x.windows(lag + 1).map(|w| w[0] * w[lag]).sum::<f64>() / n;
        assert!(corr(12) < -0.4, "{}", corr(12));
        assert!(corr(25) > 0.2, "{}", corr(25));
    }

    #[test]
    fn rate_noise_has_the_specified_density() {
        // 1e-3 of 100 °/s per √Hz: averaged over 1 s its standard deviation is 0.1/√2 °/s.
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../examples/paper.toml"
        ))
        .unwrap();
        let overrides = [
            "turntable.rate_noise_per_rthz=1e-3",
            "turntable.vibration_g_rms_per_deg_s=0",
            "turntable.max_acceleration_deg_s2=1e9",
        ]
        .map(String::from);
        let config =
            GyroConfig::from_toml_str(&text, std::path::Path::new("paper.toml"), &overrides)
                .unwrap();
        let dt = 2e-5;
        let mut table = Turntable::new(&config, dt, 3);
        table.command(100.0);
        let per_second = (1.0 / dt) as usize;
        let means: Vec<f64> = (0..200)
            .map(|_| {
                (0..per_second)
                    .map(|_| table.advance(dt).rate_deg_s)
                    .sum::<f64>()
                    / per_second as f64
            })
            .collect();
        let m = means.iter().sum::<f64>() / means.len() as f64;
        let sd =
            (means.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (means.len() - 1) as f64).sqrt();
        let expected = 0.1 / 2f64.sqrt();
        assert!((sd / expected - 1.0).abs() < 0.15, "{sd} vs {expected}");
    }
}
