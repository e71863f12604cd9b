//! Declarative gyro frames: sync bytes, fixed length, typed fields with endianness and scale, and
//! a checksum. The decoder resynchronizes by dropping a byte after a bad frame and counts
//! checksum errors, resyncs and sequence gaps; the encoder (for emulators) writes the same frames.

use serde::{Deserialize, Serialize};

use rfog_run::LinkStats;

use crate::error::StationError;

/// Byte order of a field or checksum.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Endian {
    /// Least significant byte first.
    #[default]
    Little,
    /// Most significant byte first.
    Big,
}

/// Binary type of a field.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FieldType {
    U8,
    I8,
    U16,
    I16,
    U24,
    I24,
    U32,
    I32,
    U64,
    I64,
    F32,
    F64,
}

impl FieldType {
    /// Size in bytes.
    pub fn size(self) -> usize {
        match self {
            Self::U8 | Self::I8 => 1,
            Self::U16 | Self::I16 => 2,
            Self::U24 | Self::I24 => 3,
            Self::U32 | Self::I32 | Self::F32 => 4,
            Self::U64 | Self::I64 | Self::F64 => 8,
        }
    }

    fn is_signed(self) -> bool {
        matches!(
            self,
            Self::I8 | Self::I16 | Self::I24 | Self::I32 | Self::I64
        )
    }

    fn is_float(self) -> bool {
        matches!(self, Self::F32 | Self::F64)
    }
}

/// One field of a frame: raw value times `scale` is the engineering value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FieldSpec {
    /// Field name (`output_field` and `counter_field` refer to it).
    pub name: String,
    /// Byte offset from the start of the frame (the first sync byte).
    pub offset: usize,
    /// Binary type.
    #[serde(rename = "type")]
    pub kind: FieldType,
    /// Byte order.
    #[serde(default)]
    pub endian: Endian,
    /// Engineering value per raw unit.
    #[serde(default = "unit_scale")]
    pub scale: f64,
}

fn unit_scale() -> f64 {
    1.0
}

/// Checksum algorithms.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ChecksumKind {
    /// Sum of bytes modulo 256.
    Sum8,
    /// XOR of bytes.
    Xor8,
    /// Sum of bytes modulo 65536, stored as 16 bits.
    Sum16,
    /// CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF).
    Crc16Ccitt,
    /// CRC-16/MODBUS (poly 0x8005 reflected, init 0xFFFF).
    Crc16Modbus,
    /// CRC-32 (IEEE 802.3, as zlib).
    Crc32,
}

impl ChecksumKind {
    fn size(self) -> usize {
        match self {
            Self::Sum8 | Self::Xor8 => 1,
            Self::Sum16 | Self::Crc16Ccitt | Self::Crc16Modbus => 2,
            Self::Crc32 => 4,
        }
    }

    fn compute(self, bytes: &[u8]) -> u64 {
        match self {
            Self::Sum8 => u64::from(bytes.iter().fold(0u8, |a, &b| a.wrapping_add(b))),
            Self::Xor8 => u64::from(bytes.iter().fold(0u8, |a, &b| a ^ b)),
            Self::Sum16 => u64::from(
                bytes
                    .iter()
                    .fold(0u16, |a, &b| a.wrapping_add(u16::from(b))),
            ),
            Self::Crc16Ccitt => {
                u64::from(crc::Crc::<u16>::new(&crc::CRC_16_IBM_3740).checksum(bytes))
            }
            Self::Crc16Modbus => {
                u64::from(crc::Crc::<u16>::new(&crc::CRC_16_MODBUS).checksum(bytes))
            }
            Self::Crc32 => u64::from(crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(bytes)),
        }
    }
}

/// Where the checksum sits and what it covers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChecksumSpec {
    /// Algorithm.
    pub kind: ChecksumKind,
    /// Offset of the checksum in the frame.
    pub offset: usize,
    /// First covered byte; default: the first byte after the sync.
    #[serde(default)]
    pub from: Option<usize>,
    /// One past the last covered byte; default: the checksum's offset.
    #[serde(default)]
    pub to: Option<usize>,
    /// Byte order of a multi-byte checksum.
    #[serde(default)]
    pub endian: Endian,
}

/// A gyro's frame format.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameSpec {
    /// Sync bytes that start every frame.
    pub sync: Vec<u8>,
    /// Total frame length in bytes, sync and checksum included.
    pub length: usize,
    /// Fields.
    pub fields: Vec<FieldSpec>,
    /// Checksum, if the frame has one.
    #[serde(default)]
    pub checksum: Option<ChecksumSpec>,
    /// Name of the field holding the rate output.
    pub output_field: String,
    /// Name of the field holding the gyro's sample counter, if any.
    #[serde(default)]
    pub counter_field: Option<String>,
}

impl FrameSpec {
    /// The frame used by our gyro emulator: `AA 55`, u32 counter, i32 output counts, f32 spare
    /// (temperature), sum8 over bytes 2..14, 15 bytes.
    pub fn rfog_default() -> Self {
        let field = |name: &str, offset, kind| FieldSpec {
            name: name.into(),
            offset,
            kind,
            endian: Endian::Little,
            scale: 1.0,
        };
        FrameSpec {
            sync: vec![0xAA, 0x55],
            length: 15,
            fields: vec![
                field("counter", 2, FieldType::U32),
                field("output", 6, FieldType::I32),
                field("temperature_c", 10, FieldType::F32),
            ],
            checksum: Some(ChecksumSpec {
                kind: ChecksumKind::Sum8,
                offset: 14,
                from: None,
                to: None,
                endian: Endian::Little,
            }),
            output_field: "output".into(),
            counter_field: Some("counter".into()),
        }
    }

    /// Checks that every part lies inside the frame and every named field exists.
    pub fn validate(&self) -> Result<(), StationError> {
        let bad = |m: String| Err(StationError::FrameSpec(m));
        if self.sync.is_empty() {
            return bad("sync must have at least one byte".into());
        }
        if self.length <= self.sync.len() {
            return bad(format!(
                "length {} leaves no room after {} sync bytes",
                self.length,
                self.sync.len()
            ));
        }
        for f in &self.fields {
            if f.offset < self.sync.len() || f.offset + f.kind.size() > self.length {
                return bad(format!(
                    "field `{}` at offset {} ({} bytes) lies outside the payload (bytes {}..{})",
                    f.name,
                    f.offset,
                    f.kind.size(),
                    self.sync.len(),
                    self.length
                ));
            }
            if !(f.scale.is_finite() && f.scale != 0.0) {
                return bad(format!(
                    "field `{}`: scale must be a non-zero number",
                    f.name
                ));
            }
        }
        if let Some(c) = &self.checksum {
            let (from, to) = self.checksum_range(c);
            if c.offset + c.kind.size() > self.length || from >= to || to > self.length {
                return bad(format!(
                    "checksum at offset {} over bytes {from}..{to} does not fit a {}-byte frame",
                    c.offset, self.length
                ));
            }
        }
        if self.field(&self.output_field).is_none() {
            return bad(format!(
                "output_field `{}` is not among the fields",
                self.output_field
            ));
        }
        if let Some(name) = &self.counter_field {
            match self.field(name) {
                None => return bad(format!("counter_field `{name}` is not among the fields")),
                Some(f) if f.kind.is_float() => {
                    return bad(format!("counter_field `{name}` must be an integer type"))
                }
                Some(_) => {}
            }
        }
        Ok(())
    }

    fn field(&self, name: &str) -> Option<&FieldSpec> {
        self.fields.iter().find(|f| f.name == name)
    }

    fn checksum_range(&self, c: &ChecksumSpec) -> (usize, usize) {
        (c.from.unwrap_or(self.sync.len()), c.to.unwrap_or(c.offset))
    }

    /// Encodes one frame; fields not named in `values` are zero. Values are engineering values
    /// (divided by the scale and rounded for integer fields, saturating at the type's range).
    pub fn encode(&self, values: &[(&str, f64)]) -> Vec<u8> {
        let mut frame = vec![0u8; self.length];
        frame[..self.sync.len()].copy_from_slice(&self.sync);
        for f in &self.fields {
            let value = values
                .iter()
                .find(|(n, _)| *n == f.name)
                .map_or(0.0, |(_, v)| *v)
                / f.scale;
            write_field(
                &mut frame[f.offset..f.offset + f.kind.size()],
                f.kind,
                f.endian,
                value,
            );
        }
        if let Some(c) = &self.checksum {
            let (from, to) = self.checksum_range(c);
            let sum = c.kind.compute(&frame[from..to]);
            write_uint(
                &mut frame[c.offset..c.offset + c.kind.size()],
                c.endian,
                sum,
            );
        }
        frame
    }
}

fn write_uint(dst: &mut [u8], endian: Endian, value: u64) {
    let bytes = value.to_le_bytes();
    let n = dst.len();
    for (i, d) in dst.iter_mut().enumerate() {
        *d = match endian {
            Endian::Little => bytes[i],
            Endian::Big => bytes[n - 1 - i],
        };
    }
}

fn read_uint(src: &[u8], endian: Endian) -> u64 {
    let n = src.len();
    (0..n).fold(0u64, |acc, i| {
        let b = match endian {
            Endian::Little => src[n - 1 - i],
            Endian::Big => src[i],
        };
        (acc << 8) | u64::from(b)
    })
}

fn write_field(dst: &mut [u8], kind: FieldType, endian: Endian, value: f64) {
    let bits = 8 * kind.size() as u32;
    let raw = match kind {
        FieldType::F32 => u64::from((value as f32).to_bits()),
        FieldType::F64 => value.to_bits(),
        _ if kind.is_signed() => {
            let max = ((1u64 << (bits - 1)) - 1) as f64;
            let v = value.round().clamp(-max - 1.0, max) as i64;
            (v as u64) & mask(bits)
        }
        _ => {
            let v = value.round().clamp(0.0, mask(bits) as f64) as u64;
            v & mask(bits)
        }
    };
    write_uint(dst, endian, raw);
}

fn read_field(src: &[u8], kind: FieldType, endian: Endian) -> f64 {
    let raw = read_uint(src, endian);
    let bits = 8 * kind.size() as u32;
    match kind {
        FieldType::F32 => f64::from(f32::from_bits(raw as u32)),
        FieldType::F64 => f64::from_bits(raw),
        _ if kind.is_signed() => {
            let shift = 64 - bits;
            (((raw << shift) as i64) >> shift) as f64
        }
        _ => raw as f64,
    }
}

fn mask(bits: u32) -> u64 {
    if bits >= 64 {
        u64::MAX
    } else {
        (1u64 << bits) - 1
    }
}

/// One decoded frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DecodedFrame {
    /// The gyro's sample counter, if the frame has one.
    pub counter: Option<u64>,
    /// Rate output, engineering units.
    pub output: f64,
    /// Samples missing just before this one (counter jump - 1).
    pub missing_before: u64,
}

/// Streaming decoder for one frame spec.
#[derive(Debug)]
pub struct FrameDecoder {
    spec: FrameSpec,
    output: FieldSpec,
    counter: Option<FieldSpec>,
    buffer: Vec<u8>,
    start: usize,
    last_counter: Option<u64>,
    stats: LinkStats,
}

impl FrameDecoder {
    /// A decoder for a validated spec.
    pub fn new(spec: FrameSpec) -> Result<Self, StationError> {
        spec.validate()?;
        let output = spec.field(&spec.output_field).cloned().expect("validated");
        let counter = spec
            .counter_field
            .as_deref()
            .and_then(|n| spec.field(n))
            .cloned();
        Ok(Self {
            spec,
            output,
            counter,
            buffer: Vec::with_capacity(4096),
            start: 0,
            last_counter: None,
            stats: LinkStats::default(),
        })
    }

    /// Appends received bytes.
    pub fn push(&mut self, bytes: &[u8]) {
        if self.start > 0 && self.start * 2 >= self.buffer.len() {
            self.buffer.drain(..self.start);
            self.start = 0;
        }
        self.buffer.extend_from_slice(bytes);
    }

    /// The next valid frame in the buffered bytes, if a whole one has arrived.
    pub fn next_frame(&mut self) -> Option<DecodedFrame> {
        let n = self.spec.length;
        let sync = self.spec.sync.len();
        while self.buffer.len() - self.start >= n {
            let frame = &self.buffer[self.start..self.start + n];
            if frame[..sync] != self.spec.sync[..] {
                self.start += 1;
                self.stats.bytes_dropped += 1;
                continue;
            }
            if let Some(c) = &self.spec.checksum {
                let (from, to) = self.spec.checksum_range(c);
                let want = c.kind.compute(&frame[from..to]);
                let got = read_uint(&frame[c.offset..c.offset + c.kind.size()], c.endian);
                if want != got {
                    self.stats.checksum_errors += 1;
                    self.stats.bytes_dropped += 1;
                    self.start += 1;
                    continue;
                }
            }
            let field = |f: &FieldSpec| {
                read_field(&frame[f.offset..f.offset + f.kind.size()], f.kind, f.endian)
            };
            let output = field(&self.output) * self.output.scale;
            // A signed counter's bit pattern, as the gyro counts it (masked below).
            let counter = self.counter.as_ref().map(|f| field(f) as i64 as u64);
            let mut missing_before = 0;
            if let (Some(now), Some(f)) = (counter, &self.counter) {
                if let Some(last) = self.last_counter {
                    let bits = 8 * f.kind.size() as u32;
                    missing_before = now.wrapping_sub(last).wrapping_sub(1) & mask(bits);
                    if missing_before > 0 {
                        self.stats.sequence_gaps += 1;
                        self.stats.missing_samples += missing_before;
                    }
                }
                self.last_counter = Some(now);
            }
            self.start += n;
            self.stats.frames += 1;
            return Some(DecodedFrame {
                counter,
                output,
                missing_before,
            });
        }
        None
    }

    /// Statistics so far.
    pub fn stats(&self) -> LinkStats {
        self.stats
    }

    /// The spec this decoder reads.
    pub fn spec(&self) -> &FrameSpec {
        &self.spec
    }
}

#[cfg(test)]
mod tests;
