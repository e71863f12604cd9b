//! The rfog test bench: instrument roles and drivers, transports, protocol emulators, the
//! plan's bench section and the sequencer, which writes runs through `rfog-run`.

#![forbid(unsafe_code)]

pub mod bench_setup;
pub mod bench_spec;
pub mod calibration;
pub mod emulator;
pub mod error;
pub mod frame;
pub mod gyro;
pub mod runner;
pub mod sequencer;
pub mod sg;
pub mod sim_bench;
pub mod table;
pub mod transport;
pub mod twin;

pub use error::StationError;
