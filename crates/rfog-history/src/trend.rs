//! The trend of a gyro's results over its runs.

use serde::{Deserialize, Serialize};

use crate::records::RunId;

/// One run's averaged result of one method.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrendPoint {
    /// The run.
    pub run_id: RunId,
    /// Its unique name.
    pub run_uid: String,
    /// When it began, UTC, ISO 8601.
    pub started_at: String,
    /// Scale factor K, output units per °/s.
    pub scale_factor_per_deg_s: f64,
    /// Nonlinearity, paper eq. (10), a fraction.
    pub nonlinearity_fraction: f64,
    /// Bias, °/h.
    pub bias_deg_h: Option<f64>,
}

/// The results of one gyro and one method over its completed runs, oldest first.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trend {
    /// Serial number of the gyro.
    pub gyro_serial: String,
    /// Input method.
    pub method: String,
    /// One point per run.
    pub points: Vec<TrendPoint>,
    /// Change of K from the first run to the last, ppm of the first.
    pub scale_factor_change_ppm: f64,
    /// Sample standard deviation of K over the runs, ppm of the mean; `None` below two runs.
    pub scale_factor_spread_ppm: Option<f64>,
    /// Largest nonlinearity over the runs, a fraction.
    pub nonlinearity_max_fraction: f64,
    /// Change of the bias from the first run to the last, °/h; `None` where either lacks it.
    pub bias_change_deg_h: Option<f64>,
}

impl Trend {
    /// Summarizes the points (oldest first) of one gyro and method; `None` without points.
    pub fn from_points(gyro_serial: &str, method: &str, points: Vec<TrendPoint>) -> Option<Self> {
        let first = points.first()?;
        let last = points.last()?;
        let ks: Vec<f64> = points.iter().map(|p| p.scale_factor_per_deg_s).collect();
        let n = ks.len() as f64;
        let mean = ks.iter().sum::<f64>() / n;
        let spread = (ks.len() >= 2).then(|| {
            let var = ks.iter().map(|k| (k - mean).powi(2)).sum::<f64>() / (n - 1.0);
            var.sqrt() / mean.abs() * 1e6
        });
        Some(Trend {
            gyro_serial: gyro_serial.to_owned(),
            method: method.to_owned(),
            scale_factor_change_ppm: (last.scale_factor_per_deg_s - first.scale_factor_per_deg_s)
                / first.scale_factor_per_deg_s.abs()
                * 1e6,
            scale_factor_spread_ppm: spread,
            nonlinearity_max_fraction: points
                .iter()
                .map(|p| p.nonlinearity_fraction)
                .fold(0.0, f64::max),
            bias_change_deg_h: last.bias_deg_h.zip(first.bias_deg_h).map(|(b, a)| b - a),
            points,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(id: i64, k: f64, nl: f64, bias: Option<f64>) -> TrendPoint {
        TrendPoint {
            run_id: RunId(id),
            run_uid: format!("run-{id}"),
            started_at: String::new(),
            scale_factor_per_deg_s: k,
            nonlinearity_fraction: nl,
            bias_deg_h: bias,
        }
    }

    #[test]
    fn summary_by_hand() {
        let t = Trend::from_points(
            "SN1",
            "equivalent",
            vec![
                point(1, 100_000.0, 0.002, Some(1.0)),
                point(2, 100_010.0, 0.003, None),
                point(3, 100_020.0, 0.001, Some(1.5)),
            ],
        )
        .unwrap();
        assert!((t.scale_factor_change_ppm - 200.0).abs() < 1e-9);
        // std of 100000, 100010, 100020 is 10; 10 / 100010 = 99.99 ppm.
        assert!((t.scale_factor_spread_ppm.unwrap() - 1e7 / 100_010.0).abs() < 1e-9);
        assert_eq!(t.nonlinearity_max_fraction, 0.003);
        assert_eq!(t.bias_change_deg_h, Some(0.5));
    }

    #[test]
    fn single_run_has_no_spread_and_empty_has_no_trend() {
        let t = Trend::from_points("SN1", "turntable", vec![point(1, 5.0, 0.0, None)]).unwrap();
        assert_eq!(t.scale_factor_spread_ppm, None);
        assert_eq!(t.scale_factor_change_ppm, 0.0);
        assert_eq!(t.bias_change_deg_h, None);
        assert!(Trend::from_points("SN1", "turntable", Vec::new()).is_none());
    }
}
