//! The bench of a plan (`[plan.bench]`): simulated, or the instruments' addresses, protocols and
//! the gyro's data link. The run format keeps this section as TOML; the station reads it here.

use serde::{Deserialize, Serialize};

use rfog_run::{LoadedPlan, Method, PlanError};
use rfog_sim::Engine;

use crate::frame::FrameSpec;
use crate::sg::Dialect;
use crate::table::TableProtocol;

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

impl BenchKind {
    /// Name as written in plans and run records.
    pub fn name(self) -> &'static str {
        match self {
            BenchKind::Simulated => "simulated",
            BenchKind::Instruments => "instruments",
        }
    }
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
    pub engine: Engine,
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
            engine: Engine::default(),
            timeout_s: default_timeout(),
            signal_generator: None,
            turntable: None,
            gyro: None,
        }
    }
}

impl BenchSpec {
    /// The bench of a loaded plan, checked against its methods: an instruments bench needs the
    /// gyro's link, a generator for the equivalent method and a table for the turntable method.
    pub fn of(plan: &LoadedPlan) -> Result<Self, PlanError> {
        let invalid = |key: &str, message: String| PlanError::Invalid {
            path: plan.path.clone(),
            key: key.to_owned(),
            message,
        };
        let spec: BenchSpec =
            plan.plan
                .bench
                .clone()
                .try_into()
                .map_err(|e: toml::de::Error| PlanError::File {
                    path: plan.path.clone(),
                    message: format!("[plan.bench]: {}", e.message()),
                })?;
        if !(spec.timeout_s.is_finite() && spec.timeout_s > 0.0 && spec.timeout_s <= 3_600.0) {
            return Err(invalid(
                "bench.timeout_s",
                format!("{} must be positive and at most 3600 s", spec.timeout_s),
            ));
        }
        spec.check_instruments(plan, invalid)?;
        Ok(spec)
    }

    fn check_instruments(
        &self,
        plan: &LoadedPlan,
        invalid: impl Fn(&str, String) -> PlanError,
    ) -> Result<(), PlanError> {
        if self.kind == BenchKind::Instruments {
            if self.gyro.is_none() {
                return Err(invalid(
                    "bench.gyro",
                    "an instruments bench needs the gyro's data link".into(),
                ));
            }
            if plan.plan.methods.contains(&Method::Equivalent) && self.signal_generator.is_none() {
                return Err(invalid(
                    "bench.signal_generator",
                    "the equivalent method needs a signal generator".into(),
                ));
            }
            if plan.plan.methods.contains(&Method::Turntable) && self.turntable.is_none() {
                return Err(invalid(
                    "bench.turntable",
                    "the turntable method needs a rate table".into(),
                ));
            }
            if let Some(frame) = self.gyro.as_ref().and_then(|g| g.frame.as_ref()) {
                frame
                    .validate()
                    .map_err(|e| invalid("bench.gyro.frame", e.to_string()))?;
            }
        }
        Ok(())
    }
}

/// Reads a plan with [`rfog_run::load_plan`] and its bench: what `rfog test` runs.
pub fn load_plan(
    path: &std::path::Path,
    overrides: &[String],
) -> Result<(LoadedPlan, BenchSpec), PlanError> {
    let plan = rfog_run::load_plan(path, overrides)?;
    let bench = BenchSpec::of(&plan)?;
    Ok((plan, bench))
}

#[cfg(test)]
mod tests {
    use std::path::{Path, PathBuf};

    use super::*;
    use crate::sg::Dialect;

    fn example(name: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../examples")
            .join(name)
    }

    #[test]
    fn the_papers_plan_runs_on_the_simulated_bench() {
        let (_, bench) = load_plan(&example("paper.toml"), &[]).unwrap();
        assert_eq!(bench.kind, BenchKind::Simulated);
        assert_eq!(bench.engine, Engine::Field);
    }

    #[test]
    fn the_bench_plan_example_loads() {
        let (plan, bench) = load_plan(&example("bench-plan.toml"), &[]).unwrap();
        assert_eq!(bench.kind, BenchKind::Instruments);
        assert_eq!(
            bench.signal_generator.as_ref().unwrap().dialect,
            Some(Dialect::Keysight)
        );
        assert_eq!(plan.config.gyro.serial, "LEI2020-PROTO");
    }

    #[test]
    fn an_instruments_bench_needs_its_instruments() {
        let paper = example("paper.toml");
        let e = load_plan(&paper, &["plan.bench.kind=\"instruments\"".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("plan.bench.gyro"), "{e}");
        let e = load_plan(&paper, &["plan.bench.timeout_s=0".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("plan.bench.timeout_s"), "{e}");
        let e = load_plan(&paper, &["plan.bench.kindd=1".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("paper.toml") && e.contains("kindd"), "{e}");
    }
}
