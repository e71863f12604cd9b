//! Output linearization through the public API: analytic curves inverted to their known
//! inverses, the cross-validation choosing the family that the truth belongs to, the
//! fixed-point table against the float table and the generated C header compiled and run.

use rfog_analysis::linearize::{
    fit_inverse, to_c_header, to_csv, CalibrationPoint, CompensationTable, Family, LinearizeOptions,
};
use rfog_analysis::{scale_factor, FitOptions, Point};

/// A grid of `n` rates over ±`full_deg_s` with outputs from `forward`.
fn grid(n: usize, full_deg_s: f64, forward: impl Fn(f64) -> f64) -> Vec<CalibrationPoint> {
    (0..n)
        .map(|i| {
            let rate_deg_s = -full_deg_s + 2.0 * full_deg_s * i as f64 / (n - 1) as f64;
            CalibrationPoint {
                rate_deg_s,
                output: forward(rate_deg_s),
            }
        })
        .collect()
}

/// An open-loop-like output: K·B·tanh(Ω/B), with the paper's order of curvature (B = 600 °/s
/// bends the output by 0.23 % at 50 °/s) and an offset. Its inverse is B·atanh((F − F0)/(K·B)).
const K: f64 = 141_500.0;
const B_DEG_S: f64 = 600.0;
const F0: f64 = 400.0;
fn forward(rate_deg_s: f64) -> f64 {
    K * B_DEG_S * (rate_deg_s / B_DEG_S).tanh() + F0
}
fn inverse(output: f64) -> f64 {
    B_DEG_S * ((output - F0) / (K * B_DEG_S)).atanh()
}

#[test]
fn a_saturating_curve_is_inverted_to_its_analytic_inverse() {
    let points = grid(101, 50.0, forward);
    let fit = fit_inverse(&points, &LinearizeOptions::default()).unwrap();
    let table = CompensationTable::from_fit(&fit, 25.0, "tanh").unwrap();
    // Off the grid (0.37 °/s steps between the 1 °/s grid points) and within it.
    let worst_ppm = (0..=270)
        .map(|i| -49.95 + 0.37 * i as f64)
        .map(|rate| {
            let f = forward(rate);
            // The table against the analytic inverse (not against the rate we started from).
            (table.rate_deg_s(f) - inverse(f)).abs() / 50.0 * 1e6
        })
        .fold(0.0, f64::max);
    assert!(
        worst_ppm < 0.2,
        "{worst_ppm} ppm from the analytic inverse ({})",
        table.model
    );
    // Eq. (10) nonlinearity of an 11-point test, raw and linearized: the curvature is gone.
    let nl = |out: &dyn Fn(f64) -> f64| {
        let pts: Vec<Point> = (-5..=5)
            .map(|i| {
                let rate_deg_s = 9.7 * i as f64; // off the 1 °/s grid
                Point {
                    rate_deg_s,
                    mean: out(forward(rate_deg_s)),
                    std: 0.0,
                    n: 1,
                }
            })
            .collect();
        scale_factor(&pts, &FitOptions::default())
            .unwrap()
            .nonlinearity_ppm
    };
    let raw_ppm = nl(&|f| f);
    assert!(raw_ppm > 500.0, "{raw_ppm}");
    let lin_ppm = nl(&|f| table.linearized_output(f));
    assert!(lin_ppm < 0.2, "{lin_ppm}");
    assert!(table.tabulation_error_ppm <= 0.05);
    assert!(table.residual_max_ppm < 0.2 && table.cv_rms_ppm < 0.2);
}

#[test]
fn cross_validation_picks_the_family_of_the_truth() {
    // Rate a cubic polynomial of the output: only the polynomial family holds it exactly.
    let cubic = grid(61, 50.0, |r| 3.0 * r);
    let points: Vec<CalibrationPoint> = cubic
        .iter()
        .map(|p| CalibrationPoint {
            rate_deg_s: p.output / 3.0 + 2e-5 * (p.output / 3.0).powi(3),
            output: p.output,
        })
        .collect();
    let fit = fit_inverse(&points, &LinearizeOptions::default()).unwrap();
    assert_eq!(
        fit.curve.basis.family,
        Family::Polynomial,
        "{:?}",
        fit.candidates
    );
    assert!(fit.curve.basis.complexity >= 3);
    // Rate piecewise linear in the output with a kink at the middle output: only the
    // piecewise-linear family holds it exactly.
    let points: Vec<CalibrationPoint> = grid(61, 50.0, |r| 100.0 * r)
        .into_iter()
        .map(|p| CalibrationPoint {
            rate_deg_s: if p.output < 0.0 {
                p.output / 100.0
            } else {
                p.output / 90.0
            },
            output: p.output,
        })
        .collect();
    let fit = fit_inverse(&points, &LinearizeOptions::default()).unwrap();
    assert_eq!(
        fit.curve.basis.family,
        Family::PiecewiseLinear,
        "{:?}",
        fit.candidates
    );
    let table = CompensationTable::from_fit(&fit, 20.0, "kink").unwrap();
    assert!((table.rate_deg_s(-2500.0) + 25.0).abs() < 1e-9);
    assert!((table.rate_deg_s(2700.0) - 30.0).abs() < 1e-9);
    assert_eq!(table.tabulation_error_ppm, 0.0, "its own knots");
}

#[test]
fn noise_gives_a_cross_validated_error_of_the_noise_level() {
    // A deterministic ±σ√3 uniform-like sequence (golden-ratio steps) of rms σ = 1e-3 °/s.
    let sigma = 1e-3;
    let points: Vec<CalibrationPoint> = grid(101, 50.0, forward)
        .into_iter()
        .enumerate()
        .map(|(i, p)| {
            let u = (i as f64 * 0.618_033_988_749_895).fract() - 0.5;
            CalibrationPoint {
                rate_deg_s: p.rate_deg_s + u * sigma * 12f64.sqrt(),
                output: p.output,
            }
        })
        .collect();
    let fit = fit_inverse(&points, &LinearizeOptions::default()).unwrap();
    // Held-out error a little above σ, the residuals near σ, the curve's uncertainty
    // well below (it averages the noise over many points).
    assert!(
        fit.cv_rms_deg_s > 0.9 * sigma && fit.cv_rms_deg_s < 1.5 * sigma,
        "{}",
        fit.cv_rms_deg_s
    );
    assert!(
        (fit.residual_rms_deg_s / sigma - 1.0).abs() < 0.1,
        "{} ({:?})",
        fit.residual_rms_deg_s,
        fit.curve.basis
    );
    assert!(
        fit.uncertainty_deg_s < 0.5 * sigma,
        "{}",
        fit.uncertainty_deg_s
    );
    // The curve follows the truth to within its uncertainty (a few of them), not the noise.
    let worst = (0..200)
        .map(|i| -49.0 + 0.49 * i as f64)
        .map(|r| (fit.curve.rate_deg_s(forward(r)) - r).abs())
        .fold(0.0, f64::max);
    assert!(worst < 4.0 * fit.uncertainty_deg_s + 1e-5, "{worst}");
}

#[test]
fn fixed_point_tables_lose_what_their_word_length_allows() {
    let fit = fit_inverse(&grid(101, 50.0, forward), &LinearizeOptions::default()).unwrap();
    let table = CompensationTable::from_fit(&fit, 25.0, "tanh").unwrap();
    let t32 = table.clone().with_fixed_point(32).unwrap();
    let f32 = t32.fixed_point.as_ref().unwrap();
    assert!(
        f32.max_loss_ppm < 0.05, // the requirement is 5 ppm
        "{}",
        f32.max_loss_ppm
    );
    // Check the stated loss independently, on inputs of our own.
    for rate in [-50.0, -17.3, 0.0, 0.4, 29.9, 50.0] {
        let x = forward(rate);
        let diff_ppm = (f32.rate_deg_s(x) - table.rate_deg_s(x.round())).abs() / 50.0 * 1e6;
        assert!(diff_ppm <= f32.max_loss_ppm + 1e-9, "{rate}: {diff_ppm}");
    }
    // 16-bit words: the rate's LSB is 2^-8 °/s, so the loss is tens of ppm, and stated.
    let f16 = table
        .clone()
        .with_fixed_point(16)
        .unwrap()
        .fixed_point
        .unwrap();
    assert_eq!(f16.rate_frac_bits, 15 - 7);
    let lsb_ppm = 1.0 / 256.0 / 50.0 * 1e6;
    assert!(
        f16.max_loss_ppm > 0.3 * lsb_ppm && f16.max_loss_ppm < 3.0 * lsb_ppm,
        "{} vs LSB {lsb_ppm}",
        f16.max_loss_ppm
    );
    assert!(table.clone().with_fixed_point(8).is_err());
    assert!(table.with_fixed_point(33).is_err());
}

#[test]
fn the_c_header_computes_what_the_table_computes() {
    let fit = fit_inverse(&grid(101, 50.0, forward), &LinearizeOptions::default()).unwrap();
    let table = CompensationTable::from_fit(&fit, 25.0, "tanh")
        .unwrap()
        .with_fixed_point(32)
        .unwrap();
    let dir = std::env::temp_dir().join(format!("rfog-lin-c-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("rfog_linearize.h"), to_c_header(&table)).unwrap();
    let inputs: Vec<i64> = [-60.0, -50.0, -12.34, 0.0, 7.77, 49.99, 50.0, 65.0]
        .iter()
        .map(|&r| forward(r).round() as i64)
        .collect();
    let list: Vec<String> = inputs.iter().map(|x| format!("{x}LL")).collect();
    let main = format!(
        "#include <stdio.h>\n#include \"rfog_linearize.h\"\n\
         int main(void) {{\n  const long long xs[] = {{{}}};\n\
         for (unsigned i = 0; i < sizeof xs / sizeof xs[0]; i++)\n\
         printf(\"%lld %.17e\\n\", (long long)rfog_lin_rate_q(xs[i]), rfog_lin_rate_deg_s((double)xs[i]));\n\
         return 0;\n}}\n",
        list.join(", ")
    );
    std::fs::write(dir.join("main.c"), main).unwrap();
    let exe = dir.join("lin");
    let cc = std::process::Command::new("cc")
        .args(["-std=c99", "-Wall", "-Werror", "-O2", "-o"])
        .arg(&exe)
        .arg(dir.join("main.c"))
        .output()
        .expect("a C compiler `cc` (the Rust toolchain's linker) is on PATH");
    assert!(
        cc.status.success(),
        "{}",
        String::from_utf8_lossy(&cc.stderr)
    );
    let run = std::process::Command::new(&exe).output().unwrap();
    let text = String::from_utf8(run.stdout).unwrap();
    let fixed = table.fixed_point.as_ref().unwrap();
    for (line, &x) in text.lines().zip(&inputs) {
        let (q, f) = line.split_once(' ').unwrap();
        assert_eq!(q.parse::<i64>().unwrap(), fixed.rate_q(x), "x = {x}");
        let f: f64 = f.parse().unwrap();
        assert!(
            (f - table.rate_deg_s(x as f64)).abs() < 1e-12,
            "x = {x}: {f}"
        );
    }
    assert_eq!(text.lines().count(), inputs.len());
    std::fs::remove_dir_all(&dir).unwrap();
    // The CSV has one row per breakpoint after its header.
    let csv = to_csv(&table);
    let rows = csv.lines().filter(|l| !l.starts_with('#')).count();
    assert_eq!(rows, table.breakpoints_output.len() + 1);
}

#[test]
fn temperature_and_bad_calibrations() {
    let fit = fit_inverse(&grid(41, 50.0, forward), &LinearizeOptions::default()).unwrap();
    let table = CompensationTable::from_fit(&fit, 25.0, "tanh").unwrap();
    assert_eq!(table.check_temperature(Some(27.0)).warning, None);
    let far = table.check_temperature(Some(40.0)).warning.unwrap();
    assert!(far.contains("40 °C") && far.contains("25 °C"), "{far}");
    assert!(table.check_temperature(None).warning.is_some());
    // An output that turns back is not invertible.
    let folded = grid(41, 50.0, |r| r * r);
    let e = fit_inverse(&folded, &LinearizeOptions::default()).unwrap_err();
    assert!(e.to_string().contains("not monotonic"), "{e}");
    let e = fit_inverse(&grid(6, 50.0, forward), &LinearizeOptions::default()).unwrap_err();
    assert!(e.to_string().contains("need at least 10"), "{e}");
    let mut broken = table.clone();
    broken.breakpoints_output.swap(0, 1);
    assert!(broken.validate().is_err());
}
