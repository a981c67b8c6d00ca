//! `launch`: the command line. Parses arguments, calls the library, prints, sets the exit code
//! (0 success, 1 the run ended otherwise, 2 invalid input). No rules live here.

use anyhow::Context;
use clap::{Parser, Subcommand, ValueEnum};
use launch::generate::{generate, GenSpec, StartShape};
use launch::inprocess::replay;
use launch::multiprocess::{run_multiprocess, RunOptions};
use launch::runlog::{read_run_log, write_run_log};
use launch::{Scenario, SimOptions};
use scheduler::Policy;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

#[derive(Parser)]
#[command(
    name = "launch",
    about = "Oblivious robots on the grid: run, replay and generate experiments"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum Shape {
    Box,
    Tall,
    Line,
    LinePlusOne,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario in one process, deterministically from its seed.
    Sim {
        scenario: PathBuf,
        /// Print the report as one JSON object.
        #[arg(long)]
        json: bool,
        /// Ask every robot after every move and report the most enabled at once.
        #[arg(long)]
        check_unique_mover: bool,
        /// Write the run log (scenario + schedule) to this file.
        #[arg(long)]
        log: Option<PathBuf>,
        /// Draw the grid live in the terminal while the run goes (slowed to be watched).
        #[arg(long)]
        watch: bool,
        /// With --watch: milliseconds to show each change.
        #[arg(long, default_value_t = 40)]
        watch_delay_ms: u64,
    },
    /// Run a scenario as separate processes (world-server, scheduler, one robot-agent per
    /// robot) over iceoryx2. Without a scenario: a built-in 12-robot ASYNC experiment.
    Run {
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
        #[arg(long, default_value_t = launch::multiprocess::DEFAULT_AGENT_NICE)]
        agent_nice: i32,
    },
    /// Write a random valid scenario to standard output.
    Gen {
        #[arg(long)]
        robots: usize,
        #[arg(long)]
        apf: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Side of the start box (0: chosen from the robot count).
        #[arg(long, default_value_t = 0)]
        spread: i64,
        #[arg(long, value_enum, default_value_t = Shape::Box)]
        shape: Shape,
        #[arg(long, value_enum, default_value = "async")]
        scheduler: PolicyArg,
    },
    /// The benchmark sweep: for N in 8, 64, 256, zero injected delay, the multi-process runtime
    /// over iceoryx2 and over Unix sockets, the iceoryx2 ping-pong floor and the in-process
    /// runtime, in one sitting; prints one table with the ratios.
    Bench {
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
        /// Instead: the algorithm's figures (compute per Look, in-process campaign, moves
        /// against the lower bound) over this many random instances.
        #[arg(long)]
        algorithm: Option<usize>,
    },
    /// The pong side of the bench's floor ping-pong (started by `launch bench`).
    #[command(hide = true)]
    FloorPong {
        #[arg(long)]
        run_id: String,
        #[arg(long)]
        mode: messages::floor::FloorMode,
    },
    /// Draw a run log: a self-contained HTML player (`--out`) and/or one frame as SVG (`--svg`).
    Render {
        run_log: PathBuf,
        /// The HTML player to write.
        #[arg(long)]
        out: Option<PathBuf>,
        /// An SVG figure of one frame.
        #[arg(long)]
        svg: Option<PathBuf>,
        /// Which frame the SVG shows (0 = the start; default: the final configuration).
        #[arg(long)]
        frame: Option<usize>,
    },
    /// Run a sweep (robots × APF team size × spread × policy × runtime × seeded replicates):
    /// one CSV row per run, appended as it finishes; then a summary per parameter point.
    /// Stop it with Ctrl-C and run the same command again to resume.
    Batch {
        sweep: PathBuf,
        /// The results file (created, or resumed when it exists).
        #[arg(long)]
        out: PathBuf,
        /// Worker threads for in-process runs (default: every core).
        #[arg(long)]
        jobs: Option<usize>,
        /// Print the summary as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Plots as SVG: moves and epochs against N and the success rate per policy from batch
    /// results; with --trace, the latency CDF per stage of a traced run.
    Plot {
        results: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// A Chrome trace from `launch run --trace`.
        #[arg(long)]
        trace: Option<PathBuf>,
    },
    /// Re-execute a run log in-process and confirm it reaches the same configurations.
    Replay {
        run_log: PathBuf,
        #[arg(long)]
        json: bool,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum PolicyArg {
    Fsync,
    Ssync,
    Async,
    AsyncAdversarial,
}

impl From<PolicyArg> for Policy {
    fn from(p: PolicyArg) -> Policy {
        match p {
            PolicyArg::Fsync => Policy::Fsync,
            PolicyArg::Ssync => Policy::Ssync,
            PolicyArg::Async => Policy::Async,
            PolicyArg::AsyncAdversarial => Policy::AsyncAdversarial,
        }
    }
}

/// An error that is the user's input, not a failed run.
struct InputError(anyhow::Error);

fn main() -> ExitCode {
    // Like other Unix tools, end quietly when the reader of our output goes away (`| head`).
    // SAFETY: resetting a signal disposition at start-up, before any thread exists.
    unsafe { libc::signal(libc::SIGPIPE, libc::SIG_DFL) };
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(InputError(e)) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn input<T>(r: anyhow::Result<T>) -> Result<T, InputError> {
    r.map_err(InputError)
}

fn run(cli: Cli) -> Result<ExitCode, InputError> {
    match cli.command {
        Command::Sim {
            scenario,
            json,
            check_unique_mover,
            log,
            watch,
            watch_delay_ms,
        } => {
            use std::io::IsTerminal;
            let scn = input(Scenario::from_path(&scenario).map_err(anyhow::Error::from))?;
            let opts = SimOptions {
                check_unique_mover,
                record_log: log.is_some(),
            };
            let mut view = watch.then(|| launch::watch::TerminalView::new(60));
            let bar = if !watch && std::io::stderr().is_terminal() {
                let b = indicatif::ProgressBar::new_spinner();
                b.enable_steady_tick(Duration::from_millis(200));
                b
            } else {
                indicatif::ProgressBar::hidden()
            };
            let title = format!(
                "{}: {} robots, in-process",
                scenario.display(),
                scn.robots()
            );
            let mut changes = 0u64;
            let result = launch::inprocess::run_in_process_observed(&scn, &opts, &mut |p| {
                changes += 1;
                if let Some(v) = view.as_mut() {
                    v.draw(
                        &launch::watch::ViewState {
                            positions: p.world.positions(),
                            teams: p.world.teams(),
                            moves: p.world.moves(),
                            activations: p.activations,
                            epochs: p.epochs,
                            stage: p.stage.map(|s| s.name()),
                            collisions: Some(p.world.collisions()),
                            title: &title,
                        },
                        true,
                    );
                    std::thread::sleep(Duration::from_millis(watch_delay_ms));
                } else if changes & 63 == 0 {
                    bar.set_message(format!(
                        "{} moves, {} activations, {} epochs",
                        p.world.moves(),
                        p.activations,
                        p.epochs
                    ));
                }
            });
            bar.finish_and_clear();
            let result = input(result.map_err(anyhow::Error::from))?;
            if let (Some(path), Some(run_log)) = (&log, &result.log) {
                input(write_run_log(path, run_log).map_err(anyhow::Error::from))?;
            }
            print_report(&result.report, json);
            Ok(exit_for(result.report.success))
        }
        Command::Run {
            scenario,
            json,
            log,
            wall_limit_s,
            stall_ms,
            faults,
            transport,
            trace,
            latency,
            watch,
            agent_nice,
        } => {
            use std::io::IsTerminal;
            let mut scn = match scenario {
                Some(path) => input(Scenario::from_path(&path).map_err(anyhow::Error::from))?,
                None => input(generate(&GenSpec::new(12, 4, 42)).map_err(anyhow::Error::from))?,
            };
            for f in &faults {
                let entry = input(launch::faults::parse_cli(f).map_err(anyhow::Error::msg))?;
                let spec = input(
                    launch::faults::validate(&entry, scn.robots())
                        .map_err(|(field, msg)| anyhow::anyhow!("--fault {f}: {field}: {msg}")),
                )?;
                scn.faults.push(spec);
            }
            let bin_dir = input(
                std::env::current_exe()
                    .context("locating the launch executable")
                    .map(|p| p.parent().map(Path::to_path_buf).unwrap_or_default()),
            )?;
            let opts = RunOptions {
                bin_dir,
                look_delay: scn.look_delay,
                land_delay: scn.land_delay,
                wall_limit: Duration::from_secs(wall_limit_s),
                stall: Duration::from_millis(stall_ms),
                transport,
                trace_cycles: trace.is_some() || latency,
                watch,
                progress: std::io::stderr().is_terminal(),
                agent_nice,
            };
            let rt = input(
                tokio::runtime::Builder::new_current_thread()
                    .enable_all()
                    .build()
                    .context("starting the tokio runtime"),
            )?;
            let result = rt.block_on(run_multiprocess(&scn, &opts));
            let result = match result {
                Ok(r) => r,
                Err(e) => {
                    eprintln!("error: {e:#}");
                    return Ok(ExitCode::from(1));
                }
            };
            if let Some(path) = &log {
                input(write_run_log(path, &result.log).map_err(anyhow::Error::from))?;
            }
            if let Some(path) = &trace {
                let p = &result.processes;
                let mut names = launch::chrome_trace::ProcessNames::default();
                names.insert(p.world_server_pid, "world-server");
                names.insert(p.scheduler_pid, "scheduler");
                for (slot, pid) in p.agent_pids.iter().enumerate() {
                    names.insert(*pid, format!("robot-agent {slot}"));
                }
                let doc = launch::chrome_trace::chrome_trace(&result.cycles, &names);
                input(
                    write_atomically(path, doc.to_string().as_bytes())
                        .with_context(|| format!("writing the trace {}", path.display())),
                )?;
            }
            let latency_report = (trace.is_some() || latency)
                .then(|| launch::latency::latency_report(&result.cycles));
            if json {
                let mut v = serde_json::to_value(&result.report).unwrap_or_default();
                if let Some(o) = v.as_object_mut() {
                    o.insert(
                        "processes".into(),
                        serde_json::to_value(&result.processes).unwrap_or_default(),
                    );
                    o.insert(
                        "integrity".into(),
                        serde_json::to_value(&result.integrity).unwrap_or_default(),
                    );
                    o.insert(
                        "faults".into(),
                        serde_json::to_value(&result.faults).unwrap_or_default(),
                    );
                    o.insert("transport".into(), transport.name().into());
                    if let Some(l) = &latency_report {
                        o.insert(
                            "latency".into(),
                            serde_json::to_value(l).unwrap_or_default(),
                        );
                    }
                }
                println!("{v}");
            } else {
                println!("{}", result.report.summary());
                for f in &result.faults {
                    let on = f
                        .robot
                        .map_or("the scheduler".to_string(), |r| format!("robot {r}"));
                    println!(
                        "fault: {} on {on} at {:.0} ms ({}): {}",
                        f.kind, f.at_ms, f.trigger, f.effect
                    );
                }
                let i = &result.integrity;
                println!(
                    "integrity: {} moves refused ({} forged), {} dropped, {} transient faults",
                    i.refused_moves, i.forged_moves, i.dropped_moves, i.teleports
                );
                let p = &result.processes;
                println!(
                    "processes: world-server pid {} ({:.0} ms CPU), scheduler pid {} ({:.0} ms CPU), {} agents ({:.0} ms CPU in all)",
                    p.world_server_pid, p.cpu_ms_world_server, p.scheduler_pid, p.cpu_ms_scheduler,
                    p.agent_pids.len(), p.cpu_ms_agents_total
                );
                println!(
                    "all agents connected after {:.0} ms; per agent (median): RSS {} KiB, PSS {} KiB, {} fds; shared memory {} KiB",
                    p.all_connected_ms, p.agent_rss_kib_median, p.agent_pss_kib_median, p.agent_fds_median,
                    p.shared_memory_kib
                );
                if let (true, Some(l)) = (latency, &latency_report) {
                    print!("{}", launch::latency::latency_table(l));
                }
            }
            Ok(exit_for(result.report.success))
        }
        Command::Gen {
            robots,
            apf,
            seed,
            spread,
            shape,
            scheduler,
        } => {
            let mut spec = GenSpec::new(robots, apf, seed);
            spec.spread = spread;
            spec.policy = scheduler.into();
            spec.shape = match shape {
                Shape::Box => StartShape::Box,
                Shape::Tall => StartShape::Tall,
                Shape::Line => StartShape::Line,
                Shape::LinePlusOne => StartShape::LinePlusOne,
            };
            let scn = input(generate(&spec).map_err(anyhow::Error::from))?;
            let text = input(toml::to_string(&scn.to_file()).context("serialising the scenario"))?;
            let mut out = std::io::stdout().lock();
            // A closed pipe is not worth a panic.
            let _ = out.write_all(text.as_bytes());
            Ok(ExitCode::SUCCESS)
        }
        Command::Bench {
            algorithm: Some(instances),
            ..
        } => {
            println!("{}", launch::bench::algorithm_table(instances));
            Ok(ExitCode::SUCCESS)
        }
        Command::Bench {
            with_1000,
            sizes,
            seconds,
            floor_rounds,
            json,
            algorithm: None,
        } => {
            let exe = input(std::env::current_exe().context("locating the launch executable"))?;
            let mut sizes = sizes.unwrap_or_else(|| vec![8, 64, 256]);
            if with_1000 {
                sizes.push(1000);
            }
            let opts = launch::runtime_bench::BenchOptions {
                sizes,
                seconds,
                floor_rounds,
                bin_dir: exe.parent().map(Path::to_path_buf).unwrap_or_default(),
                launch_exe: exe,
            };
            let rt = input(
                tokio::runtime::Builder::new_current_thread()
                    .enable_all()
                    .build()
                    .context("starting the tokio runtime"),
            )?;
            let result = rt.block_on(launch::runtime_bench::runtime_sweep(&opts));
            match result {
                Ok(r) if json => println!("{}", serde_json::to_string(&r).unwrap_or_default()),
                Ok(r) => print!("{}", launch::runtime_bench::sweep_table(&r)),
                Err(e) => {
                    eprintln!("error: {e:#}");
                    return Ok(ExitCode::from(1));
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::FloorPong { run_id, mode } => {
            if let Err(e) = messages::floor::pong(&run_id, mode) {
                eprintln!("error: floor pong: {e}");
                return Ok(ExitCode::from(1));
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Render {
            run_log,
            out,
            svg,
            frame,
        } => {
            if out.is_none() && svg.is_none() {
                return Err(InputError(anyhow::anyhow!(
                    "nothing to write: give --out run.html and/or --svg frame.svg"
                )));
            }
            let log = input(read_run_log(&run_log).map_err(anyhow::Error::from))?;
            let frames = match launch::frames::run_frames(&log) {
                Ok(f) => f,
                Err(e) => {
                    return Err(InputError(anyhow::anyhow!(
                        "{}: the run log does not replay: {e}",
                        run_log.display()
                    )))
                }
            };
            if let Some(k) = frame {
                if k >= frames.len() {
                    return Err(InputError(anyhow::anyhow!(
                        "--frame {k}: the run has frames 0..={}",
                        frames.len() - 1
                    )));
                }
            }
            let title = format!(
                "{}: {} robots, {} moves, {} ({}), seed {}",
                run_log
                    .file_name()
                    .map_or("run".into(), |n| n.to_string_lossy()),
                frames.teams.len(),
                frames.steps.len(),
                frames.scheduler,
                frames.runtime,
                frames.seed
            );
            if let Some(path) = &out {
                let html = input(
                    launch::render::render_html(&frames, &title).map_err(anyhow::Error::from),
                )?;
                input(
                    write_atomically(path, html.as_bytes())
                        .with_context(|| format!("writing {}", path.display())),
                )?;
                println!("wrote {} ({} frames)", path.display(), frames.len());
            }
            if let Some(path) = &svg {
                let k = frame.unwrap_or(frames.len() - 1);
                let text = launch::render::render_svg(&frames, k);
                input(
                    write_atomically(path, text.as_bytes())
                        .with_context(|| format!("writing {}", path.display())),
                )?;
                println!("wrote {} (frame {k})", path.display());
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Batch {
            sweep,
            out,
            jobs,
            json,
        } => {
            use std::io::IsTerminal;
            let sweep =
                input(launch::batch::Sweep::from_path(&sweep).map_err(anyhow::Error::from))?;
            let exe = input(std::env::current_exe().context("locating the launch executable"))?;
            let opts = launch::batch::BatchOptions {
                out: out.clone(),
                jobs: jobs
                    .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())),
                bin_dir: exe.parent().map(Path::to_path_buf).unwrap_or_default(),
                stop: stop_flag(),
                progress: std::io::stderr().is_terminal(),
            };
            let outcome = match launch::batch::run_batch(&sweep, &opts) {
                Ok(o) => o,
                Err(e @ launch::batch::BatchError::Results { .. }) => {
                    return Err(InputError(e.into()))
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    return Ok(ExitCode::from(1));
                }
            };
            let rows = input(launch::batch::rows_of(&out).map_err(anyhow::Error::from))?;
            let keys: std::collections::HashSet<&str> =
                sweep.jobs.iter().map(|j| j.key.as_str()).collect();
            let rows: Vec<_> = rows
                .into_iter()
                .filter(|r| keys.contains(r.key.as_str()))
                .collect();
            let summary = launch::batch::summarize(&rows);
            if json {
                println!("{}", serde_json::to_string(&summary).unwrap_or_default());
            } else {
                print!("{}", launch::batch::summary_table(&summary));
            }
            eprintln!(
                "{}: {} rows written now, {} from before, {} runs in the sweep",
                out.display(),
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
            Ok(exit_for(outcome.failures.is_empty()))
        }
        Command::Plot {
            results,
            out,
            trace,
        } => match launch::plot::plot(&results, trace.as_deref(), &out) {
            Ok(files) => {
                for f in files {
                    println!("wrote {}", f.display());
                }
                Ok(ExitCode::SUCCESS)
            }
            Err(
                e @ (launch::plot::PlotError::Input { .. } | launch::plot::PlotError::Results(_)),
            ) => Err(InputError(e.into())),
            Err(e) => {
                eprintln!("error: {e}");
                Ok(ExitCode::from(1))
            }
        },
        Command::Replay { run_log, json } => {
            let log = input(read_run_log(&run_log).map_err(anyhow::Error::from))?;
            match replay(&log) {
                Ok(summary) => {
                    if json {
                        println!(
                            "{}",
                            serde_json::json!({"replayed": true, "summary": summary})
                        );
                    } else {
                        println!(
                            "replay agrees: {} looks, {} landings, {} configurations, final fingerprint {:#x}",
                            summary.looks, summary.landings, summary.configurations, summary.final_fingerprint
                        );
                    }
                    Ok(ExitCode::SUCCESS)
                }
                Err(e) => {
                    eprintln!("replay differs: {e}");
                    Ok(ExitCode::from(1))
                }
            }
        }
    }
}

static STOP: std::sync::OnceLock<std::sync::Arc<std::sync::atomic::AtomicBool>> =
    std::sync::OnceLock::new();

extern "C" fn on_stop_signal(_: libc::c_int) {
    // Only an atomic store: async-signal-safe.
    if let Some(flag) = STOP.get() {
        flag.store(true, std::sync::atomic::Ordering::Relaxed);
    }
}

/// A flag that SIGINT and SIGTERM set (a batch then starts no new run and keeps what is done).
fn stop_flag() -> std::sync::Arc<std::sync::atomic::AtomicBool> {
    let flag = STOP
        .get_or_init(|| std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false)))
        .clone();
    let handler = on_stop_signal as extern "C" fn(libc::c_int);
    // SAFETY: installing a handler that only stores to an atomic.
    unsafe {
        libc::signal(libc::SIGINT, handler as libc::sighandler_t);
        libc::signal(libc::SIGTERM, handler as libc::sighandler_t);
    }
    flag
}

/// Writes `bytes` to a temporary file beside `path`, then renames it: nothing half-written.
fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = path.with_extension("partial");
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(&tmp, path)
}

fn exit_for(success: bool) -> ExitCode {
    if success {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}

fn print_report(report: &launch::Report, json: bool) {
    if json {
        match serde_json::to_string(report) {
            Ok(s) => println!("{s}"),
            Err(e) => eprintln!("error: cannot serialise the report: {e}"),
        }
    } else {
        println!("{}", report.summary());
    }
}
