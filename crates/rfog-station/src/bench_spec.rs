//! The `[plan.bench]` section of a test plan: which bench runs (simulated or instruments) and
//! where each instrument is reached. The rest of the plan lives elsewhere; this part stays with
//! the station because it names the station's drivers and transports.

use serde::{Deserialize, Serialize};

use crate::frame::FrameSpec;
use crate::sg::Dialect;
use crate::table::TableProtocol;

/// Which engine the simulated bench runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SimEngine {
    /// Field-level reference engine.
    #[default]
    Field,
    /// Per-modulation-period engine from a discriminant table.
    Fast,
}

/// What the sequencer drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BenchKind {
    /// The digital twin in-process.
    #[default]
    Simulated,
    /// Instruments at the addresses below (real, or our emulators).
    Instruments,
}

/// A signal generator on the network.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GeneratorSpec {
    /// `host:port` (raw SCPI; Keysight and Siglent 5025, Rigol 5555).
    pub address: String,
    /// SCPI dialect; default from `signal_generator.model`.
    #[serde(default)]
    pub dialect: Option<Dialect>,
    /// Text `*IDN?` must contain, else the run is refused.
    #[serde(default)]
    pub expect_idn: Option<String>,
}

/// A rate table on the network.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableSpec {
    /// `host:port`.
    pub address: String,
    /// Protocol.
    pub protocol: TableProtocol,
    /// Text the identity must contain, else the run is refused.
    #[serde(default)]
    pub expect_idn: Option<String>,
}

/// How gyro frames arrive.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GyroTransport {
    /// Connect to `host:port`.
    Tcp,
    /// Bind `host:port` and receive datagrams.
    Udp,
    /// Open a serial device path.
    Serial,
}

/// The gyro's data link.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GyroLinkSpec {
    /// Transport.
    pub transport: GyroTransport,
    /// `host:port` or a device path.
    pub address: String,
    /// Serial baud rate.
    #[serde(default = "default_baud")]
    pub baud_rate: u32,
    /// Frame format; default: the rfog emulator's frame.
    #[serde(default)]
    pub frame: Option<FrameSpec>,
}

fn default_baud() -> u32 {
    921_600
}

/// The bench of a plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BenchSpec {
    /// Simulated (default) or instruments.
    #[serde(default)]
    pub kind: BenchKind,
    /// Engine of the simulated bench.
    #[serde(default)]
    pub engine: SimEngine,
    /// Seconds to wait for any instrument answer or gyro frame.
    #[serde(default = "default_timeout")]
    pub timeout_s: f64,
    /// Signal generator (instruments bench, equivalent method).
    #[serde(default)]
    pub signal_generator: Option<GeneratorSpec>,
    /// Rate table (instruments bench, turntable method).
    #[serde(default)]
    pub turntable: Option<TableSpec>,
    /// Gyro data link (instruments bench).
    #[serde(default)]
    pub gyro: Option<GyroLinkSpec>,
}

fn default_timeout() -> f64 {
    2.0
}

impl Default for BenchSpec {
    fn default() -> Self {
        Self {
            kind: BenchKind::default(),
            engine: SimEngine::default(),
            timeout_s: default_timeout(),
            signal_generator: None,
            turntable: None,
            gyro: None,
        }
    }
}
