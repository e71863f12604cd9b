//! `rfog history` as a user runs it: the real binary on a database filled through
//! `rfog-history`, as `rfog test` fills it.

use std::path::Path;
use std::process::{Command, Output};

use rfog_history::{History, MethodResult, NewRun, Point, RunStatus};

fn rfog(args: &[&str], xdg_data_home: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rfog"))
        .args(args)
        .env("XDG_DATA_HOME", xdg_data_home)
        .output()
        .unwrap()
}

fn stdout(out: &Output) -> String {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout.clone()).unwrap()
}

fn average(method: &str, k: f64, nl: f64) -> MethodResult {
    MethodResult {
        method: method.into(),
        group_index: None,
        scale_factor_per_deg_s: k,
        scale_factor_uncertainty_per_deg_s: Some(20.0),
        bias_output: Some(40.0),
        bias_deg_h: Some(1.02),
        nonlinearity_fraction: nl,
        nonlinearity_full_scale_ppm: None,
        asymmetry_fraction: Some(2e-4),
        repeatability_ppm: Some(3000.0),
    }
}

/// Two completed runs of SN-1 (Table 2's averages, then a slightly different K) and a failed
/// run of SN-2.
fn fill(db: &Path) {
    let mut h = History::open(db).unwrap();
    let runs = [
        ("run-a", "SN-1", 141_526.0, RunStatus::Completed),
        ("run-b", "SN-1", 141_540.0, RunStatus::Completed),
        ("run-c", "SN-2", 0.0, RunStatus::Failed),
    ];
    for (uid, serial, k, status) in runs {
        let id = h
            .begin_run(&NewRun {
                run_uid: uid.into(),
                gyro_serial: serial.into(),
                ..NewRun::default()
            })
            .unwrap();
        let point = Point {
            method: "equivalent".into(),
            group_index: 1,
            step_index: 0,
            rate_deg_s: 10.0,
            sample_count: 100,
            mean_output: k * 10.0,
            std_output: 300.0,
        };
        h.add_points(id, &[point]).unwrap();
        let (results, message) = if status == RunStatus::Completed {
            let r = vec![
                average("equivalent", k, 0.0026),
                average("turntable", k * 1.0078, 0.0042),
            ];
            (r, None)
        } else {
            (Vec::new(), Some("rate table stalled"))
        };
        h.finish_run(id, status, message, &results).unwrap();
    }
}

#[test]
fn lists_both_runs_with_their_results_and_the_trend() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("h.sqlite");
    fill(&db);
    let db_arg = db.to_str().unwrap();

    let v: serde_json::Value = serde_json::from_str(&stdout(&rfog(
        &[
            "history", "--db", db_arg, "--serial", "SN-1", "--format", "json",
        ],
        dir.path(),
    )))
    .unwrap();
    let runs = v["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 2);
    assert_eq!(runs[0]["run_uid"], "run-a");
    assert_eq!(runs[1]["run_uid"], "run-b");
    assert_eq!(runs[0]["status"], "completed");
    assert_eq!(runs[0]["results"][0]["scale_factor_per_deg_s"], 141_526.0);
    let trends = v["trends"].as_array().unwrap();
    assert_eq!(trends.len(), 2);
    let change = trends[0]["scale_factor_change_ppm"].as_f64().unwrap();
    assert!((change - 14.0 / 141_526.0 * 1e6).abs() < 1e-6, "{change}");

    let table = stdout(&rfog(&["history", "--db", db_arg], dir.path()));
    for needle in [
        "run-a",
        "run-b",
        "run-c",
        "141526.0",
        "0.2600",
        "failed",
        "rate table stalled",
        "# trend",
    ] {
        assert!(table.contains(needle), "no {needle} in\n{table}");
    }

    let csv = stdout(&rfog(
        &["history", "--db", db_arg, "--format", "csv"],
        dir.path(),
    ));
    let lines: Vec<&str> = csv.lines().collect();
    assert!(lines[0].starts_with("run_id,run_uid,gyro_serial"));
    assert_eq!(
        lines.len(),
        1 + 2 + 2 + 1,
        "two methods for each completed run, one failed run"
    );
}

#[test]
fn default_database_and_missing_database() {
    let dir = tempfile::tempdir().unwrap();
    let out = rfog(&["history"], dir.path());
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("rfog/history.sqlite: no history database"),
        "{err}"
    );

    fill(&dir.path().join("rfog/history.sqlite"));
    let table = stdout(&rfog(&["history", "--serial", "SN-2"], dir.path()));
    assert!(
        table.contains("run-c") && !table.contains("run-a"),
        "{table}"
    );
}
