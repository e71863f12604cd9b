//! The step list of a plan: every static reading and rate step, per method and group, in the
//! order they run. The sequencer runs it; analysis and reports read runs by it.

use crate::plan::{LoadedPlan, Method};
use crate::run_dir::{StepId, StepKind};

/// One planned step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepPlan {
    /// Index in the run (0-based).
    pub index: usize,
    /// Method.
    pub method: Method,
    /// Group (1-based).
    pub group: u32,
    /// Static or rate.
    pub kind: StepKind,
    /// Commanded rate, °/s (0 for static steps).
    pub rate_deg_s: f64,
    /// Settle, s of gyro time.
    pub settle_s: f64,
    /// Dwell, s of gyro time.
    pub dwell_s: f64,
}

impl StepPlan {
    /// The step as the journal names it.
    pub fn id(&self) -> StepId {
        StepId {
            step: self.index,
            method: self.method,
            group: self.group,
            kind: self.kind,
            rate_deg_s: self.rate_deg_s,
        }
    }
}

/// Every step of a plan, in the order they run.
pub fn step_list(plan: &LoadedPlan) -> Vec<StepPlan> {
    let p = &plan.plan;
    let mut steps = Vec::new();
    for &method in &p.methods {
        for group in 1..=p.groups {
            let mut push = |kind, rate_deg_s, settle_s, dwell_s| {
                steps.push(StepPlan {
                    index: steps.len(),
                    method,
                    group,
                    kind,
                    rate_deg_s,
                    settle_s,
                    dwell_s,
                })
            };
            if p.static_before_s > 0.0 {
                push(StepKind::StaticBefore, 0.0, p.settle_s, p.static_before_s);
            }
            for rate in plan.group_rates(group) {
                push(StepKind::Rate, rate, p.settle_s, p.dwell_s);
            }
            if p.static_after_s > 0.0 {
                push(StepKind::StaticAfter, 0.0, p.settle_s, p.static_after_s);
            }
        }
    }
    steps
}
