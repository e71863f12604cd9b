//! Speed of the engines with a gyro configuration (default: the paper preset), on one core, and
//! the two engines side by side on the same inputs:
//! `cargo run --release -p rfog-sim --example bench [CONFIG] [SECONDS] [field|fast]`.
//! Speed, at rest and on the sawtooth's equivalent of 30 °/s (the sawtooth's setup not timed):
//! `fast` runs 1000 times as long as `field`. Agreement (without an engine argument):
//! mean and standard deviation of the output with all noise on, over two antithetic pairs
//! (`Gyro::new_mirrored`) of SECONDS each at 0, 30 and -50 °/s by the sawtooth.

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
        for input in [
            Input::Turntable { rate_deg_s: 0.0 },
            Input::Sawtooth(
                config
                    .sawtooth()
                    .setting_for_rate(30.0, config.sawtooth_amplitude_vpp()),
            ),
        ] {
            speed(&config, engine, input, sim_s)?;
        }
    }
    if only.is_none() {
        agreement(&config, seconds)?;
    }
    Ok(())
}

fn speed(
    config: &GyroConfig,
    engine: Engine,
    input: Input,
    sim_s: f64,
) -> Result<(), Box<dyn std::error::Error>> {
    let built = Instant::now();
    let mut gyro = Gyro::new(config, engine, config.simulation.seed)?;
    gyro.set_input(input)?;
    // The first sample sets up the operating point (the fast engine's noise and beat).
    gyro.next_sample();
    let setup_s = built.elapsed().as_secs_f64();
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
    let on = match input {
        Input::Sawtooth(_) => "sawtooth 30 °/s",
        _ => "at rest",
    };
    println!(
        "{:5} {on:15}: {simulated_s:.1} s simulated in {wall_s:.3} s wall: {:.1}x real time, \
         {:.3e} round-trip steps/s (both directions counted){cpu}; setup {setup_s:.3} s",
        engine.name(),
        simulated_s / wall_s,
        steps as f64 / wall_s,
    );
    Ok(())
}

/// Both engines' mean output (over antithetic pairs), output standard deviation and speed.
fn agreement(config: &GyroConfig, seconds: f64) -> Result<(), Box<dyn std::error::Error>> {
    println!(
        "\nrate °/s | field mean, sd (counts), x real time | fast mean, sd, x real time | \
         fast-field ppm, sd ratio"
    );
    for rate in [0.0, 30.0, -50.0] {
        let setting = config
            .sawtooth()
            .setting_for_rate(rate, config.sawtooth_amplitude_vpp());
        let mut row = Vec::new();
        for engine in [Engine::Field, Engine::Fast] {
            let (mut mean, mut sd, mut simulated, mut cpu) = (0.0, 0.0, 0.0, 0.0);
            for seed in 0..2 {
                for mirrored in [false, true] {
                    let mut gyro = if mirrored {
                        Gyro::new_mirrored(config, engine, 500 + seed)?
                    } else {
                        Gyro::new(config, engine, 500 + seed)?
                    };
                    gyro.set_input(Input::Sawtooth(setting))?;
                    let n = (seconds * gyro.output_rate_hz()).round() as usize;
                    let mut out = vec![Sample::default(); n];
                    let start = Instant::now();
                    gyro.fill(&mut out);
                    cpu += start.elapsed().as_secs_f64();
                    simulated += seconds;
                    let v: Vec<f64> = out[5..].iter().map(|s| s.output_counts).collect();
                    let m = v.iter().sum::<f64>() / v.len() as f64;
                    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64;
                    mean += m / 4.0;
                    sd += var.sqrt() / 4.0;
                }
            }
            row.push((mean, sd, simulated / cpu));
        }
        let [(m1, s1, x1), (m2, s2, x2)] = [row[0], row[1]];
        let reference = if rate == 0.0 { 1.0 } else { m1.abs() };
        let ppm = if rate == 0.0 {
            format!("{:+.1} counts", m2 - m1)
        } else {
            format!("{:+.1} ppm", 1e6 * (m2 - m1) / reference)
        };
        println!(
            "{rate:+6.0}   | {m1:12.1} {s1:8.0} {x1:7.1}x | {m2:12.1} {s2:8.0} {x2:7.0}x | {ppm}, {:.3}",
            s2 / s1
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
