//! Hostile input through the real binary: what spreadsheets write (a byte-order mark,
//! semicolons and decimal commas), numbers at the edge of f64, binary files, duplicate and
//! constant columns, absurd configuration values and a taken address. Every message names the
//! place and what the value is, short.

mod common;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use common::{error, json, rfog, scratch};

/// A stepped-rate log, `time_s,rate_deg_s,output`: K = 800, F0 = 100, ±5 alternating noise,
/// 20 samples per step at 10 Hz; cells separated by `sep`, decimals written with `point`.
fn log(sep: &str, point: &str) -> String {
    let mut s = format!("time_s{sep}rate_deg_s{sep}output\n");
    for (k, rate) in [-20.0, -10.0, 0.0, 10.0, 20.0].iter().enumerate() {
        for i in 0..20 {
            let n = k * 20 + i;
            let noise = if i % 2 == 0 { 5.25 } else { -5.25 };
            let row = format!(
                "{}{sep}{rate}{sep}{}",
                n as f64 / 10.0,
                800.0 * rate + 100.0 + noise
            );
            writeln!(s, "{}", row.replace('.', point)).unwrap();
        }
    }
    s
}

/// `text` with its 1-based line `line` replaced.
fn with_line(text: &str, line: usize, replacement: &str) -> String {
    let mut lines: Vec<&str> = text.lines().collect();
    lines[line - 1] = replacement;
    lines.join("\n") + "\n"
}

fn write(dir: &Path, name: &str, bytes: impl AsRef<[u8]>) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

fn analyze_json(file: &Path) -> serde_json::Value {
    json(&rfog(&[
        "analyze",
        file.to_str().unwrap(),
        "--format",
        "json",
    ]))
}

fn analyze_error(file: &Path) -> String {
    error(&rfog(&["analyze", file.to_str().unwrap()]))
}

#[test]
fn a_byte_order_mark_is_not_part_of_the_first_name() {
    let dir = scratch("input_bom");
    let mut bytes = "\u{feff}".as_bytes().to_vec();
    bytes.extend(log(",", ".").as_bytes());
    let v = analyze_json(&write(&dir, "bom.csv", bytes));
    assert!(
        (v["scale_factor"].as_f64().unwrap() - 800.0).abs() < 1e-9,
        "{v}"
    );
    assert_eq!(v["data"]["layout"], "comma-separated");
}

#[test]
fn semicolon_files_with_decimal_commas_are_read_and_said_so() {
    let dir = scratch("input_semicolon");
    let file = write(&dir, "excel.csv", log(";", ","));
    let v = analyze_json(&file);
    assert!(
        (v["scale_factor"].as_f64().unwrap() - 800.0).abs() < 1e-9,
        "{v}"
    );
    assert!((v["bias"].as_f64().unwrap() - 100.0).abs() < 1e-9, "{v}");
    assert_eq!(v["data"]["layout"], "semicolon-separated");
    let out = rfog(&["analyze", file.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("rows 100 (semicolon-separated)"), "{text}");
    // A short row says which delimiter the file was read with.
    let broken = with_line(&log(";", ","), 3, "0,1,-20,-15905,25");
    let e = analyze_error(&write(&dir, "broken.csv", broken));
    assert!(
        e.contains("broken.csv:3: 1 fields, but the semicolon-separated header has 3"),
        "{e}"
    );
}

#[test]
fn huge_numbers_are_named_as_what_they_are() {
    let dir = scratch("input_huge");
    for (value, why) in [
        ("1e308", "1e308 is too large to analyse"),
        ("-1e308", "-1e308 is too large to analyse"),
        ("1e309", "`1e309` is beyond the range of a 64-bit float"),
    ] {
        let text = with_line(&log(",", "."), 5, &format!("0.3,-20,{value}"));
        let e = analyze_error(&write(&dir, "huge.csv", text));
        assert!(e.contains("huge.csv:5: column") && e.contains(why), "{e}");
        assert!(!e.contains("NaN") && !e.contains("not finite"), "{e}");
    }
    // The Allan deviation too.
    let mut text = String::from("time_s,output\n");
    for i in 0..100 {
        let v = if i == 7 {
            "-1e308".to_owned()
        } else {
            (i % 3).to_string()
        };
        writeln!(text, "{},{v}", i as f64 / 10.0).unwrap();
    }
    let f = write(&dir, "static.csv", text);
    let e = error(&rfog(&["allan", f.to_str().unwrap()]));
    assert!(
        e.contains("static.csv:9: column `output`: -1e308 is too large to analyse"),
        "{e}"
    );
}

/// The error of `rfog saw` (which reads the configuration) with the override `set`.
fn saw_error(set: &str) -> String {
    error(&rfog(&[
        "saw",
        "-c",
        "examples/paper.toml",
        "--rates",
        "10",
        "--set",
        set,
    ]))
}

#[test]
fn numbers_are_echoed_short() {
    // 1e300 must not come back as 301 digits.
    let e = saw_error("laser.power_w=-1e300");
    assert!(
        e.contains("laser.power_w = -1e300: must be a positive number"),
        "{e}"
    );
    assert!(e.len() < 200, "{e}");
    // A command-line value too.
    let dir = scratch("input_short");
    let f = write(&dir, "log.csv", log(",", ".").replace("time_s", "t"));
    let e = error(&rfog(&[
        "analyze",
        f.to_str().unwrap(),
        "--sample-rate-hz=-1e300",
    ]));
    assert!(
        e.contains("--sample-rate-hz -1e300: must be a positive number"),
        "{e}"
    );
}

#[test]
fn an_absurd_fiber_length_is_blamed_on_the_fiber_length() {
    let e = saw_error("coil.fiber_length_m=1e300");
    assert!(
        e.contains("coil.fiber_length_m = 1e300: must lie between 0.01 and 100000"),
        "{e}"
    );
    assert!(!e.contains("triangle_deviation_hz"), "{e}");
}

#[test]
fn a_binary_file_is_refused_at_once_with_a_short_message() {
    let dir = scratch("input_binary");
    // 2 GB of NUL bytes (sparse: nothing is written to disk).
    let path = dir.join("zeros.csv");
    std::fs::File::create(&path)
        .unwrap()
        .set_len(2 << 30)
        .unwrap();
    let started = std::time::Instant::now();
    let e = analyze_error(&path);
    assert!(
        e.contains("zeros.csv:1: byte 1 is NUL: a binary file, not a text log"),
        "{e}"
    );
    assert!(e.len() < 300, "{} bytes of message", e.len());
    assert!(started.elapsed().as_secs() < 5, "{:?}", started.elapsed());
    // One endless line of text: refused after 64 KiB, quoting 80 characters.
    let endless = write(&dir, "endless.csv", "7".repeat(10 << 20));
    let e = analyze_error(&endless);
    assert!(
        e.contains("endless.csv:1: line longer than 65536 bytes: not a text log"),
        "{e}"
    );
    assert!(e.contains(&format!("`{}…`", "7".repeat(80))), "{e}");
    assert!(e.len() < 300, "{} bytes of message", e.len());
    // A cell is quoted short too.
    let long_cell = with_line(&log(",", "."), 5, &format!("0.3,-20,{}", "x".repeat(5000)));
    let e = analyze_error(&write(&dir, "cell.csv", long_cell));
    assert!(
        e.contains(&format!("`{}…` is not a number", "x".repeat(80))),
        "{e}"
    );
    assert!(e.len() < 300, "{} bytes of message", e.len());
}

#[test]
fn duplicate_header_names_are_an_error_naming_them() {
    let dir = scratch("input_duplicates");
    let text = with_line(&log(",", "."), 1, "time_s,output,output");
    let e = analyze_error(&write(&dir, "twice.csv", text));
    assert!(
        e.contains(
            "twice.csv:1: the header names a column more than once: `output` (columns 2, 3)"
        ),
        "{e}"
    );
}

#[test]
fn a_constant_output_is_no_scale_factor() {
    let dir = scratch("input_constant");
    let mut text = String::from("time_s,rate_deg_s,output\n");
    for (k, rate) in [-20, -10, 0, 10, 20].iter().enumerate() {
        for i in 0..20 {
            writeln!(text, "{},{rate},1234", (k * 20 + i) as f64 / 10.0).unwrap();
        }
    }
    let e = analyze_error(&write(&dir, "constant.csv", &text));
    assert!(
        e.contains("constant.csv: the output does not change with rate: |K| = 0 per °/s is within the noise"),
        "{e}"
    );
    // Noise without any rate response: K is within the plateaus' noise, still no result.
    let mut noisy = String::from("time_s,rate_deg_s,output\n");
    let mut g = rfog_analysis::synthetic::Gaussian::new(5);
    for (k, rate) in [-20, -10, 0, 10, 20].iter().enumerate() {
        for i in 0..200 {
            writeln!(
                noisy,
                "{},{rate},{}",
                (k * 200 + i) as f64 / 10.0,
                50.0 * g.next()
            )
            .unwrap();
        }
    }
    let e = analyze_error(&write(&dir, "noise.csv", &noisy));
    assert!(e.contains("the output does not change with rate"), "{e}");
}

#[test]
fn a_taken_address_is_named() {
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let address = taken.local_addr().unwrap().to_string();
    let e = error(&rfog(&[
        "emulate",
        "sg",
        "-c",
        "examples/paper.toml",
        "--listen",
        &address,
    ]));
    assert!(
        e.contains(&format!("{address}: cannot listen: Address already in use")),
        "{e}"
    );
}
