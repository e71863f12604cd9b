//! The sequencer: for each method, group and step it sets the input, waits (in gyro samples),
//! records the dwell, and journals the step; outputs are switched off on every exit path.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use crate::bench_spec::BenchSpec;
use crate::error::StationError;
use crate::gyro::GyroSource;
use crate::sg::RampSource;
use crate::table::RateTable;
use rfog_run::run_dir::{
    utc_now, Identities, JournalEvent, Phase, RunDir, RunDirError, SampleTag, StepKind, StepStats,
};
use rfog_run::steps::{step_list, StepPlan};
use rfog_run::{GyroSample, LoadedPlan, Method};

/// The instruments a run drives.
pub struct Bench {
    /// Signal generator (equivalent method).
    pub generator: Option<Box<dyn RampSource>>,
    /// Rate table (turntable method).
    pub table: Option<Box<dyn RateTable>>,
    /// Gyro data.
    pub gyro: Box<dyn GyroSource>,
    /// What the bench is (the plan's `[plan.bench]`): kind, addresses, expected identities.
    pub spec: BenchSpec,
}

impl Bench {
    /// Switches the generator off and stops the table; true if both answered.
    pub fn safe_off(&mut self) -> bool {
        let generator_off = self
            .generator
            .as_mut()
            .is_none_or(|g| g.output_off().is_ok());
        let table_stopped = self.table.as_mut().is_none_or(|t| t.stop().is_ok());
        generator_off && table_stopped
    }

    /// Reads every instrument's identity and checks it against the plan's expectations.
    pub fn identify(&mut self) -> Result<Identities, StationError> {
        let bench = &self.spec;
        let check = |found: String, expect: Option<&String>, address: Option<&String>| match expect
        {
            Some(e) if !found.contains(e.as_str()) => Err(StationError::Identity {
                address: address.cloned().unwrap_or_default(),
                expected: e.clone(),
                found,
            }),
            _ => Ok(found),
        };
        let sg_spec = bench.signal_generator.as_ref();
        let table_spec = bench.turntable.as_ref();
        let signal_generator = match self.generator.as_mut() {
            Some(g) => Some(check(
                g.identity()?,
                sg_spec.and_then(|s| s.expect_idn.as_ref()),
                sg_spec.map(|s| &s.address),
            )?),
            None => None,
        };
        let turntable = match self.table.as_mut() {
            Some(t) => Some(check(
                t.identity()?,
                table_spec.and_then(|s| s.expect_idn.as_ref()),
                table_spec.map(|s| &s.address),
            )?),
            None => None,
        };
        Ok(Identities {
            signal_generator,
            turntable,
            gyro: self.gyro.identity()?,
        })
    }
}

impl Drop for Bench {
    /// A backstop for panics and early returns: nothing is left driving the gyro.
    fn drop(&mut self) {
        self.safe_off();
    }
}

/// What the progress display is told.
#[derive(Debug, Clone, Copy)]
pub struct StepProgress<'a> {
    /// The step.
    pub step: &'a StepPlan,
    /// Steps in the run.
    pub total_steps: usize,
    /// Phase under way.
    pub phase: Phase,
    /// Samples of this phase so far.
    pub samples_done: usize,
    /// Samples this phase needs (for the transition: the timeout).
    pub samples_total: usize,
    /// Dwell statistics so far (n = 0 outside the dwell).
    pub stats: StepStats,
    /// Wall time since the run started.
    pub elapsed: Duration,
    /// The step is finished.
    pub done: bool,
}

/// Receives progress; the CLI draws it.
pub trait Progress {
    /// Called after every chunk of samples and at the end of every step.
    fn update(&mut self, progress: &StepProgress<'_>);
}

/// Why a run stopped early.
#[derive(Debug, thiserror::Error)]
pub enum SequenceError {
    /// An instrument failed.
    #[error("step {step}: {source}")]
    Station { step: usize, source: StationError },
    /// The run directory could not be written.
    #[error(transparent)]
    RunDir(#[from] RunDirError),
    /// Ctrl-C (SIGINT) or an interrupt request.
    #[error("step {step}: interrupted")]
    Interrupted { step: usize },
    /// At the end, the generator did not confirm its output off or the table its stop.
    #[error("the generator did not confirm output off or the table its stop: check the bench")]
    NotSafe,
}

/// Runs the steps not yet done (`done` holds completed step indices), journaling each.
/// Whatever happens, the generator is switched off and the table stopped before returning.
pub fn run_steps(
    plan: &LoadedPlan,
    bench: &mut Bench,
    run: &mut RunDir,
    attempt: u32,
    done: &[usize],
    progress: &mut dyn Progress,
    interrupt: &AtomicBool,
) -> Result<(), SequenceError> {
    let steps = step_list(plan);
    let started = Instant::now();
    let mut current = None;
    let mut result: Result<(), SequenceError> = Ok(());
    // Every run starts (and every abort ends) with the table stopped.
    let mut table_demand_deg_s = 0.0;
    for step in steps.iter().filter(|s| !done.contains(&s.index)) {
        current = Some(step.index);
        result = run_step(
            plan,
            bench,
            run,
            attempt,
            step,
            steps.len(),
            started,
            progress,
            interrupt,
            &mut table_demand_deg_s,
        );
        if result.is_err() {
            break;
        }
    }
    let outputs_off = bench.safe_off();
    if result.is_ok() && !outputs_off {
        // Every step done, but the bench did not confirm it is at rest: that is a fault.
        result = Err(SequenceError::NotSafe);
    }
    match &result {
        Ok(()) => run.journal(&JournalEvent::Completed { utc: utc_now() })?,
        Err(e) => run.journal(&JournalEvent::Aborted {
            step: current,
            reason: e.to_string(),
            outputs_off,
            utc: utc_now(),
        })?,
    }
    result
}

/// Welford running statistics of the dwell.
#[derive(Debug, Clone, Copy, Default)]
struct Running {
    n: usize,
    mean: f64,
    m2: f64,
    first: Option<u64>,
    last: u64,
}

impl Running {
    fn push(&mut self, s: &GyroSample) {
        self.n += 1;
        let d = s.output - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (s.output - self.mean);
        self.first.get_or_insert(s.counter);
        self.last = s.counter;
    }

    fn stats(&self) -> StepStats {
        StepStats {
            mean: self.mean,
            std: if self.n > 1 {
                (self.m2 / (self.n - 1) as f64).sqrt()
            } else {
                0.0
            },
            n: self.n,
            first_counter: self.first.unwrap_or(0),
            last_counter: self.last,
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn run_step(
    plan: &LoadedPlan,
    bench: &mut Bench,
    run: &mut RunDir,
    attempt: u32,
    step: &StepPlan,
    total_steps: usize,
    started: Instant,
    progress: &mut dyn Progress,
    interrupt: &AtomicBool,
    table_demand_deg_s: &mut f64,
) -> Result<(), SequenceError> {
    let station = |source| SequenceError::Station {
        step: step.index,
        source,
    };
    run.journal(&JournalEvent::StepStarted {
        id: step.id(),
        attempt,
        utc: utc_now(),
    })?;
    // An interrupt that came between steps must not switch the next input on.
    check_interrupt(interrupt, step)?;
    let rate = if step.kind == StepKind::Rate {
        step.rate_deg_s
    } else {
        0.0
    };
    // The other method's instrument at rest first: the turntable method has no sawtooth.
    if step.method == Method::Turntable {
        if let Some(g) = bench.generator.as_mut() {
            g.output_off().map_err(station)?;
        }
    }

    let rate_hz = bench.gyro.sample_rate_hz();
    let chunk = plan.samples_in(0.1).max(1);
    let mut buffer = Vec::with_capacity(chunk);
    let mut tag = SampleTag {
        step: step.index,
        method: step.method,
        group: step.group,
        rate_deg_s: step.rate_deg_s,
        phase: Phase::Transition,
        attempt,
    };
    let mut running = Running::default();
    let report = |phase, done_n, total_n, stats, done: bool, progress: &mut dyn Progress| {
        progress.update(&StepProgress {
            step,
            total_steps,
            phase,
            samples_done: done_n,
            samples_total: total_n,
            stats,
            elapsed: started.elapsed(),
            done,
        })
    };

    // Samples that arrived while the instruments were being set predate the input: keep them,
    // as transition, out of the settle count.
    let drain = |bench: &mut Bench, run: &mut RunDir| -> Result<(), SequenceError> {
        let mut stale = Vec::new();
        bench.gyro.drain(&mut stale).map_err(station)?;
        Ok(run.record(&tag, &stale, rate_hz)?)
    };
    drain(bench, run)?;

    // The table to its rate (the equivalent method: to rest, if it is not), its demand moved
    // at most by the acceleration limit per chunk; samples are read (and kept) until it is at
    // rate, and what piled up while waiting for its answers predates the rate, so it is
    // drained too.
    let table_target_deg_s = match step.method {
        Method::Turntable => rate,
        Method::Equivalent => 0.0,
    };
    let needs_table = step.method == Method::Turntable || *table_demand_deg_s != table_target_deg_s;
    if let (true, Some(_)) = (needs_table, bench.table.as_ref()) {
        let limit = plan.samples_in(plan.plan.table_timeout_s);
        let demand_step_deg_s =
            plan.config.turntable.max_acceleration_deg_s2 * chunk as f64 / rate_hz;
        let mut waited = 0;
        loop {
            check_interrupt(interrupt, step)?;
            let table = bench.table.as_mut().expect("checked above");
            let next = approach(*table_demand_deg_s, table_target_deg_s, demand_step_deg_s);
            if next != *table_demand_deg_s || waited == 0 {
                table.command_rate(next).map_err(station)?;
                *table_demand_deg_s = next;
            }
            let at_rate = next == table_target_deg_s
                && (table.read_rate().map_err(station)? - table_target_deg_s).abs()
                    <= plan.plan.table_tolerance_deg_s;
            if at_rate {
                drain(bench, run)?;
                break;
            }
            if waited >= limit {
                return Err(station(StationError::Timeout {
                    address: "turntable".into(),
                    command: format!(
                        "reach {table_target_deg_s} °/s within ±{} °/s",
                        plan.plan.table_tolerance_deg_s
                    ),
                    timeout: Duration::from_secs_f64(plan.plan.table_timeout_s),
                }));
            }
            buffer.clear();
            bench.gyro.read(&mut buffer, chunk).map_err(station)?;
            run.record(&tag, &buffer, rate_hz)?;
            waited += chunk;
            report(
                Phase::Transition,
                waited,
                limit,
                running.stats(),
                false,
                progress,
            );
        }
    }
    if step.method == Method::Equivalent {
        let g = bench
            .generator
            .as_mut()
            .expect("validated: equivalent method has a generator");
        g.apply(&plan.sawtooth_for(rate)).map_err(station)?;
        drain(bench, run)?;
    }

    for (phase, seconds) in [(Phase::Settle, step.settle_s), (Phase::Dwell, step.dwell_s)] {
        tag.phase = phase;
        let total = plan.samples_in(seconds);
        let mut got = 0;
        while got < total {
            check_interrupt(interrupt, step)?;
            let n = chunk.min(total - got);
            buffer.clear();
            bench.gyro.read(&mut buffer, n).map_err(station)?;
            run.record(&tag, &buffer, rate_hz)?;
            if phase == Phase::Dwell {
                buffer.iter().for_each(|s| running.push(s));
            }
            got += n;
            report(phase, got, total, running.stats(), false, progress);
        }
    }
    run.journal(&JournalEvent::StepDone {
        id: step.id(),
        attempt,
        stats: running.stats(),
        link: bench.gyro.link_stats(),
        utc: utc_now(),
    })?;
    let total = plan.samples_in(step.dwell_s);
    report(Phase::Dwell, total, total, running.stats(), true, progress);
    Ok(())
}

fn check_interrupt(interrupt: &AtomicBool, step: &StepPlan) -> Result<(), SequenceError> {
    if interrupt.load(Ordering::SeqCst) {
        Err(SequenceError::Interrupted { step: step.index })
    } else {
        Ok(())
    }
}

/// `from` moved toward `to` by at most `max_step` (exactly `to` once within reach).
fn approach(from: f64, to: f64, max_step: f64) -> f64 {
    if (to - from).abs() <= max_step {
        to
    } else {
        from + max_step.copysign(to - from)
    }
}
