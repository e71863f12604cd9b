//! The sawtooth as the resonator sees it: equivalent detuning of ideal and real ramps, from the
//! waveform alone, against an independent frequency-domain estimate.

mod common;

use common::*;
use rfog_physics::serrodyne::SerrodyneSpectrum;
use rfog_physics::{Ramp, SawtoothSetting};
use rfog_sim::Input;

const PAPER_FREQUENCIES_HZ: [f64; 3] = [8160.0, 24480.0, 40800.0];

fn setting(f: f64) -> SawtoothSetting {
    SawtoothSetting {
        frequency_hz: f,
        amplitude_vpp: 13.68,
        ramp: Ramp::Rising,
    }
}

/// Equivalent detuning (Hz) of a sawtooth at f in a configuration: the pure-tone detuning that
/// gives the same mean CCW error.
fn equivalent(
    config: &rfog_config::GyroConfig,
    table: &rfog_sim::fast::DiscriminantTable,
    f: f64,
    guess: f64,
) -> f64 {
    let mut gyro = field(config);
    let e = mean_ccw_error(&mut gyro, config, Input::Sawtooth(setting(f)), 0.02, 0.05);
    equivalent_detuning(table, e, guess)
}

#[test]
fn ideal_sawtooth_is_an_exact_shift_per_drive() {
    for (drive, direction, factor) in [
        ("single", "ccw", 1.0),
        ("single", "cw", 1.0),
        ("push_pull", "ccw", 2.0),
    ] {
        let config = quiet(&[
            &format!("modulator.drive={drive}"),
            &format!("modulator.single_ramp_direction={direction}"),
            "turntable.latitude_deg=0",
        ]);
        let table = tone_table(&config);
        for f in [8000.0, 16000.0, 24480.0, 33000.0, 41000.0] {
            let eq = equivalent(&config, &table, f, factor * f);
            let rel = eq / (factor * f) - 1.0;
            assert!(
                rel.abs() < 5e-4,
                "{drive}/{direction} {f} Hz: {eq} Hz, {rel:e}"
            );
        }
    }
}

#[test]
fn amplitude_error_barely_moves_the_shift() {
    // a = 0.95: eq. (7) would say -5 %; the phase still advances 2π·a and returns, the
    // resonator sees the light mostly in order 1 with the rest spread symmetrically.
    let config = quiet(&[
        "signal_generator.amplitude_error=-0.05",
        "turntable.latitude_deg=0",
    ]);
    let table = tone_table(&config);
    for f in PAPER_FREQUENCIES_HZ {
        let eq = equivalent(&config, &table, f, f);
        let rel = eq / f - 1.0;
        let spectrum = SerrodyneSpectrum::new(
            rfog_physics::serrodyne::RampWaveform {
                amplitude_ratio: 0.95,
                flyback_fraction: 0.0,
            },
            (4.0 * 10.344e6 / f) as i64,
        );
        let estimate = spectrum
            .open_loop_shift_hz(|x| table.error(x), f, 0.5 * f)
            .unwrap()
            / f
            - 1.0;
        println!(
            "a = 0.95, f = {f} Hz: field {:+.3} %, spectral estimate {:+.3} %",
            100.0 * rel,
            100.0 * estimate
        );
        assert!(rel.abs() < 0.01, "{f}: {rel}");
        assert!(
            (rel - estimate).abs() < 0.1 * estimate.abs() + 2e-4,
            "{f}: {rel} vs {estimate}"
        );
    }
}

/// Sub-grids so that a step is at most half the flyback (at most 8).
fn substeps_for(flyback_s: f64) -> u32 {
    let tau = 96.67e-9;
    ((2.0 * tau / flyback_s).ceil() as u32).clamp(1, 8)
}

#[test]
fn finite_flyback_lowers_the_shift_as_the_spectrum_predicts() {
    println!("flyback deficit of the equivalent shift, % (field engine | spectral estimate)");
    println!(
        "{:>9} {:>5} {:>9}  {:>18} {:>18}",
        "flyback", "M", "f_saw", "ramp on CCW", "ramp on CW"
    );
    for flyback_us in [0.05, 0.1, 0.2, 0.3, 0.5, 1.0] {
        let flyback_s = flyback_us * 1e-6;
        let m = substeps_for(flyback_s);
        let mut row = Vec::new();
        for f in PAPER_FREQUENCIES_HZ {
            let mut cells = Vec::new();
            for direction in ["ccw", "cw"] {
                let config = quiet(&[
                    &format!("signal_generator.flyback_s={flyback_s}"),
                    &format!("simulation.substeps_per_round_trip={m}"),
                    &format!("modulator.single_ramp_direction={direction}"),
                    "turntable.latitude_deg=0",
                ]);
                let table = tone_table(&config);
                let deficit = 1.0 - equivalent(&config, &table, f, f) / f;
                let ramp = rfog_physics::serrodyne::RampWaveform {
                    amplitude_ratio: 1.0,
                    flyback_fraction: flyback_s * f,
                };
                let reach = (3.0 / flyback_s).max(4.0 * 10.344e6);
                let spectrum = SerrodyneSpectrum::new(ramp, (reach / f).ceil() as i64);
                let d = |x: f64| table.error(x);
                let shift = if direction == "ccw" {
                    spectrum.open_loop_shift_hz(d, f, 0.5 * f)
                } else {
                    spectrum.locked_shift_hz(d, f, 0.5 * f)
                };
                let estimate = 1.0 - shift.unwrap() / f;
                cells.push(format!(
                    "{:6.3} | {:6.3}",
                    100.0 * deficit,
                    100.0 * estimate
                ));
                // On the open-loop direction the light left in order 1, about (1-2ε), is what
                // the output sees: a deficit that grows with f_saw. Through the lock only the
                // light swept near other resonances pulls the balance point: small, either sign.
                // The estimate ignores the lock's response to the beats between orders, hence
                // the wider tolerance there.
                let tolerance = if direction == "ccw" {
                    assert!(deficit > 0.0, "{flyback_us} µs {f} Hz: {deficit}");
                    0.03 * estimate.abs() + 1e-4
                } else {
                    0.1 * estimate.abs() + 5e-4
                };
                assert!(
                    (deficit - estimate).abs() < tolerance,
                    "{flyback_us} µs {f} Hz {direction}: field {deficit}, estimate {estimate}"
                );
            }
            row.push(cells);
        }
        for (f, cells) in PAPER_FREQUENCIES_HZ.iter().zip(row) {
            println!(
                "{:>7} µs {m:>5} {f:>9}  {:>18} {:>18}",
                flyback_us, cells[0], cells[1]
            );
        }
    }
}
