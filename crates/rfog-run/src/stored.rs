//! What a run directory holds, read back: its plan (hash checked) and its completed steps.

use std::collections::HashMap;
use std::path::Path;

use crate::plan::{load_plan, LoadedPlan, Method};
use crate::run_dir::{
    read_checked_plan, read_journal, read_samples, JournalEvent, LinkStats, RunDirError, RunRecord,
    StepId, StepKind, StepPhase, PLAN_FILE,
};

/// The plan stored in a run directory, after checking it against the recorded hash.
pub fn stored_plan(dir: &Path) -> Result<(LoadedPlan, RunRecord), crate::results::ReadError> {
    let (record, _) = read_checked_plan(dir)?;
    Ok((load_plan(&dir.join(PLAN_FILE), &[])?, record))
}

/// A completed step's dwell samples, read back from the run directory.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedStep {
    /// Step index.
    pub step: usize,
    /// Method.
    pub method: Method,
    /// Group (1-based).
    pub group: u32,
    /// Static or rate.
    pub kind: StepKind,
    /// Commanded rate, °/s.
    pub rate_deg_s: f64,
    /// Gyro time of each dwell sample, s.
    pub time_s: Vec<f64>,
    /// Dwell outputs.
    pub output: Vec<f64>,
    /// What the gyro link lost or repaired during the dwell.
    pub dwell_link: LinkStats,
    /// Times the step was started over, in all attempts.
    pub retries: u32,
}

/// Every completed step's dwell samples (from the attempt that completed it), in step order.
pub fn recorded_steps(dir: &Path) -> Result<Vec<RecordedStep>, RunDirError> {
    let mut steps: HashMap<usize, (u32, RecordedStep)> = HashMap::new();
    let events = read_journal(dir)?;
    for e in &events {
        if let JournalEvent::StepDone {
            id:
                StepId {
                    step,
                    method,
                    group,
                    kind,
                    rate_deg_s,
                },
            attempt,
            dwell_link,
            ..
        } = e
        {
            let retries = events
                .iter()
                .filter(|r| matches!(r, JournalEvent::StepRetried { id, .. } if id.step == *step))
                .count() as u32;
            let s = RecordedStep {
                step: *step,
                method: *method,
                group: *group,
                kind: *kind,
                rate_deg_s: *rate_deg_s,
                time_s: Vec::new(),
                output: Vec::new(),
                dwell_link: *dwell_link,
                retries,
            };
            steps.insert(*step, (*attempt, s));
        }
    }
    read_samples(dir, |row| {
        if row.tag.phase != StepPhase::Dwell {
            return;
        }
        if let Some((want, s)) = steps.get_mut(&row.tag.step) {
            if *want == row.tag.attempt {
                s.time_s.push(row.time_s);
                s.output.push(row.output);
            }
        }
    })?;
    let mut out: Vec<RecordedStep> = steps.into_values().map(|(_, s)| s).collect();
    out.sort_by_key(|s| s.step);
    Ok(out)
}

/// Every step's dwell samples from `samples.csv` alone: per step, the rows of the last attempt
/// that recorded a dwell for it (link quality and retries are in the journal, not here).
pub fn steps_from_samples(dir: &Path, plan: &LoadedPlan) -> Result<Vec<RecordedStep>, RunDirError> {
    let plan_steps = crate::steps::step_list(plan);
    let mut steps: HashMap<usize, (u32, RecordedStep)> = HashMap::new();
    read_samples(dir, |row| {
        if row.tag.phase != StepPhase::Dwell {
            return;
        }
        let Some(planned) = plan_steps.get(row.tag.step) else {
            return;
        };
        let entry = steps.entry(row.tag.step).or_insert_with(|| {
            (
                row.tag.attempt,
                RecordedStep {
                    step: planned.index,
                    method: planned.method,
                    group: planned.group,
                    kind: planned.kind,
                    rate_deg_s: planned.rate_deg_s,
                    time_s: Vec::new(),
                    output: Vec::new(),
                    dwell_link: LinkStats::default(),
                    retries: 0,
                },
            )
        });
        if row.tag.attempt > entry.0 {
            // A later attempt recorded this step again: its dwell replaces the earlier one.
            entry.0 = row.tag.attempt;
            entry.1.time_s.clear();
            entry.1.output.clear();
        }
        if row.tag.attempt == entry.0 {
            entry.1.time_s.push(row.time_s);
            entry.1.output.push(row.output);
        }
    })?;
    let mut out: Vec<RecordedStep> = steps.into_values().map(|(_, s)| s).collect();
    out.sort_by_key(|s| s.step);
    Ok(out)
}
