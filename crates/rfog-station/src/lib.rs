//! The rfog test bench: instrument roles and drivers, transports, protocol emulators, the test
//! plan, the sequencer and the run recorder.

pub mod error;
pub mod frame;

pub use error::StationError;
