//! `--transfer auto|RUN_ID`: an equivalent-input run's K corrected by the transfer coefficient
//! c = K_turntable/K_equivalent of an earlier both-methods run of the same gyro (the history's).

use std::path::Path;

use anyhow::{bail, Context, Result};
use rfog_history::{age_text, correct, find_transfer, scale_factor_estimate, Transfer};
use rfog_run::calibration::EquivalentInputBasis;
use rfog_run::{LoadedPlan, Method, RunResults};

/// File in the run directory with the correction.
pub const TRANSFER_FILE: &str = "transfer.json";

/// The transfer `source` names for the plan's gyro, found before the run starts so that a
/// missing one stops nothing; refused when its run built the equivalent input otherwise than
/// `plan` does (its c holds that input's systematic errors), or when it is older than
/// `max_age_days`. A transfer recorded before the history kept its input's basis is taken
/// with a warning on stderr.
pub fn look_up(
    source: &str,
    db: Option<&Path>,
    plan: &LoadedPlan,
    max_age_days: Option<f64>,
) -> Result<Transfer> {
    if !plan.plan.methods.contains(&Method::Equivalent) {
        bail!("--transfer corrects the equivalent input's K: the plan has no equivalent method");
    }
    let Some(db) = db else {
        bail!("--transfer needs the history (set --db, plan.history_db or HOME)");
    };
    let serial = &plan.config.gyro.serial;
    let transfer = find_transfer(db, serial, &rfog_history::TransferSource::parse(source))?;
    let basis = EquivalentInputBasis::of_plan(&plan.plan);
    match transfer.equivalent_input {
        Some(theirs) if theirs != basis => bail!(
            "--transfer: run {} made its transfer with {theirs}, this plan builds the equivalent \
             input with {basis}; its c would correct errors this run does not have (name a \
             transfer run built like this plan, or make one)",
            transfer.run_name
        ),
        Some(_) => {}
        None => eprintln!(
            "warning: the transfer of run {} does not record how its equivalent input was built \
             (recorded by an older rfog): check that it used {basis}",
            transfer.run_name
        ),
    }
    if let Some(max_days) = max_age_days {
        if max_days.is_nan() || max_days < 0.0 {
            bail!("--transfer-max-age-days {max_days}: an age is zero or more days");
        }
        let age_s = rfog_history::transfer_age_s(&transfer, &rfog_run::run_dir::utc_now());
        // An unknown age (NaN) is refused too.
        if age_s.is_nan() || age_s > max_days * 86_400.0 {
            bail!(
                "--transfer: the transfer of run {} ({}) is {}, more than --transfer-max-age-days \
                 {max_days}: calibrate against the table again",
                transfer.run_name,
                transfer.started_at,
                age_text(age_s)
            );
        }
    }
    Ok(transfer)
}

/// Corrects the run's equivalent K by `transfer`, says so (on stdout, or on stderr when
/// stdout carries JSON) and writes `transfer.json`.
pub fn apply(dir: &Path, results: &RunResults, transfer: &Transfer, json_out: bool) -> Result<()> {
    let Some(estimate) = results
        .methods
        .iter()
        .find(|m| m.method == Method::Equivalent)
        .and_then(scale_factor_estimate)
    else {
        bail!("--transfer: the run has no equivalent-input scale factor to correct");
    };
    let record = rfog_run::run_dir::read_record(dir)?;
    let c = correct(estimate, transfer, &record.started_utc);
    let line = format!(
        "transfer-corrected K: {:.1} ± {:.1} per °/s (equivalent {:.1} ± {:.1}, × c = {:.6} ± \
         {:.6} from run {} of {}, {})",
        c.k_corrected,
        c.u_k_corrected,
        c.k_equivalent,
        c.u_k_equivalent,
        transfer.coefficient,
        transfer.coefficient_uncertainty,
        transfer.run_name,
        transfer.started_at,
        age_text(c.transfer_age_s)
    );
    if json_out {
        eprintln!("{line}");
    } else {
        println!("{line}");
    }
    let path = dir.join(TRANSFER_FILE);
    std::fs::write(&path, serde_json::to_string_pretty(&c)? + "\n")
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}
