//! `rfog simulate` on the open and the closed-loop gyro: the dynamics it prints (bandwidth,
//! step response time, largest rate) against what the twin's samples show.

mod common;

use common::{json, rfog, scratch};

/// Noise and table disturbances off, steps reached at once.
const CLEAN: [&str; 7] = [
    "detector.noise=false",
    "laser.linewidth_hz=0",
    "turntable.rate_noise_per_rthz=0",
    "turntable.vibration_g_rms_per_deg_s=0",
    "turntable.latitude_deg=0",
    "turntable.max_acceleration_deg_s2=1e12",
    "turntable.max_rate_deg_s=2000",
];

/// `rfog simulate` on the table at `rate` for `seconds`, JSON summary, with `--set` overrides
/// and optionally the samples file.
fn simulate(
    config: &str,
    rate: f64,
    seconds: f64,
    sets: &[&str],
    out: Option<&str>,
) -> serde_json::Value {
    let (rate, seconds) = (rate.to_string(), seconds.to_string());
    let mut args = vec![
        "simulate",
        "-c",
        config,
        "--input",
        "turntable",
        "--rate",
        &rate,
        "--seconds",
        &seconds,
        "--engine",
        "fast",
        "--format",
        "json",
        "--settle-s",
        "0.02",
    ];
    for s in CLEAN.iter().chain(sets) {
        args.extend(["--set", s]);
    }
    if let Some(path) = out {
        args.extend(["--out", path]);
    }
    json(&rfog(&args))
}

const OPEN: &str = "examples/paper.toml";
const CLOSED: &str = "examples/paper-closed-loop.toml";

#[test]
fn each_mode_follows_rates_up_to_its_printed_limit() {
    let open = simulate(OPEN, 10.0, 0.05, &[], None)["dynamics"].clone();
    let closed = simulate(CLOSED, 10.0, 0.05, &[], None)["dynamics"].clone();
    println!("open: {open}\nclosed: {closed}");
    assert_eq!(open["mode"], "open");
    assert_eq!(closed["mode"], "closed");
    let open_max = open["max_rate_deg_s"].as_f64().unwrap();
    let closed_max = closed["max_rate_deg_s"].as_f64().unwrap();
    assert_eq!(open["max_rate_limit"], "discriminant extremum");
    // Open loop: the output peaks at the printed rate and falls beyond it.
    let sf = |v: &serde_json::Value| v["mean_counts"].as_f64().unwrap();
    let [below, at, beyond] =
        [0.8, 1.0, 1.2].map(|x| sf(&simulate(OPEN, x * open_max, 0.05, &[], None)));
    assert!(at > below && at > beyond, "{below} {at} {beyond}");
    // Closed loop: beyond the open loop's limit it still reads the rate with the Sagnac scale
    // factor (D/(n·λ) of the gyro as built times 2^32/100 MHz counts per Hz).
    assert!(closed_max > 10.0 * open_max, "{closed_max}");
    let rate = 1.5 * open_max;
    let v = simulate(CLOSED, rate, 0.05, &[], None);
    let per_deg_s = rfog_config::GyroConfig::load(&common::repo().join(CLOSED), &[])
        .unwrap()
        .as_built()
        .coil()
        .split_hz(1.0)
        * 2f64.powi(32)
        / 100e6;
    assert!(v["all_locked"].as_bool().unwrap(), "{v}");
    assert!((sf(&v) / (rate * per_deg_s) - 1.0).abs() < 10e-6, "{v}");
    // The output's bandwidth is the 100 Hz sample mean's (44 Hz) in both; the loops' are wider.
    for d in [&open, &closed] {
        let output = d["output_bandwidth_hz"].as_f64().unwrap();
        assert!((output - 44.3).abs() < 1.0, "{d}");
        assert!(
            d["loop_bandwidth_hz"].as_f64().unwrap() > 5.0 * output,
            "{d}"
        );
    }
}

#[test]
fn the_printed_step_time_is_the_samples_step_response() {
    // One sample per modulation period: the samples are the step response of a 1 °/s step.
    let dir = scratch("closed-loop-step");
    for config in [OPEN, CLOSED] {
        let path = dir.join("samples.csv");
        let v = simulate(
            config,
            1.0,
            0.03,
            &["output.rate_hz=50000"],
            Some(path.to_str().unwrap()),
        );
        let rise = v["dynamics"]["rise_90_s"].as_f64().unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let samples: Vec<(f64, f64)> = text
            .lines()
            .skip(1)
            .map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                (f[1].parse().unwrap(), f[2].parse().unwrap())
            })
            .collect();
        let last = samples.last().unwrap().1;
        // A sample's time is its period's end: the first period after the step ends at T.
        let seen = samples.iter().find(|s| s.1 >= 0.9 * last).unwrap().0;
        println!("{config}: printed rise {rise:.6} s, samples reach 90 % at {seen:.6} s");
        assert!(
            (seen - rise).abs() < 0.15 * rise,
            "{config}: {seen} vs {rise}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
