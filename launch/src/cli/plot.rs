//! `launch plot`: SVG plots of batch results, and the latency CDF of a trace.

use super::{failed, CliResult, InputError};
use std::path::PathBuf;
use std::process::ExitCode;
use viz::plot::PlotError;

#[derive(clap::Args)]
pub struct Args {
    results: PathBuf,
    #[arg(long)]
    out: PathBuf,
    /// A Chrome trace from `launch run --trace`.
    #[arg(long)]
    trace: Option<PathBuf>,
}

pub fn run(a: Args) -> CliResult {
    match viz::plot::plot(&a.results, a.trace.as_deref(), &a.out) {
        Ok(files) => {
            for f in files {
                println!("wrote {}", f.display());
            }
            Ok(ExitCode::SUCCESS)
        }
        Err(e @ (PlotError::Input { .. } | PlotError::Results(_))) => Err(InputError(e.into())),
        Err(e) => failed(e),
    }
}
