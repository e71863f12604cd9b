//! Real run directories for the CLI tests, made quickly by the station's sequencer on the
//! simulated bench around a small analytic gyro (no physics: a line with a cubic term).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use rfog_physics::Ramp;
use rfog_run::plan::{load_plan, LoadedPlan};
use rfog_station::bench_setup::simulated_bench;
use rfog_station::runner::{new_run, RunError};
use rfog_station::sequencer::{Progress, StepProgress};
use rfog_station::twin::{Twin, TwinInput};

/// Counts per °/s of the equivalent input.
pub const K_EQUIVALENT: f64 = 141_000.0;
/// The turntable's scale factor is this much larger (a fraction), so the methods differ.
pub const TURNTABLE_EXCESS: f64 = 0.004;

/// Output = K·Ω·(1 + c·Ω²) + bias + uniform noise; the table is at its rate at once. A dead
/// gyro's output is its bias alone, whatever the input.
struct CubicGyro {
    /// Sawtooth frequency per °/s of the plan's gyro, Hz.
    hz_per_deg_s: f64,
    rate_hz: f64,
    input: TwinInput,
    noise: u64,
    dead: bool,
}

impl Twin for CubicGyro {
    fn input(&self) -> TwinInput {
        self.input
    }

    fn set_input(&mut self, input: TwinInput) -> Result<(), String> {
        self.input = input;
        Ok(())
    }

    fn output_rate_hz(&self) -> f64 {
        self.rate_hz
    }

    fn next_output(&mut self) -> f64 {
        if self.dead {
            return 500.0;
        }
        let (rate, k) = match self.input {
            TwinInput::None => (0.0, K_EQUIVALENT),
            TwinInput::Turntable { rate_deg_s } => {
                (rate_deg_s, K_EQUIVALENT * (1.0 + TURNTABLE_EXCESS))
            }
            TwinInput::Sawtooth(s) => {
                let sign = match s.ramp {
                    Ramp::Rising => 1.0,
                    Ramp::Falling => -1.0,
                    Ramp::Off => 0.0,
                };
                (sign * s.frequency_hz / self.hz_per_deg_s, K_EQUIVALENT)
            }
        };
        self.noise ^= self.noise << 13;
        self.noise ^= self.noise >> 7;
        self.noise ^= self.noise << 17;
        let uniform = (self.noise >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
        k * rate * (1.0 + 2e-7 * rate * rate) + 500.0 + 400.0 * uniform
    }

    fn table_rate_deg_s(&self) -> f64 {
        match self.input {
            TwinInput::Turntable { rate_deg_s } => rate_deg_s,
            _ => 0.0,
        }
    }
}

/// Raises the interrupt flag after a number of finished steps.
struct StopAfter {
    steps: Option<usize>,
    done: usize,
    flag: Arc<AtomicBool>,
}

impl Progress for StopAfter {
    fn update(&mut self, p: &StepProgress<'_>) {
        if p.done {
            self.done += 1;
            if Some(self.done) == self.steps {
                self.flag.store(true, Ordering::SeqCst);
            }
        }
    }
}

/// The paper's plan, made short: both methods, two groups of five rates, a static reading.
pub fn short_plan(extra: &[&str]) -> LoadedPlan {
    let mut overrides: Vec<String> = [
        "plan.groups=2",
        "plan.rates_deg_s=[-20, -10, 0, 10, 20]",
        "plan.settle_s=0.1",
        "plan.dwell_s=0.5",
        "plan.static_before_s=2.0",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    overrides.extend(extra.iter().map(|s| s.to_string()));
    load_plan(&super::repo().join("examples/paper.toml"), &overrides).unwrap()
}

/// Runs `plan` into a new run directory under `runs`, interrupted (Ctrl-C) after
/// `stop_after` steps when given; returns the run directory.
pub fn make_run(plan: &LoadedPlan, runs: &Path, seed: u64, stop_after: Option<usize>) -> PathBuf {
    run_gyro(plan, runs, seed, stop_after, false)
}

/// A completed run of `plan` on a dead gyro (a constant output).
pub fn make_dead_run(plan: &LoadedPlan, runs: &Path) -> PathBuf {
    run_gyro(plan, runs, 1, None, true)
}

fn run_gyro(
    plan: &LoadedPlan,
    runs: &Path,
    seed: u64,
    stop_after: Option<usize>,
    dead: bool,
) -> PathBuf {
    let twin = CubicGyro {
        hz_per_deg_s: plan.sawtooth_for(1.0).frequency_hz,
        rate_hz: plan.config.output.rate_hz,
        input: TwinInput::None,
        noise: seed.max(1),
        dead,
    };
    let mut bench = simulated_bench(
        plan,
        &rfog_station::bench_spec::BenchSpec::default(),
        Arc::new(Mutex::new(twin)),
    );
    let flag = Arc::new(AtomicBool::new(false));
    let mut progress = StopAfter {
        steps: stop_after,
        done: 0,
        flag: flag.clone(),
    };
    match new_run(plan, &mut bench, runs, &mut progress, &flag) {
        Ok(dir) => dir,
        Err(RunError::Stopped { dir, .. }) if stop_after.is_some() => dir,
        Err(e) => panic!("{e}"),
    }
}
