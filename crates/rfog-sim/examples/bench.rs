//! Speed of the engines with a gyro configuration (default: the paper preset), on one core:
//! `cargo run --release -p rfog-sim --example bench [CONFIG] [SECONDS] [field|fast]`.
//! `fast` runs 1000 times as long as `field`.

use std::time::Instant;

use rfog_config::GyroConfig;
use rfog_sim::{Engine, Gyro, Input, Sample};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args.next().unwrap_or_else(|| "examples/paper.toml".into());
    let seconds: f64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(1.0);
    let only = args.next();
    let config = GyroConfig::load(path.as_ref(), &[])?;
    for (engine, sim_s) in [(Engine::Field, seconds), (Engine::Fast, seconds * 1000.0)] {
        if only.as_deref().is_some_and(|o| o != engine.name()) {
            continue;
        }
        let built = Instant::now();
        let mut gyro = Gyro::new(&config, engine, config.simulation.seed)?;
        let setup_s = built.elapsed().as_secs_f64();
        gyro.set_input(Input::Turntable { rate_deg_s: 0.0 })?;
        let steps_before = gyro.field_steps_done();
        let n = (sim_s * gyro.output_rate_hz()).round() as usize;
        let mut out = vec![Sample::default(); n];
        let start = Instant::now();
        let cpu_start = cpu_time_s();
        gyro.fill(&mut out);
        let wall_s = start.elapsed().as_secs_f64();
        let cpu_s = cpu_time_s().zip(cpu_start).map(|(end, start)| end - start);
        let simulated_s = n as f64 / gyro.output_rate_hz();
        let steps = gyro.field_steps_done() - steps_before;
        let cpu = cpu_s.map_or(String::new(), |c| {
            format!(
                "; on-CPU time {c:.3} s: {:.1}x real time, {:.3e} steps/s",
                simulated_s / c,
                steps as f64 / c
            )
        });
        println!(
            "{:5}: {simulated_s:.1} s simulated in {wall_s:.3} s wall: {:.1}x real time, \
             {:.3e} round-trip steps/s (both directions counted){cpu}; setup {setup_s:.3} s",
            engine.name(),
            simulated_s / wall_s,
            steps as f64 / wall_s,
        );
    }
    Ok(())
}

/// Time this process has spent on a CPU, s (Linux `/proc/self/schedstat`), so the speed on one
/// core can be read on a shared machine.
fn cpu_time_s() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/self/schedstat").ok()?;
    let ns: f64 = text.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}
