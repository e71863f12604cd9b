//! The digital twin of a resonator fiber optic gyro and its bench, in time: laser (phase
//! noise, current tuning), triangle phase modulation, the sawtooth as a signal generator
//! delivers it, the ring resonator by the exact round-trip field recursion in both directions,
//! detectors and ADC, square-wave demodulation, the accumulation filter and PI lock of the
//! laser to the CW resonance, and the CCW output, open loop or locked by a second loop with a
//! serrodyne (`loop.ccw`); a rate table as the other input.
//!
//! Two engines: [`Engine::Field`] resolves every round trip (the reference), [`Engine::Fast`]
//! advances one modulation period at a time from a table the field engine computes.
//!
//! ```no_run
//! # use rfog_config::GyroConfig;
//! # use rfog_sim::{Engine, Gyro, Input};
//! let config = GyroConfig::load("examples/paper.toml".as_ref(), &[]).unwrap();
//! let mut gyro = Gyro::new(&config, Engine::Field, config.simulation.seed).unwrap();
//! gyro.set_input(Input::Turntable { rate_deg_s: 10.0 }).unwrap();
//! let sample = gyro.next_sample();
//! ```

mod ccw_loop;
mod detector;
mod dynamics;
mod error;
pub mod fast;
pub mod field;
mod gyro;
mod lock;
mod noise;
pub mod timing;
mod turntable;
pub mod waveform;

pub use dynamics::Dynamics;
pub use error::SimError;
pub use gyro::{Engine, Gyro, Input, Sample, FAST_TABLE_POINTS};
pub use timing::Timing;
