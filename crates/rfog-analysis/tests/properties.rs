//! Properties of the scale-factor fit that hold for any input.

use proptest::prelude::*;
use rfog_analysis::{scale_factor, FitOptions, Point};

/// Distinct rates (at least two), each with an output.
fn points_strategy() -> impl Strategy<Value = Vec<(f64, f64)>> {
    prop::collection::btree_set(-500i32..=500, 2..15).prop_flat_map(|rates| {
        let n = rates.len();
        (
            Just(
                rates
                    .into_iter()
                    .map(|r| r as f64 / 10.0)
                    .collect::<Vec<f64>>(),
            ),
            prop::collection::vec(-1e3f64..1e3, n),
        )
            .prop_map(|(r, e)| r.into_iter().zip(e).collect())
    })
}

fn points(pairs: &[(f64, f64)]) -> Vec<Point> {
    pairs
        .iter()
        .map(|&(rate_deg_s, mean)| Point {
            rate_deg_s,
            mean,
            std: 1.0,
            n: 100,
        })
        .collect()
}

proptest! {
    /// A noiseless line gives its own slope and bias and zero nonlinearity.
    #[test]
    fn noiseless_line_gives_its_slope(
        rates in prop::collection::btree_set(-500i32..=500, 2..15),
        k in prop_oneof![-2e5f64..-1e-3, 1e-3f64..2e5],
        f0 in -1e4f64..1e4,
    ) {
        let pairs: Vec<(f64, f64)> =
            rates.iter().map(|&r| { let r = r as f64 / 10.0; (r, k * r + f0) }).collect();
        let r = scale_factor(&points(&pairs), &FitOptions::default()).unwrap();
        let scale = k.abs() * 50.0 + f0.abs();
        prop_assert!((r.scale_factor - k).abs() <= 1e-9 * k.abs() + 1e-9 * scale, "{} vs {k}", r.scale_factor);
        prop_assert!((r.bias - f0).abs() <= 1e-9 * scale, "{} vs {f0}", r.bias);
        prop_assert!(r.nonlinearity <= 1e-9, "{}", r.nonlinearity);
    }

    /// Scaling the output by c scales K, the bias and the residuals by c and leaves every
    /// relative figure (nonlinearity, asymmetry) unchanged.
    #[test]
    fn scaling_the_output_scales_k_only(
        pairs in points_strategy(),
        c in prop_oneof![-1e4f64..-1e-2, 1e-2f64..1e4],
    ) {
        let a = scale_factor(&points(&pairs), &FitOptions::default());
        let scaled: Vec<(f64, f64)> = pairs.iter().map(|&(r, f)| (r, c * f)).collect();
        let b = scale_factor(&points(&scaled), &FitOptions::default());
        let (Ok(a), Ok(b)) = (a, b) else {
            return Err(TestCaseError::fail("fit failed"));
        };
        let tol = |x: f64| 1e-9 * x.abs().max(1e-6);
        prop_assert!((b.scale_factor - c * a.scale_factor).abs() <= tol(c * a.scale_factor) + 1e-9 * c.abs());
        prop_assert!((b.nonlinearity - a.nonlinearity).abs() <= 1e-9 * a.nonlinearity.max(1e-3));
        prop_assert!((b.nonlinearity_sf_ppm - a.nonlinearity_sf_ppm).abs() <= 1e-6 * a.nonlinearity_sf_ppm.max(1.0));
        if let (Some(x), Some(y)) = (a.asymmetry, b.asymmetry) {
            prop_assert!((x - y).abs() <= 1e-7 * x.max(1e-3), "{x} {y}");
        }
    }
}
