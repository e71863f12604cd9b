//! `rfog saw`: the sawtooth <-> equivalent-rate calculator of eq. (3)-(8), checked against the
//! signal generator's limits.

use anyhow::{bail, Result};
use clap::Args;
use rfog_config::GyroConfig;
use rfog_physics::sawtooth::SettingRow;
use rfog_physics::SawtoothSetting;
use serde::Serialize;

use crate::common::{print_csv, print_json, print_table, ConfigArgs, Format};

/// Arguments of `rfog saw`.
#[derive(Debug, Args)]
#[command(after_help = "Examples:\n  \
    rfog saw -c examples/paper.toml --rates -50,-40,-30,-20,-10,10,20,30,40,50\n  \
    rfog saw -c examples/paper.toml --frequencies-hz 8160,-16320 --format json\n  \
    rfog saw -c examples/paper.toml --rates 30 --set modulator.drive=push_pull\n\n\
    A positive rate is a rising ramp (symmetry 100 %), a negative one a falling ramp (0 %).")]
pub struct SawArgs {
    #[command(flatten)]
    config: ConfigArgs,
    /// Equivalent rates to emulate, °/s, comma-separated.
    #[arg(
        long,
        value_name = "DEG_S,...",
        value_delimiter = ',',
        allow_hyphen_values = true,
        required_unless_present = "frequencies_hz",
        conflicts_with = "frequencies_hz"
    )]
    rates: Vec<f64>,
    /// Inverse: sawtooth frequencies, Hz, comma-separated; a negative one is a falling ramp.
    #[arg(
        long,
        value_name = "HZ,...",
        value_delimiter = ',',
        allow_hyphen_values = true
    )]
    frequencies_hz: Vec<f64>,
    /// Peak-to-peak amplitude into high-Z, V; default signal_generator.amplitude_vpp or 2·Vπ.
    #[arg(long, value_name = "V")]
    amplitude_vpp: Option<f64>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Table)]
    format: Format,
}

#[derive(Debug, Serialize)]
struct Output {
    drive: &'static str,
    signal_generator: &'static str,
    rows: Vec<SettingRow>,
}

/// Runs `rfog saw`.
pub fn run(args: &SawArgs) -> Result<()> {
    let config = args.config.load()?;
    let calc = config.sawtooth();
    let amplitude_vpp = args
        .amplitude_vpp
        .unwrap_or_else(|| config.sawtooth_amplitude_vpp());
    if !(amplitude_vpp.is_finite() && amplitude_vpp > 0.0) {
        bail!("--amplitude-vpp {amplitude_vpp}: must be a positive number");
    }
    if let Some(bad) = args
        .rates
        .iter()
        .chain(&args.frequencies_hz)
        .find(|v| !v.is_finite())
    {
        bail!("{bad} is not a number: --rates and --frequencies-hz take finite values");
    }
    let settings: Vec<SawtoothSetting> = if args.frequencies_hz.is_empty() {
        args.rates
            .iter()
            .map(|&r| calc.setting_for_rate(r, amplitude_vpp))
            .collect()
    } else {
        args.frequencies_hz
            .iter()
            .map(|&f| SawtoothSetting::from_signed_frequency(f, amplitude_vpp))
            .collect()
    };
    check_limits(&config, &settings)?;
    let rows: Vec<SettingRow> = settings.iter().map(|s| calc.describe(s)).collect();
    let output = Output {
        drive: config.drive().name(),
        signal_generator: config.signal_generator_model().name(),
        rows,
    };
    print_output(&output, args.format);
    Ok(())
}

/// Refuses any setting beyond the signal generator's ramp limits, naming the limit.
pub(crate) fn check_limits(config: &GyroConfig, settings: &[SawtoothSetting]) -> Result<()> {
    let limits = config.ramp_limits();
    let model = config.signal_generator_model().name();
    let mut problems = Vec::new();
    for s in settings {
        if let Err(e) = limits.check(s) {
            let rate_deg_s = config.sawtooth().rate_for_setting(s);
            problems.push(format!("{rate_deg_s:.2} °/s: {model}: {e}"));
        }
    }
    problems.dedup();
    if !problems.is_empty() {
        bail!(
            "refused, beyond the signal generator's limits:\n  {}",
            problems.join("\n  ")
        );
    }
    Ok(())
}

fn print_output(output: &Output, format: Format) {
    if format == Format::Json {
        print_json(output);
        return;
    }
    let header = [
        "rate_deg_s",
        "frequency_hz",
        "amplitude_vpp",
        "ramp",
        "symmetry_percent",
        "carrier_leakage",
    ];
    let cells: Vec<Vec<String>> = output
        .rows
        .iter()
        .map(|r| {
            vec![
                format!("{:.4}", r.rate_deg_s),
                format!("{:.2}", r.frequency_hz),
                format!("{:.3}", r.amplitude_vpp),
                r.ramp.to_owned(),
                r.symmetry_percent
                    .map(|s| format!("{s:.0}"))
                    .unwrap_or_default(),
                format!("{:.3e}", r.carrier_leakage),
            ]
        })
        .collect();
    match format {
        Format::Csv => print_csv(&header, &cells),
        _ => {
            println!(
                "# drive: {}, signal generator: {}",
                output.drive, output.signal_generator
            );
            print_table(&header, &cells);
        }
    }
}
