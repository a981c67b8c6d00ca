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
    /// `iceoryx2` (shared memory, the design; the default), `uds` (Unix domain sockets, the
    /// peer) or `zenoh` (through a zenoh router the run holds; the transport of `--hosts`).
    #[arg(long)]
    transport: Option<messages::Transport>,
    /// Run the agents on worker hosts (`launch worker`) named in this TOML file:
    /// `[[workers]] endpoint = "tcp/HOST:PORT"` (with `robots = K` to fix a share) and
    /// `secret_file = "..."` (else `ROBOTS_HOST_SECRET`). The world-server and the scheduler run
    /// here; the run is over zenoh.
    #[arg(long)]
    hosts: Option<PathBuf>,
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
    /// Run every robot with this command instead of the Rust agent, e.g.
    /// `--agent "python3 -m robots_agent.examples.compass_gathering"` (split at spaces; the
    /// launcher appends `--setup FILE --slot I --input K`). A scenario sets it per robot with
    /// `[agents] command = [...]` or a robot's `agent = [...]`.
    #[arg(long)]
    agent: Option<String>,
}

/// Every agent command's program exists (a path to an executable file, or a name found in
/// `PATH`), checked before anything starts: a typo is exit 2 naming the robot, not a run whose
/// agents never connect.
fn check_agent_programs(scn: &Scenario, all: Option<&[String]>) -> anyhow::Result<()> {
    let plugin = scn.prepare()?.plugin;
    if !plugin.decides_in_process() && all.is_none() {
        if let Some(k) = (0..scn.robots()).find(|&k| scn.agent_command(k).is_none()) {
            anyhow::bail!(
                "robots[{k}].agent: `{}` robots are other programs, and this robot has no \
                 agent command ([agents] command, its own agent = [...], or --agent)",
                plugin.name()
            );
        }
    }
    for k in 0..scn.robots() {
        let (field, cmd) = match all {
            Some(c) => ("--agent".to_string(), c),
            None => match scn.agent_command(k) {
                Some(c) => (format!("robots[{k}].agent"), c),
                None => continue,
            },
        };
        let program = &cmd[0];
        if launch::supervisor::processes::find_program(program).is_none() {
            anyhow::bail!(
                "{field}: the program `{program}` is not an executable file{}",
                if program.contains('/') {
                    ""
                } else {
                    " in PATH"
                }
            );
        }
        if all.is_some() {
            break;
        }
    }
    Ok(())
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
    let agent_command = a
        .agent
        .as_deref()
        .map(|c| c.split_whitespace().map(str::to_string).collect::<Vec<_>>());
    if agent_command.as_ref().is_some_and(|c| c.is_empty()) {
        return Err(super::InputError(anyhow::anyhow!(
            "--agent: an empty command: name the program to run"
        )));
    }
    check_agent_programs(&scn, agent_command.as_deref()).map_err(super::InputError)?;
    let transport = match (a.transport, &a.hosts) {
        (None | Some(messages::Transport::Zenoh), Some(_)) => messages::Transport::Zenoh,
        (Some(t), Some(_)) => {
            return Err(super::InputError(anyhow::anyhow!(
                "--hosts runs over zenoh, not --transport {}",
                t.name()
            )))
        }
        (t, None) => t.unwrap_or(messages::Transport::Iceoryx2),
    };
    let hosts = match &a.hosts {
        Some(p) => Some(launch::hosts::HostsPlan::from_path(p, scn.robots())?),
        None => None,
    };
    let host_count = hosts.as_ref().map_or(0, |h| h.workers.len());
    if let Some(why) = launch::supervisor::faults_refused_by(transport, &scn.faults, host_count) {
        return Err(super::InputError(anyhow::anyhow!("{why}")));
    }
    let opts = RunOptions {
        agent_command,
        wall_limit: Duration::from_secs(a.wall_limit_s),
        stall: Duration::from_millis(a.stall_ms),
        transport,
        hosts,
        trace_cycles: a.trace.is_some() || a.latency,
        watch: a.watch,
        progress: stderr_is_terminal(),
        agent_nice: a.agent_nice,
        ..RunOptions::for_scenario(&scn, bin_dir()?)
    };
    let result = match tokio_runtime()?.block_on(run_multiprocess(&scn, &opts)) {
        Ok(r) => r,
        // A run this machine's limits cannot hold is the user's request to change: exit 2.
        Err(e)
            if e.downcast_ref::<launch::supervisor::limits::LimitError>()
                .is_some() =>
        {
            return Err(super::InputError(e))
        }
        // So is a worker that refuses the run (its secret, a fault it cannot apply).
        Err(e) if e.downcast_ref::<launch::hosts::remote::Refused>().is_some() => {
            return Err(super::InputError(e))
        }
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
    let out = RunOutput::new(&result, transport, a.trace.is_some() || a.latency);
    if a.json {
        super::print_json(&out);
    } else {
        print!("{}", out.text(a.latency));
    }
    Ok(exit_for(result.report.success))
}
