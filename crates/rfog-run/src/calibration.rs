//! Corrections of the equivalent input that a plan asks for, and what the run measured for them:
//! flyback pre-compensation (`[plan.flyback]`) and the in-situ calibration of the sawtooth
//! amplitude V_2π (`[plan.calibration]`), whose result the run records in `run.json`.

use serde::{Deserialize, Serialize};

/// `[plan.flyback]`: raise each ramp frequency so that a sawtooth with a finite flyback gives
/// the shift of an ideal one ([`rfog_physics::flyback`]). Only for a ramp on the open-loop
/// (sensing) direction: with the ramp on the locked direction the lock absorbs most of the
/// flyback's deficit and the model does not apply.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlybackCompensation {
    /// The flyback time to compensate, s; default: the configuration's
    /// `signal_generator.flyback_s` (a datasheet value or a measured one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flyback_s: Option<f64>,
}

/// `[plan.calibration]`: before the equivalent steps, sweep the sawtooth amplitude at a fixed
/// frequency and take the amplitude where the output is largest (a full 2π ramp) as the run's
/// V_2π. Each pass sweeps `points` amplitudes over ±`span` of its centre (the nominal 2·Vπ
/// first, then the previous pass's maximum) and fits a cubic; the last pass's maximum and its
/// standard uncertainty are the result.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AmplitudeCalibration {
    /// Equivalent rate of the sweep's ramp frequency, °/s; default the plan's largest |rate|
    /// (the amplitude's effect on the shift grows with the frequency).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate_deg_s: Option<f64>,
    /// Half-width of each pass's sweep, as a fraction of its centre amplitude.
    #[serde(default = "default_span")]
    pub span: f64,
    /// Amplitudes per pass.
    #[serde(default = "default_points")]
    pub points: usize,
    /// Passes (1 to 4).
    #[serde(default = "default_passes")]
    pub passes: u32,
    /// Gyro time dropped after each amplitude change, s; default the plan's `settle_s`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub settle_s: Option<f64>,
    /// Gyro time recorded at each amplitude, s; default the plan's `dwell_s`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dwell_s: Option<f64>,
}

fn default_span() -> f64 {
    0.08
}
fn default_points() -> usize {
    9
}
fn default_passes() -> u32 {
    2
}

/// One amplitude of the sweep, as recorded.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SweepPoint {
    /// Pass (1-based).
    pub pass: u32,
    /// Peak-to-peak amplitude set, V.
    pub amplitude_vpp: f64,
    /// Mean output over the dwell.
    pub mean: f64,
    /// Standard deviation of the dwell's samples.
    pub std: f64,
    /// Samples in the dwell.
    pub n: usize,
}

/// What the amplitude calibration measured: `run.json`'s `calibration`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AmplitudeResult {
    /// The measured full-ramp amplitude V_2π, Vpp: the run's sawtooth amplitude.
    pub v_2pi_vpp: f64,
    /// Its standard uncertainty, V (from the last pass's fit: residual scatter and curvature).
    pub u_v_2pi_vpp: f64,
    /// The nominal amplitude it replaces (the configuration's), Vpp.
    pub nominal_vpp: f64,
    /// Ramp frequency of the sweep, Hz (as set, with any flyback pre-compensation).
    pub frequency_hz: f64,
    /// Equivalent rate of that frequency, °/s.
    pub rate_deg_s: f64,
    /// Relative fall of the output per unit (ΔV/V_2π)², from the fit's curvature: a residual
    /// amplitude error δ lowers the shift at the sweep's frequency by about this·δ².
    pub curvature_per_unit2: f64,
    /// Every amplitude swept, in order.
    pub points: Vec<SweepPoint>,
}

impl AmplitudeResult {
    /// The measured half-wave voltage, V_2π/2, V.
    pub fn v_pi_v(&self) -> f64 {
        0.5 * self.v_2pi_vpp
    }
}
