//! `world-server`: a thin shell over `world_server::process::serve`.

use anyhow::Context;
use clap::Parser;
use std::path::PathBuf;
use world_server::process::serve;
use world_server::setup::WorldSetup;

#[derive(Parser)]
#[command(about = "The world-server process of a multi-process run (started by `launch run`)")]
struct Args {
    /// The setup JSON written by the launcher.
    #[arg(long)]
    setup: PathBuf,
    /// Where to write the summary JSON at the end.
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
    let _span = tracing::info_span!("world-server").entered();
    let text = std::fs::read_to_string(&args.setup)
        .with_context(|| format!("reading {}", args.setup.display()))?;
    let setup: WorldSetup =
        serde_json::from_str(&text).with_context(|| format!("parsing {}", args.setup.display()))?;
    let summary = serve(setup)?;
    model::input_file::write_atomically(&args.summary, &serde_json::to_vec_pretty(&summary)?)
        .with_context(|| format!("writing {}", args.summary.display()))?;
    Ok(())
}
