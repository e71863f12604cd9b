//! An emulated rate table (Acutronic ACL or Ideal Aerosmith style) driving the twin's table.

use super::LineDevice;
use crate::sg::dialect_number as number;
use crate::twin::{drive, lock, SharedTwin, TwinInput};

/// Which table protocol the emulator speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TableDialect {
    /// Acutronic ACL.
    Acutronic,
    /// Ideal Aerosmith 3-letter ASCII.
    Aerosmith,
}

/// The emulated table controller.
pub struct EmulatedTable {
    dialect: TableDialect,
    twin: SharedTwin,
    rate_mode: bool,
    commanded_deg_s: f64,
    wrong_readback: bool,
    /// The ACL controller's error queue.
    errors: Vec<String>,
}

impl EmulatedTable {
    /// A table at rest, driving `twin`.
    pub fn new(dialect: TableDialect, twin: SharedTwin) -> Self {
        Self {
            dialect,
            twin,
            rate_mode: false,
            commanded_deg_s: 0.0,
            wrong_readback: false,
            errors: Vec::new(),
        }
    }

    /// Passes a new rate demand to the twin. A demand the table already has changes nothing,
    /// so stopping a stopped table leaves the twin's other input (the sawtooth) alone.
    fn drive(&mut self, rate_deg_s: f64) {
        if rate_deg_s != self.commanded_deg_s {
            self.commanded_deg_s = rate_deg_s;
            drive(&self.twin, TwinInput::Turntable { rate_deg_s });
        }
    }

    fn measured(&mut self) -> f64 {
        let r = lock(&self.twin).table_rate_deg_s();
        if std::mem::take(&mut self.wrong_readback) {
            r * 1.01
        } else {
            r
        }
    }
}

impl LineDevice for EmulatedTable {
    fn handle(&mut self, line: &str) -> Option<String> {
        let lower = line.trim().to_ascii_lowercase();
        match self.dialect {
            TableDialect::Acutronic => {
                if lower == "*idn?" {
                    return Some("ACUTRONIC,ACL-EMULATOR,0001,rfog".into());
                } else if lower == ":mode:rate 1" {
                    self.rate_mode = true;
                } else if let Some(arg) = lower.strip_prefix(":demand:rate 1,") {
                    match number(arg) {
                        Some(rate) if self.rate_mode => self.drive(rate),
                        Some(_) => self
                            .errors
                            .push("-221,\"Settings conflict;axis 1 not in rate mode\"".into()),
                        None => self.errors.push("-104,\"Data type error\"".into()),
                    }
                } else if lower == ":read:rate? 1" {
                    return Some(format!("{:.6}", self.measured()));
                } else if lower == ":read:mode? 1" {
                    return Some(if self.rate_mode { "RATE" } else { "OFF" }.into());
                } else if lower == ":mode:off 1" {
                    self.rate_mode = false;
                    self.drive(0.0);
                } else if lower == ":syst:err?" {
                    return Some(if self.errors.is_empty() {
                        "0,\"No error\"".into()
                    } else {
                        self.errors.remove(0)
                    });
                } else {
                    // Unknown commands are refused into the error queue, not ignored.
                    self.errors.push("-113,\"Undefined header\"".into());
                }
            }
            TableDialect::Aerosmith => {
                let (cmd, arg) = lower.split_once(' ').unwrap_or((&lower, ""));
                match cmd {
                    "ver" => return Some("IDEAL AEROSMITH 1291BR EMULATOR V1.0 rfog".into()),
                    "jog" => match number(arg) {
                        Some(rate) => self.drive(rate),
                        None => return Some("?".into()),
                    },
                    "sto" => self.drive(0.0),
                    "pve" => {
                        let v = self.measured();
                        // Position is not modelled: the gyro only senses rate.
                        return Some(format!("P=0.0000,V={v:.6}"));
                    }
                    // The controller answers `?` to a line it does not know.
                    _ => return Some("?".into()),
                }
            }
        }
        None
    }

    fn inject_error(&mut self) {
        // Tables report faults by state, not an error queue: drop out of rate mode.
        self.rate_mode = false;
        self.drive(0.0);
    }

    fn inject_wrong_readback(&mut self) {
        self.wrong_readback = true;
    }

    fn query_interrupted(&mut self) {
        // The ACL queues the IEEE 488.2 error; the Aerosmith controller has no error queue.
        if self.dialect == TableDialect::Acutronic {
            self.errors.push("-410,\"Query INTERRUPTED\"".into());
        }
    }

    fn status_byte(&self, message_available: bool) -> u8 {
        // The ACL reports its error queue in bit 2, as IEEE 488.2 has it; both set MAV.
        let errors = self.dialect == TableDialect::Acutronic && !self.errors.is_empty();
        (u8::from(errors) << 2) | (u8::from(message_available) << 4)
    }
}
