//! `robot-agent`: a thin shell over `robot_agent::process::serve`.

use anyhow::Context;
use clap::Parser;
use robot_agent::process::serve;
use robot_agent::AgentSetup;
use std::path::PathBuf;

#[derive(Parser)]
#[command(about = "One robot of a multi-process run (started by `launch run`)")]
struct Args {
    /// The agents' setup JSON written by the launcher.
    #[arg(long)]
    setup: PathBuf,
    #[arg(long, required_unless_present = "hatch")]
    slot: Option<u32>,
    /// Be the hatchery: fork one agent per order read from standard input.
    #[arg(long)]
    hatch: bool,
    /// The robot's private input (its algorithm's code, e.g. its team).
    #[arg(long, default_value_t = 0)]
    input: u32,
}

fn main() -> anyhow::Result<()> {
    // First: die with the launcher, owner-only files, the niceness asked for.
    messages::lifecycle::adopt_launcher()?;
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_writer(std::io::stderr)
        .init();
    let args = Args::parse();
    let text = std::fs::read_to_string(&args.setup)
        .with_context(|| format!("reading {}", args.setup.display()))?;
    let setup: AgentSetup =
        serde_json::from_str(&text).with_context(|| format!("parsing {}", args.setup.display()))?;
    match args.slot {
        Some(slot) if !args.hatch => {
            let _span = tracing::info_span!("robot-agent", slot).entered();
            serve(&setup, slot, algorithm::Input(args.input))
        }
        _ => robot_agent::hatchery::hatch(&setup),
    }
}
