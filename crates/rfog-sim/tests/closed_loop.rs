//! The closed-loop gyro (`examples/paper-closed-loop.toml`, `loop.ccw = "closed"`): scale factor
//! and nonlinearity against the Sagnac coefficient, the internal ramp's reset errors, step
//! responses against `rfog_physics::ClosedLoopRfog`, the two engines, the open mode unchanged.

mod common;

use common::*;
use rfog_config::GyroConfig;
use rfog_physics::serrodyne::{RampWaveform, SerrodyneSpectrum};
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

/// The closed loop's shift at a split Δf with the CCW light spread over a real serrodyne, solved
/// independently of the twin's loop: the root in f of Σ P_n·D(n·f - Δf) over all orders out to
/// 8000 (the twin stops at 4096), D the field engine's tone discriminant (no loop, word, truncation or tail).
fn balance_shift_hz(
    config: &GyroConfig,
    table: &rfog_sim::fast::DiscriminantTable,
    split_hz: f64,
) -> f64 {
    let c = config.lock.ccw_lock.as_ref().unwrap();
    let error = |f: f64| {
        let ramp = RampWaveform {
            amplitude_ratio: 1.0 + c.amplitude_error,
            flyback_fraction: c.flyback_s * f.abs(),
        };
        let max_order = 8_000;
        let s = SerrodyneSpectrum::new(ramp, max_order);
        let total = s.captured_power();
        // The light is below the CCW resonance by Δf; order n is raised by n·f (D(δ) with δ the
        // light minus the resonance, the tone table's convention).
        s.orders
            .iter()
            .map(|&(n, p)| p * table.error(n as f64 * f - split_hz))
            .sum::<f64>()
            / total
    };
    // Secant from the ideal answer.
    let (mut a, mut b) = (split_hz, split_hz * (1.0 + 1e-3));
    let (mut ea, mut eb) = (error(a), error(b));
    for _ in 0..30 {
        if eb == ea {
            break;
        }
        let next = b - eb * (b - a) / (eb - ea);
        (a, ea) = (b, eb);
        b = next;
        eb = error(b);
        if (b - a).abs() < 1e-6 * split_hz.abs() {
            break;
        }
    }
    b
}

#[test]
fn the_internal_ramps_reset_errors_tabulated_against_an_independent_balance() {
    let rates = paper_rates();
    let mut rows = Vec::new();
    // The tone discriminant does not depend on the CCW loop.
    let table = tone_table(&closed(&[]));
    for (amplitude_error, flyback_s) in [
        (-0.05, 0.0),
        (0.05, 0.0),
        (-0.02, 0.0),
        (0.0, 50e-9),
        (0.0, 100e-9),
    ] {
        let config = closed(&[
            "turntable.latitude_deg=0",
            &format!("loop.ccw_lock.amplitude_error={amplitude_error}"),
            &format!("loop.ccw_lock.flyback_s={flyback_s}"),
        ]);
        let cph = counts_per_hz(&config);
        let nominal = config.coil().split_hz(1.0) * cph;
        let mut gyro = Gyro::new(&config, Engine::Fast, 1).unwrap();
        let out: Vec<f64> = rates
            .iter()
            .map(|&r| mean_counts(&mut gyro, equivalent(&config, r), 0.02, 0.03))
            .collect();
        let (k, _, nl) = fit_and_nonlinearity(&rates, &out);
        // The independent balance at the same rates.
        let solved: Vec<f64> = rates
            .iter()
            .map(|&r| balance_shift_hz(&config, &table, config.coil().split_hz(r)) * cph)
            .collect();
        let (k_solved, _, nl_solved) = fit_and_nonlinearity(&rates, &solved);
        rows.push((
            amplitude_error,
            flyback_s,
            (k / nominal - 1.0) * 1e6,
            nl * 1e6,
            (k_solved / nominal - 1.0) * 1e6,
            nl_solved * 1e6,
        ));
        // Each rate's output against the balance, to 2 ppm of full scale.
        let full_scale = out[out.len() - 1].abs();
        for ((r, o), s) in rates.iter().zip(&out).zip(&solved) {
            assert!(
                (o - s).abs() < 2e-6 * full_scale,
                "a {amplitude_error} flyback {flyback_s}: {r} °/s: {o} vs {s}"
            );
        }
    }
    println!("reset error         SF error ppm  NL ppm   (balance: SF ppm, NL ppm)");
    for (a, f, sf, nl, sfs, nls) in &rows {
        println!(
            "a {a:+.2} flyback {:>4.0} ns  {sf:+9.1}  {nl:7.1}   ({sfs:+9.1}, {nls:7.1})",
            f * 1e9
        );
    }
    // Amplitude error: the light's mean order is a - sin(2πa)/(2π) (the sinc² spectrum's first
    // moment), so at small rates the loop over-shifts by 1 - a + sin(2πa)/(2π) ≈ 6.6·(1-a)³:
    // about ±790 ppm at ∓5 %, of opposite sign for the opposite error.
    for &(amplitude_error, sign) in &[(-0.05, 1.0), (0.05, -1.0)] {
        let a: f64 = 1.0 + amplitude_error;
        let expect =
            1.0 - a + (2.0 * std::f64::consts::PI * a).sin() / (2.0 * std::f64::consts::PI);
        assert!(expect * sign > 7e-4);
        let config = closed(&[
            "turntable.latitude_deg=0",
            &format!("loop.ccw_lock.amplitude_error={amplitude_error}"),
        ]);
        let mut gyro = Gyro::new(&config, Engine::Fast, 1).unwrap();
        let small = 0.25;
        let up = mean_counts(&mut gyro, equivalent(&config, small), 0.02, 0.1);
        let down = mean_counts(&mut gyro, equivalent(&config, -small), 0.02, 0.1);
        let gain =
            (up - down) / (2.0 * config.coil().split_hz(small) * counts_per_hz(&config)) - 1.0;
        println!(
            "a = {a}: small-rate gain error {:.1} ppm, first moment {:.1} ppm",
            gain * 1e6,
            expect * 1e6
        );
        assert!(
            (gain - expect).abs() < 0.05 * expect.abs(),
            "{gain} vs {expect}"
        );
    }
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

#[test]
fn field_and_fast_engines_agree_closed_loop() {
    let config = closed(&CLEAN_TABLE);
    let cph = counts_per_hz(&config);
    let outputs = [Engine::Field, Engine::Fast].map(|engine| {
        let mut gyro = Gyro::new(&config, engine, 1).unwrap();
        [-30.0, 10.0, 50.0].map(|r| mean_counts(&mut gyro, equivalent(&config, r), 0.01, 0.02))
    });
    for (r, (field, fast)) in [-30.0, 10.0, 50.0]
        .iter()
        .zip(outputs[0].iter().zip(&outputs[1]))
    {
        let ideal = config.coil().split_hz(*r) * cph;
        println!("{r} °/s: field {field:.1}, fast {fast:.1}, D/(n·λ)·gain {ideal:.1} counts");
        assert!(
            (field - fast).abs() < 2e-6 * ideal.abs(),
            "{r}: {field} vs {fast}"
        );
        assert!(
            (field - ideal).abs() < 5e-6 * ideal.abs(),
            "{r}: {field} vs {ideal}"
        );
    }
    // A real reset is the fast engine's only.
    let real = closed(&["loop.ccw_lock.amplitude_error=0.01"]);
    let e = Gyro::new(&real, Engine::Field, 1).unwrap_err().to_string();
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
