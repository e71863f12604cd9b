//! A deterministic analytic twin for testing the sequencing logic (journal, resume, faults,
//! transports) quickly; the physics is tested with the real digital twin elsewhere.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use rfog_physics::Ramp;
use rfog_run::plan::{load_plan, LoadedPlan};
use rfog_run::run_dir::StepStats;
use rfog_station::emulator::bench::RunningBench;
use rfog_station::sequencer::{Progress, StepProgress};
use rfog_station::sg::Dialect;
use rfog_station::twin::{SharedTwin, Twin, TwinInput};

/// Output = K·(rate) + bias + a deterministic ripple; the table slews at 100 °/s².
pub struct LineTwin {
    pub counts_per_deg_s: f64,
    pub bias: f64,
    pub hz_per_deg_s: f64,
    pub rate_hz: f64,
    input: TwinInput,
    table_deg_s: f64,
    n: u64,
}

impl LineTwin {
    pub fn shared() -> SharedTwin {
        Arc::new(Mutex::new(LineTwin {
            counts_per_deg_s: 141_500.0,
            bias: 1_000.0,
            hz_per_deg_s: 815.893,
            rate_hz: 100.0,
            input: TwinInput::None,
            table_deg_s: 0.0,
            n: 0,
        }))
    }
}

impl Twin for LineTwin {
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
        self.n += 1;
        let target = match self.input {
            TwinInput::Turntable { rate_deg_s } => rate_deg_s,
            _ => 0.0,
        };
        let step = 100.0 / self.rate_hz;
        self.table_deg_s += (target - self.table_deg_s).clamp(-step, step);
        let rate = match self.input {
            TwinInput::Sawtooth(s) => match s.ramp {
                Ramp::Rising => s.frequency_hz / self.hz_per_deg_s,
                Ramp::Falling => -s.frequency_hz / self.hz_per_deg_s,
                Ramp::Off => 0.0,
            },
            _ => self.table_deg_s,
        };
        let ripple = 50.0 * ((self.n % 7) as f64 - 3.0);
        self.counts_per_deg_s * rate + self.bias + ripple
    }

    fn table_rate_deg_s(&self) -> f64 {
        self.table_deg_s
    }
}

pub fn paper() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/paper.toml")
}

/// The paper's plan, made short.
pub fn short_plan(extra: &[&str]) -> LoadedPlan {
    let mut o: Vec<String> = [
        "plan.groups=1",
        "plan.rates_deg_s=[-20, 0, 20]",
        "plan.settle_s=0.2",
        "plan.dwell_s=0.5",
        "plan.static_before_s=0.5",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    o.extend(extra.iter().map(|s| s.to_string()));
    load_plan(&paper(), &o).unwrap()
}

pub fn tempdir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "rfog-{tag}-{}-{:?}",
        std::process::id(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap()
            .as_nanos()
    ));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Records finished steps; can raise the interrupt flag after some of them.
#[derive(Default)]
pub struct Recorder {
    pub done: Vec<(usize, StepStats)>,
    pub interrupt_after: Option<usize>,
    pub flag: Option<Arc<std::sync::atomic::AtomicBool>>,
}

impl Progress for Recorder {
    fn update(&mut self, p: &StepProgress<'_>) {
        if p.done {
            self.done.push((p.step.index, p.stats));
            if Some(self.done.len()) == self.interrupt_after {
                if let Some(f) = &self.flag {
                    f.store(true, std::sync::atomic::Ordering::SeqCst);
                }
            }
        }
    }
}

/// Plan overrides for an instruments bench at the emulators of `running` (generator in
/// `dialect`, Acutronic table, gyro over `transport`).
pub fn instrument_overrides(
    running: &RunningBench,
    dialect: Dialect,
    transport: &str,
) -> Vec<String> {
    vec![
        "plan.bench.kind=\"instruments\"".into(),
        format!(
            "plan.bench.signal_generator.address=\"{}\"",
            running.signal_generator.as_ref().unwrap().address()
        ),
        format!("plan.bench.signal_generator.dialect=\"{}\"", dialect.name()),
        format!(
            "plan.bench.turntable.address=\"{}\"",
            running.turntable.as_ref().unwrap().address()
        ),
        "plan.bench.turntable.protocol=\"acutronic\"".into(),
        format!("plan.bench.gyro.transport=\"{transport}\""),
        format!(
            "plan.bench.gyro.address=\"{}\"",
            running.gyro_address.as_ref().unwrap()
        ),
    ]
}

/// A completed run of `plan` on the in-process bench around a fresh analytic twin.
pub fn completed_run(plan: &LoadedPlan, tag: &str) -> PathBuf {
    let mut bench = rfog_station::bench_setup::simulated_bench(
        plan,
        &rfog_station::bench_spec::BenchSpec::default(),
        LineTwin::shared(),
    );
    rfog_station::runner::new_run(
        plan,
        &mut bench,
        &tempdir(tag),
        &mut Recorder::default(),
        &std::sync::atomic::AtomicBool::new(false),
    )
    .unwrap()
}
