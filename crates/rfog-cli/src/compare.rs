//! `rfog compare`: the paper's Table 2 for any runs — per group the scale factor and
//! nonlinearity of each method, the averages, and the deviation between the methods.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use rfog_report::compare::{table_2, RunComparison};

use crate::budget::agreement;
use crate::common::{print_csv, print_table, Format};
use crate::report::{load_model, run_label};

/// Arguments of `rfog compare`.
#[derive(Debug, Args)]
#[command(after_help = "Examples:\n  \
    rfog compare runs/SN-0001-20250101T120000\n  \
    rfog compare runs/* --format json\n\n\
    K is output per °/s, NL the paper's eq. (10) in %, and the deviation\n\
    (K_equivalent - K_turntable) / K_turntable in % (the paper: -0.77 %). When the runs carry\n\
    their uncertainty budget (`[uncertainty]` in the gyro file), En = (K_e - K_t)/√(U_e² + U_t²)\n\
    with each K corrected for its budget's expected bias and U its expanded uncertainty\n\
    (budget and statistics, k = 2): |En| ≤ 1 says the methods agree within it.\n\
    A run without results.json (or with one older than its journal) is analysed first.")]
pub struct CompareArgs {
    /// Run directories (made by `rfog test`).
    #[arg(required = true, value_name = "RUN_DIR")]
    run_dirs: Vec<PathBuf>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Table)]
    format: Format,
}

/// Runs `rfog compare`.
pub fn run(args: &CompareArgs) -> Result<()> {
    let runs = args
        .run_dirs
        .iter()
        .map(|dir| {
            let model = load_model(dir)?;
            Ok(RunComparison::of(&model, &run_label(&model, dir)))
        })
        .collect::<Result<Vec<_>>>()?;
    match args.format {
        Format::Json => println!("{}", serde_json::to_string_pretty(&runs)?),
        Format::Csv | Format::Table => {
            let (header, rows) = table_2(&runs);
            let header: Vec<&str> = header.iter().map(String::as_str).collect();
            if args.format == Format::Csv {
                print_csv(&header, &rows);
            } else {
                print_table(&header, &rows);
                for run in &runs {
                    for d in run.deviations.iter().filter(|d| d.en_number.is_some()) {
                        let en = d.en_number.unwrap_or(f64::NAN);
                        println!(
                            "{}: En ({} vs {}) = {en:.2}: {}",
                            run.run,
                            d.method,
                            d.reference_method,
                            agreement(en)
                        );
                    }
                }
            }
        }
    }
    Ok(())
}
