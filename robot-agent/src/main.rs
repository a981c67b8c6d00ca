//! `robot-agent`: a thin shell over `robot_agent::process::serve`.

use anyhow::Context;
use clap::Parser;
use grid::Point;
use robot_agent::process::{serve, AgentSetup};

#[derive(Parser)]
#[command(about = "One robot of a multi-process run (started by `launch run`)")]
struct Args {
    #[arg(long)]
    run_id: String,
    #[arg(long)]
    slot: u32,
    #[arg(long)]
    robots: usize,
    /// "gather" or "apf".
    #[arg(long)]
    team: String,
    /// The pattern as "x,y;x,y;...".
    #[arg(long)]
    pattern: String,
    /// `iceoryx2` (the design) or `uds` (the Unix-socket peer).
    #[arg(long, default_value = "iceoryx2")]
    transport: messages::Transport,
}

fn parse_pattern(s: &str) -> anyhow::Result<Vec<Point>> {
    s.split(';')
        .filter(|p| !p.is_empty())
        .map(|p| {
            let (x, y) = p
                .split_once(',')
                .with_context(|| format!("pattern point {p:?} is not x,y"))?;
            Ok(Point::new(x.trim().parse()?, y.trim().parse()?))
        })
        .collect()
}

fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_writer(std::io::stderr)
        .init();
    let args = Args::parse();
    let _span = tracing::info_span!("robot-agent", slot = args.slot).entered();
    let team = match args.team.as_str() {
        "gather" => algorithm::Team::Gather,
        "apf" => algorithm::Team::Apf,
        other => anyhow::bail!("--team must be gather or apf, not {other:?}"),
    };
    let setup = AgentSetup {
        run_id: args.run_id,
        slot: args.slot,
        robots: args.robots,
        team,
        pattern: parse_pattern(&args.pattern)?,
        transport: args.transport,
    };
    serve(&setup)
}
