//! The rfog test bench: instrument roles and drivers, transports, protocol emulators, the test
//! plan, the sequencer and the run recorder.

pub mod emulator;
pub mod error;
pub mod frame;
pub mod sg;
pub mod transport;

pub use error::StationError;
