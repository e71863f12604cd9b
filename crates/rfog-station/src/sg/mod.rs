//! Signal generators that make the sawtooth: the `RampSource` role and its SCPI drivers.

mod dialect;

pub use dialect::{number as dialect_number, Dialect, RampState};

use std::time::Duration;

use rfog_physics::signal_generator::RampLimits;
use rfog_physics::SawtoothSetting;

use crate::error::StationError;
use crate::transport::LineClient;

/// The role of the signal generator in a test: set a sawtooth, or switch it off.
pub trait RampSource: Send {
    /// The instrument's identity string (`*IDN?`).
    fn identity(&mut self) -> Result<String, StationError>;
    /// Sets the sawtooth (or switches the output off for `Ramp::Off`), reads every setting back
    /// and drains the error queue.
    fn apply(&mut self, setting: &SawtoothSetting) -> Result<(), StationError>;
    /// Switches the output off. Called on every exit path.
    fn output_off(&mut self) -> Result<(), StationError>;
    /// Reads every setting back, sending none, and checks it is still `setting` (during a
    /// dwell: a generator that was reset or reconfigured from its front panel is caught).
    fn confirm(&mut self, setting: &SawtoothSetting) -> Result<(), StationError>;
}

/// The generator state a setting asks for.
fn ramp_state(setting: &SawtoothSetting) -> RampState {
    match setting.ramp.symmetry_percent() {
        Some(symmetry_percent) => RampState {
            ramp_function: true,
            frequency_hz: setting.frequency_hz,
            amplitude_vpp: setting.amplitude_vpp,
            offset_v: 0.0,
            symmetry_percent,
            output_on: true,
            high_z: true,
        },
        None => RampState {
            output_on: false,
            ..RampState::default()
        },
    }
}

/// Checks a setting against the generator's limits before anything is sent.
pub fn check_ramp_limits(
    setting: &SawtoothSetting,
    limits: &RampLimits,
) -> Result<(), StationError> {
    limits
        .check(setting)
        .map_err(|e| StationError::Limit(format!("sawtooth refused: {e}")))
}

/// A signal generator over raw SCPI/TCP in one of the supported dialects.
#[derive(Debug)]
pub struct ScpiGenerator {
    client: LineClient,
    dialect: Dialect,
    limits: RampLimits,
}

impl ScpiGenerator {
    /// Connects; nothing is sent until `identity` or `apply`.
    pub fn connect(
        address: &str,
        dialect: Dialect,
        limits: RampLimits,
        timeout: Duration,
    ) -> Result<Self, StationError> {
        Ok(Self {
            client: LineClient::connect(address, timeout)?,
            dialect,
            limits,
        })
    }

    fn send_checked(&mut self, commands: &[String]) -> Result<(), StationError> {
        for c in commands {
            self.client.send(c)?;
        }
        // *OPC? waits for the commands to complete; then the error queue must be empty.
        let opc = self.client.query("*OPC?")?;
        if opc.trim() != "1" {
            return Err(self.protocol("*OPC?", &opc));
        }
        self.drain_errors(commands.last().map_or("", String::as_str))
    }

    fn drain_errors(&mut self, after: &str) -> Result<(), StationError> {
        let mut errors = Vec::new();
        for _ in 0..32 {
            let answer = self.client.query(self.dialect.error_query())?;
            let code: i64 = answer
                .split(',')
                .next()
                .and_then(|c| c.trim().parse().ok())
                .ok_or_else(|| self.protocol(self.dialect.error_query(), &answer))?;
            if code == 0 {
                break;
            }
            errors.push(answer);
        }
        if errors.is_empty() {
            Ok(())
        } else {
            Err(StationError::Instrument {
                address: self.client.address().to_owned(),
                command: after.to_owned(),
                message: errors.join("; "),
            })
        }
    }

    fn protocol(&self, command: &str, answer: &str) -> StationError {
        StationError::Protocol {
            address: self.client.address().to_owned(),
            command: command.to_owned(),
            answer: answer.to_owned(),
        }
    }

    fn verify(&mut self, want: &RampState) -> Result<(), StationError> {
        let got = self.dialect.read_state(&mut self.client)?;
        let address = self.client.address().to_owned();
        let mismatch = |setting: &str, sent: String, read: String| StationError::Readback {
            address: address.clone(),
            setting: setting.to_owned(),
            sent,
            read,
        };
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-6 * a.abs().max(b.abs()) + 1e-9;
        if got.output_on != want.output_on {
            return Err(mismatch(
                "output",
                on_off(want.output_on),
                on_off(got.output_on),
            ));
        }
        if !want.output_on {
            return Ok(());
        }
        if !got.ramp_function {
            return Err(mismatch("function", "RAMP".into(), "not RAMP".into()));
        }
        if !got.high_z {
            return Err(mismatch("load", "high-Z".into(), "50 ohm".into()));
        }
        for (name, sent, read) in [
            ("frequency (Hz)", want.frequency_hz, got.frequency_hz),
            ("amplitude (Vpp)", want.amplitude_vpp, got.amplitude_vpp),
            ("offset (V)", want.offset_v, got.offset_v),
            ("symmetry (%)", want.symmetry_percent, got.symmetry_percent),
        ] {
            if !close(sent, read) {
                return Err(mismatch(name, sent.to_string(), read.to_string()));
            }
        }
        Ok(())
    }
}

fn on_off(on: bool) -> String {
    if on { "ON" } else { "OFF" }.to_owned()
}

impl RampSource for ScpiGenerator {
    fn identity(&mut self) -> Result<String, StationError> {
        self.client.query("*IDN?")
    }

    fn apply(&mut self, setting: &SawtoothSetting) -> Result<(), StationError> {
        check_ramp_limits(setting, &self.limits)?;
        if setting.ramp.symmetry_percent().is_none() {
            return self.output_off();
        }
        let state = ramp_state(setting);
        let commands = self.dialect.configure_commands(&state);
        self.send_checked(&commands)?;
        self.verify(&state)
    }

    fn confirm(&mut self, setting: &SawtoothSetting) -> Result<(), StationError> {
        self.verify(&ramp_state(setting))
    }

    /// Switches off; after a lost or stalled connection it reconnects once and tries again,
    /// so a fault never leaves the sawtooth running.
    fn output_off(&mut self) -> Result<(), StationError> {
        let off = |g: &mut Self| {
            let commands = g.dialect.off_commands();
            g.send_checked(&commands)?;
            let off = RampState {
                output_on: false,
                ..RampState::default()
            };
            g.verify(&off)
        };
        match off(self) {
            Err(e) if e.is_link_failure() => {
                self.client.reconnect()?;
                off(self)
            }
            other => other,
        }
    }
}
