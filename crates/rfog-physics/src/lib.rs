//! Pure maths of a resonator fiber optic gyro (RFOG): units, the Sagnac relation, the serrodyne
//! sawtooth and its equivalent rate, the ring resonator and the lock loop's transfer functions.
//!
//! No I/O; everything is SI `f64` inside. The configuration file lives in `rfog-config`.

pub mod lock_loop;
pub mod resonator;
pub mod sagnac;
pub mod sawtooth;
pub mod serrodyne;
pub mod signal_generator;
pub mod units;

pub use lock_loop::LockLoop;
pub use sagnac::Coil;
pub use sawtooth::{Direction, Drive, Ramp, SawtoothSetting};
pub use signal_generator::{RampLimitError, RampLimits};
