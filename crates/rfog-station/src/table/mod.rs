//! Rate tables: the `RateTable` role and its drivers (Acutronic ACL, Ideal Aerosmith 3-letter
//! ASCII, and a command-template driver for anything else).

use std::time::Duration;

use serde::{Deserialize, Serialize};

use crate::error::StationError;
use crate::sg::dialect_number as number;
use crate::transport::{LineClient, LineSettings};

/// The role of the rate table in a test.
pub trait RateTable: Send {
    /// The table controller's identity string.
    fn identity(&mut self) -> Result<String, StationError>;
    /// Commands a constant rate, °/s (the table accelerates to it at its own limit).
    fn command_rate(&mut self, rate_deg_s: f64) -> Result<(), StationError>;
    /// The measured table rate, °/s.
    fn read_rate(&mut self) -> Result<f64, StationError>;
    /// Brings the table to rest and releases the axis. Called on every exit path.
    fn stop(&mut self) -> Result<(), StationError>;
}

/// Table limits, checked before any command is sent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TableLimits {
    /// Largest rate magnitude, °/s.
    pub max_rate_deg_s: f64,
}

/// Checks a rate against the limits.
pub fn check_rate_limit(rate_deg_s: f64, limits: &TableLimits) -> Result<(), StationError> {
    if rate_deg_s.is_finite() && rate_deg_s.abs() <= limits.max_rate_deg_s {
        Ok(())
    } else {
        Err(StationError::Limit(format!(
            "table rate {rate_deg_s} °/s is beyond the limit of ±{} °/s",
            limits.max_rate_deg_s
        )))
    }
}

/// Command templates for a table the built-in drivers do not know; `{rate_deg_s}` is replaced
/// by the rate. The first number in the answer to `read_rate` is the rate.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CommandTemplate {
    /// Identity query.
    pub identity: String,
    /// Commands, in order, that start rate mode at `{rate_deg_s}`.
    pub set_rate: Vec<String>,
    /// Query whose answer holds the measured rate.
    pub read_rate: String,
    /// Commands that stop the table.
    pub stop: Vec<String>,
    /// Query whose answer tells the axis mode, asked after the rate commands.
    #[serde(default)]
    pub mode_query: Option<String>,
    /// Text the mode answer contains once the axis is in rate mode (case ignored).
    #[serde(default)]
    pub rate_mode_reply: Option<String>,
    /// Query that pops the controller's error queue, asked after every command group.
    #[serde(default)]
    pub error_query: Option<String>,
    /// The error query's first field (before a comma or blank) when there is no error (`0`).
    #[serde(default)]
    pub no_error_reply: Option<String>,
}

/// Table protocol.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TableProtocol {
    /// Acutronic ACL: `:mode:rate 1`, `:demand:rate 1,X`, `:read:rate? 1`, `:mode:off 1`.
    Acutronic,
    /// Ideal Aerosmith style 3-letter ASCII: `JOG X`, `PVE` (position, velocity), `STO`, `VER`.
    Aerosmith,
    /// Commands from the plan.
    Template(CommandTemplate),
}

impl TableProtocol {
    fn template(&self) -> CommandTemplate {
        let v = |items: &[&str]| items.iter().map(|s| s.to_string()).collect();
        match self {
            Self::Acutronic => CommandTemplate {
                identity: "*IDN?".into(),
                set_rate: v(&[":mode:rate 1", ":demand:rate 1,{rate_deg_s}"]),
                read_rate: ":read:rate? 1".into(),
                // Leaving rate mode brings the axis to rest; a zero demand would be refused
                // (-221) by a controller whose axis is already off.
                stop: v(&[":mode:off 1"]),
                mode_query: Some(":read:mode? 1".into()),
                rate_mode_reply: Some("rate".into()),
                error_query: Some(":syst:err?".into()),
                no_error_reply: Some("0".into()),
            },
            // The 3-letter protocol has no error queue; a controller that did not take `JOG`
            // answers `?` to the next line, which the rate read-back then refuses.
            Self::Aerosmith => CommandTemplate {
                identity: "VER".into(),
                set_rate: v(&["JOG {rate_deg_s}"]),
                read_rate: "PVE".into(),
                stop: v(&["STO"]),
                mode_query: None,
                rate_mode_reply: None,
                error_query: None,
                no_error_reply: None,
            },
            Self::Template(t) => t.clone(),
        }
    }
}

/// A rate table over TCP speaking one of the protocols.
#[derive(Debug)]
pub struct LineTable {
    client: LineClient,
    protocol: TableProtocol,
    commands: CommandTemplate,
    limits: TableLimits,
}

impl LineTable {
    /// Connects; nothing is sent until a call.
    pub fn connect(
        address: &str,
        protocol: TableProtocol,
        limits: TableLimits,
        timeout: Duration,
    ) -> Result<Self, StationError> {
        Self::open(address, &LineSettings::default(), protocol, limits, timeout)
    }

    /// As [`LineTable::connect`], with the line's terminator and serial settings.
    pub fn open(
        address: &str,
        line: &LineSettings,
        protocol: TableProtocol,
        limits: TableLimits,
        timeout: Duration,
    ) -> Result<Self, StationError> {
        Ok(Self {
            client: LineClient::open(address, line, timeout)?,
            commands: protocol.template(),
            protocol,
            limits,
        })
    }
}

/// The rate in a table's answer: for Aerosmith `P=..,V=..` the V field, else the first number.
fn parse_rate(protocol: &TableProtocol, answer: &str) -> Option<f64> {
    if *protocol == TableProtocol::Aerosmith {
        // Only the V field is the rate; P is the position.
        return answer
            .split(',')
            .find_map(|p| p.trim().strip_prefix("V="))
            .and_then(number);
    }
    answer
        .split(|c: char| !(c.is_ascii_digit() || matches!(c, '.' | '-' | '+' | 'e' | 'E')))
        .find_map(number)
}

impl LineTable {
    /// Pops the controller's error queue (where the protocol has one) after `command`.
    fn check_errors(&mut self, command: &str) -> Result<(), StationError> {
        let (Some(q), Some(ok)) = (
            self.commands.error_query.clone(),
            self.commands.no_error_reply.clone(),
        ) else {
            return Ok(());
        };
        // The answer's first field is the code (`0,"No error"`): compared whole, so that a
        // stale reply such as a rate `0.000123` read out of step is not taken for "no error".
        self.client.pop_errors(&q, command, |answer| {
            let code = answer.trim().trim_start_matches('+');
            let code = code.split([',', ' ', '\t']).next().unwrap_or_default();
            Some(code == ok.as_str())
        })
    }
}

impl RateTable for LineTable {
    fn identity(&mut self) -> Result<String, StationError> {
        self.client.query(&self.commands.identity)
    }

    fn command_rate(&mut self, rate_deg_s: f64) -> Result<(), StationError> {
        check_rate_limit(rate_deg_s, &self.limits)?;
        let mut last = String::new();
        for c in &self.commands.set_rate {
            last = c.replace("{rate_deg_s}", &rate_deg_s.to_string());
            self.client.send(&last)?;
        }
        self.check_errors(&last)?;
        if let (Some(q), Some(want)) = (
            self.commands.mode_query.clone(),
            self.commands.rate_mode_reply.clone(),
        ) {
            let mode = self.client.query(&q)?;
            if !mode
                .to_ascii_lowercase()
                .contains(&want.to_ascii_lowercase())
            {
                return Err(StationError::Readback {
                    address: self.client.address().to_owned(),
                    setting: "axis mode".into(),
                    sent: want,
                    read: mode,
                });
            }
        }
        Ok(())
    }

    fn read_rate(&mut self) -> Result<f64, StationError> {
        let q = self.commands.read_rate.clone();
        let answer = self.client.query(&q)?;
        parse_rate(&self.protocol, &answer).ok_or_else(|| StationError::Protocol {
            address: self.client.address().to_owned(),
            command: q,
            answer,
        })
    }

    /// Stops; after a lost connection it reconnects once and tries again.
    fn stop(&mut self) -> Result<(), StationError> {
        let stop = |t: &mut Self| -> Result<(), StationError> {
            let stop = t.commands.stop.clone();
            for c in &stop {
                t.client.send(c)?;
            }
            t.check_errors(stop.last().map_or("", String::as_str))?;
            // A query proves the controller took the commands.
            t.read_rate().map(|_| ())
        };
        match stop(self) {
            Err(e) if e.is_link_failure() => {
                self.client.reconnect()?;
                stop(self)
            }
            other => other,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_parse_from_each_protocol() {
        assert_eq!(
            parse_rate(&TableProtocol::Acutronic, "-29.9991"),
            Some(-29.9991)
        );
        assert_eq!(
            parse_rate(&TableProtocol::Aerosmith, "P=123.4,V=10.002"),
            Some(10.002)
        );
        assert_eq!(
            parse_rate(&TableProtocol::Aerosmith, "P=123.4"),
            None,
            "P is not a rate"
        );
        let t = TableProtocol::Template(TableProtocol::Acutronic.template());
        assert_eq!(parse_rate(&t, "RATE 1.5E+01 DEG/S"), Some(15.0));
        assert_eq!(parse_rate(&t, "BUSY"), None);
    }

    #[test]
    fn limits() {
        let l = TableLimits {
            max_rate_deg_s: 100.0,
        };
        assert!(check_rate_limit(-100.0, &l).is_ok());
        assert!(check_rate_limit(100.5, &l)
            .unwrap_err()
            .to_string()
            .contains("±100"));
        assert!(check_rate_limit(f64::NAN, &l).is_err());
    }
}
