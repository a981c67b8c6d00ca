//! `launch bench`: the runtime sweep (iceoryx2, the Unix-socket peer, the floor, in-process)
//! or, with `--algorithm`, every registered algorithm's compute and campaign figures.

use super::{bin_dir, failed, tokio_runtime, CliResult, InputError};
use launch::bench::runtime::{runtime_sweep, sweep_table, BenchOptions};
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// Add N = 1000 to the sweep.
    #[arg(long)]
    with_1000: bool,
    /// Robot counts to sweep instead of 8, 64, 256.
    #[arg(long, value_delimiter = ',')]
    sizes: Option<Vec<usize>>,
    /// Scheduling seconds to accumulate per point.
    #[arg(long, default_value_t = 3.0)]
    seconds: f64,
    /// Round trips per floor mode.
    #[arg(long, default_value_t = 5000)]
    floor_rounds: usize,
    /// Print the result as JSON instead of the table.
    #[arg(long)]
    json: bool,
    /// Instead: the algorithms' figures (compute per Look, in-process campaign, moves against
    /// the lower bound) over this many random instances each.
    #[arg(long)]
    algorithm: Option<usize>,
    /// Instead: the explorer's throughput and memory (every start of small families, the
    /// largest single instances, the reduction on and off, stateright as a reference).
    #[arg(long)]
    explore: bool,
    /// With --explore: small work only (a check that the benchmark runs).
    #[arg(long)]
    quick: bool,
    /// Instead: Rust agents against Python agents (compass gathering, N = 8 and 64 unless
    /// --sizes), with this interpreter (one with the `robots_agent` package and iceoryx2).
    #[arg(long)]
    python: Option<String>,
    /// With --explore or --decide: threads for the sweeps (default: every core).
    #[arg(long)]
    threads: Option<usize>,
    /// Instead: robots as decision services: Looks per second of the Python compass gathering
    /// through `--decide` (one at a time, batched, cached) against the Rust robogram, and the
    /// explorer's rate with each on every start of two families, with this interpreter (one
    /// with the `robots_agent` package).
    #[arg(long)]
    decide: Option<String>,
}

/// One runtime point with the agents on worker hosts (run by `launch bench` inside a
/// namespace): the row as JSON.
#[derive(clap::Args)]
pub struct PointArgs {
    #[arg(long)]
    robots: usize,
    #[arg(long, default_value_t = 3.0)]
    seconds: f64,
    #[arg(long)]
    hosts: std::path::PathBuf,
}

pub fn point(a: PointArgs) -> CliResult {
    let exe = std::env::current_exe()
        .map_err(|e| InputError(anyhow::anyhow!("locating the launch executable: {e}")))?;
    let opts = BenchOptions {
        sizes: vec![a.robots],
        seconds: a.seconds,
        floor_rounds: 0,
        bin_dir: bin_dir()?,
        launch_exe: exe,
        hosts: Some(launch::hosts::HostsPlan::from_path(&a.hosts, a.robots)?),
    };
    match tokio_runtime()?.block_on(launch::bench::runtime::hosts_point(&opts, a.robots)) {
        Ok(row) => super::print_json(&row),
        Err(e) => return failed(e),
    }
    Ok(ExitCode::SUCCESS)
}

#[derive(clap::Args)]
pub struct PongArgs {
    #[arg(long)]
    run_id: String,
    #[arg(long)]
    mode: messages::floor::FloorMode,
}

pub fn run(a: Args) -> CliResult {
    if a.explore {
        let threads = a
            .threads
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
        return match launch::bench::explore::explore_bench(a.quick, threads) {
            Ok(b) if a.json => {
                super::print_json(&b);
                Ok(ExitCode::SUCCESS)
            }
            Ok(b) => {
                print!("{}", launch::bench::explore::explore_table(&b));
                Ok(ExitCode::SUCCESS)
            }
            Err(e) => failed(e),
        };
    }
    if let Some(py) = &a.decide {
        let threads = a
            .threads
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
        return match launch::bench::decide::decide_bench(py, threads) {
            Ok(r) if a.json => {
                super::print_json(&r);
                Ok(ExitCode::SUCCESS)
            }
            Ok(r) => {
                print!("{}", launch::bench::decide::decide_table(&r));
                Ok(ExitCode::SUCCESS)
            }
            Err(e) => failed(e),
        };
    }
    if let Some(instances) = a.algorithm {
        println!("{}", launch::bench::algorithm_table(instances));
        return Ok(ExitCode::SUCCESS);
    }
    let exe = std::env::current_exe()
        .map_err(|e| InputError(anyhow::anyhow!("locating the launch executable: {e}")))?;
    let default_sizes = if a.python.is_some() {
        vec![8, 64]
    } else {
        vec![8, 64, 256]
    };
    let mut sizes = a.sizes.unwrap_or(default_sizes);
    if a.with_1000 {
        sizes.push(1000);
    }
    let opts = BenchOptions {
        sizes,
        seconds: a.seconds,
        floor_rounds: a.floor_rounds,
        bin_dir: bin_dir()?,
        launch_exe: exe,
        hosts: None,
    };
    if let Some(py) = &a.python {
        return match tokio_runtime()?.block_on(launch::bench::runtime::python_sweep(&opts, py)) {
            Ok(r) if a.json => {
                super::print_json(&r);
                Ok(ExitCode::SUCCESS)
            }
            Ok(r) => {
                print!("{}", launch::bench::runtime::python_table(&r));
                Ok(ExitCode::SUCCESS)
            }
            Err(e) => failed(e),
        };
    }
    match tokio_runtime()?.block_on(runtime_sweep(&opts)) {
        Ok(r) if a.json => super::print_json(&r),
        Ok(r) => print!("{}", sweep_table(&r)),
        Err(e) => return failed(e),
    }
    Ok(ExitCode::SUCCESS)
}

pub fn pong(a: PongArgs) -> CliResult {
    if let Err(e) = messages::floor::pong(&a.run_id, a.mode) {
        return failed(format!("floor pong: {e}"));
    }
    Ok(ExitCode::SUCCESS)
}
