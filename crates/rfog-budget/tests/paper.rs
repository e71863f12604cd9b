//! The budget of the paper preset: eq. 8's analytic budget against hand arithmetic, the twin's
//! flyback sensitivity against the ~2·t_f·f_saw deficit, and the amplitude's.

use std::path::PathBuf;

use rfog_budget::model::{EquivalentModel, Model};
use rfog_budget::twin::waveform_sensitivities;
use rfog_budget::{method_budget, BudgetOptions};
use rfog_config::GyroConfig;
use rfog_run::budget::WaveformSensitivity;
use rfog_run::Method;

fn paper(overrides: &[&str]) -> GyroConfig {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/paper.toml");
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    GyroConfig::load(&path, &o).unwrap()
}

fn rates() -> Vec<f64> {
    (-5..=5).map(|i| 10.0 * f64::from(i)).collect()
}

/// Sawtooth frequency per °/s of the paper preset by eq. 8 (f = D·Ω/(n·λ)), by hand.
fn hz_per_deg_s() -> f64 {
    0.105 * 1f64.to_radians() / (1.449 * 1550.12e-9)
}

/// A waveform whose flyback lowers the shift by exactly 2·t_f·f_saw and whose amplitude ratio
/// does nothing: eq. 8's inputs and the flyback alone, computable by hand.
fn flyback_only(rates: &[f64]) -> Vec<WaveformSensitivity> {
    rates
        .iter()
        .filter(|r| **r != 0.0)
        .map(|&r| {
            let f = hz_per_deg_s() * r.abs();
            WaveformSensitivity {
                rate_deg_s: r,
                sawtooth_frequency_hz: f,
                configured_deficit_ppm: 0.0,
                per_amplitude_ratio_ppm: 0.0,
                per_amplitude_ratio_squared_ppm: 0.0,
                // -2·f relative per second of flyback = -2·f ppm per µs.
                per_flyback_ppm_per_us: -2.0 * f,
            }
        })
        .collect()
}

#[test]
fn analytic_budget_of_eq_8_against_hand_arithmetic() {
    let config = paper(&[]);
    let u = config.uncertainty.as_ref().unwrap();
    let rates = rates();
    let model = EquivalentModel::new(&config, u, &rates, &flyback_only(&rates));
    let b = method_budget(
        Method::Equivalent,
        &model,
        &BudgetOptions::new(rates.clone()),
    )
    .unwrap();
    let k = &b.scale_factor_ppm;
    let by_name = |name: &str| {
        k.contributions
            .iter()
            .find(|c| c.input.name == name)
            .unwrap_or_else(|| panic!("{name}"))
    };
    // Hand arithmetic (the preset's values): each a relative uncertainty of eq. 8's factors.
    let flyback_lever_deg_s = 2.0 * (1000.0 + 8000.0 + 27000.0 + 64000.0 + 125000.0)
        / (2.0 * (100.0 + 400.0 + 900.0 + 1600.0 + 2500.0)); // Σ|Ω|³/ΣΩ² = 40.909 °/s
    let expected = [
        ("diameter_m", -1e6 / 0.105, 1e6 * 5e-4 / 0.105), // 4761.9 ppm
        ("group_index", 1e6 / 1.449, 1e6 * 9e-4 / 1.449), // 621.1 ppm
        ("wavelength_nm", 1e6 / 1550.12, 1e6 * 0.0115 / 1550.12), // 7.42 ppm
        ("generator_frequency_ppm", 1.0, 0.58),           // ppm per ppm
        (
            "temperature_offset_c",
            1e6 * (1.1e-5 / 1.449 - 23e-6),
            15.409,
        ), // dn/dT/n - α
        ("dn_dt_per_c", 0.0, 0.0),                        // ΔT = 0: second order
        ("thermal_expansion_per_c", 0.0, 0.0),
        (
            "flyback_s",
            -2.0 * hz_per_deg_s() * flyback_lever_deg_s * 1e6,
            2.0 * hz_per_deg_s() * flyback_lever_deg_s * 1e6 * 2e-8, // 1335 ppm
        ),
        ("generator_amplitude_percent", 0.0, 0.0),
        ("v_pi_v", 0.0, 0.0),
    ];
    for (name, sensitivity, contribution) in expected {
        let c = by_name(name);
        let tol = 1e-6 * sensitivity.abs().max(1e-9);
        assert!(
            (c.sensitivity - sensitivity).abs() <= tol,
            "{name}: sensitivity {} against {sensitivity}",
            c.sensitivity
        );
        assert!(
            (c.contribution - contribution).abs() <= 1e-3 * contribution.max(1e-6),
            "{name}: contribution {} ppm against {contribution}",
            c.contribution
        );
    }
    let u_hand = [4761.905f64, 621.118, 7.4188, 0.58, 15.4086, 1335.10]
        .iter()
        .map(|c| c * c)
        .sum::<f64>()
        .sqrt();
    assert!(
        (k.combined_standard_uncertainty - u_hand).abs() < 0.05,
        "{}",
        k.combined_standard_uncertainty
    );
    assert!((k.expanded_uncertainty - 2.0 * u_hand).abs() < 0.1);
    assert!(k.estimate.abs() < 1e-6);
    // The model's own central differences (step u) agree with the analytic coefficients, to
    // their truncation error (u/x)²: 2.3e-5 for the diameter's 1/D.
    let numeric = rfog_analysis::budget::sensitivities(model.inputs(), &mut |x| {
        model.scale_factor_error_ppm(x)
    });
    for (c, n) in model.analytic_sensitivities().iter().zip(&numeric) {
        if let Some(c) = c {
            assert!((c - n).abs() <= 1e-4 * c.abs().max(1.0), "{c} {n}");
        }
    }
    // Rate by rate, at 50 °/s: the flyback's part is 2·f·u(t_f) = 2·40.79 kHz·20 ns = 1632 ppm.
    let at_50 = b
        .applied_rate
        .iter()
        .find(|r| r.rate_deg_s == 50.0)
        .unwrap();
    let fly_50 = 2.0 * hz_per_deg_s() * 50.0 * 2e-8 * 1e6;
    let u_50 = [4761.905f64, 621.118, 7.4188, 0.58, 15.4086, fly_50]
        .iter()
        .map(|c| c * c)
        .sum::<f64>()
        .sqrt();
    // (Rate by rate the sensitivities are central differences: D's truncation error 2.3e-5.)
    assert!(
        (at_50.standard_uncertainty_ppm - u_50).abs() < 0.5,
        "{}",
        at_50.standard_uncertainty_ppm
    );
}

/// The twin's flyback sensitivity, rate by rate, against the ~2·t_f·f_saw deficit of DESIGN §2
/// (field engine and two independent models). That estimate is the first order of the ramp's
/// spectrum; the field engine gives 0.94 of it at 8 kHz (1539 ppm against 1632 ppm for 0.1 µs,
/// `rfog simulate --engine field`, noise off, M = 2) and 0.96-0.98 above: within -10 %/+5 %
/// (a factor 2 or a sign fails).
/// And the amplitude ratio: the shift's response is nearly quadratic about a full ramp and far
/// below eq. 8's proportionality.
#[test]
fn twin_waveform_sensitivities_against_the_flyback_estimate() {
    let config = paper(&[]);
    let rates = [-30.0, 0.0, 10.0, 50.0];
    let w = waveform_sensitivities(&config, &rates).unwrap();
    assert_eq!(w.len(), 3, "the zero rate has no sawtooth");
    for s in &w {
        let estimate = -2.0 * s.sawtooth_frequency_hz; // ppm per µs
        let ratio = s.per_flyback_ppm_per_us / estimate;
        println!("{} °/s: flyback {:.0} ppm/µs against {estimate:.0} ({ratio:.3}); amplitude {:.0} ppm/unit, {:.0} ppm/unit²",
            s.rate_deg_s, s.per_flyback_ppm_per_us, s.per_amplitude_ratio_ppm, s.per_amplitude_ratio_squared_ppm);
        assert!(
            (0.90..=1.05).contains(&ratio),
            "{} °/s: {ratio}",
            s.rate_deg_s
        );
        assert!(
            s.configured_deficit_ppm.abs() < 1.0,
            "an ideal configured ramp: {s:?}"
        );
        // Eq. 8 says 10⁶ ppm per unit of a: the twin's linear slope is below 1 % of it, and
        // the deficit is quadratic (a ±2 % error lowers the shift either way).
        assert!(s.per_amplitude_ratio_ppm.abs() < 1e4, "{s:?}");
        assert!(s.per_amplitude_ratio_squared_ppm < -1e5, "{s:?}");
    }
    // The deficit grows with f_saw: a nonlinearity, not only a bias.
    assert!(w[2].per_amplitude_ratio_squared_ppm < 2.0 * w[1].per_amplitude_ratio_squared_ppm);
}
