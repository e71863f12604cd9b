//! The laser lock in time: acquisition from a cold start, and small-signal step responses
//! against the paper's eq. (1)/(2) and the loop's tracking response (`rfog_physics::LockLoop`).

mod common;

use common::*;
use rfog_physics::{Ramp, SawtoothSetting};
use rfog_sim::{Engine, Gyro, Input};

/// Stated acquisition time: from a start within a quarter of the resonance width (the preset's
/// 60 kHz) or even a whole width away, the lock settles to 10 Hz within 5 ms.
const ACQUISITION_S: f64 = 5e-3;

#[test]
fn lock_acquires_from_a_cold_start() {
    for start_hz in [60e3, -60e3, 150e3, -250e3] {
        let config = quiet(&[
            &format!("laser.initial_detuning_hz={start_hz}"),
            "simulation.warm_up_s=0",
        ]);
        let mut gyro = Gyro::new(&config, Engine::Field, 1).unwrap();
        let period = gyro.timing().period_s();
        let mut t = 0.0;
        let mut locked_at = None;
        while t < 4.0 * ACQUISITION_S {
            gyro.step_period();
            t += period;
            let residual = gyro.lock_residual_hz().abs();
            match (residual < 10.0, locked_at) {
                (true, None) => locked_at = Some(t),
                (false, Some(_)) => locked_at = None,
                _ => {}
            }
        }
        let at = locked_at.expect("never settled");
        assert!(at < ACQUISITION_S, "{start_hz} Hz: locked after {at} s");
    }
    // With noise on, the warm-up of the preset leaves it locked and flags it.
    let config = paper(&[]);
    let mut gyro = Gyro::new(&config, Engine::Field, 3).unwrap();
    assert!(gyro.next_sample().locked);
}

/// Per-period CW filtered error and CCW error after an input step at t = 0, relative to the
/// settled values before the step.
fn step(
    config: &rfog_config::GyroConfig,
    input: Input,
    periods: usize,
) -> (f64, Vec<(f64, f64, f64)>) {
    let mut gyro = Gyro::new(config, Engine::Field, 1).unwrap();
    let period = gyro.timing().period_s();
    let [_, ccw0] = gyro.step_period();
    let u0 = gyro.filtered_cw_error();
    gyro.set_input(input).unwrap();
    let out = (1..=periods)
        .map(|k| {
            let [_, ccw] = gyro.step_period();
            (k as f64 * period, gyro.filtered_cw_error() - u0, ccw - ccw0)
        })
        .collect();
    (period, out)
}

#[test]
fn rate_step_follows_eq_1_and_the_tracking_response() {
    // A 1 °/s table step (Δf = 816 Hz, far inside the linear range), reached at once.
    let config = quiet(&[
        "turntable.max_acceleration_deg_s2=1e12",
        "turntable.latitude_deg=0",
        "turntable.vibration_jitter_hz_per_deg_s=0",
    ]);
    let gyro = Gyro::new(&config, Engine::Field, 1).unwrap();
    let model = gyro.lock_model();
    let split = config.coil().split_hz(1.0);
    let (period, out) = step(&config, Input::Turntable { rate_deg_s: 1.0 }, 300);
    // The CW resonance moves by -Δf/2 against the light: K1 = -Δf/2 in eq. (1).
    let peak = (0..2000)
        .map(|i| {
            model
                .filtered_error_step(i as f64 * 1e-6, -split / 2.0)
                .abs()
        })
        .fold(0.0, f64::max);
    let k2_ccw = model.discriminant_per_hz;
    let mut worst = 0.0f64;
    for &(t, u, ccw) in &out {
        // The twin's filter output after period k is the continuous one at t = k·T; the laser
        // it sets holds through period k+1: one period T of extra delay against the loop's
        // fastest time constant (1/5000 s, T/τ ≈ 0.1) shifts the response by up to ~5 % of peak.
        let expect = model.filtered_error_step(t, -split / 2.0);
        worst = worst.max((u - expect).abs() / peak);
        assert!(
            (u - expect).abs() < 0.05 * peak,
            "t={t}: U {u} vs eq.(1) {expect}"
        );
        // CCW detuning -Δf/2·(1 + T(t)): half at once, half with the loop.
        let expect_ccw = k2_ccw * split / 2.0 * (1.0 + model.tracking_step(t - period));
        assert!(
            (ccw - expect_ccw).abs() < 0.05 * k2_ccw * split,
            "t={t}: CCW {ccw} vs {expect_ccw}"
        );
    }
    println!("worst |U - eq.(1)| / peak = {worst:.4}");
    // Settled: the error is nulled, the output holds the full step.
    let &(_, u_end, ccw_end) = out.last().unwrap();
    assert!(u_end.abs() < 0.01 * peak);
    assert!((ccw_end / (k2_ccw * split) - 1.0).abs() < 0.01);
}

#[test]
fn sawtooth_step_follows_eq_2_through_the_lock() {
    // Push-pull: the CW light moves by +f, so eq. (2) with K1' = -f; the CCW detuning by
    // -f·(1 + T(t)), like the table's -Δf/2·(1 + T) with Δf = 2f.
    let config = quiet(&["modulator.drive=push_pull", "turntable.latitude_deg=0"]);
    let gyro = Gyro::new(&config, Engine::Field, 1).unwrap();
    let model = gyro.lock_model();
    let f = 408.0;
    let saw = SawtoothSetting {
        frequency_hz: f,
        amplitude_vpp: 13.68,
        ramp: Ramp::Rising,
    };
    let (period, out) = step(&config, Input::Sawtooth(saw), 300);
    let peak = (0..2000)
        .map(|i| model.filtered_error_step(i as f64 * 1e-6, -f).abs())
        .fold(0.0, f64::max);
    let k2 = model.discriminant_per_hz;
    for &(t, u, ccw) in &out {
        let expect = model.filtered_error_step(t, -f);
        assert!(
            (u - expect).abs() < 0.05 * peak,
            "t={t}: U {u} vs eq.(2) {expect}"
        );
        let expect_ccw = k2 * f * (1.0 + model.tracking_step(t - period));
        assert!(
            (ccw - expect_ccw).abs() < 0.05 * 2.0 * k2 * f,
            "t={t}: {ccw} vs {expect_ccw}"
        );
    }
}
