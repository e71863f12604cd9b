//! The instrument side of SCPI (IEEE 488.2 and SCPI-1999) for the emulators: program messages
//! split into units at `;` (with the compound-header rule: a header after `;` continues from the
//! previous header's node, `;:` starts again at the root), headers matched against a command
//! tree written in the manuals' notation (`[SOURce#:]FREQuency[:CW]`: upper case is the short
//! form, `[...]` an optional node, `#` a numeric suffix defaulting to 1), numeric parameters
//! with suffix units and multipliers (`8.16 KHZ`), `MINimum|MAXimum|DEFault`, the IEEE 488.2
//! common commands, the status bytes and the error queue.
//!
//! Hand-written rather than the `scpi` crate: that crate builds one static command tree for a
//! `no_std` device and brings `uom` for units; the emulators need three vendor trees, one of
//! them (Siglent's `C1:BSWV WVTP,RAMP,FRQ,8160HZ`) with key/value parameters outside SCPI's
//! parameter grammar, and each vendor's own reply formats. The grammar they need is small.

/// A SCPI error as the instruments queue it: a standard code and its standard message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ScpiError {
    /// The SCPI error number (-113, -222, ...).
    pub code: i32,
    /// The standard message, with detail after `;` where instruments add it.
    pub message: String,
}

impl ScpiError {
    /// An error with its standard message and a detail.
    pub fn new(code: i32, detail: &str) -> Self {
        let standard = match code {
            -102 => "Syntax error",
            -104 => "Data type error",
            -108 => "Parameter not allowed",
            -109 => "Missing parameter",
            -113 => "Undefined header",
            -114 => "Header suffix out of range",
            -131 => "Invalid suffix",
            -138 => "Suffix not allowed",
            -221 => "Settings conflict",
            -222 => "Data out of range",
            -224 => "Illegal parameter value",
            -350 => "Queue overflow",
            -410 => "Query INTERRUPTED",
            _ => "Error",
        };
        let message = if detail.is_empty() {
            standard.to_owned()
        } else {
            format!("{standard};{detail}")
        };
        Self { code, message }
    }

    /// `-113,"Undefined header"`, the SYST:ERR? reply (`+` sign before the code if `signed`).
    fn reply(&self, signed: bool) -> String {
        let sign = if signed && self.code >= 0 { "+" } else { "" };
        format!("{sign}{},\"{}\"", self.code, self.message)
    }
}

/// One node of a command pattern.
#[derive(Debug, Clone)]
struct Node {
    short: String,
    long: String,
    numeric_suffix: bool,
    optional: bool,
}

/// A command tree: patterns in the manuals' notation, each with the id the device handles.
#[derive(Debug, Clone, Default)]
pub struct CommandTree {
    patterns: Vec<(Vec<Node>, usize)>,
}

/// A header as received: its mnemonics with their numeric suffixes, and whether it is a query.
#[derive(Debug, Clone, PartialEq)]
pub struct Header {
    mnemonics: Vec<(String, Option<u32>)>,
    /// The header ends in `?`.
    pub query: bool,
}

impl CommandTree {
    /// Adds `pattern` (e.g. `[SOURce#:]FUNCtion:RAMP:SYMMetry`) as command `id`.
    pub fn add(&mut self, pattern: &str, id: usize) -> &mut Self {
        let mut nodes = Vec::new();
        let mut depth = 0usize;
        let mut name = String::new();
        let mut optional = false;
        let mut finish = |name: &mut String, optional: bool| {
            if name.is_empty() {
                return;
            }
            let (text, numeric_suffix) = match name.strip_suffix('#') {
                Some(n) => (n.to_owned(), true),
                None => (name.clone(), false),
            };
            nodes.push(Node {
                short: text
                    .chars()
                    .filter(|c| c.is_ascii_uppercase() || c.is_ascii_digit())
                    .collect::<String>(),
                long: text.to_ascii_uppercase(),
                numeric_suffix,
                optional,
            });
            name.clear();
        };
        for c in pattern.chars() {
            match c {
                '[' => depth += 1,
                ']' => {
                    finish(&mut name, optional);
                    depth = depth.saturating_sub(1);
                }
                ':' => finish(&mut name, optional),
                _ => {
                    if name.is_empty() {
                        optional = depth > 0;
                    }
                    name.push(c);
                }
            }
        }
        finish(&mut name, optional);
        self.patterns.push((nodes, id));
        self
    }

    /// The command a header names and the numeric suffixes it gave (one per suffixed node,
    /// 1 where omitted).
    pub fn find(&self, header: &Header) -> Option<(usize, Vec<u32>)> {
        self.patterns.iter().find_map(|(nodes, id)| {
            let mut suffixes = Vec::new();
            matches(nodes, &header.mnemonics, &mut suffixes).then_some((*id, suffixes))
        })
    }
}

fn matches(nodes: &[Node], given: &[(String, Option<u32>)], suffixes: &mut Vec<u32>) -> bool {
    let Some((node, rest)) = nodes.split_first() else {
        return given.is_empty();
    };
    let mark = suffixes.len();
    if let Some(((name, suffix), given_rest)) = given.split_first() {
        let name_ok = *name == node.short || *name == node.long;
        let suffix_ok = node.numeric_suffix || suffix.is_none_or(|n| n == 1);
        if name_ok && suffix_ok {
            if node.numeric_suffix {
                suffixes.push(suffix.unwrap_or(1));
            }
            if matches(rest, given_rest, suffixes) {
                return true;
            }
            suffixes.truncate(mark);
        }
    }
    if node.optional {
        if node.numeric_suffix {
            suffixes.push(1);
        }
        if matches(rest, given, suffixes) {
            return true;
        }
        suffixes.truncate(mark);
    }
    false
}

/// Splits `text` at `sep` outside quoted strings.
pub fn split_outside_quotes(text: &str, sep: char) -> Vec<&str> {
    let mut parts = Vec::new();
    let mut quote = None;
    let mut start = 0;
    for (i, c) in text.char_indices() {
        match quote {
            Some(q) if c == q => quote = None,
            Some(_) => {}
            None if c == '"' || c == '\'' => quote = Some(c),
            None if c == sep => {
                parts.push(&text[start..i]);
                start = i + c.len_utf8();
            }
            None => {}
        }
    }
    parts.push(&text[start..]);
    parts
}

/// One program message unit: `*IDN?`, or a header (resolved against the previous one) and its
/// parameters.
#[derive(Debug, Clone, PartialEq)]
pub enum Unit<'a> {
    /// An IEEE 488.2 common command, upper-cased (`*IDN?`).
    Common(String, Vec<&'a str>),
    /// A header and its parameters.
    Command(Header, Vec<&'a str>),
}

/// Splits a program message into its units, applying the compound-header rule.
pub fn units(message: &str) -> Result<Vec<Unit<'_>>, ScpiError> {
    let mut out = Vec::new();
    let mut path: Vec<(String, Option<u32>)> = Vec::new();
    for unit in split_outside_quotes(message, ';') {
        let unit = unit.trim();
        if unit.is_empty() {
            continue;
        }
        let (head, params) = match unit.find(char::is_whitespace) {
            Some(i) => (&unit[..i], unit[i..].trim()),
            None => (unit, ""),
        };
        let params: Vec<&str> = if params.is_empty() {
            Vec::new()
        } else {
            split_outside_quotes(params, ',')
                .into_iter()
                .map(str::trim)
                .collect()
        };
        if head.starts_with('*') {
            out.push(Unit::Common(head.to_ascii_uppercase(), params));
            continue;
        }
        let (absolute, body) = match head.strip_prefix(':') {
            Some(b) => (true, b),
            None => (false, head),
        };
        let (body, query) = match body.strip_suffix('?') {
            Some(b) => (b, true),
            None => (body, false),
        };
        let mut mnemonics = if absolute { Vec::new() } else { path.clone() };
        for m in body.split(':') {
            mnemonics.push(mnemonic(m)?);
        }
        path = mnemonics[..mnemonics.len() - 1].to_vec();
        out.push(Unit::Command(Header { mnemonics, query }, params));
    }
    Ok(out)
}

/// `SOUR1` -> (`SOUR`, Some(1)); letters, digits after them, `_` inside (Siglent's names).
fn mnemonic(text: &str) -> Result<(String, Option<u32>), ScpiError> {
    let upper = text.to_ascii_uppercase();
    let digits_at = upper
        .rfind(|c: char| !c.is_ascii_digit())
        .map_or(0, |i| i + 1);
    let (name, digits) = upper.split_at(digits_at);
    let well_formed = name.starts_with(|c: char| c.is_ascii_alphabetic())
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    if !well_formed {
        return Err(ScpiError::new(-102, ""));
    }
    let suffix = if digits.is_empty() {
        None
    } else {
        Some(digits.parse().map_err(|_| ScpiError::new(-113, ""))?)
    };
    Ok((name.to_owned(), suffix))
}

/// The unit a numeric parameter is in, for its suffix.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// Hz (HZ, KHZ, MHZ = MAHZ = 1e6, GHZ).
    Frequency,
    /// Volts (V, MV); amplitudes also take VPP, VRMS, DBM (see [`Numeric::Amplitude`]).
    Voltage,
    /// Ohms (OHM, KOHM, MOHM = 1e6).
    Resistance,
    /// A plain number (percent, degrees): no suffix allowed but `PCT` / `DEG`.
    Plain,
}

/// The unit of an amplitude given with its value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AmplitudeUnit {
    /// Peak-to-peak volts.
    Vpp,
    /// RMS volts.
    Vrms,
    /// dBm into the load.
    Dbm,
}

impl AmplitudeUnit {
    /// The name as SCPI writes it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Vpp => "VPP",
            Self::Vrms => "VRMS",
            Self::Dbm => "DBM",
        }
    }

    /// The unit of `VPP|VRMS|DBM`.
    pub fn parse(text: &str) -> Option<Self> {
        match text.to_ascii_uppercase().as_str() {
            "VPP" => Some(Self::Vpp),
            "VRMS" => Some(Self::Vrms),
            "DBM" => Some(Self::Dbm),
            _ => None,
        }
    }
}

/// A numeric parameter as given.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Numeric {
    /// A value in the base unit (Hz, V, Ω).
    Value(f64),
    /// An amplitude with an explicit unit (`3 VRMS`), value in that unit (V or dBm).
    Amplitude(f64, AmplitudeUnit),
    /// `MINimum`.
    Min,
    /// `MAXimum`.
    Max,
    /// `DEFault`.
    Default,
}

/// Parses a numeric parameter of `quantity`: `<NRf>[<white>][<suffix>]` or MIN/MAX/DEF.
pub fn numeric(text: &str, quantity: Quantity) -> Result<Numeric, ScpiError> {
    let t = text.trim();
    let upper = t.to_ascii_uppercase();
    match upper.as_str() {
        "MIN" | "MINIMUM" => return Ok(Numeric::Min),
        "MAX" | "MAXIMUM" => return Ok(Numeric::Max),
        "DEF" | "DEFAULT" => return Ok(Numeric::Default),
        "" => return Err(ScpiError::new(-109, "")),
        _ => {}
    }
    let split = number_end(&upper);
    let (mantissa, suffix) = upper.split_at(split);
    let value: f64 = mantissa
        .parse()
        .map_err(|_| ScpiError::new(-104, ""))
        .and_then(|v: f64| {
            if v.is_finite() {
                Ok(v)
            } else {
                Err(ScpiError::new(-104, ""))
            }
        })?;
    let suffix = suffix.trim();
    if suffix.is_empty() {
        return Ok(Numeric::Value(value));
    }
    let invalid = || Err(ScpiError::new(-131, ""));
    match quantity {
        Quantity::Plain => {
            if suffix == "PCT" || suffix == "DEG" {
                Ok(Numeric::Value(value))
            } else {
                Err(ScpiError::new(-138, ""))
            }
        }
        Quantity::Frequency => match suffix {
            "HZ" => Ok(Numeric::Value(value)),
            "KHZ" => Ok(Numeric::Value(value * 1e3)),
            "MHZ" | "MAHZ" => Ok(Numeric::Value(value * 1e6)), // SCPI: MHZ is mega
            "GHZ" => Ok(Numeric::Value(value * 1e9)),
            _ => invalid(),
        },
        Quantity::Resistance => match suffix {
            "OHM" => Ok(Numeric::Value(value)),
            "KOHM" => Ok(Numeric::Value(value * 1e3)),
            "MOHM" | "MAOHM" => Ok(Numeric::Value(value * 1e6)), // SCPI: MOHM is mega
            _ => invalid(),
        },
        Quantity::Voltage => {
            if suffix == "DBM" {
                return Ok(Numeric::Amplitude(value, AmplitudeUnit::Dbm));
            }
            let (scale, unit) = match suffix.strip_prefix('M') {
                Some(u) if !u.is_empty() && u.starts_with('V') => (1e-3, u),
                _ => match suffix.strip_prefix('U') {
                    Some(u) if u.starts_with('V') => (1e-6, u),
                    _ => (1.0, suffix),
                },
            };
            match unit {
                "V" => Ok(Numeric::Value(value * scale)),
                "VPP" => Ok(Numeric::Amplitude(value * scale, AmplitudeUnit::Vpp)),
                "VRMS" => Ok(Numeric::Amplitude(value * scale, AmplitudeUnit::Vrms)),
                _ => invalid(),
            }
        }
    }
}

/// Length of the `<NRf>` at the start of `text`.
fn number_end(text: &str) -> usize {
    let b = text.as_bytes();
    let mut i = 0;
    if i < b.len() && (b[i] == b'+' || b[i] == b'-') {
        i += 1;
    }
    while i < b.len() && (b[i].is_ascii_digit() || b[i] == b'.') {
        i += 1;
    }
    // An exponent only if digits follow (so `8.16E` ... is not eaten from `8.16 EX`).
    if i < b.len() && b[i] == b'E' {
        let mut j = i + 1;
        if j < b.len() && (b[j] == b'+' || b[j] == b'-') {
            j += 1;
        }
        if j < b.len() && b[j].is_ascii_digit() {
            while j < b.len() && b[j].is_ascii_digit() {
                j += 1;
            }
            i = j;
        }
    }
    i
}

/// `ON|OFF|1|0`.
pub fn boolean(text: &str) -> Result<bool, ScpiError> {
    match text.trim().to_ascii_uppercase().as_str() {
        "ON" | "1" => Ok(true),
        "OFF" | "0" => Ok(false),
        "" => Err(ScpiError::new(-109, "")),
        _ => Err(ScpiError::new(-224, "")),
    }
}

/// The IEEE 488.2 status registers and the SCPI error queue.
#[derive(Debug, Clone, Default)]
pub struct Status {
    errors: Vec<ScpiError>,
    capacity: usize,
    /// Standard Event Status Register.
    esr: u8,
    /// Standard Event Status Enable.
    ese: u8,
    /// Service Request Enable.
    sre: u8,
}

impl Status {
    /// An empty queue holding at most `capacity` errors (the last slot turns into -350 when it
    /// overflows, as SCPI-1999 specifies).
    pub fn new(capacity: usize) -> Self {
        Self {
            capacity: capacity.max(2),
            ..Self::default()
        }
    }

    /// Queues an error and sets its event bit in the ESR.
    pub fn push(&mut self, error: ScpiError) {
        self.esr |= match error.code {
            -199..=-100 => 0x20, // command error
            -299..=-200 => 0x10, // execution error
            -399..=-300 => 0x08, // device-specific error
            -499..=-400 => 0x04, // query error
            _ => 0x08,
        };
        if self.errors.len() + 1 < self.capacity {
            self.errors.push(error);
        } else if self.errors.len() + 1 == self.capacity {
            self.errors.push(ScpiError::new(-350, ""));
        }
    }

    /// Pops the oldest error; `0,"No error"` when empty.
    pub fn pop_reply(&mut self, signed: bool) -> String {
        if self.errors.is_empty() {
            let sign = if signed { "+" } else { "" };
            format!("{sign}0,\"No error\"")
        } else {
            self.errors.remove(0).reply(signed)
        }
    }

    /// The status byte (IEEE 488.2 §11.2): bit 2 the error queue not empty, bit 4 (MAV) a
    /// reply waiting in the output queue, bit 5 an enabled standard event, bit 6 the master
    /// summary of the bits the SRE enables.
    pub fn status_byte(&self, message_available: bool) -> u8 {
        let mut stb = 0u8;
        if !self.errors.is_empty() {
            stb |= 0x04;
        }
        if message_available {
            stb |= 0x10;
        }
        if self.esr & self.ese != 0 {
            stb |= 0x20;
        }
        if stb & self.sre & !0x40 != 0 {
            stb |= 0x40;
        }
        stb
    }

    /// `*CLS`: empties the queue and the event register.
    pub fn clear(&mut self) {
        self.errors.clear();
        self.esr = 0;
    }

    /// Handles an IEEE 488.2 common command other than `*IDN?`/`*RST` (which need the device);
    /// `Ok(None)` if the command gives no reply.
    pub fn common(
        &mut self,
        command: &str,
        params: &[&str],
        signed: bool,
    ) -> Result<Option<String>, ScpiError> {
        let sign = if signed { "+" } else { "" };
        let byte = |params: &[&str]| -> Result<u8, ScpiError> {
            let p = params.first().ok_or_else(|| ScpiError::new(-109, ""))?;
            match numeric(p, Quantity::Plain)? {
                Numeric::Value(v) if (0.0..=255.0).contains(&v) => Ok(v.round() as u8),
                _ => Err(ScpiError::new(-222, "")),
            }
        };
        let no_params = |params: &[&str]| {
            if params.is_empty() {
                Ok(())
            } else {
                Err(ScpiError::new(-108, ""))
            }
        };
        Ok(match command {
            "*CLS" => {
                no_params(params)?;
                self.clear();
                None
            }
            "*ESR?" => Some(format!("{sign}{}", std::mem::take(&mut self.esr))),
            "*ESE" => {
                self.ese = byte(params)?;
                None
            }
            "*ESE?" => Some(format!("{sign}{}", self.ese)),
            "*SRE" => {
                self.sre = byte(params)?;
                None
            }
            "*SRE?" => Some(format!("{sign}{}", self.sre)),
            // The reply is not queued yet while the query runs: MAV reads 0 here.
            "*STB?" => Some(format!("{sign}{}", self.status_byte(false))),
            "*OPC" => {
                self.esr |= 0x01;
                None
            }
            "*OPC?" => Some("1".into()),
            "*WAI" => None,
            "*TST?" => Some(format!("{sign}0")),
            _ => return Err(ScpiError::new(-113, "")),
        })
    }
}

/// `+8.16000000000000E+03`: Keysight's reply format for numbers (NR3, 15 digits, signed).
pub fn keysight_number(v: f64) -> String {
    nr3(v, 14, true)
}

/// `8.160000E+03`: Rigol's reply format for numbers.
pub fn rigol_number(v: f64) -> String {
    nr3(v, 6, false)
}

fn nr3(v: f64, decimals: usize, plus: bool) -> String {
    let text = format!("{v:.decimals$E}");
    let (mantissa, exponent) = text.split_once('E').unwrap_or((&text, "0"));
    let exponent: i32 = exponent.parse().unwrap_or(0);
    let sign = if plus && !mantissa.starts_with('-') {
        "+"
    } else {
        ""
    };
    let esign = if exponent < 0 { '-' } else { '+' };
    format!("{sign}{mantissa}E{esign}{:02}", exponent.abs())
}

/// Up to `digits` significant digits, trailing zeros dropped: Siglent's number format (`8160`,
/// `13.68`, `0.000122549`).
pub fn short_number(v: f64, digits: usize) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let magnitude = v.abs().log10().floor() as i32;
    let decimals = (digits as i32 - 1 - magnitude).max(0) as usize;
    let text = format!("{v:.decimals$}");
    if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        text
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(text: &str) -> Header {
        match units(text).unwrap().remove(0) {
            Unit::Command(h, _) => h,
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn short_long_optional_and_suffixed_nodes_match() {
        let mut tree = CommandTree::default();
        tree.add("[SOURce#:]FREQuency[:CW]", 1)
            .add("OUTPut#[:STATe]", 2)
            .add("OUTPut#:LOAD", 3)
            .add("C#:BaSic_WaVe", 4);
        for (text, want) in [
            ("FREQ 1", Some((1, vec![1]))),
            ("freq 1", Some((1, vec![1]))),
            ("FREQUENCY 1", Some((1, vec![1]))),
            ("SOUR2:FREQ:CW 1", Some((1, vec![2]))),
            (":SOURce1:frequency 1", Some((1, vec![1]))),
            ("FREQU 1", None), // neither the short nor the long form
            ("OUTP1 ON", Some((2, vec![1]))),
            ("OUTP:STAT ON", Some((2, vec![1]))),
            ("OUTP2:LOAD INF", Some((3, vec![2]))),
            ("C1:BSWV WVTP,RAMP", Some((4, vec![1]))),
            ("C2:BASIC_WAVE WVTP,RAMP", Some((4, vec![2]))),
            ("FREQ2 1", None), // no suffix on FREQuency
        ] {
            assert_eq!(tree.find(&header(text)), want, "{text}");
        }
    }

    #[test]
    fn compound_messages_continue_from_the_previous_node() {
        let u = units("SOUR1:FREQ 8160;VOLT 13.68;:OUTP ON;*OPC?").unwrap();
        let names: Vec<String> = u
            .iter()
            .map(|u| match u {
                Unit::Common(c, _) => c.clone(),
                Unit::Command(h, p) => format!(
                    "{} {}",
                    h.mnemonics
                        .iter()
                        .map(|(m, s)| format!("{m}{}", s.map_or(String::new(), |s| s.to_string())))
                        .collect::<Vec<_>>()
                        .join(":"),
                    p.join(",")
                ),
            })
            .collect();
        assert_eq!(
            names,
            ["SOUR1:FREQ 8160", "SOUR1:VOLT 13.68", "OUTP ON", "*OPC?"]
        );
        // Quoted strings keep their separators.
        let u = units("DISP:TEXT \"a;b,c\";*CLS").unwrap();
        assert_eq!(u.len(), 2);
    }

    #[test]
    fn suffix_units_and_multipliers_mean_what_they_say() {
        let f = |t| numeric(t, Quantity::Frequency);
        assert_eq!(f("8.16 KHZ"), Ok(Numeric::Value(8160.0)));
        assert_eq!(f("8.16KHZ"), Ok(Numeric::Value(8160.0)));
        assert_eq!(f("+8.16E+03"), Ok(Numeric::Value(8160.0)));
        assert_eq!(f("1 MHZ"), Ok(Numeric::Value(1e6)), "MHZ is mega in SCPI");
        assert_eq!(f("MAX"), Ok(Numeric::Max));
        assert_eq!(f("def"), Ok(Numeric::Default));
        assert_eq!(f("8160 V").unwrap_err().code, -131);
        assert_eq!(f("abc").unwrap_err().code, -104);
        let v = |t| numeric(t, Quantity::Voltage);
        assert_eq!(v("500 MV"), Ok(Numeric::Value(0.5)));
        assert_eq!(
            v("13.68 VPP"),
            Ok(Numeric::Amplitude(13.68, AmplitudeUnit::Vpp))
        );
        assert_eq!(
            v("2 VRMS"),
            Ok(Numeric::Amplitude(2.0, AmplitudeUnit::Vrms))
        );
        assert_eq!(numeric("100 HZ", Quantity::Plain).unwrap_err().code, -138);
        assert_eq!(
            numeric("1 MOHM", Quantity::Resistance),
            Ok(Numeric::Value(1e6))
        );
    }

    #[test]
    fn the_error_queue_overflows_into_350_and_sets_event_bits() {
        let mut s = Status::new(4);
        for _ in 0..6 {
            s.push(ScpiError::new(-113, ""));
        }
        let replies: Vec<String> = (0..5).map(|_| s.pop_reply(true)).collect();
        assert_eq!(
            replies,
            [
                "-113,\"Undefined header\"",
                "-113,\"Undefined header\"",
                "-113,\"Undefined header\"",
                "-350,\"Queue overflow\"",
                "+0,\"No error\""
            ]
        );
        assert_eq!(s.common("*ESR?", &[], false).unwrap(), Some("32".into()));
        assert_eq!(s.common("*ESR?", &[], false).unwrap(), Some("0".into()));
    }

    #[test]
    fn numbers_are_written_as_each_vendor_writes_them() {
        assert_eq!(keysight_number(8160.0), "+8.16000000000000E+03");
        assert_eq!(keysight_number(9.9e37), "+9.90000000000000E+37");
        assert_eq!(keysight_number(-0.001), "-1.00000000000000E-03");
        assert_eq!(rigol_number(9.9e37), "9.900000E+37");
        assert_eq!(rigol_number(13.68), "1.368000E+01");
        assert_eq!(short_number(8160.0, 10), "8160");
        assert_eq!(short_number(1.0 / 8160.0, 6), "0.000122549");
        assert_eq!(short_number(-6.84, 10), "-6.84");
    }
}
