//! Signal-generator models and their ramp limits, from the makers' datasheets.

use serde::{Deserialize, Serialize};

/// A supported signal-generator family; decides the SCPI dialect and default limits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum SignalGeneratorModel {
    /// Keysight 33500B series: ramp to 200 kHz, 20 Vpp into high-Z.
    #[serde(rename = "keysight-33500b")]
    Keysight33500b,
    /// Keysight 33600A series: ramp to 800 kHz, 20 Vpp into high-Z.
    #[serde(rename = "keysight-33600a")]
    Keysight33600a,
    /// Rigol DG1000Z: ramp to 500 kHz, 20 Vpp into high-Z.
    #[serde(rename = "rigol-dg1000z")]
    RigolDg1000z,
    /// Siglent SDG2000X: ramp to 1 MHz, 20 Vpp into high-Z.
    #[serde(rename = "siglent-sdg2000x")]
    SiglentSdg2000x,
    /// Anything else: limits must be given in the config.
    #[serde(rename = "custom")]
    Custom,
}

/// What a signal generator can do with a ramp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RampLimits {
    /// Largest peak-to-peak amplitude into a high-impedance load, V.
    pub max_amplitude_vpp: f64,
    /// Highest ramp frequency, Hz.
    pub max_frequency_hz: f64,
    /// Lowest ramp frequency, Hz.
    pub min_frequency_hz: f64,
}

impl SignalGeneratorModel {
    /// Datasheet ramp limits, or `None` for `custom`.
    pub fn datasheet_limits(self) -> Option<RampLimits> {
        let (max_amplitude_vpp, max_frequency_hz) = match self {
            Self::Keysight33500b => (20.0, 200e3),
            Self::Keysight33600a => (20.0, 800e3),
            Self::RigolDg1000z => (20.0, 500e3),
            Self::SiglentSdg2000x => (20.0, 1e6),
            Self::Custom => return None,
        };
        Some(RampLimits {
            max_amplitude_vpp,
            max_frequency_hz,
            min_frequency_hz: 1e-6,
        })
    }

    /// Name as written in configs.
    pub fn name(self) -> &'static str {
        match self {
            Self::Keysight33500b => "keysight-33500b",
            Self::Keysight33600a => "keysight-33600a",
            Self::RigolDg1000z => "rigol-dg1000z",
            Self::SiglentSdg2000x => "siglent-sdg2000x",
            Self::Custom => "custom",
        }
    }
}
