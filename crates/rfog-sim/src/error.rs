//! The one error type of the digital twin.

/// What went wrong building or driving the simulated gyro.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The configuration describes something the simulator cannot run; names the key.
    #[error("{key} = {value}: {message}")]
    Config {
        /// Dotted configuration key.
        key: &'static str,
        /// The offending value as written.
        value: String,
        /// Why it cannot be simulated.
        message: String,
    },
    /// An input (sawtooth setting or table rate) the simulated bench cannot apply.
    #[error("input {input}: {message}")]
    Input {
        /// The input as given.
        input: String,
        /// Why it is refused.
        message: String,
    },
    /// The laser did not lock to the CW resonance within the warm-up time.
    #[error(
        "laser lock not acquired after {after_s} s of warm-up (residual CW detuning {residual_hz:.0} Hz); \
         check laser.initial_detuning_hz and the [loop] gains"
    )]
    NotLocked {
        /// Warm-up time spent, s.
        after_s: f64,
        /// Laser detuning from the CW resonance at the end of warm-up, Hz.
        residual_hz: f64,
    },
    /// The closed CCW loop did not lock the CCW light to its resonance within the warm-up.
    #[error(
        "CCW loop not locked after {after_s} s of warm-up (residual CCW detuning {residual_hz:.0} Hz); \
         check the [loop.ccw_lock] gains"
    )]
    CcwNotLocked {
        /// Warm-up time spent, s.
        after_s: f64,
        /// CCW light minus the CCW resonance at the end of warm-up, Hz.
        residual_hz: f64,
    },
}
