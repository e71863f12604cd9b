//! The field engine's resonator against analytic references: the Airy curve, the FWHM, and the
//! square-wave-FM discriminant (exact periodic solution and quasi-static limit).

mod common;

use std::f64::consts::PI;

use common::*;
use rfog_sim::field::{FieldOptics, PeriodDrive, PhaseNoise};
use rfog_sim::Timing;

/// Mean intensity per sample of each half, laser at `detuning_hz` from both resonances, after a
/// period to settle.
fn halves(optics: &mut FieldOptics, timing: &Timing, detuning_hz: f64) -> [f64; 2] {
    let drive = PeriodDrive::steady(detuning_hz);
    optics.run_period(&drive);
    optics.run_period(&drive);
    let s = optics.run_period(&drive).sums[0];
    let n = timing.samples_per_half() as f64;
    [s[0] / n, s[1] / n]
}

fn optics(config: &rfog_config::GyroConfig, deviation_hz: f64) -> (FieldOptics, Timing) {
    let timing = Timing::new(config).unwrap();
    let r = config.resonator().round_trip_amplitude;
    let o = FieldOptics::new(timing, r, deviation_hz, (0.0, PhaseNoise::Off), 0.0, 0);
    (o, timing)
}

#[test]
fn steady_state_is_the_airy_curve_and_fwhm_is_fsr_over_finesse() {
    for m in ["1", "3"] {
        let config = quiet(&[&format!("simulation.substeps_per_round_trip={m}")]);
        let ring = config.resonator();
        let (mut o, timing) = optics(&config, 0.0);
        let fsr = ring.fsr_hz;
        for detuning in [0.0, 30e3, -130e3, 400e3, 2e6, -5e6] {
            let [up, down] = halves(&mut o, &timing, detuning);
            let airy = ring.transmission(detuning) / ring.peak_transmission();
            assert!(
                (up - airy).abs() < 0.01 * airy,
                "M={m} {detuning}: {up} vs {airy}"
            );
            assert!((up - down).abs() < 1e-12);
        }
        // Half-power point by bisection on the engine's own steady state.
        let (mut lo, mut hi) = (0.0, fsr / 4.0);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if halves(&mut o, &timing, mid)[0] > 0.5 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let fwhm = lo + hi;
        let expect = fsr / ring.finesse();
        assert!(
            (fwhm - expect).abs() < 0.01 * expect,
            "M={m}: {fwhm} vs {expect}"
        );
    }
}

/// Steady-state field (normalized, peak 1) at a light detuning: (1-R)/(1 - R·e^{iθ}).
fn steady_field(r: f64, detuning_hz: f64, fsr_hz: f64) -> (f64, f64) {
    let theta = -2.0 * PI * detuning_hz / fsr_hz;
    let (dr, di) = (1.0 - r * theta.cos(), -r * theta.sin());
    let d2 = dr * dr + di * di;
    ((1.0 - r) * dr / d2, -(1.0 - r) * di / d2)
}

/// The demodulated error of square-wave FM of ±`deviation_hz` on the ring's recursion
/// G_k = κ1 + R·e^{-2πiτ·ν_k}·G_{k-1}, sampled at the end of each round trip (the switches fall
/// on samples), each half's sum closed into the trapezoid rule, in closed form: the periodic
/// steady state is G_0 = (Σ inputs propagated over a period)/(1 - Π multipliers).
fn trapezoid_periodic_demod(
    r: f64,
    tau_s: f64,
    detuning_hz: f64,
    deviation_hz: f64,
    half: usize,
) -> f64 {
    use num_complex::Complex64;
    let multiplier = |nu: f64| Complex64::from_polar(r, -2.0 * PI * tau_s * nu);
    let nus: Vec<f64> = (0..2 * half)
        .map(|k| {
            if k < half {
                detuning_hz + deviation_hz
            } else {
                detuning_hz - deviation_hz
            }
        })
        .collect();
    let c = Complex64::new(1.0 - r, 0.0);
    // One period from G = 0 gives the inputs' sum; the product of the multipliers closes it.
    let (mut g, mut product) = (Complex64::new(0.0, 0.0), Complex64::new(1.0, 0.0));
    for &nu in &nus {
        g = c + multiplier(nu) * g;
        product *= multiplier(nu);
    }
    let mut g = g / (1.0 - product);
    let mut intensity = vec![g.norm_sqr()];
    for &nu in &nus {
        g = c + multiplier(nu) * g;
        intensity.push(g.norm_sqr());
    }
    // intensity[k + 1] is step k's; intensity[0] the previous period's last step's.
    let trapezoid = |from: usize, to: usize| {
        intensity[from + 1..=to].iter().sum::<f64>() + 0.5 * (intensity[from] - intensity[to])
    };
    (trapezoid(0, half) - trapezoid(half, 2 * half)) / half as f64
}

#[test]
fn discriminant_matches_the_exact_periodic_solution_and_the_quasi_static_curve() {
    let config = quiet(&[]);
    let ring = config.resonator();
    let deviation = config.modulator.triangle_deviation_hz;
    let (mut o, timing) = optics(&config, deviation);
    let n = timing.half_steps();
    let r = ring.round_trip_amplitude;
    let fsr = ring.fsr_hz;
    let mut largest_share = 0.0f64;
    for detuning in [-400e3, -150e3, -41e3, -8e3, 0.0, 3e3, 60e3, 250e3, 1e6] {
        let [up, down] = halves(&mut o, &timing, detuning);
        let engine = up - down;
        // The same recursion solved in closed form: agreement to rounding.
        let exact = trapezoid_periodic_demod(r, timing.round_trip_s, detuning, deviation, n);
        assert!(
            (engine - exact).abs() < 1e-9,
            "{detuning}: {engine} vs {exact}"
        );
        // The quasi-static discriminant differs by the transient after each switch. Within a
        // half the field relaxes as G_ss + m^k·Δ, |m| = R, from Δ ≈ G_ss(other half) - G_ss, so
        // |Σ_k (|G_k|² - |G_ss|²)| ≤ 2|G_ss||Δ|·R/(1-R) + |Δ|²·R²/(1-R²) per half; divided by N
        // per half and summed over the two halves it bounds |D - D_qs|.
        let quasi = ring.discriminant(detuning, deviation);
        let a = steady_field(r, detuning + deviation, fsr);
        let b = steady_field(r, detuning - deviation, fsr);
        let delta = ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt();
        let per_half = |g: (f64, f64)| {
            let g = (g.0 * g.0 + g.1 * g.1).sqrt();
            2.0 * g * delta * r / (1.0 - r) + delta * delta * r * r / (1.0 - r * r)
        };
        let bound = (per_half(a) + per_half(b)) / n as f64;
        let gap = (engine - quasi).abs();
        assert!(gap <= bound, "{detuning}: |{engine} - {quasi}| > {bound}");
        largest_share = largest_share.max(gap / bound);
    }
    // The transient is real physics: the gap is a good part of its bound somewhere.
    assert!(largest_share > 0.2, "{largest_share}");
}

/// The adjoint phase-noise response sums to the slope of the mean (linewidth-broadened)
/// discriminant: a constant laser frequency ν is phase increments 2πν·τ/M in every sub-step.
#[test]
fn phase_noise_response_sums_to_the_broadened_slope() {
    for substeps in [
        "simulation.substeps_per_round_trip=1",
        "simulation.substeps_per_round_trip=3",
    ] {
        let config = paper(&[substeps]);
        let timing = Timing::new(&config).unwrap();
        let r = config.resonator().round_trip_amplitude;
        let deviation = config.modulator.triangle_deviation_hz;
        let linewidth = (config.laser.linewidth_hz, PhaseNoise::Expected);
        let mut optics = FieldOptics::new(timing, r, deviation, linewidth, 0.0, 0);
        let n = timing.samples_per_half() as f64;
        for detuning in [0.0, 24e3, -41e3] {
            let response = optics.phase_noise_response([detuning, detuning + 60e3]);
            for (lane, at) in [(0, detuning), (1, detuning + 60e3)] {
                let per_hz = 2.0 * PI * timing.round_trip_s / timing.substeps as f64;
                let summed: f64 = response[lane].iter().sum::<f64>() * per_hz;
                let mut error = |x: f64| {
                    let drive = PeriodDrive::steady(x);
                    optics.run_period(&drive);
                    optics.run_period(&drive);
                    let s = optics.run_period(&drive).sums[0];
                    (s[0] - s[1]) / n
                };
                let h = 5.0;
                let slope = (error(at + h) - error(at - h)) / (2.0 * h);
                assert!(
                    (summed / slope - 1.0).abs() < 1e-5,
                    "{substeps} at {at} Hz: {summed:e} vs {slope:e}"
                );
            }
        }
    }
}

/// The trapezoid rule over each half makes the discriminant converge at one sub-grid: the
/// slope at lock and the error at the 50 °/s detuning against M (the M → ∞ limit by Richardson
/// extrapolation of the two finest, whose difference bounds what is left).
#[test]
fn discriminant_converges_at_one_sample_per_round_trip() {
    let rows: Vec<(u32, f64, f64)> = [1u32, 2, 4, 8, 16]
        .iter()
        .map(|&m| {
            let config = quiet(&[&format!("simulation.substeps_per_round_trip={m}")]);
            let table = tone_table(&config);
            let h = 10.0;
            let slope = (table.error(h) - table.error(-h)) / (2.0 * h);
            (m, slope, table.error(-40.8e3))
        })
        .collect();
    let (_, s8, e8) = rows[3];
    let (_, s16, e16) = rows[4];
    // Second-order convergence: the limit is x16 + (x16 - x8)/3.
    let (slope_limit, error_limit) = (s16 + (s16 - s8) / 3.0, e16 + (e16 - e8) / 3.0);
    println!("  M   slope/limit - 1   error(-40.8 kHz)/limit - 1");
    for &(m, slope, error) in &rows {
        println!(
            "{m:3}   {:+.2e}         {:+.2e}",
            slope / slope_limit - 1.0,
            error / error_limit - 1.0
        );
    }
    let (_, s1, e1) = rows[0];
    assert!(
        (s1 / slope_limit - 1.0).abs() < 1e-3,
        "{s1} vs {slope_limit}"
    );
    assert!(
        (e1 / error_limit - 1.0).abs() < 1e-3,
        "{e1} vs {error_limit}"
    );
    // And it is a real convergence, not a coincidence at one point: every M agrees.
    for &(m, slope, _) in &rows {
        assert!((slope / slope_limit - 1.0).abs() < 1e-5, "M = {m}: {slope}");
    }
}
