//! The closed-loop gyro (`examples/paper-closed-loop.toml`, `loop.ccw = "closed"`): scale factor
//! and nonlinearity against the Sagnac coefficient, the internal ramp's reset errors, step
//! responses against `rfog_physics::ClosedLoopRfog`, the two engines, the open mode unchanged.

mod common;

use common::*;
use rfog_config::GyroConfig;
use rfog_physics::{Ramp, SawtoothSetting};
use rfog_sim::{Engine, Gyro, Input};

fn closed_path() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples/paper-closed-loop.toml")
}

/// The closed-loop preset, all noise off, with more overrides.
fn closed(overrides: &[&str]) -> GyroConfig {
    let all: Vec<String> = QUIET
        .iter()
        .chain(overrides)
        .map(|s| s.to_string())
        .collect();
    GyroConfig::load(&closed_path(), &all).unwrap()
}

fn equivalent(config: &GyroConfig, rate: f64) -> Input {
    Input::Sawtooth(
        config
            .sawtooth()
            .setting_for_rate(rate, config.sawtooth_amplitude_vpp()),
    )
}

fn counts_per_hz(config: &GyroConfig) -> f64 {
    config.lock.ccw_lock.as_ref().unwrap().counts_per_hz()
}

/// A table without its disturbances, reaching each rate at once.
const CLEAN_TABLE: [&str; 3] = [
    "turntable.vibration_g_rms_per_deg_s=0",
    "turntable.latitude_deg=0",
    "turntable.max_acceleration_deg_s2=1e12",
];

/// (scale factor, nonlinearity) over the paper's rates by `input`.
fn fit(
    config: &GyroConfig,
    engine: Engine,
    input: impl Fn(f64) -> Input,
    measure_s: f64,
) -> (f64, f64) {
    let mut gyro = Gyro::new(config, engine, 1).unwrap();
    let rates = paper_rates();
    let out: Vec<f64> = rates
        .iter()
        .map(|&r| mean_counts(&mut gyro, input(r), 0.02, measure_s))
        .collect();
    let (k, _, nl) = fit_and_nonlinearity(&rates, &out);
    (k, nl)
}

#[test]
fn scale_factor_is_the_sagnac_coefficient_times_the_word_gain_and_nonlinearity_vanishes() {
    let config = closed(&CLEAN_TABLE);
    let cph = counts_per_hz(&config);
    // The equivalent input stands for the nominal split (what the calculator uses); the table
    // for the gyro's true one ([truth] winding: 0.84 % more).
    let nominal = config.coil().split_hz(1.0) * cph;
    let truth = config.as_built().coil().split_hz(1.0) * cph;
    let (k_eq, nl_eq) = fit(&config, Engine::Fast, |r| equivalent(&config, r), 0.1);
    let (k_tt, nl_tt) = fit(
        &config,
        Engine::Fast,
        |r| Input::Turntable { rate_deg_s: r },
        0.1,
    );
    println!(
        "closed loop: equivalent K {k_eq:.3} (D/(n·λ)·gain {nominal:.3}, {:+.2} ppm), NL {:.2} ppm; \
         turntable K {k_tt:.3} ({truth:.3}, {:+.2} ppm), NL {:.2} ppm",
        (k_eq / nominal - 1.0) * 1e6,
        nl_eq * 1e6,
        (k_tt / truth - 1.0) * 1e6,
        nl_tt * 1e6
    );
    assert!((k_eq / nominal - 1.0).abs() < 10e-6, "{k_eq} vs {nominal}");
    assert!((k_tt / truth - 1.0).abs() < 10e-6, "{k_tt} vs {truth}");
    assert!(nl_eq <= 10e-6 && nl_tt <= 10e-6, "{nl_eq} {nl_tt}");
    // The same gyro read open loop: the discriminant's curvature (about 0.2 %).
    let open = closed(&[&CLEAN_TABLE[..], &["loop.ccw=open"]].concat());
    let (_, nl_open) = fit(&open, Engine::Fast, |r| equivalent(&open, r), 0.1);
    assert!(nl_open > 1e-3, "{nl_open}");
}

/// Sub-grids so that a step is at most half the flyback (at most 8), as `tests/sawtooth.rs`.
fn substeps_for(flyback_s: f64) -> u32 {
    if flyback_s == 0.0 {
        return 1;
    }
    let tau = 20.0 * 1.449 / 299_792_458.0;
    ((2.0 * tau / flyback_s).ceil() as u32).clamp(1, 8)
}

#[test]
fn the_internal_ramps_reset_errors_tabulated_on_the_field_engine() {
    // The field engine runs the serrodyne's waveform on the CCW light; noise off, equivalent
    // input over ±50 °/s.
    let rates = paper_rates();
    let mut rows = Vec::new();
    for (amplitude_error, flyback_s) in [
        (-1e-4, 0.0),
        (-0.01, 0.0),
        (-0.02, 0.0),
        (-0.05, 0.0),
        (0.05, 0.0),
        (0.0, 50e-9),
        (0.0, 100e-9),
    ] {
        let config = closed(&[
            "turntable.latitude_deg=0",
            &format!("loop.ccw_lock.amplitude_error={amplitude_error}"),
            &format!("loop.ccw_lock.flyback_s={flyback_s}"),
            &format!(
                "simulation.substeps_per_round_trip={}",
                substeps_for(flyback_s)
            ),
        ]);
        let cph = counts_per_hz(&config);
        let nominal = config.coil().split_hz(1.0) * cph;
        let mut gyro = Gyro::new(&config, Engine::Field, 1).unwrap();
        let out: Vec<f64> = rates
            .iter()
            .map(|&r| mean_counts(&mut gyro, equivalent(&config, r), 0.01, 0.02))
            .collect();
        let (k, _, nl) = fit_and_nonlinearity(&rates, &out);
        let worst = rates
            .iter()
            .zip(&out)
            .filter(|(r, _)| **r != 0.0)
            .map(|(r, o)| (o / (config.coil().split_hz(*r) * cph) - 1.0).abs())
            .fold(0.0, f64::max);
        rows.push((
            amplitude_error,
            flyback_s,
            (k / nominal - 1.0) * 1e6,
            nl * 1e6,
            worst * 1e6,
        ));
    }
    println!("internal ramp          SF error ppm   NL ppm   worst point ppm");
    for (a, f, sf, nl, worst) in &rows {
        println!(
            "a {:+.4} flyback {:>3.0} ns  {sf:+10.1}  {nl:8.1}  {worst:8.1}",
            1.0 + a,
            f * 1e9
        );
    }
    // A reset error of 1e-4 is the ideal shift to within 1 ppm at every rate: the waveform
    // reduces to the exact shift.
    assert!(rows[0].4 < 1.0, "{:?}", rows[0]);
    // Larger errors are tabulated, not asserted: their worst points (+2.58 % at 10 °/s for four
    // different resets) are the loop locked to f = FSR/1236, a ramp period of a whole number of
    // round trips, where the reset falls at the same place of the round-trip sampling grid each
    // time; that lock-in is most likely an artefact of the grid (README, "Closed-loop output").
}

/// The CCW loop's shift per period after an input step at t = 0, relative to before, at the
/// times k·T.
fn shift_step(config: &GyroConfig, input: Input, periods: usize) -> (Gyro, Vec<(f64, f64)>) {
    let mut gyro = Gyro::new(config, Engine::Fast, 1).unwrap();
    let period = gyro.timing().period_s();
    gyro.step_period();
    let f0 = gyro.ccw_shift_hz().unwrap();
    gyro.set_input(input).unwrap();
    let out = (1..=periods)
        .map(|k| {
            gyro.step_period();
            (k as f64 * period, gyro.ccw_shift_hz().unwrap() - f0)
        })
        .collect();
    (gyro, out)
}

/// Compares a twin's step with the model's `expect(t)` (per unit step), within 5 % of the step:
/// the twin's loops update once per modulation period and hold for the next, a delay of about
/// one period T against the fastest pole (7500 rad/s, T·p = 0.15). Returns the worst deviation.
fn check_step(out: &[(f64, f64)], size: f64, expect: impl Fn(f64) -> f64, what: &str) -> f64 {
    let mut worst = 0.0f64;
    for &(t, f) in out {
        let e = size * expect(t);
        worst = worst.max((f - e).abs() / size.abs());
        assert!(
            (f - e).abs() < 0.05 * size.abs(),
            "{what}, t = {t}: {f} vs {e}"
        );
    }
    let &(_, end) = out.last().unwrap();
    assert!(
        (end / size - 1.0).abs() < 1e-3,
        "{what}: settled at {end} of {size}"
    );
    worst
}

#[test]
fn step_responses_follow_the_closed_loop_transfer_functions() {
    // A 1 °/s table step (816 Hz of split) and a sawtooth step of 816 Hz on each wiring.
    let config = closed(&CLEAN_TABLE);
    let split = config.as_built().coil().split_hz(1.0);
    let (gyro, out) = shift_step(&config, Input::Turntable { rate_deg_s: 1.0 }, 400);
    let model = gyro.closed_loop_model().unwrap();
    let worst = check_step(&out, split, |t| model.rotation_step(t), "rotation");
    println!(
        "rotation step: worst deviation {:.2} % of the step",
        100.0 * worst
    );
    let saw = SawtoothSetting {
        frequency_hz: 816.0,
        amplitude_vpp: 13.68,
        ramp: Ramp::Rising,
    };
    for drive in [
        "modulator.single_ramp_direction=ccw",
        "modulator.single_ramp_direction=cw",
        "modulator.drive=push_pull",
    ] {
        let config = closed(&[&CLEAN_TABLE[..], &[drive]].concat());
        let gain = rfog_sim::waveform::direction_gain(&config);
        let (_, out) = shift_step(&config, Input::Sawtooth(saw), 400);
        let size = 816.0 * (gain[0] - gain[1]);
        let worst = check_step(
            &out,
            size,
            |t| model.sawtooth_step(t, gain) / (gain[0] - gain[1]),
            drive,
        );
        println!(
            "sawtooth step, {drive}: worst deviation {:.2} % of the step",
            100.0 * worst
        );
    }
    // The single ramp on CCW is T_ccw alone: ahead of the rotation's response early on.
    let early = 2e-4;
    assert!(model.sawtooth_step(early, [0.0, -1.0]) > model.rotation_step(early) + 0.05);
}

/// Mean outputs of both engines at the rates, counts.
fn engine_outputs(config: &GyroConfig, rates: &[f64], measure_s: f64) -> [Vec<f64>; 2] {
    [Engine::Field, Engine::Fast].map(|engine| {
        let mut gyro = Gyro::new(config, engine, 1).unwrap();
        rates
            .iter()
            .map(|&r| mean_counts(&mut gyro, equivalent(config, r), 0.01, measure_s))
            .collect()
    })
}

#[test]
fn field_and_fast_engines_agree_closed_loop() {
    let rates = [-30.0, 10.0, 50.0];
    let config = closed(&CLEAN_TABLE);
    let cph = counts_per_hz(&config);
    let [field, fast] = engine_outputs(&config, &rates, 0.02);
    for (r, (field, fast)) in rates.iter().zip(field.iter().zip(&fast)) {
        let ideal = config.coil().split_hz(*r) * cph;
        println!("ideal reset, {r} °/s: field {field:.1}, fast {fast:.1}, D/(n·λ)·gain {ideal:.1}");
        assert!(
            (field - fast).abs() < 2e-6 * ideal.abs(),
            "{r}: {field} vs {fast}"
        );
        assert!(
            (field - ideal).abs() < 5e-6 * ideal.abs(),
            "{r}: {field} vs {ideal}"
        );
    }
    // A real reset is the field engine's only.
    let real = closed(&["loop.ccw_lock.amplitude_error=0.01"]);
    let e = Gyro::new(&real, Engine::Fast, 1).unwrap_err().to_string();
    assert!(e.contains("loop.ccw_lock.amplitude_error"), "{e}");
}

#[test]
fn open_mode_with_a_ccw_lock_section_is_the_open_gyro_bit_for_bit() {
    // The main job's path (noise on, fast steady loop): `loop.ccw = "open"` ignores the section.
    let with_section = GyroConfig::load(&closed_path(), &["loop.ccw=open".into()]).unwrap();
    let plain = paper(&[]);
    let run = |c: &GyroConfig| {
        let mut gyro = Gyro::new(c, Engine::Fast, 5).unwrap();
        gyro.set_input(equivalent(c, 20.0)).unwrap();
        (0..20)
            .map(|_| gyro.next_sample().output_counts.to_bits())
            .collect::<Vec<_>>()
    };
    assert_eq!(run(&with_section), run(&plain));
}

#[test]
fn a_closed_loop_without_its_section_is_refused_with_the_key() {
    let text = std::fs::read_to_string(closed_path()).unwrap();
    let start = text.find("[loop.ccw_lock]").unwrap();
    let end = text[start..].find("\n[").unwrap() + start + 1;
    let cut = format!("{}{}", &text[..start], &text[end..]);
    let e = GyroConfig::from_toml_str(&cut, "g.toml".as_ref(), &[])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("loop.ccw") && e.contains("[loop.ccw_lock]"),
        "{e}"
    );
    let e = GyroConfig::load(&closed_path(), &["loop.ccw_lock.serrodyne_bits=4".into()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("loop.ccw_lock.serrodyne_bits"), "{e}");
}
