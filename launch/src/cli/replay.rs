//! `launch replay`: re-executes a run log in-process and says whether it agrees.

use super::{failed, CliResult};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    run_log: PathBuf,
    #[arg(long)]
    json: bool,
}

pub fn run(a: Args) -> CliResult {
    let log = model::runlog::read_run_log(&a.run_log)?;
    match sim::replay(&log) {
        Ok(summary) => {
            if a.json {
                super::print_json(&launch::output::ReplayOutput {
                    replayed: true,
                    summary,
                });
            } else {
                println!(
                    "replay agrees: {} ({}), {} looks, {} landings, {} configurations, final fingerprint {:#x}",
                    summary.algorithm, log.runtime, summary.looks, summary.landings, summary.configurations, summary.final_fingerprint
                );
            }
            Ok(ExitCode::SUCCESS)
        }
        // A log whose scenario is refused is bad input; one that replays differently is a
        // finding about the run.
        Err(e @ sim::ReplayError::Scenario(_)) => Err(e.into()),
        Err(e) => failed(format!("replay differs: {e}")),
    }
}
