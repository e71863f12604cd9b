//! The rfog test bench: instrument roles and drivers, transports, protocol emulators, the test
//! plan, the sequencer and the run recorder.

pub mod bench_setup;
pub mod bench_spec;
pub mod emulator;
pub mod error;
pub mod frame;
pub mod gyro;
pub mod plan;
pub mod record;
pub mod results;
pub mod run_dir;
pub mod runner;
pub mod sequencer;
pub mod sg;
pub mod sim_bench;
pub mod table;
pub mod transport;
pub mod twin;

pub use error::StationError;
