//! `launch run`: one scenario as separate processes (the default experiment without one),
//! with faults, traces, latency tables, a live view and the report as text or JSON.

use super::{
    bin_dir, exit_for, failed, stderr_is_terminal, tokio_runtime, write_output, CliResult,
};
use launch::output::RunOutput;
use launch::supervisor::{run_multiprocess, RunOptions, DEFAULT_AGENT_NICE};
use scenario::{generate, GenSpec, Scenario};
use std::path::PathBuf;
use std::time::Duration;

#[derive(clap::Args)]
pub struct Args {
    scenario: Option<PathBuf>,
    #[arg(long)]
    json: bool,
    /// Write the run log (scenario + schedule) to this file, for `launch replay`.
    #[arg(long)]
    log: Option<PathBuf>,
    /// Give up after this many seconds.
    #[arg(long, default_value_t = 300)]
    wall_limit_s: u64,
    /// Report the run as stuck after this many milliseconds without progress.
    #[arg(long, default_value_t = 3000)]
    stall_ms: u64,
    /// Inject a fault (repeatable), e.g. `crash-restart:target=3:at_ms=500:delay_ms=200`;
    /// keys as in a scenario's [[faults]] table.
    #[arg(long = "fault")]
    faults: Vec<String>,
    /// `iceoryx2` (shared memory, the design) or `uds` (Unix domain sockets, the peer).
    #[arg(long, default_value = "iceoryx2")]
    transport: messages::Transport,
    /// Write a Chrome trace event file (Perfetto, chrome://tracing) of every cycle.
    #[arg(long)]
    trace: Option<PathBuf>,
    /// Print per-stage cycle latency percentiles (the JSON report carries them too).
    #[arg(long)]
    latency: bool,
    /// Draw the grid live in the terminal while the run goes.
    #[arg(long)]
    watch: bool,
    /// Niceness added to the agent processes, so that the world-server and the scheduler
    /// (the serial stages) do not queue behind them on a busy machine; 0 for none.
    #[arg(long, default_value_t = DEFAULT_AGENT_NICE)]
    agent_nice: i32,
}

/// The experiment `launch run` runs without a scenario: 12 robots of the default algorithm.
fn default_experiment() -> Result<Scenario, scenario::GenerateError> {
    generate(&GenSpec::new(algorithms::DEFAULT, 12, 42).axis("apf", 4))
}

pub fn run(a: Args) -> CliResult {
    let mut scn = match &a.scenario {
        Some(path) => Scenario::from_path(path)?,
        None => default_experiment()?,
    };
    for f in &a.faults {
        let entry = scenario::faults::parse_cli(f).map_err(anyhow::Error::msg)?;
        let spec = scenario::faults::validate(&entry, scn.robots())
            .map_err(|(field, msg)| anyhow::anyhow!("--fault {f}: {field}: {msg}"))?;
        scn.faults.push(spec);
    }
    let opts = RunOptions {
        wall_limit: Duration::from_secs(a.wall_limit_s),
        stall: Duration::from_millis(a.stall_ms),
        transport: a.transport,
        trace_cycles: a.trace.is_some() || a.latency,
        watch: a.watch,
        progress: stderr_is_terminal(),
        agent_nice: a.agent_nice,
        ..RunOptions::for_scenario(&scn, bin_dir()?)
    };
    let result = match tokio_runtime()?.block_on(run_multiprocess(&scn, &opts)) {
        Ok(r) => r,
        Err(e) => return failed(e),
    };
    if let Some(path) = &a.log {
        model::runlog::write_run_log(path, &result.log)?;
    }
    let labels = scn.prepare()?.plugin.labels();
    if let Some(path) = &a.trace {
        let doc = launch::output::chrome_trace_of(&result, labels);
        write_output(path, doc.to_string().as_bytes())?;
    }
    let out = RunOutput::new(&result, a.transport, a.trace.is_some() || a.latency);
    if a.json {
        super::print_json(&out);
    } else {
        print!("{}", out.text(a.latency));
    }
    Ok(exit_for(result.report.success))
}
