//! `rfog analyze` as a user runs it: the real binary on logs the tests write.

mod common;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use common::{error, json, rfog, scratch, write_npy};
use rfog_analysis::synthetic::Gaussian;

const RATES: [f64; 11] = [
    -50.0, -40.0, -30.0, -20.0, -10.0, 0.0, 10.0, 20.0, 30.0, 40.0, 50.0,
];
/// Samples per step at 10 Hz; the first 6 carry a settling transient (dropped by a settle time
/// of 0.55 s, which leaves 34: the alternating noise then averages to zero).
const PER_STEP: usize = 40;

/// One row per sample: (time_s, rate_deg_s, output, step), output = K·Ω + F0 + bump(Ω),
/// ±50 alternating noise, and a +1e5 transient during the first 0.6 s of each step.
fn rows(k: f64, bump: impl Fn(f64) -> f64) -> Vec<(f64, f64, f64, usize)> {
    let mut out = Vec::new();
    for (s, &rate) in RATES.iter().enumerate() {
        for i in 0..PER_STEP {
            let n = out.len();
            let noise = if i % 2 == 0 { 50.0 } else { -50.0 };
            let transient = if i < 6 { 1e5 } else { 0.0 };
            let f = k * rate + 100.0 + bump(rate) + noise + transient;
            out.push((n as f64 / 10.0, rate, f, s));
        }
    }
    out
}

fn csv(rows: &[(f64, f64, f64, usize)]) -> String {
    let mut s = String::from("time_s,rate_deg_s,output,step\n");
    for (t, r, f, st) in rows {
        writeln!(s, "{t},{r},{f},{st}").unwrap();
    }
    s
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn analyze(file: &Path, extra: &[&str]) -> serde_json::Value {
    let f = file.to_str().unwrap();
    let mut args = vec!["analyze", f, "--settle-s", "0.55", "--format", "json"];
    args.extend(extra);
    json(&rfog(&args))
}

/// A bump δ at Ω = 0 only: the slope is untouched, the intercept moves by δ/11, and eq. (10)
/// gives δ·(10/11)/|F_m| with F_m the output at +50 °/s.
#[test]
fn known_line_and_nonlinearity() {
    let dir = scratch("known_line");
    let k = 141_526.0;
    let delta = 1000.0;
    let file = write(
        &dir,
        "run.csv",
        &csv(&rows(k, |r| if r == 0.0 { delta } else { 0.0 })),
    );
    let v = analyze(&file, &[]);
    let sf = v["scale_factor"].as_f64().unwrap();
    assert!((sf - k).abs() < 1e-6, "{sf}");
    let f0 = v["bias"].as_f64().unwrap();
    assert!((f0 - (100.0 + delta / 11.0)).abs() < 1e-6, "{f0}");
    let f_m = k * 50.0 + 100.0;
    let nl = v["nonlinearity"].as_f64().unwrap();
    assert!((nl - delta * 10.0 / 11.0 / f_m).abs() < 1e-12, "{nl}");
    assert!((v["nonlinearity_ppm"].as_f64().unwrap() - nl * 1e6).abs() < 1e-6);
    let points = v["points"].as_array().unwrap();
    assert_eq!(points.len(), 11);
    for p in points {
        assert_eq!(p["n"], 34, "the settle time drops 6 samples: {p}");
        assert!((p["std"].as_f64().unwrap() - 50.0 * (34.0f64 / 33.0).sqrt()).abs() < 1e-9);
        assert!(p["residual"].is_number() && p["rate_deg_s"].is_number() && p["mean"].is_number());
    }
    // K± over 0..±50 see the bump at their end: ∓δ·25/Sxx with Sxx = 1750, so
    // |K+ - K-|/K̄ = (2δ/70)/K.
    let asym = v["asymmetry"].as_f64().unwrap();
    assert!((asym - 2.0 * delta / 70.0 / k).abs() < 1e-12, "{asym}");
    assert_eq!(v["data"]["dropped_nan"], 0);
    assert_eq!(v["plateaus"].as_array().unwrap().len(), 11);
}

/// The paper's Table 2: three groups with K = 141005, 141612, 141961 average 141526.
#[test]
fn repeatability_over_groups_is_table_2() {
    let dir = scratch("table_2");
    let files: Vec<PathBuf> = [141_005.0, 141_612.0, 141_961.0]
        .iter()
        .enumerate()
        .map(|(i, &k)| write(&dir, &format!("g{i}.csv"), &csv(&rows(k, |_| 0.0))))
        .collect();
    let names: Vec<&str> = files.iter().map(|f| f.to_str().unwrap()).collect();
    let mut args = vec!["analyze", "--settle-s", "0.55", "--format", "json"];
    args.extend(&names);
    let v = json(&rfog(&args));
    assert_eq!(v["groups"].as_array().unwrap().len(), 3);
    let r = &v["repeatability"];
    assert!(
        (r["scale_factor_mean"].as_f64().unwrap() - 141_526.0).abs() < 1e-6,
        "{r}"
    );
    assert!((r["scale_factor_spread"].as_f64().unwrap() - 956.0).abs() < 1e-6);
    // The table form prints the same.
    let mut args = vec!["analyze", "--settle-s", "0.55"];
    args.extend(&names);
    let text = String::from_utf8(rfog(&args).stdout).unwrap();
    assert!(
        text.contains("repeatability over 3 groups: K̄ 141526.0000"),
        "{text}"
    );
}

/// Earth rate at 40° N moves the bias by K·Ω_E and nothing else.
#[test]
fn latitude_removes_earth_rate() {
    let dir = scratch("earth");
    let file = write(&dir, "run.csv", &csv(&rows(1000.0, |_| 0.0)));
    let plain = analyze(&file, &[]);
    let earth = analyze(&file, &["--latitude-deg", "40"]);
    let e = earth["earth_rate_deg_s"].as_f64().unwrap();
    assert!((e - 0.002_686).abs() < 1e-5, "{e}");
    let db = plain["bias"].as_f64().unwrap() - earth["bias"].as_f64().unwrap();
    assert!((db - 1000.0 * e).abs() < 1e-6, "{db}");
    assert_eq!(plain["scale_factor"], earth["scale_factor"]);
}

#[test]
fn whitespace_text_without_header_and_npy_columns() {
    let dir = scratch("formats");
    let r = rows(500.0, |_| 0.0);
    let mut text = String::from("# rate output, 10 Hz\n");
    for (_, rate, f, _) in &r {
        writeln!(text, "{rate}   {f}").unwrap();
    }
    let file = write(&dir, "log.txt", &text);
    let args = [
        "--sample-rate-hz",
        "10",
        "--rate-column",
        "1",
        "--output-column",
        "2",
    ];
    let v = analyze(&file, &args);
    assert!((v["scale_factor"].as_f64().unwrap() - 500.0).abs() < 1e-9);
    let flat: Vec<f64> = r.iter().flat_map(|(_, rate, f, _)| [*rate, *f]).collect();
    let npy = dir.join("log.npy");
    write_npy(&npy, &flat, 2);
    let w = analyze(&npy, &args);
    assert_eq!(v["scale_factor"], w["scale_factor"]);
    assert_eq!(v["points"], w["points"]);
}

/// NaN and empty cells: the rows are dropped and counted; the answer does not change.
#[test]
fn nan_rows_are_dropped_and_counted() {
    let dir = scratch("nan");
    let r = rows(800.0, |_| 0.0);
    let clean = analyze(&write(&dir, "clean.csv", &csv(&r)), &[]);
    let mut text = csv(&r);
    // Blank the output of two settled samples (an even and an odd one, so the alternating
    // noise stays balanced): one NaN, one empty.
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    for (line, col) in [(31, 2), (32, 2)] {
        let mut cells: Vec<String> = lines[line].split(',').map(String::from).collect();
        cells[col] = if line % 2 == 0 {
            "NaN".into()
        } else {
            String::new()
        };
        lines[line] = cells.join(",");
    }
    text = lines.join("\n");
    let path = write(&dir, "nan.csv", &text);
    let v = analyze(&path, &[]);
    assert_eq!(v["data"]["dropped_nan"], 2);
    let out = rfog(&["analyze", path.to_str().unwrap(), "--format", "csv"]);
    let note = String::from_utf8_lossy(&out.stderr);
    assert!(
        note.contains(&format!(
            "note: {}: 2 rows dropped for a NaN or empty cell in a used column (first: {}:32)",
            path.display(),
            path.display()
        )),
        "{note}"
    );
    assert_eq!(v["points"][0]["n"], 32);
    let (a, b) = (
        clean["scale_factor"].as_f64().unwrap(),
        v["scale_factor"].as_f64().unwrap(),
    );
    assert!((a - b).abs() < 1e-6, "{a} {b}");
}

/// A time gap is counted and kept; the plateau means are unaffected.
#[test]
fn gaps_are_counted() {
    let dir = scratch("gaps");
    let mut r = rows(800.0, |_| 0.0);
    for row in r.iter_mut().skip(100) {
        row.0 += 7.0;
    }
    let v = analyze(&write(&dir, "gap.csv", &csv(&r)), &[]);
    assert_eq!(v["data"]["gaps"], 1);
    assert!((v["data"]["gap_time_s"].as_f64().unwrap() - 7.0).abs() < 1e-9);
    assert!((v["scale_factor"].as_f64().unwrap() - 800.0).abs() < 1e-9);
}

#[test]
fn each_defect_has_its_message() {
    let dir = scratch("defects");
    let good = csv(&rows(800.0, |_| 0.0));
    let run = |name: &str, text: &str| {
        let f = write(&dir, name, text);
        let out = rfog(&["analyze", f.to_str().unwrap()]);
        (f.display().to_string(), error(&out))
    };
    // Missing column: named, with the columns there are.
    let (f, e) = run("missing.csv", &good.replacen("output", "out", 1));
    assert!(
        e.contains(&format!(
            "{f}: no column `output` (columns: time_s, rate_deg_s, out, step)"
        )),
        "{e}"
    );
    // Not a number: file, line and column.
    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    lines[7] = "0.6,-50,12.x,0".into();
    let (f, e) = run("word.csv", &lines.join("\n"));
    assert!(
        e.contains(&format!(
            "{f}:8: column 3 (`output`): `12.x` is not a number"
        )),
        "{e}"
    );
    // Non-monotonic time: both lines named.
    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    lines[10] = lines[10].replacen("0.9,", "0.7,", 1);
    let (f, e) = run("time.csv", &lines.join("\n"));
    assert!(
        e.contains(&format!(
            "{f}:11: column `time_s`: time 0.7 s is not after 0.8 s of line 10"
        )),
        "{e}"
    );
    // A short row.
    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    lines[3] = "0.2,-50,1".into();
    let (f, e) = run("short.csv", &lines.join("\n"));
    assert!(
        e.contains(&format!(
            "{f}:4: 3 fields, but the comma-separated header has 4"
        )),
        "{e}"
    );
    // No time column and no sample rate.
    let (f, e) = run("notime.csv", &good.replacen("time_s", "t", 1));
    assert!(
        e.contains(&format!("{f}: no column `time_s`")) && e.contains("--sample-rate-hz"),
        "{e}"
    );
    // A rate that changes inside a numbered step.
    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    lines[20] = lines[20].replacen(",-50,", ",-49,", 1);
    let (f, e) = run("rate.csv", &lines.join("\n"));
    assert!(
        e.contains(&format!(
            "{f}:21: column `rate_deg_s`: commanded rate changes within a step (-50 then -49)"
        )),
        "{e}"
    );
}

/// No rate column: plateaus are found in the output and take --rates in order.
#[test]
fn plateaus_detected_without_rate_column() {
    let dir = scratch("detect");
    let k = 2000.0;
    let mut g = Gaussian::new(31);
    let mut text = String::from("time_s,output\n");
    for (s, &rate) in RATES.iter().enumerate() {
        for i in 0..200 {
            let t = (s * 200 + i) as f64 / 10.0;
            let transient = if i < 10 {
                3e4 * (1.0 - i as f64 / 10.0)
            } else {
                0.0
            };
            writeln!(text, "{t},{}", k * rate + 7.0 + transient + 5.0 * g.next()).unwrap();
        }
    }
    let file = write(&dir, "out.csv", &text);
    let f = file.to_str().unwrap();
    let rates = "-50,-40,-30,-20,-10,0,10,20,30,40,50";
    let v = json(&rfog(&[
        "analyze",
        f,
        "--rates",
        rates,
        "--min-plateau-s",
        "8",
        "--format",
        "json",
    ]));
    let sf = v["scale_factor"].as_f64().unwrap();
    assert!((sf / k - 1.0).abs() < 1e-4, "{sf}");
    assert_eq!(v["points"].as_array().unwrap().len(), 11);
    // Every plateau lies inside its 20 s step, after the transient.
    for (i, p) in v["plateaus"].as_array().unwrap().iter().enumerate() {
        let first = p["first_line"].as_u64().unwrap() as usize;
        assert!(first >= 2 + i * 200 + 10, "{i}: {p}");
        assert!(p["n"].as_u64().unwrap() >= 150, "{i}: {p}");
    }
    let e = error(&rfog(&["analyze", f, "--rates", "-50,50"]));
    assert!(
        e.contains(&format!(
            "{f}: found 11 plateaus (starting at lines 37, 237, "
        )) && e.contains("but --rates gives 2"),
        "{e}"
    );
    let e = error(&rfog(&["analyze", f]));
    assert!(
        e.contains("no column `rate_deg_s`") && e.contains("--rates to detect the plateaus"),
        "{e}"
    );
}
