//! Pass/fail of a report's results against its limits.

use serde::{Deserialize, Serialize};

use crate::model::ReportModel;

/// One limit applied to one value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Check {
    /// What was checked, e.g. `turntable group 2: nonlinearity (eq. 10)`.
    pub item: String,
    /// The value, in the limit's unit.
    pub value: f64,
    /// The limit as shown, e.g. `≤ 0.300 %`.
    pub limit: String,
    /// Whether the value is within the limit (a non-finite value never is).
    pub pass: bool,
}

/// The overall outcome.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Every check passed.
    Pass,
    /// At least one check failed.
    Fail,
    /// No limits were given.
    NoLimits,
}

/// Every check the model's limits call for, in a fixed order.
pub fn checks(model: &ReportModel) -> Vec<Check> {
    let limits = &model.limits;
    let mut out = Vec::new();
    let mut at_most = |item: String, value: f64, max: f64, shown: String| {
        out.push(Check {
            item,
            value,
            limit: format!("\u{2264} {shown}"),
            pass: value.is_finite() && value <= max,
        });
    };
    for m in &model.methods {
        for g in &m.groups {
            let name = format!("{} group {}", m.method, g.group);
            if let Some(max) = limits.max_nonlinearity_fraction {
                at_most(
                    format!("{name}: nonlinearity (eq. 10), %"),
                    g.fit.nonlinearity.paper_fraction * 100.0,
                    max * 100.0,
                    format!("{:.3} %", max * 100.0),
                );
            }
            if let Some(max) = limits.max_asymmetry_fraction {
                at_most(
                    format!("{name}: asymmetry, ppm"),
                    g.fit.asymmetry_fraction.unwrap_or(f64::NAN) * 1e6,
                    max * 1e6,
                    format!("{:.0} ppm", max * 1e6),
                );
            }
        }
        if let (Some(nominal), Some(tolerance)) = (
            limits.scale_factor_nominal_per_deg_s,
            limits.scale_factor_tolerance_fraction,
        ) {
            at_most(
                format!("{}: |K̄ - {nominal}| / {nominal}, %", m.method),
                ((m.summary.scale_factor_per_deg_s - nominal) / nominal).abs() * 100.0,
                tolerance * 100.0,
                format!("{:.3} %", tolerance * 100.0),
            );
        }
        if let Some(max) = limits.max_repeatability_ppm {
            at_most(
                format!("{}: repeatability of K over groups, ppm", m.method),
                m.summary.repeatability_ppm.unwrap_or(f64::NAN),
                max,
                format!("{max:.0} ppm"),
            );
        }
    }
    if let Some(max) = limits.max_method_deviation_percent {
        for d in &model.comparison {
            at_most(
                format!(
                    "{} vs {}: |deviation of K|, %",
                    d.method, d.reference_method
                ),
                d.deviation_percent.abs(),
                max,
                format!("{max:.3} %"),
            );
        }
    }
    if let Some(max) = limits.max_bias_stability_deg_h {
        for s in &model.static_readings {
            at_most(
                format!("static {}: bias stability, °/h", s.label),
                s.bias_stability_deg_h,
                max,
                format!("{max} °/h"),
            );
        }
    }
    out
}

/// The overall outcome of `checks`.
pub fn verdict(checks: &[Check]) -> Verdict {
    if checks.is_empty() {
        Verdict::NoLimits
    } else if checks.iter().all(|c| c.pass) {
        Verdict::Pass
    } else {
        Verdict::Fail
    }
}
