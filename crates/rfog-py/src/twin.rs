//! The configuration and the digital twin: `Config`, `ConfigError`, `simulate`.

use std::path::PathBuf;
use std::time::Instant;

use numpy::IntoPyArray;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rfog_config::{ConfigError as RustConfigError, GyroConfig};
use rfog_physics::sawtooth::SettingRow;
use rfog_physics::SawtoothSetting;
use rfog_sim::{Engine, Gyro, Input, Sample};

use crate::value_error;

pyo3::create_exception!(
    rfog,
    ConfigError,
    PyValueError,
    "A configuration that cannot be used: the message names the file, line and key; the \
     attributes `path`, `line` and `key` hold them (None where unknown)."
);

/// The Python `ConfigError` for `e`, with its path, line and key as attributes.
fn config_error(py: Python<'_>, e: RustConfigError) -> PyErr {
    let err = ConfigError::new_err(e.to_string());
    let (path, line, key) = match &e {
        RustConfigError::Io { path, .. } | RustConfigError::Parse { path, .. } => {
            (Some(path.clone()), None, None)
        }
        RustConfigError::Override { expression, .. } => (
            None,
            None,
            expression.split_once('=').map(|(k, _)| k.trim().to_owned()),
        ),
        RustConfigError::Invalid {
            path, line, key, ..
        } => (Some(path.clone()), *line, Some(key.clone())),
    };
    let value = err.value(py);
    let set = || -> PyResult<()> {
        value.setattr("path", path.map(|p| p.display().to_string()))?;
        value.setattr("line", line)?;
        value.setattr("key", key)?;
        Ok(())
    };
    match set() {
        Ok(()) => err,
        Err(e) => e,
    }
}

/// A validated gyro-and-bench configuration (a TOML file with `--set`-style overrides).
#[pyclass(name = "Config", module = "rfog._rfog", frozen)]
pub struct PyConfig {
    pub(crate) inner: GyroConfig,
    path: PathBuf,
}

#[pymethods]
impl PyConfig {
    /// Reads `path`, applies the `key.path=value` overrides and validates the result.
    #[new]
    #[pyo3(signature = (path, overrides = Vec::new()))]
    fn new(py: Python<'_>, path: PathBuf, overrides: Vec<String>) -> PyResult<Self> {
        let inner = GyroConfig::load(&path, &overrides).map_err(|e| config_error(py, e))?;
        Ok(Self { inner, path })
    }

    /// The file it was read from.
    #[getter]
    fn path(&self) -> String {
        self.path.display().to_string()
    }

    /// The whole configuration as JSON text (sections and keys as in the TOML file).
    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.inner).map_err(value_error)
    }

    fn __repr__(&self) -> String {
        format!(
            "Config({:?}, serial={:?})",
            self.path, self.inner.gyro.serial
        )
    }
}

/// What the twin produced, before it becomes NumPy arrays.
struct Record {
    samples: Vec<Sample>,
    output_rate_hz: f64,
    wall_s: f64,
    field_steps: u64,
    /// What the output can follow (`rfog simulate`'s `dynamics`), as JSON.
    dynamics_json: String,
}

/// Runs the twin at one input for `seconds`: every sample and the twin's timing.
fn run_twin(
    config: &GyroConfig,
    input: Input,
    engine: Engine,
    seed: u64,
    seconds: f64,
) -> Result<Record, String> {
    let mut gyro = Gyro::new(config, engine, seed).map_err(|e| e.to_string())?;
    gyro.set_input(input).map_err(|e| e.to_string())?;
    let output_rate_hz = gyro.output_rate_hz();
    let total = (seconds * output_rate_hz).round().max(1.0) as usize;
    let mut samples = vec![Sample::default(); total];
    let steps_before = gyro.field_steps_done();
    let start = Instant::now();
    gyro.fill(&mut samples);
    Ok(Record {
        samples,
        output_rate_hz,
        wall_s: start.elapsed().as_secs_f64(),
        field_steps: gyro.field_steps_done() - steps_before,
        dynamics_json: serde_json::to_string(&gyro.dynamics()).map_err(|e| e.to_string())?,
    })
}

/// The twin at one input: the samples as arrays and how they were made. `input` is
/// "turntable" (the table at `rate_deg_s`) or "equivalent" (the sawtooth of eq. 8 for it at
/// the configured amplitude, table at rest). Releases the GIL while it runs.
#[pyfunction]
#[pyo3(signature = (config, input, rate_deg_s, seconds, engine, seed))]
fn simulate<'py>(
    py: Python<'py>,
    config: &PyConfig,
    input: &str,
    rate_deg_s: f64,
    seconds: f64,
    engine: &str,
    seed: Option<u64>,
) -> PyResult<Bound<'py, PyDict>> {
    let cfg = &config.inner;
    if !(seconds.is_finite() && seconds > 0.0) {
        return Err(value_error(format!(
            "seconds = {seconds}: must be a positive number"
        )));
    }
    if !rate_deg_s.is_finite() {
        return Err(value_error(format!(
            "rate = {rate_deg_s}: must be a number"
        )));
    }
    let input = match input {
        "turntable" => Input::Turntable { rate_deg_s },
        "equivalent" => {
            let setting = cfg
                .sawtooth()
                .setting_for_rate(rate_deg_s, cfg.sawtooth_amplitude_vpp());
            check_limits(cfg, &setting)?;
            Input::Sawtooth(setting)
        }
        other => {
            return Err(value_error(format!(
                "input = {other:?}: must be 'turntable' or 'equivalent'"
            )))
        }
    };
    let engine = match engine {
        "field" => Engine::Field,
        "fast" => Engine::Fast,
        other => {
            return Err(value_error(format!(
                "engine = {other:?}: must be 'field' or 'fast'"
            )))
        }
    };
    let seed = seed.unwrap_or(cfg.simulation.seed);
    let r = py
        .detach(|| run_twin(cfg, input, engine, seed, seconds))
        .map_err(value_error)?;
    let column = |f: fn(&Sample) -> f64| r.samples.iter().map(f).collect::<Vec<f64>>();
    let d = PyDict::new(py);
    let index: Vec<u64> = r.samples.iter().map(|s| s.index).collect();
    d.set_item("index", index.into_pyarray(py))?;
    d.set_item("time_s", column(|s| s.time_s).into_pyarray(py))?;
    d.set_item(
        "true_rate_deg_s",
        column(|s| s.true_rate_deg_s).into_pyarray(py),
    )?;
    d.set_item(
        "output_counts",
        column(|s| s.output_counts).into_pyarray(py),
    )?;
    let locked: Vec<bool> = r.samples.iter().map(|s| s.locked).collect();
    d.set_item("locked", locked.into_pyarray(py))?;
    d.set_item("output_rate_hz", r.output_rate_hz)?;
    d.set_item("seed", seed)?;
    d.set_item("engine", engine.name())?;
    d.set_item("wall_s", r.wall_s)?;
    d.set_item("dynamics_json", r.dynamics_json)?;
    d.set_item(
        "round_trip_steps",
        (engine == Engine::Field).then_some(r.field_steps),
    )?;
    d.set_item(
        "max_acceleration_deg_s2",
        cfg.turntable.max_acceleration_deg_s2,
    )?;
    Ok(d)
}

/// Refuses a setting beyond the signal generator's ramp limits, naming the limit.
fn check_limits(cfg: &GyroConfig, setting: &SawtoothSetting) -> PyResult<()> {
    cfg.ramp_limits().check(setting).map_err(|e| {
        value_error(format!(
            "{:.2} °/s: {}: {e}",
            cfg.sawtooth().rate_for_setting(setting),
            cfg.signal_generator_model().name()
        ))
    })
}

/// The sawtooth settings for `rates_deg_s` (or, when given, for the sawtooth
/// `frequencies_hz`, negative for a falling ramp) at `amplitude_vpp` (default: the
/// configured one), refused beyond the signal generator's limits: JSON text of
/// `{"drive", "signal_generator", "rows"}` as `rfog saw --format json`.
#[pyfunction]
#[pyo3(signature = (config, rates_deg_s, frequencies_hz, amplitude_vpp))]
fn saw(
    config: &PyConfig,
    rates_deg_s: Vec<f64>,
    frequencies_hz: Option<Vec<f64>>,
    amplitude_vpp: Option<f64>,
) -> PyResult<String> {
    let cfg = &config.inner;
    let calc = cfg.sawtooth();
    let amplitude_vpp = amplitude_vpp.unwrap_or_else(|| cfg.sawtooth_amplitude_vpp());
    if !(amplitude_vpp.is_finite() && amplitude_vpp > 0.0) {
        return Err(value_error(format!(
            "amplitude_vpp = {amplitude_vpp}: must be a positive number"
        )));
    }
    let values = frequencies_hz.as_ref().unwrap_or(&rates_deg_s);
    if let Some(bad) = values.iter().find(|v| !v.is_finite()) {
        return Err(value_error(format!("{bad} is not a finite number")));
    }
    let settings: Vec<SawtoothSetting> = match &frequencies_hz {
        None => rates_deg_s
            .iter()
            .map(|&r| calc.setting_for_rate(r, amplitude_vpp))
            .collect(),
        Some(f) => f
            .iter()
            .map(|&f| SawtoothSetting::from_signed_frequency(f, amplitude_vpp))
            .collect(),
    };
    settings.iter().try_for_each(|s| check_limits(cfg, s))?;
    let rows: Vec<SettingRow> = settings.iter().map(|s| calc.describe(s)).collect();
    serde_json::to_string(&serde_json::json!({
        "drive": cfg.drive().name(),
        "signal_generator": cfg.signal_generator_model().name(),
        "rows": rows,
    }))
    .map_err(value_error)
}

/// Adds this module's classes and functions to the extension module.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("ConfigError", m.py().get_type::<ConfigError>())?;
    m.add_class::<PyConfig>()?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(saw, m)?)?;
    Ok(())
}
