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
        let exact = ring.square_fm_demod_periodic(detuning, deviation, n as u32);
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
