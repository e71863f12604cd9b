//! The per-sample ADC (`detector.adc_per_sample`) against the statistical model of the half
//! sums, its quantization, and its clipping.

mod common;

use common::*;
use rfog_sim::{Engine, Gyro, Input};

fn saw(config: &rfog_config::GyroConfig, rate: f64) -> Input {
    Input::Sawtooth(
        config
            .sawtooth()
            .setting_for_rate(rate, config.sawtooth_amplitude_vpp()),
    )
}

/// Mean and standard deviation of the output over `seconds` at 30 °/s.
fn output(config: &rfog_config::GyroConfig, seed: u64, seconds: f64) -> (f64, f64, u64) {
    let mut gyro = Gyro::new(config, Engine::Field, seed).unwrap();
    gyro.set_input(saw(config, 30.0)).unwrap();
    for _ in 0..3 {
        gyro.next_sample();
    }
    let n = (seconds * gyro.output_rate_hz()) as usize;
    let v: Vec<f64> = (0..n).map(|_| gyro.next_sample().output_counts).collect();
    let mean = v.iter().sum::<f64>() / n as f64;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    (mean, var.sqrt(), gyro.adc_clipped_samples())
}

#[test]
fn a_dithered_per_sample_adc_matches_the_statistical_model() {
    // Detector noise only (the laser's would hide it); the thermal noise dithers the ADC.
    let stat = paper(&["laser.linewidth_hz=0"]);
    let real = paper(&["laser.linewidth_hz=0", "detector.adc_per_sample=true"]);
    let (m_stat, sd_stat, clips_stat) = output(&stat, 3, 1.0);
    let (m_real, sd_real, clips_real) = output(&real, 3, 1.0);
    println!("statistical {m_stat:.1} ± {sd_stat:.1}, per sample {m_real:.1} ± {sd_real:.1}");
    assert_eq!((clips_stat, clips_real), (0, 0));
    // 100 samples each: the means agree within their noise, the noise within 25 %.
    assert!(
        (m_real - m_stat).abs() < 4.0 * sd_stat / 10.0 * 2f64.sqrt(),
        "{m_real} vs {m_stat}"
    );
    assert!(
        (sd_real / sd_stat - 1.0).abs() < 0.25,
        "{sd_real} vs {sd_stat}"
    );
}

#[test]
fn samples_are_quantized_to_the_adc_codes() {
    // No analog noise at all, 8 bits: each half sum is a whole number of LSBs (the trapezoid
    // closing weighs two samples by one half), so the period's error times samples·peak/LSB is
    // a multiple of 1/2.
    let config = quiet(&["detector.adc_per_sample=true", "detector.adc_bits=8"]);
    let d = &config.detector;
    let peak_v = config.laser.power_w / 2.0
        * config.resonator().peak_transmission()
        * d.responsivity_a_per_w
        * d.transimpedance_v_per_a;
    let lsb_v = d.adc_full_scale_v / 256.0;
    let mut gyro = Gyro::new(&config, Engine::Field, 1).unwrap();
    gyro.set_input(saw(&config, 20.0)).unwrap();
    let samples = gyro.timing().samples_per_half() as f64;
    let mut distinct = std::collections::BTreeSet::new();
    for _ in 0..200 {
        let [cw, ccw] = gyro.step_period();
        for e in [cw, ccw] {
            let halves = 2.0 * e * samples * peak_v / lsb_v;
            assert!((halves - halves.round()).abs() < 1e-6, "{halves}");
            distinct.insert(halves.round() as i64);
        }
    }
    // And the statistical model (noise off) is not quantized: its errors are not on that grid.
    let mut plain = Gyro::new(&quiet(&["detector.adc_bits=8"]), Engine::Field, 1).unwrap();
    plain.set_input(saw(&config, 20.0)).unwrap();
    let off_grid = (0..200).any(|_| {
        let halves = 2.0 * plain.step_period()[1] * samples * peak_v / lsb_v;
        (halves - halves.round()).abs() > 1e-3
    });
    assert!(off_grid);
    assert!(distinct.len() > 2, "{distinct:?}");
}

#[test]
fn noise_peaks_above_full_scale_are_clipped_and_counted() {
    // Full scale a hair above the resonance peak and a noisy preamplifier (0.23 V rms per
    // sample against the 0.55 V between the locked signal, about 0.46 of the peak, and full
    // scale): the noise's peaks clip.
    let base = paper(&["detector.thermal_noise_a_per_rthz=1e-8"]);
    let d = &base.detector;
    let peak_v = base.laser.power_w / 2.0
        * base.resonator().peak_transmission()
        * d.responsivity_a_per_w
        * d.transimpedance_v_per_a;
    let fs = format!("detector.adc_full_scale_v={}", peak_v * 1.0005);
    let noisy = "detector.thermal_noise_a_per_rthz=1e-8";
    let clipped = paper(&[
        &fs,
        noisy,
        "detector.adc_per_sample=true",
        "laser.linewidth_hz=0",
    ]);
    let (_, _, clips) = output(&clipped, 1, 0.05);
    assert!(clips > 0, "{clips}");
    let statistical = paper(&[&fs, noisy, "laser.linewidth_hz=0"]);
    assert_eq!(output(&statistical, 1, 0.05).2, 0);
}
