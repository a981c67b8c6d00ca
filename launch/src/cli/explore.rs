//! `launch explore`: every schedule of one start (or of every start of a small family) checked
//! by the explorer, with the verdicts, the figures, and the counterexample as a run log.

use super::{print_json, stderr_is_terminal, stop_flag, CliResult, InputError};
use anyhow::anyhow;
use explore::{check_limits, explore, starts::all_starts, Options, Semantics};
use launch::explore::{family_identity, run_all_starts, SweepError, SweepOptions};
use scenario::{generate, GenSpec, Scenario};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

/// The most files tried when choosing a fresh name for a counterexample.
const MAX_NAME_TRIES: usize = 1000;

#[derive(Clone, Copy, clap::ValueEnum)]
enum PolicyArg {
    Async,
    Ssync,
    Fsync,
    Sequential,
    Permutation,
    Bounded,
    KAsync,
}

#[derive(Clone, Copy, clap::ValueEnum)]
pub(crate) enum EventsArg {
    #[value(name = "look-compute+move")]
    LookComputeThenMove,
    #[value(name = "look+compute+move")]
    Separate,
    #[value(name = "look+compute-move")]
    LookThenComputeMove,
}

impl EventsArg {
    pub(crate) fn events(self) -> model::CycleEvents {
        match self {
            EventsArg::LookComputeThenMove => model::CycleEvents::LookComputeThenMove,
            EventsArg::Separate => model::CycleEvents::Separate,
            EventsArg::LookThenComputeMove => model::CycleEvents::LookThenComputeMove,
        }
    }
}

#[derive(clap::Args)]
pub struct Args {
    /// The start to explore (with --all-starts: the template whose algorithm, parameters, model
    /// and robot inputs every start shares; without one, --algorithm and --robots generate it).
    scenario: Option<PathBuf>,
    #[arg(long, value_enum, default_value = "async")]
    policy: PolicyArg,
    /// Stop after this many distinct states (and say the exploration is incomplete).
    #[arg(long, default_value_t = 20_000_000)]
    max_states: usize,
    /// States whose robots spread wider or taller than this are not expanded (and counted).
    #[arg(long, default_value_t = 64)]
    box_limit: i64,
    /// Identify states up to translation only, not up to the model's isometries.
    #[arg(long)]
    no_reduction: bool,
    /// The adversary may crash up to this many robots, before any step (a crashed robot keeps
    /// its node, is still seen, never acts again). Default: the scenario's `[scheduler]
    /// crash`, else 0.
    #[arg(long)]
    crash: Option<usize>,
    /// `--policy bounded`: every robot acts at least once every K rounds; `--policy k-async`:
    /// no robot Looks more than K times inside another's cycle (default: the scenario's
    /// `[scheduler] k`, else 1).
    #[arg(long)]
    k: Option<u32>,
    /// ASYNC cycles as one event for Look and Compute, then the Move (`look-compute+move`),
    /// as three events (`look+compute+move`: a light shows at the Compute, a position at the
    /// Move), or a Look, then Compute and Move as one event (`look+compute-move`: the light
    /// shows at the landing). Default: the scenario's `[scheduler] events`, else the first.
    #[arg(long, value_enum)]
    events: Option<EventsArg>,
    /// Worker threads (--all-starts explores starts side by side; default: every core).
    #[arg(long)]
    threads: Option<usize>,
    /// Print the report as one JSON object.
    #[arg(long)]
    json: bool,
    /// Where a counterexample's run log goes (default: a new `counterexample-N.robolog`).
    #[arg(long)]
    counterexample: Option<PathBuf>,
    /// Explore every start of the family in a `--box` × `--box` box.
    #[arg(long)]
    all_starts: bool,
    #[arg(long = "box", default_value_t = 4)]
    side: i64,
    /// With --all-starts and no scenario: the algorithm whose generator gives the template.
    #[arg(long, default_value = algorithms::DEFAULT)]
    algorithm: String,
    #[arg(long)]
    robots: Option<usize>,
    /// One of the generator's axes, `key=value` (repeatable), e.g. `apf=2`.
    #[arg(long = "param", value_parser = super::gen::parse_axis)]
    params: Vec<(String, i64)>,
    /// With --all-starts: the results file, one row per start (resumed when it holds rows).
    #[arg(long)]
    out: Option<PathBuf>,
    /// With --all-starts: the folder for the counterexamples of violating starts.
    #[arg(long)]
    counterexamples: Option<PathBuf>,
    /// With --all-starts: also count the family's shared graph (the union of every start's
    /// classes and edges, Simulant's convention for its published counts).
    #[arg(long)]
    shared_graph: bool,
}

pub fn run(a: Args) -> CliResult {
    let opts = Options {
        semantics: match a.policy {
            PolicyArg::Async => Semantics::Async,
            PolicyArg::Ssync => Semantics::Ssync,
            PolicyArg::Fsync => Semantics::Fsync,
            PolicyArg::Sequential => Semantics::Sequential,
            PolicyArg::Permutation => Semantics::Permutation,
            PolicyArg::Bounded => Semantics::Bounded,
            PolicyArg::KAsync => Semantics::KAsync,
        },
        max_states: a.max_states,
        box_limit: a.box_limit,
        reduction: !a.no_reduction,
        crash: a.crash.unwrap_or(0),
        events: a
            .events
            .map_or(model::CycleEvents::default(), EventsArg::events),
        k: a.k.unwrap_or(1),
    };
    if a.all_starts {
        return sweep(&a, opts);
    }
    let Some(path) = &a.scenario else {
        return Err(anyhow!("give a scenario to explore, or --all-starts").into());
    };
    let scn = Scenario::from_path(path)?;
    let opts = Options {
        crash: a.crash.unwrap_or(scn.crash as usize),
        k: a.k.unwrap_or(scn.k),
        events: a.events.map_or(scn.events, EventsArg::events),
        ..opts
    };
    check_limits(scn.robots(), &opts).map_err(|e| anyhow!("{e}"))?;
    let bar = spinner();
    let exploration = explore(&scn, opts, &mut |states, depth| {
        bar.set_message(format!("{states} states, depth {depth}"));
    })
    .map_err(|e| anyhow!("{}: {e}", path.display()))?;
    bar.finish_and_clear();
    let mut written = None;
    if let Some(log) = &exploration.counterexample {
        let to = write_counterexample(a.counterexample.as_deref(), log)?;
        written = Some(to);
    }
    let r = &exploration.report;
    if a.json {
        print_json(&serde_json::json!({ "report": r, "counterexample_file": written }));
    } else {
        print!("{}", r.text());
        if let Some(to) = &written {
            println!(
                "written to {} (launch replay / launch render show it)",
                to.display()
            );
        } else if r.counterexample.is_some() {
            println!(
                "no run log: a Compute apart from its Look has no runtime counterpart yet (the \
                 steps above are the counterexample)"
            );
        }
    }
    Ok(super::exit_for(!r.violated))
}

/// Writes the counterexample to `to` (replacing it: the user named it), or to a new
/// `counterexample-N.robolog` in the current folder (never replacing a file).
fn write_counterexample(to: Option<&Path>, log: &model::RunLog) -> Result<PathBuf, InputError> {
    if let Some(to) = to {
        model::runlog::write_run_log(to, log)?;
        return Ok(to.to_path_buf());
    }
    for n in 1..=MAX_NAME_TRIES {
        let p = PathBuf::from(format!("counterexample-{n}.robolog"));
        match model::runlog::write_new_run_log(&p, log) {
            Ok(()) => return Ok(p),
            Err(model::runlog::RunLogError::Write { cause, .. })
                if cause.kind() == std::io::ErrorKind::AlreadyExists => {}
            Err(e) => return Err(e.into()),
        }
    }
    Err(anyhow!("no free name counterexample-N.robolog here: give --counterexample FILE").into())
}

fn spinner() -> indicatif::ProgressBar {
    if stderr_is_terminal() {
        let b = indicatif::ProgressBar::new_spinner();
        b.enable_steady_tick(Duration::from_millis(200));
        b
    } else {
        indicatif::ProgressBar::hidden()
    }
}

/// The template of an --all-starts family: the scenario given, or one the generator makes.
fn template(a: &Args) -> Result<Scenario, InputError> {
    if let Some(path) = &a.scenario {
        return Ok(Scenario::from_path(path)?);
    }
    let Some(robots) = a.robots else {
        return Err(anyhow!("--all-starts needs a template scenario or --robots N").into());
    };
    let mut spec = GenSpec::new(&a.algorithm, robots, 0);
    for (k, v) in &a.params {
        spec = spec.axis(k, *v);
    }
    Ok(generate(&spec)?)
}

fn sweep(a: &Args, opts: Options) -> CliResult {
    let Some(out) = &a.out else {
        return Err(anyhow!("--all-starts needs --out FILE for its rows").into());
    };
    let template = template(a)?;
    check_limits(template.robots(), &opts).map_err(|e| anyhow!("{e}"))?;
    if a.side <= 0 {
        return Err(anyhow!("--box must be positive").into());
    }
    let group = explore::starts::start_group(&template.model);
    let starts = all_starts(&template, a.side, &group).map_err(|e| anyhow!("{e}"))?;
    if starts.is_empty() {
        return Err(anyhow!(
            "no start of {} robots of {} in a {}×{} box is valid for the algorithm",
            template.robots(),
            template.algorithm,
            a.side,
            a.side
        )
        .into());
    }
    let family = family_identity(&template, a.side, &opts);
    let sweep_opts = SweepOptions {
        out: out.clone(),
        threads: a
            .threads
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())),
        explore: opts,
        counterexamples: a.counterexamples.clone(),
        stop: stop_flag(),
        progress: stderr_is_terminal(),
    };
    let outcome = match run_all_starts(&starts, &family, &sweep_opts) {
        Ok(o) => o,
        Err(e @ SweepError::Refused { .. }) => return Err(InputError(e.into())),
        Err(SweepError::Resume(launch::resumable::ResumeError::Results(r))) => {
            return Err(InputError(r.into()))
        }
        Err(e) => return super::failed(e),
    };
    if a.json {
        print_json(&outcome);
    } else {
        println!(
            "{} starts ({} explored now, {} from before): {} violated, {} incomplete\n\
             {} states, {} transitions in {:.2} s ({:.0} states/s); largest {} states, depth {}",
            outcome.starts,
            outcome.explored_now,
            outcome.from_before,
            outcome.violated,
            outcome.incomplete,
            outcome.states,
            outcome.transitions,
            outcome.wall_s,
            outcome.states_per_s,
            outcome.largest_states,
            outcome.deepest
        );
    }
    if a.shared_graph && !outcome.stopped {
        let scenarios: Vec<scenario::Scenario> =
            starts.iter().map(|s| s.scenario.clone()).collect();
        match explore::shared_graph(&scenarios, &sweep_opts.explore) {
            Ok(g) if a.json => print_json(&g),
            Ok(g) => println!(
                "shared graph of the {} starts: {} states, {} edges",
                g.starts, g.states, g.edges
            ),
            Err(e) => eprintln!("shared graph not counted: {e}"),
        }
    }
    for e in &outcome.errors {
        eprintln!("failed: {e}");
    }
    if outcome.stopped {
        eprintln!("stopped before the end: run the same command again to resume");
        return Ok(ExitCode::from(1));
    }
    Ok(super::exit_for(
        outcome.violated == 0 && outcome.errors.is_empty(),
    ))
}
