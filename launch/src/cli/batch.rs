//! `launch batch`: a sweep into a results file (resumable), then a summary per point. Ctrl-C
//! and SIGTERM start no new run and keep the finished rows.

use super::{bin_dir, failed, stderr_is_terminal, stop_flag, CliResult, InputError};
use launch::batch::{rows_of, run_batch, summarize, summary_table, BatchError, BatchOptions};
use scenario::sweep::Sweep;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    sweep: PathBuf,
    /// The results file (created, or resumed when it holds this sweep's rows).
    #[arg(long)]
    out: PathBuf,
    /// Worker threads for in-process runs (default: every core).
    #[arg(long)]
    jobs: Option<usize>,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

pub fn run(a: Args) -> CliResult {
    let sweep = Sweep::from_path(&a.sweep)?;
    let opts = BatchOptions {
        out: a.out.clone(),
        jobs: a
            .jobs
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())),
        bin_dir: bin_dir()?,
        stop: stop_flag(),
        progress: stderr_is_terminal(),
    };
    let outcome = match run_batch(&sweep, &opts) {
        Ok(o) => o,
        Err(e @ (BatchError::Results(_) | BatchError::Refused { .. })) => {
            return Err(InputError(e.into()))
        }
        Err(e) => return failed(e),
    };
    let rows = rows_of(&a.out)?;
    let keys: std::collections::HashSet<&str> = sweep.jobs.iter().map(|j| j.key.as_str()).collect();
    let rows: Vec<_> = rows
        .into_iter()
        .filter(|r| keys.contains(r.key.as_str()))
        .collect();
    let summary = summarize(&rows);
    if a.json {
        super::print_json(&summary);
    } else {
        print!("{}", summary_table(&summary));
    }
    eprintln!(
        "{}: {} rows written now, {} from before, {} runs in the sweep",
        a.out.display(),
        outcome.written,
        outcome.resumed,
        outcome.total
    );
    for f in &outcome.failures {
        eprintln!("failed: {f}");
    }
    if outcome.stopped {
        eprintln!("stopped before the end: run the same command again to resume");
        return Ok(ExitCode::from(1));
    }
    Ok(super::exit_for(outcome.failures.is_empty()))
}
