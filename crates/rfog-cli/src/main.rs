//! `rfog`: the scale-factor test system for resonator fiber optic gyros.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod common;
mod saw;
mod simulate;

/// Scale-factor test system for resonator fiber optic gyros (RFOG): the biased-sawtooth
/// equivalent-rate method beside the rate table, on a digital twin or real instruments.
#[derive(Debug, Parser)]
#[command(name = "rfog", version, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Sawtooth calculator: equivalent rate <-> ramp frequency, amplitude and direction.
    Saw(saw::SawArgs),
    /// Runs the digital twin at one input (table rate or sawtooth) and summarizes its output.
    Simulate(simulate::SimulateArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Saw(args) => saw::run(&args),
        Command::Simulate(args) => simulate::run(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("rfog: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
