use std::path::{Path, PathBuf};

use super::*;

fn paper_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/paper.toml")
}

fn paper_text() -> String {
    std::fs::read_to_string(paper_path()).unwrap()
}

fn load_err(text: &str, overrides: &[&str]) -> String {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    GyroConfig::from_toml_str(text, Path::new("gyro.toml"), &overrides)
        .unwrap_err()
        .to_string()
}

#[test]
fn paper_preset_loads() {
    let c = GyroConfig::load(&paper_path(), &[]).unwrap();
    assert_eq!(c.modulator.drive, Drive::Single);
    assert!((c.sawtooth_amplitude_vpp() - 13.68).abs() < 1e-12);
    assert_eq!(c.ramp_limits().max_frequency_hz, 200e3);
    let fin = c.resonator().finesse();
    assert!(fin > 10.0 && fin < 500.0, "{fin}");
}

#[test]
fn unknown_key_names_key_file_and_line() {
    let text = paper_text().replace("diameter_m = 0.105", "diameter_m = 0.105\ndiamter_mm = 105");
    let e = load_err(&text, &[]);
    assert!(e.starts_with("gyro.toml:"), "{e}");
    assert!(e.contains("diamter_mm"), "{e}");
    assert!(e.contains("line"), "{e}");
}

#[test]
fn missing_field_is_named() {
    let text = paper_text().replace("v_pi_v = 6.84", "");
    let e = load_err(&text, &[]);
    assert!(e.contains("missing field `v_pi_v`"), "{e}");
}

#[test]
fn impossible_values_are_named_with_line() {
    let e = load_err(
        &paper_text().replace("fiber_length_m = 20.0", "fiber_length_m = -20.0"),
        &[],
    );
    assert!(e.contains("coil.fiber_length_m = -20"), "{e}");
    assert!(e.contains("positive"), "{e}");
    let line = paper_text()
        .lines()
        .position(|l| l.starts_with("fiber_length_m"))
        .unwrap()
        + 1;
    assert!(e.starts_with(&format!("gyro.toml:{line}:")), "{e}");

    let e = load_err(&paper_text(), &["modulator.v_pi_v=0"]);
    assert!(e.contains("modulator.v_pi_v = 0"), "{e}");
    let e = load_err(&paper_text(), &["resonator.coupling_in=1.2"]);
    assert!(e.contains("resonator.coupling_in = 1.2"), "{e}");
    assert!(e.contains("between 0 and 1"), "{e}");
}

#[test]
fn overrides_apply_and_keep_strings() {
    let over = [
        "modulator.drive=push_pull".to_string(),
        "coil.diameter_m = 0.2".to_string(),
    ];
    let c = GyroConfig::from_toml_str(&paper_text(), Path::new("p.toml"), &over).unwrap();
    assert_eq!(c.modulator.drive, Drive::PushPull);
    assert_eq!(c.coil.diameter_m, 0.2);
}

#[test]
fn bad_overrides_are_refused() {
    let e = load_err(&paper_text(), &["coil.diameter_m"]);
    assert!(
        e.contains("--set coil.diameter_m") && e.contains("key.path=value"),
        "{e}"
    );
    let e = load_err(&paper_text(), &["coil.no_such_key=3"]);
    assert!(e.contains("no_such_key"), "{e}");
    let e = load_err(&paper_text(), &["modulator.drive=sideways"]);
    assert!(e.contains("sideways"), "{e}");
}

#[test]
fn custom_generator_needs_limits() {
    let text = paper_text().replace("model = \"keysight-33500b\"", "model = \"custom\"");
    let e = load_err(&text, &[]);
    assert!(e.contains("signal_generator.max_amplitude_vpp"), "{e}");
    let c = GyroConfig::from_toml_str(
        &text,
        Path::new("p.toml"),
        &[
            "signal_generator.max_amplitude_vpp=10".into(),
            "signal_generator.max_frequency_hz=5e4".into(),
        ],
    )
    .unwrap();
    assert_eq!(c.ramp_limits().max_frequency_hz, 5e4);
}

#[test]
fn unreadable_file_is_named() {
    let e = GyroConfig::load(Path::new("/no/such/gyro.toml"), &[])
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("/no/such/gyro.toml: cannot read"), "{e}");
}
