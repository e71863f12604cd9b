//! `rfog allan` as a user runs it: the real binary on records the tests write.

mod common;

use std::fmt::Write as _;
use std::path::Path;

use common::{error, json, rfog, scratch, write_npy, write_npy_raw};
use rfog_analysis::synthetic::Gaussian;

fn allan(file: &Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["allan", file.to_str().unwrap(), "--format", "json"];
    args.extend(extra);
    json(&rfog(&args))
}

fn csv(y: &[f64], fs: f64) -> String {
    let mut s = String::from("time_s,output\n");
    for (i, v) in y.iter().enumerate() {
        writeln!(s, "{},{v}", i as f64 / fs).unwrap();
    }
    s
}

/// White rate noise of 0.01 °/s at 100 Hz: ARW 0.06 °/√h; the JSON has what the issue asks.
#[test]
fn white_noise_record_from_csv() {
    let dir = scratch("allan_csv");
    let y = Gaussian::new(21).white(50_000, 0.2, 0.01);
    let file = dir.join("static.csv");
    std::fs::write(&file, csv(&y, 100.0)).unwrap();
    let v = allan(&file, &[]);
    assert_eq!(v["kind"], "adev");
    let fs = v["sample_rate_hz"].as_f64().unwrap();
    assert!((fs - 100.0).abs() < 1e-9, "{fs}");
    for key in ["taus_s", "deviation", "edf", "ci_low", "ci_high"] {
        assert_eq!(v[key].as_array().unwrap().len(), 15, "{key}");
    }
    let arw = v["terms"]["angle_random_walk_deg_sqrt_h"]["value"]
        .as_f64()
        .unwrap();
    assert!((arw / 0.06 - 1.0).abs() < 0.05, "{arw}");
    let d0 = v["deviation"][0].as_f64().unwrap();
    assert!(v["ci_low"][0].as_f64().unwrap() < d0 && d0 < v["ci_high"][0].as_f64().unwrap());
}

/// The same record as .npy in counts: identical curve once scaled; other kinds and tau lists.
#[test]
fn npy_counts_and_kinds() {
    let dir = scratch("allan_npy");
    let y = Gaussian::new(22).white(20_000, 0.2, 0.01);
    let deg = dir.join("deg.npy");
    write_npy(&deg, &y, 1);
    let counts: Vec<f64> = y.iter().map(|v| v * 141_526.0).collect();
    let cnt = dir.join("counts.npy");
    write_npy(&cnt, &counts, 1);
    let a = allan(&deg, &["--sample-rate-hz", "100"]);
    let b = allan(
        &cnt,
        &[
            "--sample-rate-hz",
            "100",
            "--units",
            "counts",
            "--scale-factor",
            "141526",
        ],
    );
    for (x, y) in a["deviation"]
        .as_array()
        .unwrap()
        .iter()
        .zip(b["deviation"].as_array().unwrap())
    {
        let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
        assert!((x - y).abs() / x < 1e-12, "{x} {y}");
    }
    // The streamed .npy and the in-memory text path agree.
    let text = dir.join("deg.csv");
    std::fs::write(&text, csv(&y, 100.0)).unwrap();
    let c = allan(&text, &["--sample-rate-hz", "100"]);
    assert_eq!(a["deviation"], c["deviation"]);
    assert_eq!(a["edf"], c["edf"]);
    let h = allan(
        &deg,
        &[
            "--sample-rate-hz",
            "100",
            "--kind",
            "hdev",
            "--taus",
            "decade",
        ],
    );
    assert_eq!(h["kind"], "hdev");
    assert_eq!(h["taus_s"][3], 0.1);
    assert_eq!(h["terms_from"], "adev");
    let t = allan(
        &deg,
        &[
            "--sample-rate-hz",
            "100",
            "--kind",
            "tdev",
            "--taus",
            "0.1,1",
        ],
    );
    assert_eq!(t["deviation_unit"], "deg");
    assert_eq!(t["m"], serde_json::json!([10, 100]));
    let h = allan(
        &deg,
        &[
            "--sample-rate-hz",
            "100",
            "--kind",
            "totdev",
            "--taus",
            "log:5",
        ],
    );
    assert_eq!(h["taus_s"][1], 0.02);
}

#[test]
fn each_defect_has_its_message() {
    let dir = scratch("allan_defects");
    let y = Gaussian::new(23).white(1000, 0.0, 1.0);
    let run = |name: &str, text: &str, extra: &[&str]| {
        let f = dir.join(name);
        std::fs::write(&f, text).unwrap();
        let mut args = vec!["allan", f.to_str().unwrap()];
        args.extend(extra);
        (f.display().to_string(), error(&rfog(&args)))
    };
    let good = csv(&y, 10.0);
    // NaN: the Allan deviation needs every sample.
    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    lines[5] = "0.4,nan".into();
    let (f, e) = run("nan.csv", &lines.join("\n"), &[]);
    assert!(
        e.contains(&format!(
            "{f}:6: column `output`: NaN is not a number: the Allan deviation needs every sample"
        )),
        "{e}"
    );
    // A gap in time.
    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    lines.remove(300);
    let (f, e) = run("gap.csv", &lines.join("\n"), &[]);
    assert!(
        e.contains(&format!(
            "{f}:301: column `time_s`: gap of 0.200000 s after 29.8 s"
        )),
        "{e}"
    );
    assert!(e.contains("evenly sampled"), "{e}");
    // Time going backwards.
    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    lines[9] = lines[9].replacen("0.8,", "0.6,", 1);
    let (f, e) = run("back.csv", &lines.join("\n"), &[]);
    assert!(
        e.contains(&format!(
            "{f}:10: column `time_s`: time 0.6 s is not after 0.7 s"
        )),
        "{e}"
    );
    // A missing column.
    let (f, e) = run("col.csv", &good, &["--column", "rate"]);
    assert!(
        e.contains(&format!("{f}: no column `rate` (columns: time_s, output)")),
        "{e}"
    );
    // Not a number.
    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    lines[2] = "0.1,1e".into();
    let (f, e) = run("word.csv", &lines.join("\n"), &[]);
    assert!(
        e.contains(&format!("{f}:3: column 2 (`output`): `1e` is not a number")),
        "{e}"
    );
    // A tau the record cannot support; counts without a scale factor.
    let (_, e) = run("ok.csv", &good, &["--taus", "60"]);
    assert!(
        e.contains("tau = 60 s (m = 600) is outside 1..=499 samples for adev"),
        "{e}"
    );
    let (_, e) = run("ok.csv", &good, &["--units", "counts"]);
    assert!(e.contains("--units counts needs --scale-factor"), "{e}");
    // NaN inside a streamed .npy names its row; .npy needs a sample rate.
    let mut bad = y.clone();
    bad[700] = f64::NAN;
    let npy = dir.join("bad.npy");
    write_npy(&npy, &bad, 1);
    let e = error(&rfog(&[
        "allan",
        npy.to_str().unwrap(),
        "--sample-rate-hz",
        "10",
    ]));
    assert!(
        e.contains(&format!("{} row 701: NaN is not a number", npy.display())),
        "{e}"
    );
    // Past the first chunk read (1 MiB), a huge value too.
    let mut long: Vec<f64> = (0..140_000).map(|i| (i % 7) as f64).collect();
    long[139_000] = 1e300;
    let far = dir.join("far.npy");
    write_npy(&far, &long, 1);
    let e = error(&rfog(&[
        "allan",
        far.to_str().unwrap(),
        "--sample-rate-hz",
        "10",
    ]));
    assert!(
        e.contains(&format!("{} row 139001: 1e300 is too large", far.display())),
        "{e}"
    );
    let e = error(&rfog(&["allan", npy.to_str().unwrap()]));
    assert!(e.contains("a .npy file needs --sample-rate-hz"), "{e}");
    let short = dir.join("short.npy");
    write_npy(&short, &[1.0], 1);
    let e = error(&rfog(&[
        "allan",
        short.to_str().unwrap(),
        "--sample-rate-hz",
        "10",
    ]));
    assert!(e.contains("1 samples: need at least 2"), "{e}");
    std::fs::write(dir.join("junk.npy"), b"not numpy").unwrap();
    let junk = dir.join("junk.npy");
    let e = error(&rfog(&[
        "allan",
        junk.to_str().unwrap(),
        "--sample-rate-hz",
        "10",
    ]));
    assert!(e.contains("not a .npy file"), "{e}");
}

#[test]
fn malformed_npy_headers_are_errors_not_panics() {
    let dir = scratch("allan-bad-npy");
    for (name, dict, want) in [
        (
            "empty-descr.npy",
            "{'descr': '', 'fortran_order': False, 'shape': (10,), }",
            "not supported",
        ),
        (
            "huge.npy",
            "{'descr': '<f8', 'fortran_order': False, 'shape': (100000000000000000,), }",
            "needs",
        ),
        (
            "overflow.npy",
            "{'descr': '<f8', 'fortran_order': False, 'shape': (4611686018427387904, 4), }",
            "too large",
        ),
    ] {
        let path = dir.join(name);
        write_npy_raw(&path, dict, &[0; 80]);
        let out = rfog(&["allan", path.to_str().unwrap(), "--sample-rate-hz", "100"]);
        let err = error(&out);
        assert!(err.contains(name) && err.contains(want), "{name}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}
