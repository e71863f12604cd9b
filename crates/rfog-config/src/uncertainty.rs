//! `[uncertainty]`: the standard uncertainties of the inputs of the scale-factor budget
//! (`rfog budget`), each with where it comes from. Every key carries its unit in its name;
//! values the rest of the configuration holds (D, n, λ, Vπ, flyback) are not repeated here,
//! only their uncertainty. Three inputs have their own value: the test temperature's offset
//! from the one the coil's values hold at, and the coil's thermal coefficients.
//!
//! ```toml
//! [uncertainty]
//! diameter_m = { u = 5e-4, source = "assumed" }
//! temperature_offset_c = { value = 0.0, u = 1.0, source = "measured" }
//! ```

use serde::{Deserialize, Serialize};

use crate::validate::Violation;

/// Where a standard uncertainty comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UncertaintySource {
    /// A manufacturer's specification.
    Datasheet,
    /// Measured on this unit or bench (a calibration, a survey).
    Measured,
    /// An engineering judgement, stated as such.
    Assumed,
}

impl UncertaintySource {
    /// The name as written in the configuration.
    pub fn name(self) -> &'static str {
        match self {
            UncertaintySource::Datasheet => "datasheet",
            UncertaintySource::Measured => "measured",
            UncertaintySource::Assumed => "assumed",
        }
    }
}

/// The distribution of an input for the Monte Carlo propagation.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UncertaintyDistribution {
    /// Gaussian, of standard deviation `u`.
    #[default]
    Normal,
    /// Uniform over ±√3·u (a datasheet's ± limit L has u = L/√3).
    Rectangular,
}

/// The standard uncertainty of a value given elsewhere in the configuration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Uncertainty {
    /// Standard uncertainty, in the key's unit.
    pub u: f64,
    /// Where it comes from.
    pub source: UncertaintySource,
    /// Distribution (default normal).
    #[serde(default)]
    pub distribution: UncertaintyDistribution,
}

/// A value with its standard uncertainty (inputs the rest of the configuration does not hold).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UncertainValue {
    /// Best estimate, in the key's unit.
    pub value: f64,
    /// Standard uncertainty, same unit.
    pub u: f64,
    /// Where it comes from.
    pub source: UncertaintySource,
    /// Distribution (default normal).
    #[serde(default)]
    pub distribution: UncertaintyDistribution,
}

/// `[uncertainty]`: one key per input of the budget.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UncertaintySection {
    /// Sagnac diameter 4A/L (`coil.diameter_m`), m.
    pub diameter_m: Uncertainty,
    /// Group index (`coil.group_index`), dimensionless.
    pub group_index: Uncertainty,
    /// Laser wavelength (`coil.wavelength_nm`), nm.
    pub wavelength_nm: Uncertainty,
    /// Signal generator's frequency accuracy, ppm of the setting.
    pub generator_frequency_ppm: Uncertainty,
    /// Signal generator's amplitude accuracy, % of the setting.
    pub generator_amplitude_percent: Uncertainty,
    /// Half-wave voltage (`modulator.v_pi_v`, or the V_2π a calibration measured / 2), V.
    pub v_pi_v: Uncertainty,
    /// Sawtooth flyback time (`signal_generator.flyback_s`), s.
    pub flyback_s: Uncertainty,
    /// Rate table's rate accuracy, ppm of the rate.
    pub table_rate_accuracy_ppm: Uncertainty,
    /// Rate table's rate stability over a dwell (what does not average out), ppm of the rate.
    pub table_rate_stability_ppm: Uncertainty,
    /// Gyro input axis against the table axis (mounting alignment), mrad: the rate seen is
    /// Ω·cos θ, a second-order effect on K.
    pub input_axis_alignment_mrad: Uncertainty,
    /// Table axis tilt from the local vertical, mrad: moves the Earth rate on the input axis
    /// (a bias, not K).
    pub table_axis_tilt_mrad: Uncertainty,
    /// Site latitude (`turntable.latitude_deg`), °: the Earth rate the fit removes (a bias).
    pub latitude_deg: Uncertainty,
    /// Test temperature minus the temperature the coil's values hold at, °C.
    pub temperature_offset_c: UncertainValue,
    /// Thermal coefficient of the group index dn/dT, 1/°C.
    pub dn_dt_per_c: UncertainValue,
    /// Thermal expansion of the coil's diameter (spool and fiber), 1/°C.
    pub thermal_expansion_per_c: UncertainValue,
}

fn check_u(key: &str, u: f64) -> Result<(), Violation> {
    if u.is_finite() && u >= 0.0 {
        Ok(())
    } else {
        Err(Violation {
            key: format!("uncertainty.{key}"),
            value: format!("{{ u = {u} }}"),
            message: "u must be a standard uncertainty: zero or positive".into(),
        })
    }
}

impl UncertaintySection {
    /// Every stated uncertainty with its key and unit, in budget order.
    pub fn uncertainties(&self) -> [(&'static str, &Uncertainty); 12] {
        [
            ("diameter_m", &self.diameter_m),
            ("group_index", &self.group_index),
            ("wavelength_nm", &self.wavelength_nm),
            ("generator_frequency_ppm", &self.generator_frequency_ppm),
            (
                "generator_amplitude_percent",
                &self.generator_amplitude_percent,
            ),
            ("v_pi_v", &self.v_pi_v),
            ("flyback_s", &self.flyback_s),
            ("table_rate_accuracy_ppm", &self.table_rate_accuracy_ppm),
            ("table_rate_stability_ppm", &self.table_rate_stability_ppm),
            ("input_axis_alignment_mrad", &self.input_axis_alignment_mrad),
            ("table_axis_tilt_mrad", &self.table_axis_tilt_mrad),
            ("latitude_deg", &self.latitude_deg),
        ]
    }

    /// The inputs that carry their own value.
    pub fn values(&self) -> [(&'static str, &UncertainValue); 3] {
        [
            ("temperature_offset_c", &self.temperature_offset_c),
            ("dn_dt_per_c", &self.dn_dt_per_c),
            ("thermal_expansion_per_c", &self.thermal_expansion_per_c),
        ]
    }

    pub(crate) fn validate(&self) -> Result<(), Violation> {
        for (key, u) in self.uncertainties() {
            check_u(key, u.u)?;
        }
        for (key, v) in self.values() {
            if !v.value.is_finite() {
                return Err(Violation {
                    key: format!("uncertainty.{key}"),
                    value: format!("{{ value = {} }}", v.value),
                    message: "value must be a number".into(),
                });
            }
            check_u(key, v.u)?;
        }
        Ok(())
    }
}
