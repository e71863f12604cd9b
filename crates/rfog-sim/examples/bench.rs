//! Speed of the engines with a gyro configuration (default: the paper preset), on one core:
//! `cargo run --release -p rfog-sim --example bench [CONFIG] [SECONDS] [field|fast]`.
//! `fast` runs 100 times as long as `field`.

use std::time::Instant;

use rfog_physics::GyroConfig;
use rfog_sim::{Engine, Gyro, Input, Sample};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args.next().unwrap_or_else(|| "examples/paper.toml".into());
    let seconds: f64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(1.0);
    let only = args.next();
    let config = GyroConfig::load(path.as_ref(), &[])?;
    for (engine, sim_s) in [(Engine::Field, seconds), (Engine::Fast, seconds * 100.0)] {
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
        gyro.fill(&mut out);
        let wall_s = start.elapsed().as_secs_f64();
        let simulated_s = n as f64 / gyro.output_rate_hz();
        let steps = gyro.field_steps_done() - steps_before;
        println!(
            "{:5}: {simulated_s:.1} s simulated in {wall_s:.3} s: {:.1}x real time, \
             {:.3e} round-trip steps/s (directions counted), setup {setup_s:.3} s",
            engine.name(),
            simulated_s / wall_s,
            steps as f64 / wall_s,
        );
    }
    Ok(())
}
