//! `scheduler`: a thin shell over `scheduler::process::serve`.

use anyhow::Context;
use clap::Parser;
use scheduler::process::serve;
use scheduler::setup::SchedulerSetup;
use std::path::PathBuf;

#[derive(Parser)]
#[command(about = "The scheduler process of a multi-process run (started by `launch run`)")]
struct Args {
    #[arg(long)]
    setup: PathBuf,
    /// Where to write the summary (bincode) at the end.
    #[arg(long)]
    summary: PathBuf,
}

fn main() -> anyhow::Result<()> {
    // First: die with the launcher, owner-only files, the niceness asked for.
    messages::lifecycle::adopt_launcher()?;
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_writer(std::io::stderr)
        .init();
    let args = Args::parse();
    let _span = tracing::info_span!("scheduler").entered();
    let text = std::fs::read_to_string(&args.setup)
        .with_context(|| format!("reading {}", args.setup.display()))?;
    let setup: SchedulerSetup =
        serde_json::from_str(&text).with_context(|| format!("parsing {}", args.setup.display()))?;
    let summary = serve(setup)?;
    let bytes = bincode::serde::encode_to_vec(&summary, bincode::config::standard())?;
    model::input_file::write_atomically(&args.summary, &bytes)
        .with_context(|| format!("writing {}", args.summary.display()))?;
    Ok(())
}
