//! The frame presets in examples/frames decode frames built byte by byte from the vendors'
//! documented layouts, with the CRC computed here straight from the `crc` crate.

use std::path::PathBuf;

use rfog_station::frame::{FrameDecoder, FrameSpec};

fn preset(name: &str) -> FrameSpec {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples/frames")
        .join(name);
    let text = std::fs::read_to_string(&path).unwrap();
    let spec: FrameSpec = toml::from_str(&text).unwrap_or_else(|e| panic!("{name}: {e}"));
    spec.validate().unwrap();
    spec
}

const MPEG2: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_MPEG_2);

/// A KVH DSP-1750 message: header, three f32 rates, three f32 accelerations, status, sequence,
/// i16 temperature, CRC-32 (non-reflected, init all ones) over everything before it.
fn kvh_message(rate_x: f32, sequence: u8) -> Vec<u8> {
    let mut m = vec![0xFE, 0x81, 0xFF, 0x55];
    for v in [rate_x, -0.5, 0.25, 0.0, 0.0, 1.0f32] {
        m.extend_from_slice(&v.to_be_bytes());
    }
    m.push(0x77); // status: every sensor valid
    m.push(sequence);
    m.extend_from_slice(&31i16.to_be_bytes());
    let crc = MPEG2.checksum(&m);
    m.extend_from_slice(&crc.to_be_bytes());
    assert_eq!(m.len(), 36);
    m
}

#[test]
fn kvh_dsp1750_sequence_wraps_at_128_without_missing_samples() {
    let mut d = FrameDecoder::new(preset("kvh-dsp1750.toml")).unwrap();
    // 300 messages: the sequence number runs 0..127 twice and then some.
    for n in 0..300u32 {
        d.push(&kvh_message(n as f32 * 0.01, (n % 128) as u8));
    }
    let mut outputs = Vec::new();
    while let Some(f) = d.next_frame() {
        assert_eq!(f.missing_before, 0, "{f:?}");
        outputs.push(f.output);
    }
    assert_eq!(outputs.len(), 300);
    assert!((outputs[150] - 1.5).abs() < 1e-6, "{}", outputs[150]);
    let s = d.stats();
    assert_eq!(
        (s.missing_samples, s.sequence_gaps, s.checksum_errors),
        (0, 0, 0)
    );

    // A lost message across the wrap is one missing sample, not 128.
    let mut d = FrameDecoder::new(preset("kvh-dsp1750.toml")).unwrap();
    for seq in [126u8, 127, 1, 2] {
        d.push(&kvh_message(0.0, seq));
    }
    while d.next_frame().is_some() {}
    assert_eq!(d.stats().missing_samples, 1);

    // zlib's CRC-32 (what the frame used to be checked with) is refused.
    let mut bad = kvh_message(1.0, 0);
    let zlib = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(&bad[..32]);
    bad[32..].copy_from_slice(&zlib.to_be_bytes());
    let mut d = FrameDecoder::new(preset("kvh-dsp1750.toml")).unwrap();
    d.push(&bad);
    assert!(d.next_frame().is_none());
    assert_eq!(d.stats().checksum_errors, 1);
}

fn i24_be(v: i32) -> [u8; 3] {
    let b = v.to_be_bytes();
    [b[1], b[2], b[3]]
}

/// A STIM300 0x93 datagram; the CRC is over the 34 bytes padded with two zero bytes.
fn stim_datagram(gyro_x_lsb: i32, counter: u8) -> Vec<u8> {
    let mut m = vec![0x93];
    for v in [gyro_x_lsb, -16_384, 1] {
        m.extend_from_slice(&i24_be(v));
    }
    m.push(0); // gyro status
    for _ in 0..3 {
        m.extend_from_slice(&i24_be(1 << 20)); // 1 g
    }
    m.push(0);
    for _ in 0..3 {
        m.extend_from_slice(&i24_be(0));
    }
    m.push(0);
    m.push(counter);
    m.extend_from_slice(&500u16.to_be_bytes());
    assert_eq!(m.len(), 34);
    let mut padded = m.clone();
    padded.extend_from_slice(&[0, 0]);
    let crc = MPEG2.checksum(&padded);
    m.extend_from_slice(&crc.to_be_bytes());
    m
}

#[test]
fn stim300_crc_covers_the_padded_datagram_and_rates_scale_by_2_pow_minus_14() {
    let spec = preset("stim300.toml");
    let mut d = FrameDecoder::new(spec.clone()).unwrap();
    // 10 °/s is 163 840 LSB; -400 °/s is the range's end.
    for (n, lsb) in [(254u8, 163_840), (255, -6_553_600), (0, 1)] {
        d.push(&stim_datagram(lsb, n));
    }
    let f: Vec<_> = std::iter::from_fn(|| d.next_frame()).collect();
    assert_eq!(f.len(), 3, "{:?}", d.stats());
    assert!((f[0].output - 10.0).abs() < 1e-12);
    assert!((f[1].output + 400.0).abs() < 1e-12);
    assert_eq!(d.stats().missing_samples, 0);

    // The same CRC over the unpadded 34 bytes is refused: the padding is part of the check.
    let mut unpadded = stim_datagram(5, 1);
    let crc = MPEG2.checksum(&unpadded[..34]);
    unpadded[34..].copy_from_slice(&crc.to_be_bytes());
    d.push(&unpadded);
    assert!(d.next_frame().is_none());
    assert!(d.stats().checksum_errors >= 1);
}

#[test]
fn the_paper_dsp_preset_is_the_emulator_frame() {
    let spec = preset("rfog-dsp.toml");
    assert_eq!(spec, FrameSpec::rfog_default());
    // Built by hand: AA 55, counter 3, output -1000, 25.0 °C, sum8 of bytes 2..14.
    let mut m = vec![0xAA, 0x55];
    m.extend_from_slice(&3u32.to_le_bytes());
    m.extend_from_slice(&(-1000i32).to_le_bytes());
    m.extend_from_slice(&25.0f32.to_le_bytes());
    m.push(m[2..].iter().fold(0u8, |a, &b| a.wrapping_add(b)));
    let mut d = FrameDecoder::new(spec).unwrap();
    d.push(&m);
    let f = d.next_frame().unwrap();
    assert_eq!((f.counter, f.output), (Some(3), -1000.0));
}
