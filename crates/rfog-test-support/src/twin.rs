//! An analytic gyro for the simulated bench: fast, exact and deterministic, so that tests of
//! sequencing, resume, faults and the CLI know the answer; the physics is tested with the real
//! digital twin elsewhere.

use std::sync::{Arc, Mutex};

use rfog_physics::Ramp;
use rfog_station::twin::{SharedTwin, Twin, TwinInput};

/// What is added to the ideal output at each sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Disturbance {
    /// None.
    None,
    /// `amplitude·(n mod 7 − 3)` at the n-th sample (1-based): a ripple with zero mean over
    /// seven samples.
    Ripple {
        /// Counts per step of the ripple.
        amplitude: f64,
    },
    /// Uniform noise in ±amplitude/2 from a xorshift64 generator.
    Uniform {
        /// Peak-to-peak width, counts.
        amplitude: f64,
        /// Generator state (non-zero).
        state: u64,
    },
}

/// Output = K·Ω·(1 + c·Ω²)·(1 + e on the table) + bias + disturbance, where Ω is the applied
/// rate: the sawtooth's frequency over `hz_per_deg_s` (signed by its ramp), or the table's rate.
/// The table reaches its demand at `table_acceleration_deg_s2` (infinite: at once). A dead gyro
/// outputs its bias alone, whatever the input.
#[derive(Debug, Clone)]
pub struct AnalyticGyro {
    /// K, output counts per °/s.
    pub counts_per_deg_s: f64,
    /// c, the cubic term's coefficient, 1/(°/s)².
    pub cubic_per_deg2_s2: f64,
    /// e, the turntable's excess scale factor (a fraction), so that the methods differ.
    pub turntable_excess: f64,
    /// Output at zero rate, counts.
    pub bias: f64,
    /// Sawtooth frequency per °/s of equivalent rate, Hz.
    pub hz_per_deg_s: f64,
    /// Output samples per second, Hz.
    pub rate_hz: f64,
    /// The table's acceleration, °/s² (`f64::INFINITY`: at its demand at once).
    pub table_acceleration_deg_s2: f64,
    /// Added at each sample.
    pub disturbance: Disturbance,
    /// A dead gyro: the bias alone.
    pub dead: bool,
    input: TwinInput,
    table_deg_s: f64,
    samples: u64,
}

impl AnalyticGyro {
    /// A line of slope `counts_per_deg_s`, no bias, no cubic term, no disturbance, a table at
    /// its rate at once.
    pub fn new(counts_per_deg_s: f64, hz_per_deg_s: f64, rate_hz: f64) -> Self {
        AnalyticGyro {
            counts_per_deg_s,
            cubic_per_deg2_s2: 0.0,
            turntable_excess: 0.0,
            bias: 0.0,
            hz_per_deg_s,
            rate_hz,
            table_acceleration_deg_s2: f64::INFINITY,
            disturbance: Disturbance::None,
            dead: false,
            input: TwinInput::None,
            table_deg_s: 0.0,
            samples: 0,
        }
    }

    /// The gyro behind the lock the station's benches share.
    pub fn shared(self) -> SharedTwin {
        Arc::new(Mutex::new(self))
    }

    fn disturbance(&mut self) -> f64 {
        match &mut self.disturbance {
            Disturbance::None => 0.0,
            Disturbance::Ripple { amplitude } => *amplitude * ((self.samples % 7) as f64 - 3.0),
            Disturbance::Uniform { amplitude, state } => {
                *state ^= *state << 13;
                *state ^= *state >> 7;
                *state ^= *state << 17;
                let uniform = (*state >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                *amplitude * uniform
            }
        }
    }
}

impl Twin for AnalyticGyro {
    fn input(&self) -> TwinInput {
        self.input
    }

    fn set_input(&mut self, input: TwinInput) -> Result<(), String> {
        self.input = input;
        Ok(())
    }

    fn output_rate_hz(&self) -> f64 {
        self.rate_hz
    }

    fn next_output(&mut self) -> f64 {
        self.samples += 1;
        let demand_deg_s = match self.input {
            TwinInput::Turntable { rate_deg_s } => rate_deg_s,
            _ => 0.0,
        };
        let step_deg_s = self.table_acceleration_deg_s2 / self.rate_hz;
        self.table_deg_s += (demand_deg_s - self.table_deg_s).clamp(-step_deg_s, step_deg_s);
        if self.dead {
            return self.bias;
        }
        let (rate_deg_s, k) = match self.input {
            TwinInput::Sawtooth(s) => {
                let sign = match s.ramp {
                    Ramp::Rising => 1.0,
                    Ramp::Falling => -1.0,
                    Ramp::Off => 0.0,
                };
                (
                    sign * s.frequency_hz / self.hz_per_deg_s,
                    self.counts_per_deg_s,
                )
            }
            _ => (
                self.table_deg_s,
                self.counts_per_deg_s * (1.0 + self.turntable_excess),
            ),
        };
        let cubic = 1.0 + self.cubic_per_deg2_s2 * rate_deg_s * rate_deg_s;
        k * rate_deg_s * cubic + self.bias + self.disturbance()
    }

    fn table_rate_deg_s(&self) -> f64 {
        self.table_deg_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rfog_physics::SawtoothSetting;

    #[test]
    fn the_output_is_the_line_with_its_terms() {
        let mut g = AnalyticGyro::new(1000.0, 800.0, 100.0);
        g.bias = 5.0;
        g.cubic_per_deg2_s2 = 1e-3;
        g.turntable_excess = 0.01;
        g.set_input(TwinInput::Turntable { rate_deg_s: 10.0 })
            .unwrap();
        // 1000·10·(1 + 0.1)·1.01 + 5
        assert!((g.next_output() - 11_115.0).abs() < 1e-9);
        assert_eq!(g.table_rate_deg_s(), 10.0);
        g.table_acceleration_deg_s2 = 100.0;
        g.set_input(TwinInput::Sawtooth(SawtoothSetting {
            frequency_hz: 8000.0,
            amplitude_vpp: 13.68,
            ramp: Ramp::Falling,
        }))
        .unwrap();
        // −10 °/s from the sawtooth, no excess; the table slows by 1 °/s per sample.
        assert!((g.next_output() - (-11_000.0 + 5.0)).abs() < 1e-9);
        assert_eq!(g.table_rate_deg_s(), 9.0);
        g.dead = true;
        assert_eq!(g.next_output(), 5.0);
    }

    #[test]
    fn the_ripple_has_zero_mean_over_seven_samples() {
        let mut g = AnalyticGyro::new(1.0, 1.0, 100.0);
        g.disturbance = Disturbance::Ripple { amplitude: 50.0 };
        let sum: f64 = (0..7).map(|_| g.next_output()).sum();
        assert_eq!(sum, 0.0);
    }
}
