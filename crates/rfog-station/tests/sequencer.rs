//! The sequencer, run directory and resume on the in-process bench.

mod common;

use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use common::{short_plan, tempdir, LineTwin, Recorder};
use rfog_station::bench_setup::simulated_bench;
use rfog_station::plan::Method;
use rfog_station::run_dir::{read_journal, JournalEvent, StepKind, SAMPLES_FILE};
use rfog_station::runner::{new_run, recorded_steps, resume_run, stored_plan, RunError};
use rfog_station::sequencer::step_list;

#[test]
fn a_run_records_every_step_and_sample() {
    let plan = short_plan(&[]);
    let runs = tempdir("seq-run");
    let mut bench = simulated_bench(&plan, LineTwin::shared());
    let mut rec = Recorder::default();
    let dir = new_run(&plan, &mut bench, &runs, &mut rec, &AtomicBool::new(false)).unwrap();

    let steps = step_list(&plan);
    // 2 methods × (static + 3 rates)
    assert_eq!(steps.len(), 8);
    assert_eq!(rec.done.len(), 8);
    let journal = read_journal(&dir).unwrap();
    assert!(matches!(
        journal.last(),
        Some(JournalEvent::Completed { .. })
    ));

    let recorded = recorded_steps(&dir).unwrap();
    assert_eq!(recorded.len(), 8);
    for s in &recorded {
        assert_eq!(s.output.len(), 50, "0.5 s at 100 Hz");
        let mean = s.output.iter().sum::<f64>() / s.output.len() as f64;
        let want = 141_500.0
            * if s.kind == StepKind::Rate {
                s.rate_deg_s
            } else {
                0.0
            }
            + 1_000.0;
        // The sawtooth is computed from the coil (815.893 Hz per °/s for the paper's gyro).
        assert!(
            (mean - want).abs() < 0.002 * 141_500.0 * 20.0 + 60.0,
            "{s:?}: {mean} vs {want}"
        );
    }
    // Turntable steps include the table's transition, recorded but not in the dwell.
    let samples = std::fs::read_to_string(dir.join(SAMPLES_FILE)).unwrap();
    assert!(samples
        .lines()
        .any(|l| l.contains(",turntable,") && l.contains(",transition,")));
    assert!(recorded.iter().any(|s| s.method == Method::Turntable));
}

#[test]
fn interrupted_run_resumes_without_losing_samples() {
    let plan = short_plan(&[]);
    let runs = tempdir("seq-resume");
    let flag = Arc::new(AtomicBool::new(false));
    let mut rec = Recorder {
        interrupt_after: Some(3),
        flag: Some(flag.clone()),
        ..Recorder::default()
    };
    let mut bench = simulated_bench(&plan, LineTwin::shared());
    let err = new_run(&plan, &mut bench, &runs, &mut rec, &flag).unwrap_err();
    let RunError::Stopped { dir, .. } = &err else {
        panic!("{err}")
    };
    assert!(
        err.to_string().contains("interrupted") && err.to_string().contains("--resume"),
        "{err}"
    );
    let journal = read_journal(dir).unwrap();
    match journal.last() {
        Some(JournalEvent::Aborted {
            reason,
            outputs_off,
            step,
            ..
        }) => {
            assert!(reason.contains("interrupted"));
            assert!(*outputs_off);
            assert_eq!(*step, Some(3));
        }
        other => panic!("{other:?}"),
    }
    let before = std::fs::read(dir.join(SAMPLES_FILE)).unwrap();

    let (stored, _) = stored_plan(dir).unwrap();
    let mut bench = simulated_bench(&stored, LineTwin::shared());
    let mut rec = Recorder::default();
    resume_run(dir, &stored, &mut bench, &mut rec, &AtomicBool::new(false)).unwrap();
    assert_eq!(rec.done.len(), 5, "only the steps not done");
    let after = std::fs::read(dir.join(SAMPLES_FILE)).unwrap();
    assert_eq!(
        &after[..before.len()],
        &before[..],
        "earlier samples intact"
    );
    assert_eq!(recorded_steps(dir).unwrap().len(), 8);

    let again = resume_run(
        dir,
        &stored,
        &mut simulated_bench(&stored, LineTwin::shared()),
        &mut rec,
        &AtomicBool::new(false),
    );
    assert!(again.unwrap_err().to_string().contains("already complete"));
}

#[test]
fn resume_refuses_an_edited_plan() {
    let plan = short_plan(&[]);
    let runs = tempdir("seq-edited");
    let flag = Arc::new(AtomicBool::new(true));
    let err = new_run(
        &plan,
        &mut simulated_bench(&plan, LineTwin::shared()),
        &runs,
        &mut Recorder::default(),
        &flag,
    )
    .unwrap_err();
    let RunError::Stopped { dir, .. } = err else {
        panic!()
    };
    let p = dir.join("plan.toml");
    let text = std::fs::read_to_string(&p)
        .unwrap()
        .replace("dwell_s = 0.5", "dwell_s = 0.6");
    std::fs::write(&p, text).unwrap();
    let e = stored_plan(&dir).unwrap_err().to_string();
    assert!(
        e.contains("edited") && e.contains("refusing to resume"),
        "{e}"
    );
}
