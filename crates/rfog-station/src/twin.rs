//! The digital twin as the bench sees it: what the emulators and the in-process simulated bench
//! drive and read. `rfog-sim`'s gyro implements it; the bench never needs more than this.

use std::sync::{Arc, Mutex};

use rfog_config::GyroConfig;
use rfog_physics::SawtoothSetting;

use rfog_sim::Engine;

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
    /// Applies an input from the next sample on; an input the twin's own instruments cannot
    /// make is refused with the reason.
    fn set_input(&mut self, input: TwinInput) -> Result<(), String>;
    /// Output sample rate, Hz.
    fn output_rate_hz(&self) -> f64;
    /// Produces the next output sample, counts.
    fn next_output(&mut self) -> f64;
    /// The table's present rate, °/s (0 when not on a table).
    fn table_rate_deg_s(&self) -> f64;
    /// The input applied now (the simulated generator reads its setting back from it).
    fn input(&self) -> TwinInput;
}

/// A twin shared by several instruments (generator, table, gyro output).
pub type SharedTwin = Arc<Mutex<dyn Twin>>;

/// Applies `input` to a shared twin from an emulated instrument, which has no way to refuse
/// it on the wire: a refused input leaves the twin without input, and says why on stderr.
pub fn drive(twin: &SharedTwin, input: TwinInput) {
    let mut t = lock(twin);
    if let Err(e) = t.set_input(input) {
        eprintln!("rfog emulator: the twin refused {input:?}: {e}; input off");
        let _ = t.set_input(TwinInput::None);
    }
}

/// Locks a shared twin; a poisoned lock (a panicking instrument thread) is still usable since
/// every twin method leaves the twin consistent.
pub fn lock(twin: &SharedTwin) -> std::sync::MutexGuard<'_, dyn Twin + 'static> {
    twin.lock().unwrap_or_else(|p| p.into_inner())
}

impl Twin for rfog_sim::Gyro {
    fn set_input(&mut self, input: TwinInput) -> Result<(), String> {
        let input = match input {
            TwinInput::None => rfog_sim::Input::None,
            TwinInput::Turntable { rate_deg_s } => rfog_sim::Input::Turntable { rate_deg_s },
            TwinInput::Sawtooth(s) => rfog_sim::Input::Sawtooth(s),
        };
        rfog_sim::Gyro::set_input(self, input).map_err(|e| e.to_string())
    }

    fn output_rate_hz(&self) -> f64 {
        rfog_sim::Gyro::output_rate_hz(self)
    }

    fn next_output(&mut self) -> f64 {
        self.next_sample().output_counts
    }

    fn table_rate_deg_s(&self) -> f64 {
        rfog_sim::Gyro::table_rate_deg_s(self)
    }

    fn input(&self) -> TwinInput {
        match rfog_sim::Gyro::input(self) {
            rfog_sim::Input::None => TwinInput::None,
            rfog_sim::Input::Turntable { rate_deg_s } => TwinInput::Turntable { rate_deg_s },
            rfog_sim::Input::Sawtooth(s) => TwinInput::Sawtooth(s),
        }
    }
}

/// The digital twin of `config`'s gyro and bench (warmed up and locked), shareable by the
/// instruments of a simulated or emulated bench.
pub fn simulated_twin(
    config: &GyroConfig,
    engine: Engine,
    seed: u64,
) -> Result<SharedTwin, rfog_sim::SimError> {
    Ok(Arc::new(Mutex::new(rfog_sim::Gyro::new(
        config, engine, seed,
    )?)))
}
