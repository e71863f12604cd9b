//! The laser lock: digital accumulation filter 1/(1+τs) and PI controller Kp(1+τ1·s)/(τ1·s)
//! driving the laser current, updated once per modulation period from the CW demodulated error;
//! the same structure drives the CCW loop's serrodyne ([`crate::ccw_loop`]).

use rfog_config::GyroConfig;
use rfog_physics::LockLoop;

/// State of the lock loop.
#[derive(Debug, Clone)]
pub struct Lock {
    /// Filter coefficient per period, 1 - e^{-T/τ} (exact for a first-order lag).
    pub(crate) alpha: f64,
    /// Period over the integral time, T/τ1.
    pub(crate) period_over_integral: f64,
    /// Laser tuning per unit filtered error, Kp·Ki, Hz.
    pub(crate) gain_hz: f64,
    /// Free-running laser frequency relative to the simulation frame, Hz.
    pub(crate) free_running_hz: f64,
    /// Accumulation filter output.
    pub(crate) filtered: f64,
    /// Integrator state (in units of the filtered error).
    pub(crate) integral: f64,
}

impl Lock {
    /// A cold lock (filter and integrator at zero) for a configuration and modulation period.
    pub fn new(config: &GyroConfig, period_s: f64) -> Self {
        let l = &config.lock;
        Self {
            free_running_hz: config.laser.initial_detuning_hz,
            ..Self::with_gains(
                l.accumulation_time_s,
                l.proportional_gain_a * config.laser.current_tuning_hz_per_a,
                l.integral_time_s,
                period_s,
            )
        }
    }

    /// A cold loop of this structure with its command starting at 0 Hz: accumulation time τ,
    /// proportional gain (command per unit filtered error, Hz), integral time τ1, period.
    pub(crate) fn with_gains(
        accumulation_time_s: f64,
        gain_hz: f64,
        integral_time_s: f64,
        period_s: f64,
    ) -> Self {
        Self {
            alpha: 1.0 - (-period_s / accumulation_time_s).exp(),
            period_over_integral: period_s / integral_time_s,
            gain_hz,
            free_running_hz: 0.0,
            filtered: 0.0,
            integral: 0.0,
        }
    }

    /// The loop's continuous-time model (eq. 1/2) for a discriminant slope K2 per Hz.
    pub fn model(config: &GyroConfig, discriminant_per_hz: f64) -> LockLoop {
        let l = &config.lock;
        LockLoop {
            discriminant_per_hz,
            proportional_gain_hz: l.proportional_gain_a * config.laser.current_tuning_hz_per_a,
            accumulation_time_s: l.accumulation_time_s,
            integral_time_s: l.integral_time_s,
        }
    }

    /// Laser frequency the controller sets now, relative to the simulation frame, Hz.
    pub fn laser_hz(&self) -> f64 {
        self.command_hz()
    }

    /// What the controller commands now, Hz (the laser's frequency for the laser lock).
    pub fn command_hz(&self) -> f64 {
        self.free_running_hz + self.gain_hz * (self.filtered + self.integral)
    }

    /// Takes one period's CW demodulated error.
    pub fn update(&mut self, error: f64) {
        self.filtered += self.alpha * (error - self.filtered);
        self.integral += self.period_over_integral * self.filtered;
    }

    /// Output of the accumulation filter (the paper's U in eq. 1/2).
    pub fn filtered_error(&self) -> f64 {
        self.filtered
    }
}
