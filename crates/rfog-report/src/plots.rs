//! The report's plots, built from the model: output against time with the steps (Fig. 4b),
//! input against output with the fitted lines (Fig. 5), residuals against rate, and the Allan
//! deviation of a static reading with its noise-term slopes.

use crate::chart::{Axis, Chart, ErrorBar, MarkerBand, Series, StepMarker, Style};
use crate::format::{fixed, significant};
use crate::model::{ReportModel, StaticReading};
use crate::scale::ScaleKind;

fn axis(label: String, kind: ScaleKind) -> Axis {
    Axis { label, kind }
}

fn series(name: Option<String>, color: usize, style: Style, points: Vec<(f64, f64)>) -> Series {
    Series {
        name,
        color,
        style,
        points,
        error_bars: Vec::new(),
        reference: false,
    }
}

/// Signed rate label of a step marker: `+10`, `0`, `−50`.
fn rate_label(rate_deg_s: f64) -> String {
    let s = fixed(rate_deg_s, if rate_deg_s.fract() == 0.0 { 0 } else { 1 });
    if rate_deg_s > 0.0 {
        format!("+{s}")
    } else {
        s
    }
}

/// Output against time of every method that has a trace, each with its own row of step
/// markers (labelled with the rate in °/s); `None` if no method has one.
pub fn time_plot(model: &ReportModel) -> Option<Chart> {
    let traced: Vec<_> = model
        .methods
        .iter()
        .enumerate()
        .filter_map(|(i, m)| m.trace.as_ref().map(|t| (i, m, t)))
        .filter(|(_, _, t)| !t.samples.is_empty())
        .collect();
    if traced.is_empty() {
        return None;
    }
    Some(Chart {
        id: "plot-time".into(),
        title: "Gyro output against time, steps marked with the input rate (°/s)".into(),
        x: axis(
            "time from the start of the method (s)".into(),
            ScaleKind::Linear,
        ),
        y: axis(
            format!("output ({})", model.conditions.output_unit),
            ScaleKind::Linear,
        ),
        series: traced
            .iter()
            .map(|(i, m, t)| {
                let points = t.samples.iter().map(|[x, y]| (*x, *y)).collect();
                series(Some(format!("{} input", m.method)), *i, Style::Line, points)
            })
            .collect(),
        bands: traced
            .iter()
            .map(|(i, _, t)| MarkerBand {
                color: *i,
                steps: t
                    .steps
                    .iter()
                    .map(|s| StepMarker {
                        start: s.start_s,
                        end: s.end_s,
                        label: rate_label(s.rate_deg_s),
                    })
                    .collect(),
            })
            .collect(),
    })
}

/// Plateau means against input rate, every group, with each method's mean fitted line.
pub fn fit_plot(model: &ReportModel) -> Option<Chart> {
    let mut all = Vec::new();
    for (i, m) in model.methods.iter().enumerate() {
        let points: Vec<(f64, f64)> = m
            .groups
            .iter()
            .flat_map(|g| g.plateaus.iter().map(|p| (p.rate_deg_s, p.mean_output)))
            .collect();
        let rates = points.iter().map(|p| p.0).filter(|r| r.is_finite());
        let (lo, hi) = rates.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), r| {
            (l.min(r), h.max(r))
        });
        if lo > hi {
            continue;
        }
        let (k, f0) = (m.summary.scale_factor_per_deg_s, m.summary.bias_output);
        all.push(series(
            Some(format!("{} plateaus", m.method)),
            i,
            Style::Points,
            points,
        ));
        let sign = if f0 < 0.0 { "\u{2212}" } else { "+" };
        all.push(Series {
            reference: true,
            ..series(
                Some(format!(
                    "{} fit: F = {}·Ω {sign} {}",
                    m.method,
                    significant(k, 6),
                    significant(f0.abs(), 4)
                )),
                i,
                Style::Dashed,
                vec![(lo, k * lo + f0), (hi, k * hi + f0)],
            )
        });
    }
    (!all.is_empty()).then(|| Chart {
        id: "plot-fit".into(),
        title: "Input against output with the fitted lines".into(),
        x: axis("input rate (°/s)".into(), ScaleKind::Linear),
        y: axis(
            format!("output ({})", model.conditions.output_unit),
            ScaleKind::Linear,
        ),
        series: all,
        bands: Vec::new(),
    })
}

/// Fit residuals against input rate, as rate (residual / K), a line per group.
pub fn residual_plot(model: &ReportModel) -> Option<Chart> {
    let mut all = Vec::new();
    for (i, m) in model.methods.iter().enumerate() {
        let mut points = Vec::new();
        for g in &m.groups {
            let k = g.fit.scale_factor_per_deg_s;
            let mut line: Vec<(f64, f64)> = g
                .plateaus
                .iter()
                .map(|p| (p.rate_deg_s, p.residual_output / k))
                .filter(|(x, y)| x.is_finite() && y.is_finite())
                .collect();
            line.sort_by(|a, b| a.0.total_cmp(&b.0));
            points.extend_from_slice(&line);
            all.push(series(None, i, Style::Line, line));
        }
        if !points.is_empty() {
            all.push(series(
                Some(format!("{} (groups joined)", m.method)),
                i,
                Style::Points,
                points,
            ));
        }
    }
    (!all.is_empty()).then(|| Chart {
        id: "plot-residual".into(),
        title: "Fit residual against input rate".into(),
        x: axis("input rate (°/s)".into(), ScaleKind::Linear),
        y: axis(
            "residual as rate, (F − F̂)/K (°/s)".into(),
            ScaleKind::Linear,
        ),
        series: all,
        bands: Vec::new(),
    })
}

/// Allan deviation of static reading number `index` with confidence bars and the slopes of its
/// noise terms; `None` without Allan points.
pub fn allan_plot(reading: &StaticReading, index: usize) -> Option<Chart> {
    let allan = &reading.allan;
    if allan.is_empty() {
        return None;
    }
    let taus = allan
        .iter()
        .map(|a| a.tau_s)
        .filter(|t| *t > 0.0 && t.is_finite());
    let (lo, hi) = taus.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), t| {
        (l.min(t), h.max(t))
    });
    let mut adev = series(
        Some("Allan deviation, confidence interval".into()),
        0,
        Style::Points,
        allan.iter().map(|a| (a.tau_s, a.adev_deg_h)).collect(),
    );
    adev.error_bars = allan
        .iter()
        .map(|a| ErrorBar {
            x: a.tau_s,
            low: a.ci_low_deg_h,
            high: a.ci_high_deg_h,
        })
        .collect();
    let mut all = vec![adev];
    let noise = &reading.noise;
    let slope = |name: String, color: usize, f: &dyn Fn(f64) -> f64| Series {
        reference: true,
        ..series(
            Some(name),
            color,
            Style::Dashed,
            vec![(lo, f(lo)), (hi, f(hi))],
        )
    };
    if lo < hi {
        if let Some(n) = noise.arw_deg_sqrt_h {
            let name = format!("ARW N = {} °/√h (slope −1/2)", significant(n, 3));
            all.push(slope(name, 1, &|tau| 60.0 * n / tau.sqrt()));
        }
        if let Some(b) = noise.bias_instability_deg_h {
            let name = format!("bias instability B = {} °/h (0.664·B)", significant(b, 3));
            all.push(slope(name, 2, &|_| 0.664 * b));
        }
        if let Some(k) = noise.rrw_deg_h_sqrt_h {
            let name = format!("RRW K = {} °/h/√h (slope +1/2)", significant(k, 3));
            all.push(slope(name, 3, &|tau| k * (tau / 3.0).sqrt() / 60.0));
        }
    }
    Some(Chart {
        id: format!("plot-allan-{index}"),
        title: format!("Allan deviation of the static reading {:?}", reading.label),
        x: axis("averaging time τ (s)".into(), ScaleKind::Log),
        y: axis("Allan deviation σ(τ) (°/h)".into(), ScaleKind::Log),
        series: all,
        bands: Vec::new(),
    })
}

/// Every plot the model has data for, in report order.
pub fn all_plots(model: &ReportModel) -> Vec<Chart> {
    let mut plots: Vec<Chart> = [time_plot(model), fit_plot(model), residual_plot(model)]
        .into_iter()
        .flatten()
        .collect();
    plots.extend(
        model
            .static_readings
            .iter()
            .enumerate()
            .filter_map(|(i, r)| allan_plot(r, i)),
    );
    plots
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rate_labels_are_signed() {
        assert_eq!(rate_label(10.0), "+10");
        assert_eq!(rate_label(-50.0), "\u{2212}50");
        assert_eq!(rate_label(0.0), "0");
        assert_eq!(rate_label(2.5), "+2.5");
    }
}
