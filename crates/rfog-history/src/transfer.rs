//! Transfer calibration between the methods: a run with both methods records, per gyro serial,
//! c = K_turntable/K_equivalent with its standard uncertainty; a later equivalent-only run is
//! corrected by it (K·c, uncertainties combined), so the sawtooth alone gives the table's scale
//! factor (in a thermal chamber, beyond a table's rate limit).
//!
//! The uncertainties are the runs' own statistics, as their results state them
//! ([`rfog_run::results::statistical_ppm`]): the spread of K over the groups over √groups, or
//! the one group's fit standard error. Systematic terms (the error budget) are not in them.

use std::path::Path;

use rusqlite::{params, OptionalExtension};
use serde::{Deserialize, Serialize};

use rfog_run::calibration::EquivalentInputBasis;
use rfog_run::results::{MethodResults, RunResults};
use rfog_run::Method;

use crate::{History, HistoryError, Result, RunId};

/// A transfer coefficient as recorded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Transfer {
    /// The both-methods run it comes from (history row id).
    pub run_id: RunId,
    /// That run's directory name (`run.json`'s `run_id`).
    pub run_name: String,
    /// Gyro serial.
    pub gyro_serial: String,
    /// When that run started, UTC, RFC 3339.
    pub started_at: String,
    /// c = K_turntable/K_equivalent.
    pub coefficient: f64,
    /// Its standard uncertainty.
    pub coefficient_uncertainty: f64,
    /// The turntable's K and its standard uncertainty, output per °/s.
    pub k_turntable: f64,
    /// u(K_turntable).
    pub u_k_turntable: f64,
    /// The equivalent input's K and its standard uncertainty, output per °/s.
    pub k_equivalent: f64,
    /// u(K_equivalent).
    pub u_k_equivalent: f64,
    /// What that run's equivalent input was built from; `None` for a transfer recorded by an
    /// rfog that did not keep it.
    #[serde(default)]
    pub equivalent_input: Option<EquivalentInputBasis>,
}

/// A scale factor with its standard uncertainty from the run's statistics.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ScaleFactorEstimate {
    /// K, output per °/s (mean over the groups).
    pub k: f64,
    /// Its standard uncertainty.
    pub u_k: f64,
}

/// A method's K (the mean over its groups) and its statistical standard uncertainty: the run's
/// own ([`rfog_run::results::statistical_ppm`], what its stated uncertainty holds), so u(c) and
/// the run's stated statistics agree; `None` without groups or without a finite uncertainty.
pub fn scale_factor_estimate(m: &MethodResults) -> Option<ScaleFactorEstimate> {
    if m.groups.is_empty() {
        return None;
    }
    let k = m.average.scale_factor;
    let u_k = 1e-6 * rfog_run::results::statistical_ppm(m) * k.abs();
    (k.is_finite() && u_k.is_finite()).then_some(ScaleFactorEstimate { k, u_k })
}

/// The transfer coefficient of a run's results, when it has both methods: (c, u(c), K_t, K_e).
pub fn transfer_of_results(
    results: &RunResults,
) -> Option<(f64, f64, ScaleFactorEstimate, ScaleFactorEstimate)> {
    let of = |method| {
        results
            .methods
            .iter()
            .find(|m| m.method == method)
            .and_then(scale_factor_estimate)
    };
    let (t, e) = (of(Method::Turntable)?, of(Method::Equivalent)?);
    let c = t.k / e.k;
    let u_c = c.abs() * ((t.u_k / t.k).powi(2) + (e.u_k / e.k).powi(2)).sqrt();
    (c.is_finite() && u_c.is_finite()).then_some((c, u_c, t, e))
}

/// An equivalent-input K corrected by a transfer coefficient.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TransferCorrection {
    /// The transfer used.
    pub transfer: Transfer,
    /// The run's own equivalent-input K and its statistical uncertainty.
    pub k_equivalent: f64,
    /// u(K_equivalent).
    pub u_k_equivalent: f64,
    /// K·c: the table's scale factor as the sawtooth measures it.
    pub k_corrected: f64,
    /// Its standard uncertainty, u(K)/K and u(c)/c combined.
    pub u_k_corrected: f64,
    /// Age of the transfer at this run's start, s.
    pub transfer_age_s: f64,
}

/// Corrects an equivalent-input estimate by `transfer`; `started_at` is this run's start (RFC
/// 3339) for the transfer's age.
pub fn correct(
    estimate: ScaleFactorEstimate,
    transfer: &Transfer,
    started_at: &str,
) -> TransferCorrection {
    let k = estimate.k * transfer.coefficient;
    let u = k.abs()
        * ((estimate.u_k / estimate.k).powi(2)
            + (transfer.coefficient_uncertainty / transfer.coefficient).powi(2))
        .sqrt();
    let age = transfer_age_s(transfer, started_at);
    TransferCorrection {
        transfer: transfer.clone(),
        k_equivalent: estimate.k,
        u_k_equivalent: estimate.u_k,
        k_corrected: k,
        u_k_corrected: u,
        transfer_age_s: age,
    }
}

/// Age of `transfer` at `at` (RFC 3339), s; NaN when either time does not parse.
pub fn transfer_age_s(transfer: &Transfer, at: &str) -> f64 {
    let parse = |t: &str| chrono::DateTime::parse_from_rfc3339(t).ok();
    match (parse(at), parse(&transfer.started_at)) {
        (Some(now), Some(then)) => (now - then).num_milliseconds() as f64 / 1e3,
        _ => f64::NAN,
    }
}

/// Age as a person says it: seconds, minutes, hours or days.
pub fn age_text(seconds: f64) -> String {
    if !seconds.is_finite() {
        return "of unknown age".into();
    }
    let s = seconds.abs();
    let text = if s < 120.0 {
        format!("{s:.0} s")
    } else if s < 7200.0 {
        format!("{:.0} min", s / 60.0)
    } else if s < 2.0 * 86_400.0 {
        format!("{:.1} h", s / 3600.0)
    } else {
        format!("{:.1} days", s / 86_400.0)
    };
    if seconds < 0.0 {
        format!("{text} newer than the run")
    } else {
        format!("{text} old")
    }
}

impl History {
    /// Records (or, with `None`, removes) the transfer coefficient of run `run`, whose
    /// equivalent input was built on `basis`.
    pub fn set_transfer(
        &mut self,
        run: RunId,
        transfer: Option<(f64, f64, ScaleFactorEstimate, ScaleFactorEstimate)>,
        basis: Option<EquivalentInputBasis>,
    ) -> Result<()> {
        let err = self.sqlite(format!("cannot record the transfer of run {run}"));
        let write = |conn: &mut rusqlite::Connection| -> rusqlite::Result<()> {
            let tx = conn.transaction_with_behavior(rusqlite::TransactionBehavior::Immediate)?;
            tx.execute("DELETE FROM transfers WHERE run_id = ?1", [run.0])?;
            if let Some((c, u_c, t, e)) = transfer {
                tx.execute(
                    "INSERT INTO transfers (run_id, coefficient, coefficient_uncertainty,
                        k_turntable, u_k_turntable, k_equivalent, u_k_equivalent,
                        equivalent_input)
                     VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)",
                    params![
                        run.0,
                        c,
                        u_c,
                        t.k,
                        t.u_k,
                        e.k,
                        e.u_k,
                        basis.map(|b| b.key())
                    ],
                )?;
            }
            tx.commit()
        };
        write(&mut self.conn).map_err(err)
    }

    fn query_transfers(&self, clause: &str, value: &str) -> rusqlite::Result<Vec<Transfer>> {
        let mut stmt = self.conn.prepare(&format!(
            "SELECT runs.id, runs.run_uid, runs.gyro_serial, runs.started_at,
                t.coefficient, t.coefficient_uncertainty, t.k_turntable, t.u_k_turntable,
                t.k_equivalent, t.u_k_equivalent, t.equivalent_input
             FROM transfers t JOIN runs ON runs.id = t.run_id
             WHERE runs.status = 'completed' AND {clause}
             ORDER BY runs.started_at DESC, runs.id DESC"
        ))?;
        let rows = stmt.query_map([value], |r| {
            let uid: String = r.get(1)?;
            Ok(Transfer {
                run_id: RunId(r.get(0)?),
                run_name: uid.split('@').next().unwrap_or_default().to_owned(),
                gyro_serial: r.get(2)?,
                started_at: r.get(3)?,
                coefficient: r.get(4)?,
                coefficient_uncertainty: r.get(5)?,
                k_turntable: r.get(6)?,
                u_k_turntable: r.get(7)?,
                k_equivalent: r.get(8)?,
                u_k_equivalent: r.get(9)?,
                equivalent_input: r
                    .get::<_, Option<String>>(10)?
                    .as_deref()
                    .and_then(EquivalentInputBasis::from_key),
            })
        })?;
        rows.collect()
    }

    /// The newest transfer of a gyro serial (from a completed both-methods run).
    pub fn latest_transfer(&self, gyro_serial: &str) -> Result<Option<Transfer>> {
        let found = self
            .query_transfers("runs.gyro_serial = ?1", gyro_serial)
            .map_err(self.sqlite(format!("cannot read the transfers of {gyro_serial}")))?;
        Ok(found.into_iter().next())
    }

    /// The transfer of one run, named by its history id or its run directory name; `Ok(None)`
    /// when that run is recorded but has none (not a completed both-methods run).
    pub fn transfer_of_run(&self, run: &str) -> Result<Option<Transfer>> {
        let id: Option<i64> = run.parse().ok();
        let row: Option<i64> = self
            .conn
            .query_row(
                "SELECT id FROM runs WHERE id = ?1 OR run_uid = ?2 OR run_uid LIKE ?2 || '@%'
                 ORDER BY id DESC LIMIT 1",
                params![id, run],
                |r| r.get(0),
            )
            .optional()
            .map_err(self.sqlite(format!("cannot look up run {run}")))?;
        let Some(row) = row else {
            return Err(HistoryError::UnknownRunName {
                path: self.path.clone(),
                run: run.to_owned(),
            });
        };
        let found = self
            .query_transfers("runs.id = CAST(?1 AS INTEGER)", &row.to_string())
            .map_err(self.sqlite(format!("cannot read the transfer of run {run}")))?;
        Ok(found.into_iter().next())
    }
}

/// How a run asks for its transfer: the newest of its serial, or a named run's.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TransferSource {
    /// `auto`: the newest transfer of the gyro's serial.
    Auto,
    /// A run's history id or directory name.
    Run(String),
}

impl TransferSource {
    /// `auto`, or a run id or name.
    pub fn parse(text: &str) -> Self {
        if text == "auto" {
            TransferSource::Auto
        } else {
            TransferSource::Run(text.to_owned())
        }
    }
}

/// Finds the transfer `source` names for `gyro_serial` in the history at `db`, or says why
/// there is none.
pub fn find_transfer(db: &Path, gyro_serial: &str, source: &TransferSource) -> Result<Transfer> {
    let history = History::open(db)?;
    let missing = |message: String| HistoryError::NoTransfer {
        path: db.to_owned(),
        message,
    };
    match source {
        TransferSource::Auto => history.latest_transfer(gyro_serial)?.ok_or_else(|| {
            missing(format!(
                "no transfer coefficient for gyro {gyro_serial:?}: run both methods on it first \
                 (plan.methods = [\"equivalent\", \"turntable\"])"
            ))
        }),
        TransferSource::Run(run) => {
            let t = history.transfer_of_run(run)?.ok_or_else(|| {
                missing(format!(
                    "run {run} has no transfer coefficient (not a completed run with both methods)"
                ))
            })?;
            if t.gyro_serial != gyro_serial {
                return Err(missing(format!(
                    "run {run} is of gyro {:?}, not {gyro_serial:?}",
                    t.gyro_serial
                )));
            }
            Ok(t)
        }
    }
}
