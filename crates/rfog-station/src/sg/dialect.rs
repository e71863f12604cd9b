//! The three SCPI dialects for a ramp: the commands that set it and the queries that read it back.

use serde::{Deserialize, Serialize};

use rfog_physics::signal_generator::SignalGeneratorModel;

use crate::error::StationError;
use crate::transport::LineClient;

/// A signal generator's ramp state, as set or as read back.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RampState {
    /// The function is RAMP.
    pub ramp_function: bool,
    /// Ramp frequency, Hz.
    pub frequency_hz: f64,
    /// Peak-to-peak amplitude (high-Z), V.
    pub amplitude_vpp: f64,
    /// DC offset, V.
    pub offset_v: f64,
    /// Ramp symmetry, % of the period rising.
    pub symmetry_percent: f64,
    /// Output relay on.
    pub output_on: bool,
    /// Output load set to high impedance (so amplitudes are the open-circuit voltage).
    pub high_z: bool,
    /// Amplitudes are in Vpp (not Vrms or dBm).
    pub vpp_unit: bool,
}

/// SCPI dialect of a signal-generator family.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Dialect {
    /// Keysight 33500B/33600A: `FUNC RAMP`, `FUNC:RAMP:SYMM`, `FREQ`, `VOLT`, `OUTP:LOAD INF`.
    Keysight,
    /// Rigol DG: `:SOUR1:APPL:RAMP`, `:SOUR1:FUNC:RAMP:SYMM`, `:OUTP1:IMP INF`.
    Rigol,
    /// Siglent SDG: `C1:BSWV WVTP,RAMP,...,SYM,100`, `C1:OUTP LOAD,HZ`.
    Siglent,
}

impl Dialect {
    /// The dialect of a model family.
    pub fn for_model(model: SignalGeneratorModel) -> Option<Self> {
        match model {
            SignalGeneratorModel::Keysight33500b | SignalGeneratorModel::Keysight33600a => {
                Some(Self::Keysight)
            }
            SignalGeneratorModel::RigolDg1000z => Some(Self::Rigol),
            SignalGeneratorModel::SiglentSdg2000x => Some(Self::Siglent),
            SignalGeneratorModel::Custom => None,
        }
    }

    /// Name as written in plans and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Keysight => "keysight",
            Self::Rigol => "rigol",
            Self::Siglent => "siglent",
        }
    }

    /// The query that pops the error queue.
    pub fn error_query(self) -> &'static str {
        match self {
            Self::Rigol => ":SYST:ERR?",
            Self::Keysight | Self::Siglent => "SYST:ERR?",
        }
    }

    /// Commands that set a ramp, load high-Z before the amplitude, output last.
    pub fn configure_commands(self, s: &RampState) -> Vec<String> {
        let (f, v, o, y) = (
            s.frequency_hz,
            s.amplitude_vpp,
            s.offset_v,
            s.symmetry_percent,
        );
        match self {
            Self::Keysight => vec![
                "FUNC RAMP".into(),
                "OUTP:LOAD INF".into(),
                "VOLT:UNIT VPP".into(),
                format!("FREQ {f}"),
                format!("VOLT {v}"),
                format!("VOLT:OFFS {o}"),
                format!("FUNC:RAMP:SYMM {y}"),
                "OUTP ON".into(),
            ],
            Self::Rigol => vec![
                ":OUTP1:IMP INF".into(),
                ":SOUR1:VOLT:UNIT VPP".into(),
                format!(":SOUR1:APPL:RAMP {f},{v},{o},0"),
                format!(":SOUR1:FUNC:RAMP:SYMM {y}"),
                ":OUTP1 ON".into(),
            ],
            // BSWV amplitudes are Vpp whatever the panel shows: no unit to set.
            Self::Siglent => vec![
                "C1:OUTP LOAD,HZ".into(),
                format!("C1:BSWV WVTP,RAMP,FRQ,{f}HZ,AMP,{v}V,OFST,{o}V,SYM,{y}"),
                "C1:OUTP ON".into(),
            ],
        }
    }

    /// Seconds to wait after each setting command before the next: the Siglent SDG needs time
    /// to apply a BSWV before it takes the next command (QCoDeS's SDG driver waits too).
    pub fn default_settle_s(self) -> f64 {
        match self {
            Self::Siglent => 0.1,
            Self::Keysight | Self::Rigol => 0.0,
        }
    }

    /// Commands that switch the output off.
    pub fn off_commands(self) -> Vec<String> {
        vec![match self {
            Self::Keysight => "OUTP OFF",
            Self::Rigol => ":OUTP1 OFF",
            Self::Siglent => "C1:OUTP OFF",
        }
        .into()]
    }

    /// Reads the whole ramp state back.
    pub fn read_state(self, client: &mut LineClient) -> Result<RampState, StationError> {
        let mut q = |command: &str| -> Result<(String, String), StationError> {
            Ok((command.to_owned(), client.query(command)?))
        };
        let bad = |(command, answer): &(String, String), address: &str| StationError::Protocol {
            address: address.to_owned(),
            command: command.clone(),
            answer: answer.clone(),
        };
        match self {
            Self::Keysight => {
                let outp = q("OUTP?")?;
                let func = q("FUNC?")?;
                let load = q("OUTP:LOAD?")?;
                let unit = q("VOLT:UNIT?")?;
                let freq = q("FREQ?")?;
                let volt = q("VOLT?")?;
                let offs = q("VOLT:OFFS?")?;
                let symm = q("FUNC:RAMP:SYMM?")?;
                let address = client.address().to_owned();
                let num = |a: &(String, String)| number(&a.1).ok_or_else(|| bad(a, &address));
                Ok(RampState {
                    output_on: on_off(&outp.1).ok_or_else(|| bad(&outp, &address))?,
                    ramp_function: func.1.trim().eq_ignore_ascii_case("RAMP"),
                    high_z: high_z(&load.1).ok_or_else(|| bad(&load, &address))?,
                    vpp_unit: unit.1.trim().eq_ignore_ascii_case("VPP"),
                    frequency_hz: num(&freq)?,
                    amplitude_vpp: num(&volt)?,
                    offset_v: num(&offs)?,
                    symmetry_percent: num(&symm)?,
                })
            }
            Self::Rigol => {
                let outp = q(":OUTP1?")?;
                let imp = q(":OUTP1:IMP?")?;
                let unit = q(":SOUR1:VOLT:UNIT?")?;
                let appl = q(":SOUR1:APPL?")?;
                let symm = q(":SOUR1:FUNC:RAMP:SYMM?")?;
                let address = client.address().to_owned();
                // `"RAMP,8.160000E+03,1.368000E+01,0.000000E+00,0.000000E+00"`: shape,
                // frequency, amplitude, offset, phase, quoted (DG800/DG900/DG1000Z/DG2000).
                let body = appl
                    .1
                    .trim()
                    .strip_prefix('"')
                    .and_then(|b| b.strip_suffix('"'))
                    .ok_or_else(|| bad(&appl, &address))?;
                let parts: Vec<&str> = body.split(',').map(str::trim).collect();
                if parts.len() < 4 {
                    return Err(bad(&appl, &address));
                }
                let num = |s: &str, a: &(String, String)| number(s).ok_or_else(|| bad(a, &address));
                Ok(RampState {
                    output_on: on_off(&outp.1).ok_or_else(|| bad(&outp, &address))?,
                    high_z: high_z(&imp.1).ok_or_else(|| bad(&imp, &address))?,
                    vpp_unit: unit.1.trim().eq_ignore_ascii_case("VPP"),
                    ramp_function: parts[0].eq_ignore_ascii_case("RAMP"),
                    frequency_hz: num(parts[1], &appl)?,
                    amplitude_vpp: num(parts[2], &appl)?,
                    offset_v: num(parts[3], &appl)?,
                    symmetry_percent: num(&symm.1, &symm)?,
                })
            }
            Self::Siglent => {
                let outp = q("C1:OUTP?")?;
                let bswv = q("C1:BSWV?")?;
                let address = client.address().to_owned();
                let body = bswv
                    .1
                    .trim()
                    .strip_prefix("C1:BSWV")
                    .ok_or_else(|| bad(&bswv, &address))?;
                let items: Vec<&str> = body.trim().split(',').collect();
                let get = |key: &str| -> Result<f64, StationError> {
                    items
                        .chunks(2)
                        .find(|kv| kv[0].eq_ignore_ascii_case(key))
                        .and_then(|kv| kv.get(1))
                        .and_then(|v| number(v.trim_end_matches(|c: char| c.is_ascii_alphabetic())))
                        .ok_or_else(|| bad(&bswv, &address))
                };
                let wave = items
                    .chunks(2)
                    .find(|kv| kv[0].eq_ignore_ascii_case("WVTP"))
                    .and_then(|kv| kv.get(1));
                let outp_items: Vec<&str> = outp
                    .1
                    .trim()
                    .trim_start_matches("C1:OUTP")
                    .trim()
                    .split(',')
                    .collect();
                Ok(RampState {
                    vpp_unit: true, // BSWV AMP is always Vpp
                    output_on: outp_items
                        .first()
                        .is_some_and(|s| s.eq_ignore_ascii_case("ON")),
                    high_z: outp_items.windows(2).any(|w| {
                        w[0].eq_ignore_ascii_case("LOAD") && w[1].eq_ignore_ascii_case("HZ")
                    }),
                    ramp_function: wave.is_some_and(|w| w.eq_ignore_ascii_case("RAMP")),
                    frequency_hz: get("FRQ")?,
                    amplitude_vpp: get("AMP")?,
                    offset_v: get("OFST")?,
                    symmetry_percent: get("SYM")?,
                })
            }
        }
    }
}

/// `1`/`0` (Keysight) or `ON`/`OFF` (Rigol).
fn on_off(text: &str) -> Option<bool> {
    match text.trim().to_ascii_uppercase().as_str() {
        "1" | "ON" => Some(true),
        "0" | "OFF" => Some(false),
        _ => None,
    }
}

/// A load reply: `9.9E+37` (Keysight, Rigol: the SCPI infinity) or `INFINITY`/`INF` (older
/// Rigol firmware) is high-Z; any other number is a finite load.
fn high_z(text: &str) -> Option<bool> {
    let t = text.trim();
    if t.to_ascii_uppercase().starts_with("INF") {
        return Some(true);
    }
    number(t).map(|ohm| ohm >= 9.9e37)
}

/// Parses an SCPI number (`+8.16E+03`, `13.68`).
pub fn number(text: &str) -> Option<f64> {
    text.trim().parse::<f64>().ok().filter(|v| v.is_finite())
}
