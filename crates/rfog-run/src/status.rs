//! Where a run stands, from its journal.

use serde::{Deserialize, Serialize};

use crate::run_dir::JournalEvent;

/// Where a run stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunStatus {
    /// Begun and not finished: still going, or its writer died.
    Running,
    /// Every step done and analysed.
    Completed,
    /// Stopped by an error.
    Failed,
    /// Stopped on purpose (Ctrl-C, operator).
    Aborted,
}

impl RunStatus {
    /// The name stored in the database and shown to users.
    pub fn name(self) -> &'static str {
        match self {
            RunStatus::Running => "running",
            RunStatus::Completed => "completed",
            RunStatus::Failed => "failed",
            RunStatus::Aborted => "aborted",
        }
    }

    /// The status of a stored name.
    pub fn from_name(name: &str) -> Option<Self> {
        [
            RunStatus::Running,
            RunStatus::Completed,
            RunStatus::Failed,
            RunStatus::Aborted,
        ]
        .into_iter()
        .find(|s| s.name() == name)
    }
}

/// How the run ended, from the last start or end event of its journal: the status and, unless
/// it completed, why (the abort reason, or that the journal has no end).
pub fn journal_status(events: &[JournalEvent]) -> (RunStatus, Option<String>) {
    let last = events.iter().rev().find(|e| {
        matches!(
            e,
            JournalEvent::RunStarted { .. }
                | JournalEvent::Aborted { .. }
                | JournalEvent::Completed { .. }
        )
    });
    match last {
        Some(JournalEvent::Completed { .. }) => (RunStatus::Completed, None),
        Some(JournalEvent::Aborted { reason, .. }) => {
            let status = if reason.ends_with("interrupted") {
                RunStatus::Aborted
            } else {
                RunStatus::Failed
            };
            (status, Some(reason.clone()))
        }
        _ => (
            RunStatus::Running,
            Some("the journal has no end: the run is still going, or its writer died".into()),
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn started(attempt: u32) -> JournalEvent {
        JournalEvent::RunStarted {
            attempt,
            utc: String::new(),
        }
    }

    fn aborted(reason: &str) -> JournalEvent {
        JournalEvent::Aborted {
            step: Some(3),
            reason: reason.into(),
            outputs_off: true,
            utc: String::new(),
        }
    }

    #[test]
    fn the_last_start_or_end_decides_the_status() {
        let completed = JournalEvent::Completed { utc: String::new() };
        assert_eq!(journal_status(&[]).0, RunStatus::Running);
        assert_eq!(journal_status(&[started(1)]).0, RunStatus::Running);
        assert_eq!(
            journal_status(&[started(1), aborted("step 3: interrupted")]),
            (RunStatus::Aborted, Some("step 3: interrupted".into()))
        );
        assert_eq!(
            journal_status(&[started(1), aborted("step 3: 127.0.0.1:5025: timeout")]).0,
            RunStatus::Failed
        );
        let resumed = [started(1), aborted("x"), started(2), completed];
        assert_eq!(journal_status(&resumed), (RunStatus::Completed, None));
        assert_eq!(
            journal_status(&[started(1), aborted("x"), started(2)]).0,
            RunStatus::Running
        );
    }
}
