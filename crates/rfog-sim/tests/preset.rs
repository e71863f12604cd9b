//! The paper's gyro (`examples/paper.toml`) as a whole: scale factor and nonlinearity, the two
//! inputs against each other, the two engines against each other, the table's disturbances,
//! determinism.

mod common;

use common::*;
use rfog_config::GyroConfig;
use rfog_sim::{Engine, Gyro, Input, Sample};

fn equivalent(config: &GyroConfig, rate: f64) -> Input {
    Input::Sawtooth(
        config
            .sawtooth()
            .setting_for_rate(rate, config.sawtooth_amplitude_vpp()),
    )
}

/// Mean outputs at the paper's rates by the sawtooth.
fn sawtooth_curve(config: &GyroConfig, engine: Engine, measure_s: f64) -> Vec<f64> {
    let mut gyro = Gyro::new(config, engine, 11).unwrap();
    paper_rates()
        .iter()
        .map(|&r| mean_counts(&mut gyro, equivalent(config, r), 0.02, measure_s))
        .collect()
}

/// (scale factor, nonlinearity) by the sawtooth for the field and the fast engine.
fn engine_fits(config: &GyroConfig, measure_s: f64) -> [(f64, f64); 2] {
    [Engine::Field, Engine::Fast].map(|engine| {
        let curve = sawtooth_curve(config, engine, measure_s);
        let (k, _, nl) = fit_and_nonlinearity(&paper_rates(), &curve);
        (k, nl)
    })
}

#[test]
fn paper_preset_scale_factor_nonlinearity_and_engine_agreement() {
    let config = paper(&[]);
    let [(k_field, nl_field), (k_fast, nl_fast)] = engine_fits(&config, 2.0);
    println!(
        "paper preset, equivalent input: field SF {k_field:.0} counts/(°/s), NL {:.3} %; \
         fast SF {k_fast:.0}, NL {:.3} %",
        100.0 * nl_field,
        100.0 * nl_fast
    );
    // The paper: 141 526 and 0.26 % (Table 2 averages).
    assert!((k_field / 141_500.0 - 1.0).abs() < 0.01, "{k_field}");
    assert!((nl_field - 0.0026).abs() < 0.0006, "{nl_field}");
    // Engines: slope within 0.5 %, nonlinearity within 0.05 % of full scale (with noise on,
    // 2 s per point leaves about ±0.02 % of full scale of noise in each nonlinearity).
    assert!(
        (k_fast / k_field - 1.0).abs() < 0.005,
        "{k_fast} vs {k_field}"
    );
    assert!(
        (nl_fast - nl_field).abs() < 0.0005,
        "{nl_fast} vs {nl_field}"
    );
}

#[test]
fn engines_agree_exactly_when_quiet() {
    let [(k_field, nl_field), (k_fast, nl_fast)] = engine_fits(&quiet(&[]), 0.05);
    assert!(
        (k_fast / k_field - 1.0).abs() < 1e-4,
        "{k_fast} vs {k_field}"
    );
    assert!((nl_fast - nl_field).abs() < 5e-5, "{nl_fast} vs {nl_field}");
}

#[test]
fn ideal_turntable_and_ideal_sawtooth_give_the_same_output() {
    let config = quiet(&[
        "turntable.max_acceleration_deg_s2=1e9",
        "turntable.vibration_jitter_hz_per_deg_s=0",
    ]);
    let mut gyro = field(&config);
    for rate in paper_rates().into_iter().filter(|&r| r != 0.0) {
        let table = mean_counts(&mut gyro, Input::Turntable { rate_deg_s: rate }, 0.02, 0.03);
        let saw = mean_counts(&mut gyro, equivalent(&config, rate), 0.02, 0.03);
        assert!((saw / table - 1.0).abs() < 1e-3, "{rate}: {saw} vs {table}");
    }
}

#[test]
fn turntable_vibration_raises_the_nonlinearity_as_in_the_paper() {
    // Fast engine (the vibration keeps it on its per-period path), noise on.
    let config = paper(&[]);
    let mut gyro = Gyro::new(&config, Engine::Fast, 5).unwrap();
    let rates = paper_rates();
    let accel = config.turntable.max_acceleration_deg_s2;
    let mut previous = 0.0;
    let out: Vec<f64> = rates
        .iter()
        .map(|&r| {
            let settle_s = (r - previous).abs() / accel + 0.05;
            previous = r;
            mean_counts(&mut gyro, Input::Turntable { rate_deg_s: r }, settle_s, 2.0)
        })
        .collect();
    let (k, _, nl) = fit_and_nonlinearity(&rates, &out);
    println!(
        "paper preset, turntable input: SF {k:.0}, NL {:.3} %",
        100.0 * nl
    );
    // The paper: 0.42 % on the table against 0.26 % by the sawtooth.
    assert!((nl - 0.0042).abs() < 0.0006, "{nl}");
    assert!((k / 141_500.0 - 1.0).abs() < 0.01, "{k}");
}

#[test]
fn earth_rate_and_table_ripple() {
    // At rest the gyro reads Earth's rate on its vertical axis: 0.002 68 °/s at 39.9° N.
    let config = quiet(&[]);
    let mut gyro = Gyro::new(&config, Engine::Fast, 1).unwrap();
    let at_rest = mean_counts(&mut gyro, Input::None, 0.01, 0.1);
    let sf = mean_counts(&mut gyro, Input::Turntable { rate_deg_s: 1.0 }, 0.1, 0.1) - at_rest;
    let earth = rfog_physics::units::earth_rate_vertical_deg_s(39.9);
    assert!(
        (at_rest / sf - earth).abs() < 0.01 * earth,
        "{} vs {earth}",
        at_rest / sf
    );
    // Ripple once per revolution averages out over whole revolutions (36 s at 10 °/s).
    let rippled = quiet(&[
        "turntable.ripple_fraction=0.01",
        "turntable.max_acceleration_deg_s2=1e9",
    ]);
    let clean = quiet(&["turntable.max_acceleration_deg_s2=1e9"]);
    let mut a = Gyro::new(&rippled, Engine::Fast, 1).unwrap();
    let mut b = Gyro::new(&clean, Engine::Fast, 1).unwrap();
    let ra = mean_counts(&mut a, Input::Turntable { rate_deg_s: 10.0 }, 0.0, 36.0);
    let rb = mean_counts(&mut b, Input::Turntable { rate_deg_s: 10.0 }, 0.0, 36.0);
    assert!((ra / rb - 1.0).abs() < 1e-4, "{ra} vs {rb}");
}

fn run(config: &GyroConfig, engine: Engine, seed: u64, n: usize) -> Vec<Sample> {
    let mut gyro = Gyro::new(config, engine, seed).unwrap();
    gyro.set_input(Input::Turntable { rate_deg_s: 20.0 })
        .unwrap();
    let mut out = vec![Sample::default(); n];
    gyro.fill(&mut out[..n / 2]);
    for s in &mut out[n / 2..] {
        *s = gyro.next_sample();
    }
    out
}

#[test]
fn the_twin_can_run_in_a_thread() {
    fn send<T: Send + 'static>(_: &T) {}
    let mut gyro = Gyro::new(&paper(&[]), Engine::Fast, 1).unwrap();
    send(&gyro);
    let sample = std::thread::spawn(move || gyro.next_sample())
        .join()
        .unwrap();
    assert_eq!(sample.index, 0);
}

#[test]
fn deterministic_for_a_seed() {
    let config = paper(&[]);
    for engine in [Engine::Field, Engine::Fast] {
        let a = run(&config, engine, 42, 20);
        let b = run(&config, engine, 42, 20);
        let c = run(&config, engine, 43, 20);
        assert_eq!(a, b, "{engine:?}");
        assert_ne!(a, c, "{engine:?}");
        assert!(a.iter().enumerate().all(|(i, s)| s.index == i as u64));
    }
}

#[test]
fn bad_inputs_are_refused_not_panicked() {
    let config = quiet(&[]);
    let mut gyro = field(&config);
    assert!(gyro
        .set_input(Input::Turntable { rate_deg_s: 1e4 })
        .is_err());
    assert!(gyro
        .set_input(Input::Turntable {
            rate_deg_s: f64::NAN
        })
        .is_err());
    let mut s = config.sawtooth().setting_for_rate(10.0, 13.68);
    s.frequency_hz = -1.0;
    assert!(gyro.set_input(Input::Sawtooth(s)).is_err());
    let long = quiet(&["signal_generator.flyback_s=1e-4"]);
    let mut g = field(&long);
    let e = g
        .set_input(equivalent(&long, 50.0))
        .unwrap_err()
        .to_string();
    assert!(e.contains("flyback"), "{e}");
    // A configuration whose ADC would clip is named.
    let clip = quiet(&["detector.transimpedance_v_per_a=1e6"]);
    let e = Gyro::new(&clip, Engine::Field, 1).unwrap_err().to_string();
    assert!(e.contains("detector.adc_full_scale_v"), "{e}");
}

/// Standard deviation of the output samples over `seconds` at an input.
fn output_sd(config: &GyroConfig, engine: Engine, input: Input, seconds: f64) -> f64 {
    let mut gyro = Gyro::new(config, engine, 21).unwrap();
    gyro.set_input(input).unwrap();
    for _ in 0..5 {
        gyro.next_sample();
    }
    let n = (seconds * gyro.output_rate_hz()) as usize;
    let v: Vec<f64> = (0..n).map(|_| gyro.next_sample().output_counts).collect();
    let mean = v.iter().sum::<f64>() / n as f64;
    (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
}

#[test]
fn fast_noise_is_near_the_field_noise() {
    // The laser's frequency noise dominates; the operating point's slope asymmetry makes it
    // grow with rate (field 8 000 counts at rest, 18 000 at 50 °/s). The fast engine models
    // the period-mean and modulation-harmonic parts (see `FastOptics::set_noise`).
    let config = paper(&[]);
    for rate in [0.0, 50.0] {
        let input = equivalent(&config, rate);
        let field = output_sd(&config, Engine::Field, input, 2.0);
        let fast = output_sd(&config, Engine::Fast, input, 2.0);
        println!("output noise at {rate} °/s: field {field:.0}, fast {fast:.0} counts");
        assert!(
            fast < field && fast > 0.6 * field,
            "{rate}: {fast} vs {field}"
        );
    }
}
