//! An emulated signal generator in the Keysight, Rigol or Siglent dialect. Every change of the
//! delivered waveform is reported to a sink (the digital twin's sawtooth input).

use rfog_physics::signal_generator::RampLimits;
use rfog_physics::{Ramp, SawtoothSetting};

use super::LineDevice;
use crate::sg::dialect_number as number;
use crate::sg::{Dialect, RampState};

/// Receives the waveform the generator delivers to a high-impedance load (`None`: output off).
pub type WaveformSink = Box<dyn FnMut(Option<SawtoothSetting>) + Send>;

/// The emulated instrument.
pub struct EmulatedGenerator {
    dialect: Dialect,
    limits: RampLimits,
    state: RampState,
    errors: Vec<String>,
    wrong_readback: bool,
    sink: WaveformSink,
    delivered: Option<Option<SawtoothSetting>>,
}

impl EmulatedGenerator {
    /// A generator after `*RST`: sine, output off, 50 Ω load assumed.
    pub fn new(dialect: Dialect, limits: RampLimits, sink: WaveformSink) -> Self {
        Self {
            dialect,
            limits,
            state: RampState {
                frequency_hz: 1e3,
                amplitude_vpp: 0.1,
                symmetry_percent: 100.0,
                ..RampState::default()
            },
            errors: Vec::new(),
            wrong_readback: false,
            sink,
            delivered: Some(None),
        }
    }

    fn identity(&self) -> &'static str {
        match self.dialect {
            Dialect::Keysight => "Keysight Technologies,33522B,MY00000001,4.03-1.19-2.00-52-00",
            Dialect::Rigol => "Rigol Technologies,DG1032Z,DG1ZA000000001,00.01.14",
            Dialect::Siglent => "Siglent Technologies,SDG2042X,SDG2XCAX000001,2.01.01.35R3",
        }
    }

    fn error(&mut self, code: i32, message: &str) {
        self.errors.push(format!("{code},\"{message}\""));
    }

    fn set_frequency(&mut self, text: &str) {
        match number(text.trim_end_matches(|c: char| c.is_ascii_alphabetic())) {
            Some(f) if f >= self.limits.min_frequency_hz && f <= self.limits.max_frequency_hz => {
                self.state.frequency_hz = f
            }
            _ => self.error(-222, "Data out of range; FREQ"),
        }
    }

    fn set_amplitude(&mut self, text: &str) {
        match number(text.trim_end_matches(|c: char| c.is_ascii_alphabetic())) {
            Some(v) if v > 0.0 && v <= self.limits.max_amplitude_vpp => {
                self.state.amplitude_vpp = v
            }
            _ => self.error(-222, "Data out of range; VOLT"),
        }
    }

    fn set_offset(&mut self, text: &str) {
        match number(text.trim_end_matches(|c: char| c.is_ascii_alphabetic())) {
            Some(v) if v.abs() <= self.limits.max_amplitude_vpp / 2.0 => self.state.offset_v = v,
            _ => self.error(-222, "Data out of range; VOLT:OFFS"),
        }
    }

    fn set_symmetry(&mut self, text: &str) {
        match number(text) {
            Some(s) if (0.0..=100.0).contains(&s) => self.state.symmetry_percent = s,
            _ => self.error(-222, "Data out of range; SYMM"),
        }
    }

    /// The frequency as read back; an injected wrong readback hits the next read with the
    /// output on (where a wrong frequency matters).
    fn read_frequency(&mut self) -> f64 {
        let f = self.state.frequency_hz;
        if self.state.output_on && std::mem::take(&mut self.wrong_readback) {
            f * 1.01
        } else {
            f
        }
    }

    /// What reaches the modulator: into high-Z the set amplitude, or twice it if the instrument
    /// believes it drives 50 Ω.
    fn waveform(&self) -> Option<SawtoothSetting> {
        let s = &self.state;
        if !(s.output_on && s.ramp_function) {
            return None;
        }
        Some(SawtoothSetting {
            frequency_hz: s.frequency_hz,
            amplitude_vpp: if s.high_z {
                s.amplitude_vpp
            } else {
                2.0 * s.amplitude_vpp
            },
            ramp: if s.symmetry_percent >= 50.0 {
                Ramp::Rising
            } else {
                Ramp::Falling
            },
        })
    }

    fn publish(&mut self) {
        let w = self.waveform();
        if self.delivered != Some(w) {
            self.delivered = Some(w);
            (self.sink)(w);
        }
    }

    fn on_off(&mut self, text: &str) {
        match text.trim().to_ascii_uppercase().as_str() {
            "ON" | "1" => self.state.output_on = true,
            "OFF" | "0" => self.state.output_on = false,
            _ => self.error(-224, "Illegal parameter value; OUTP"),
        }
    }

    fn handle_keysight(&mut self, header: &str, args: &str) -> Option<String> {
        let s = self.state;
        match header {
            "FUNC" => match args.to_ascii_uppercase().as_str() {
                "RAMP" => self.state.ramp_function = true,
                "SIN" | "SQU" | "PULS" | "DC" => self.state.ramp_function = false,
                _ => self.error(-224, "Illegal parameter value; FUNC"),
            },
            "FUNC?" => return Some(if s.ramp_function { "RAMP" } else { "SIN" }.into()),
            "OUTP:LOAD" => match args.to_ascii_uppercase().as_str() {
                "INF" => self.state.high_z = true,
                "50" => self.state.high_z = false,
                _ => self.error(-224, "Illegal parameter value; OUTP:LOAD"),
            },
            "OUTP:LOAD?" => return Some(if s.high_z { "9.9E+37" } else { "+5.0E+01" }.into()),
            "FREQ" => self.set_frequency(args),
            "FREQ?" => return Some(format!("{:E}", self.read_frequency())),
            "VOLT" => self.set_amplitude(args),
            "VOLT?" => return Some(format!("{:E}", s.amplitude_vpp)),
            "VOLT:OFFS" => self.set_offset(args),
            "VOLT:OFFS?" => return Some(format!("{:E}", s.offset_v)),
            "FUNC:RAMP:SYMM" => self.set_symmetry(args),
            "FUNC:RAMP:SYMM?" => return Some(format!("{:E}", s.symmetry_percent)),
            "OUTP" => self.on_off(args),
            "OUTP?" => return Some(if s.output_on { "1" } else { "0" }.into()),
            "SYST:ERR?" => return Some(self.pop_error("+0,\"No error\"")),
            _ => self.error(-113, "Undefined header"),
        }
        None
    }

    fn handle_rigol(&mut self, header: &str, args: &str) -> Option<String> {
        let s = self.state;
        match header {
            ":OUTP1:IMP" => match args.to_ascii_uppercase().as_str() {
                "INF" | "INFINITY" => self.state.high_z = true,
                "50" => self.state.high_z = false,
                _ => self.error(-224, "Illegal parameter value"),
            },
            ":OUTP1:IMP?" => {
                return Some(if s.high_z { "INFINITY" } else { "5.000000E+01" }.into())
            }
            ":SOUR1:APPL:RAMP" => {
                let parts: Vec<&str> = args.split(',').collect();
                if parts.len() < 2 {
                    self.error(-109, "Missing parameter");
                } else {
                    self.state.ramp_function = true;
                    self.set_frequency(parts[0]);
                    self.set_amplitude(parts[1]);
                    if let Some(o) = parts.get(2) {
                        self.set_offset(o);
                    }
                }
            }
            ":SOUR1:APPL?" => {
                let f = self.read_frequency();
                let func = if s.ramp_function { "RAMP" } else { "SIN" };
                return Some(format!(
                    "\"{func},{f:E},{:E},{:E},0.000000E+00\"",
                    s.amplitude_vpp, s.offset_v
                ));
            }
            ":SOUR1:FUNC:RAMP:SYMM" => self.set_symmetry(args),
            ":SOUR1:FUNC:RAMP:SYMM?" => return Some(format!("{:E}", s.symmetry_percent)),
            ":OUTP1" => self.on_off(args),
            ":OUTP1?" => return Some(if s.output_on { "ON" } else { "OFF" }.into()),
            ":SYST:ERR?" => return Some(self.pop_error("0,\"No error\"")),
            _ => self.error(-113, "Undefined header"),
        }
        None
    }

    fn handle_siglent(&mut self, header: &str, args: &str) -> Option<String> {
        let s = self.state;
        match header {
            "C1:OUTP" => {
                for item in args.split(',').map(str::trim) {
                    match item.to_ascii_uppercase().as_str() {
                        "ON" | "OFF" => self.on_off(item),
                        "LOAD" => {}
                        "HZ" => self.state.high_z = true,
                        "50" => self.state.high_z = false,
                        _ => self.error(-224, "Illegal parameter value; C1:OUTP"),
                    }
                }
            }
            "C1:OUTP?" => {
                let on = if s.output_on { "ON" } else { "OFF" };
                let load = if s.high_z { "HZ" } else { "50" };
                return Some(format!("C1:OUTP {on},LOAD,{load},PLRT,NOR"));
            }
            "C1:BSWV" => {
                let items: Vec<&str> = args.split(',').map(str::trim).collect();
                for kv in items.chunks(2) {
                    let value = kv.get(1).copied().unwrap_or("");
                    match kv[0].to_ascii_uppercase().as_str() {
                        "WVTP" => self.state.ramp_function = value.eq_ignore_ascii_case("RAMP"),
                        "FRQ" => self.set_frequency(value),
                        "AMP" => self.set_amplitude(value),
                        "OFST" => self.set_offset(value),
                        "SYM" => self.set_symmetry(value),
                        _ => self.error(-224, "Illegal parameter value; C1:BSWV"),
                    }
                }
            }
            "C1:BSWV?" => {
                let f = self.read_frequency();
                let func = if s.ramp_function { "RAMP" } else { "SINE" };
                return Some(format!(
                    "C1:BSWV WVTP,{func},FRQ,{f}HZ,PERI,{}S,AMP,{}V,OFST,{}V,HLEV,{}V,LLEV,{}V,PHSE,0,SYM,{}",
                    1.0 / f,
                    s.amplitude_vpp,
                    s.offset_v,
                    s.offset_v + s.amplitude_vpp / 2.0,
                    s.offset_v - s.amplitude_vpp / 2.0,
                    s.symmetry_percent
                ));
            }
            "SYST:ERR?" => return Some(self.pop_error("0,\"No error\"")),
            _ => self.error(-113, "Undefined header"),
        }
        None
    }

    fn pop_error(&mut self, none: &str) -> String {
        if self.errors.is_empty() {
            none.to_owned()
        } else {
            self.errors.remove(0)
        }
    }
}

impl LineDevice for EmulatedGenerator {
    fn handle(&mut self, line: &str) -> Option<String> {
        let (header, args) = line.split_once(' ').unwrap_or((line, ""));
        let header = header.to_ascii_uppercase();
        let args = args.trim();
        let answer = match header.as_str() {
            "*IDN?" => Some(self.identity().to_owned()),
            "*OPC?" => Some("1".to_owned()),
            "*CLS" => {
                self.errors.clear();
                None
            }
            _ => match self.dialect {
                Dialect::Keysight => self.handle_keysight(&header, args),
                Dialect::Rigol => self.handle_rigol(&header, args),
                Dialect::Siglent => self.handle_siglent(&header, args),
            },
        };
        self.publish();
        answer
    }

    fn inject_error(&mut self) {
        self.error(-350, "Queue overflow (injected)");
    }

    fn inject_wrong_readback(&mut self) {
        self.wrong_readback = true;
    }
}
