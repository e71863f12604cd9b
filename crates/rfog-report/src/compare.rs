//! The paper's Table 2 for any runs: per group the scale factor and nonlinearity of each
//! method, the averages, and the deviation between the methods. Made from report models, so
//! `rfog compare`, its JSON and the report's section across runs show the same numbers.

use crate::format::{fixed, significant};
use crate::model::ReportModel;
pub use crate::model::{GroupComparison, MethodComparison, RunComparison};

impl RunComparison {
    /// Table 2 of the run that `model` reports, named `run`.
    pub fn of(model: &ReportModel, run: &str) -> Self {
        RunComparison {
            run: run.to_owned(),
            gyro_serial: model.conditions.gyro_serial.clone(),
            status: model.conditions.status.clone(),
            methods: model
                .methods
                .iter()
                .map(|m| MethodComparison {
                    method: m.method.clone(),
                    groups: m
                        .groups
                        .iter()
                        .map(|g| GroupComparison {
                            group: g.group,
                            scale_factor_per_deg_s: g.fit.scale_factor_per_deg_s,
                            nonlinearity_fraction: g.fit.nonlinearity.paper_fraction,
                        })
                        .collect(),
                    scale_factor_per_deg_s: m.summary.scale_factor_per_deg_s,
                    nonlinearity_fraction: m.summary.nonlinearity_fraction,
                    repeatability_ppm: m.summary.repeatability_ppm,
                    expanded_uncertainty_ppm: m.uncertainty.as_ref().map(|u| u.stated.expanded_ppm),
                })
                .collect(),
            deviations: model.comparison.clone(),
        }
    }
}

/// Table 2 of several runs as text cells: a header and, per run, a row per group and an
/// `average` row that carries the deviation between the methods. Methods are the columns, in
/// the order they first appear; a method a run lacks shows `—`.
pub fn table_2(runs: &[RunComparison]) -> (Vec<String>, Vec<Vec<String>>) {
    let mut methods: Vec<&str> = Vec::new();
    for m in runs.iter().flat_map(|r| &r.methods) {
        if !methods.contains(&m.method.as_str()) {
            methods.push(&m.method);
        }
    }
    let mut header = vec!["run".to_owned(), "group".to_owned()];
    for m in &methods {
        header.push(format!("{m}: K (output/(°/s))"));
        header.push(format!("{m}: NL (%)"));
    }
    header.push("deviation of K (%)".to_owned());
    let dash = || "\u{2014}".to_owned();
    let mut rows = Vec::new();
    for run in runs {
        let mut groups: Vec<u32> = run
            .methods
            .iter()
            .flat_map(|m| m.groups.iter().map(|g| g.group))
            .collect();
        groups.sort_unstable();
        groups.dedup();
        for g in groups {
            let mut row = vec![run.run.clone(), g.to_string()];
            for &name in &methods {
                let cell = run
                    .methods
                    .iter()
                    .find(|m| m.method == name)
                    .and_then(|m| m.groups.iter().find(|x| x.group == g));
                match cell {
                    Some(c) => row.extend([
                        significant(c.scale_factor_per_deg_s, 7),
                        fixed(c.nonlinearity_fraction * 100.0, 3),
                    ]),
                    None => row.extend([dash(), dash()]),
                }
            }
            row.push(String::new());
            rows.push(row);
        }
        let mut average = vec![run.run.clone(), "average".to_owned()];
        for &name in &methods {
            match run.methods.iter().find(|m| m.method == name) {
                Some(m) => average.extend([
                    significant(m.scale_factor_per_deg_s, 7),
                    fixed(m.nonlinearity_fraction * 100.0, 3),
                ]),
                None => average.extend([dash(), dash()]),
            }
        }
        let deviations: Vec<String> = run
            .deviations
            .iter()
            .map(|d| {
                let en = d
                    .en_number
                    .map(|en| format!(", En {}", fixed(en, 2)))
                    .unwrap_or_default();
                format!(
                    "{} ({} vs {}{en})",
                    fixed(d.deviation_percent, 2),
                    d.method,
                    d.reference_method
                )
            })
            .collect();
        average.push(if deviations.is_empty() {
            dash()
        } else {
            deviations.join("; ")
        });
        rows.push(average);
    }
    (header, rows)
}
