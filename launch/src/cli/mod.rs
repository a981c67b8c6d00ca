//! The command line: the subcommands (one module each), what is an input error (exit 2) and
//! what is a run that ended otherwise (exit 1), and the few helpers every subcommand shares.
//! Each module parses its arguments, calls the libraries and prints; no rule lives here.

mod algorithms;
mod batch;
mod bench;
mod explore;
mod gen;
mod plot;
mod render;
mod replay;
mod run;
mod sim;
mod worker;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "launch",
    about = "Oblivious robots on the grid: run, replay, generate and measure experiments"
)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario in one process, deterministically from its seed.
    Sim(sim::Args),
    /// Run a scenario as separate processes (world-server, scheduler, one robot-agent per
    /// robot) over iceoryx2. Without a scenario: a built-in 12-robot ASYNC experiment.
    Run(run::Args),
    /// Write a random valid scenario of an algorithm to standard output.
    Gen(gen::Args),
    /// The registered algorithms, with their parameters, robot keys and model requirements.
    Algorithms(algorithms::Args),
    /// The benchmark sweep (latency, throughput, floor, peer) or the algorithms' figures.
    Bench(bench::Args),
    /// The pong side of the bench's floor ping-pong (started by `launch bench`).
    #[command(hide = true)]
    FloorPong(bench::PongArgs),
    /// One bench point with the agents on worker hosts (started by `launch bench`).
    #[command(hide = true)]
    BenchPoint(bench::PointArgs),
    /// Draw a run log: a self-contained HTML player (`--out`) and/or one frame as SVG (`--svg`).
    Render(render::Args),
    /// Run a sweep (algorithm × robots × generator axes × spread × policy × runtime × seeded
    /// replicates): one CSV row per run, appended as it finishes; then a summary per point.
    /// Stop it with Ctrl-C and run the same command again to resume.
    Batch(batch::Args),
    /// Plots as SVG from batch results; with --trace, the latency CDF per stage of a run.
    Plot(plot::Args),
    /// Re-execute a run log in-process and confirm it reaches the same configurations.
    Replay(replay::Args),
    /// Check a start under every ASYNC (SSYNC, FSYNC) schedule: collisions, the multiplicity
    /// bound, unique movers, irregular decisions, terminal states and fair livelocks outside
    /// the goal; the counterexample as a run log. `--all-starts`: every start of a family.
    Explore(explore::Args),
    /// Be a worker host for runs across hosts (`launch run --hosts`): listen on a zenoh
    /// endpoint, run the agents a launcher with the host secret asks for, stop them at its end.
    Worker(worker::Args),
}

/// An error that is the user's input, not a failed run: exit 2.
pub struct InputError(pub anyhow::Error);

impl<E: Into<anyhow::Error>> From<E> for InputError {
    fn from(e: E) -> Self {
        InputError(e.into())
    }
}

pub type CliResult = Result<ExitCode, InputError>;

pub fn run(cli: Cli) -> CliResult {
    match cli.command {
        Command::Sim(a) => sim::run(a),
        Command::Run(a) => run::run(a),
        Command::Gen(a) => gen::run(a),
        Command::Algorithms(a) => algorithms::run(a),
        Command::Bench(a) => bench::run(a),
        Command::FloorPong(a) => bench::pong(a),
        Command::BenchPoint(a) => bench::point(a),
        Command::Render(a) => render::run(a),
        Command::Batch(a) => batch::run(a),
        Command::Plot(a) => plot::run(a),
        Command::Replay(a) => replay::run(a),
        Command::Explore(a) => explore::run(a),
        Command::Worker(a) => worker::run(a),
    }
}

/// Exit 0 for a success, 1 for a run that ended otherwise.
pub fn exit_for(success: bool) -> ExitCode {
    if success {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}

/// A run that could not be carried out (not the user's input): printed, exit 1.
pub fn failed(e: impl std::fmt::Display) -> CliResult {
    eprintln!("error: {e:#}");
    Ok(ExitCode::from(1))
}

/// The folder of this executable: the process binaries live beside it.
pub fn bin_dir() -> Result<PathBuf, InputError> {
    let exe = std::env::current_exe()
        .map_err(|e| anyhow::anyhow!("locating the launch executable: {e}"))?;
    Ok(exe.parent().map(|p| p.to_path_buf()).unwrap_or_default())
}

/// Writes an output file whole or not at all (a folder or an unwritable path is an input
/// error: exit 2, and nothing is left behind).
pub fn write_output(path: &std::path::Path, bytes: &[u8]) -> Result<(), InputError> {
    model::input_file::write_atomically(path, bytes)
        .map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))?;
    Ok(())
}

/// A current-thread tokio runtime for the supervisor.
pub fn tokio_runtime() -> Result<tokio::runtime::Runtime, InputError> {
    Ok(tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| anyhow::anyhow!("starting the tokio runtime: {e}"))?)
}

/// Whether standard error is a terminal (progress lines only then).
pub fn stderr_is_terminal() -> bool {
    use std::io::IsTerminal;
    std::io::stderr().is_terminal()
}

/// Prints a value as one line of JSON.
pub fn print_json<T: serde::Serialize>(v: &T) {
    match serde_json::to_string(v) {
        Ok(s) => println!("{s}"),
        Err(e) => eprintln!("error: cannot serialise the report: {e}"),
    }
}

pub use launch::signals::stop_flag;
