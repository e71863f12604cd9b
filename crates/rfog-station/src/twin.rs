//! The digital twin as the bench sees it: what the emulators and the in-process simulated bench
//! drive and read. `rfog-sim`'s gyro implements it; the bench never needs more than this.

use std::sync::{Arc, Mutex};

use rfog_physics::SawtoothSetting;

/// An input applied to the gyro.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TwinInput {
    /// No input (gyro at rest on the bench).
    None,
    /// Rate-table rate, °/s (the table ramps to it at its acceleration limit).
    Turntable { rate_deg_s: f64 },
    /// Sawtooth delivered to the modulators.
    Sawtooth(SawtoothSetting),
}

/// A gyro (with its table and modulators) that produces output samples.
pub trait Twin: Send {
    /// Applies an input from the next sample on.
    fn set_input(&mut self, input: TwinInput);
    /// Output sample rate, Hz.
    fn output_rate_hz(&self) -> f64;
    /// Produces the next output sample, counts.
    fn next_output(&mut self) -> f64;
    /// The table's present rate, °/s (0 when not on a table).
    fn table_rate_deg_s(&self) -> f64;
}

/// A twin shared by several instruments (generator, table, gyro output).
pub type SharedTwin = Arc<Mutex<dyn Twin>>;

/// Locks a shared twin; a poisoned lock (a panicking instrument thread) is still usable since
/// every twin method leaves the twin consistent.
pub fn lock(twin: &SharedTwin) -> std::sync::MutexGuard<'_, dyn Twin + 'static> {
    twin.lock().unwrap_or_else(|p| p.into_inner())
}
