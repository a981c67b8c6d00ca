//! `launch gen`: a random valid scenario of a registered algorithm, as TOML on standard output.

use super::CliResult;
use algorithm::StartShape;
use model::Policy;
use scenario::{generate, GenSpec};
use std::io::Write;
use std::process::ExitCode;

#[derive(Clone, Copy, clap::ValueEnum)]
enum Shape {
    Box,
    Tall,
    Line,
    LinePlusOne,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum PolicyArg {
    Fsync,
    Ssync,
    Async,
    AsyncAdversarial,
    Sequential,
    Permutation,
    Bounded,
    KAsync,
}

#[derive(clap::Args)]
pub struct Args {
    /// The registered algorithm (`launch algorithms` lists them).
    #[arg(long, default_value = algorithms::DEFAULT)]
    algorithm: String,
    #[arg(long)]
    robots: usize,
    /// One of the algorithm's generator axes, `key=value` (repeatable), e.g. `apf=4`.
    #[arg(long = "param", value_parser = parse_axis)]
    params: Vec<(String, i64)>,
    /// The two-team algorithm's APF team size: shorthand for `--param apf=K`.
    #[arg(long)]
    apf: Option<i64>,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Side of the start box (0: chosen from the robot count).
    #[arg(long, default_value_t = 0)]
    spread: i64,
    #[arg(long, value_enum, default_value_t = Shape::Box)]
    shape: Shape,
    /// The scheduler to write (default: the one the algorithm is proved under, `launch
    /// algorithms` says which).
    #[arg(long, value_enum)]
    scheduler: Option<PolicyArg>,
    /// The space to generate in: `grid`, `line`, `ring:N`, `grid:WxH` or `graph:FILE` (a graph
    /// file: `[[node]]` entries with `name` and `neighbours`; default: the generator's own).
    #[arg(long, value_parser = parse_space)]
    space: Option<grid::Space>,
    /// The k of `--scheduler bounded` or `k-async` (default 2).
    #[arg(long)]
    k: Option<u32>,
    /// The adversary crashes this many robots (`[scheduler] crash`).
    #[arg(long, default_value_t = 0)]
    crash: u32,
    /// With `--algorithm external`: the registered algorithm whose problem the robots' program
    /// solves (`[algorithm] problem`: its goal, referee, generator and model).
    #[arg(long)]
    problem: Option<String>,
    /// Every robot's program (`[agents] command`), a command line split at spaces, e.g.
    /// `--agent "python3 robots/my_rule.py"`.
    #[arg(long)]
    agent: Option<String>,
    /// ASYNC: how a cycle's Look, Compute and Move make up events (`[scheduler] events`).
    #[arg(long, value_enum)]
    events: Option<super::explore::EventsArg>,
    /// The adversary moves this many robots as it likes (`[scheduler] byzantine`).
    #[arg(long, default_value_t = 0)]
    byzantine: u32,
    /// How the Byzantine robots move in runs (`[scheduler] byzantine_strategy`).
    #[arg(long, value_enum)]
    byzantine_strategy: Option<ByzantineArg>,
}

#[derive(Copy, Clone, clap::ValueEnum)]
enum ByzantineArg {
    Random,
    Nearest,
}

/// `--space`: "grid", "line", "ring:N", "grid:WxH", "graph:FILE".
pub(crate) fn parse_space(s: &str) -> Result<grid::Space, String> {
    let bad = || format!("{s:?} is not a space: grid, line, ring:N, grid:WxH or graph:FILE");
    let number = |t: &str, least: u32| -> Result<u32, String> {
        t.parse::<u32>()
            .ok()
            .filter(|v| (least..=grid::MAX_SPACE_SIDE).contains(v))
            .ok_or_else(bad)
    };
    match s.split_once(':') {
        None if s == "grid" => Ok(grid::Space::Grid),
        None if s == "line" => Ok(grid::Space::Line),
        Some(("ring", n)) => Ok(grid::Space::Ring {
            n: number(n, grid::MIN_RING_NODES)?,
        }),
        Some(("grid", wh)) => {
            let (w, h) = wh.split_once('x').ok_or_else(bad)?;
            Ok(grid::Space::FiniteGrid {
                w: number(w, 1)?,
                h: number(h, 1)?,
            })
        }
        Some(("graph", file)) => {
            scenario::read_graph_file(std::path::Path::new(file)).map(grid::Space::Graph)
        }
        _ => Err(bad()),
    }
}

pub(crate) fn parse_axis(s: &str) -> Result<(String, i64), String> {
    let (k, v) = s
        .split_once('=')
        .ok_or_else(|| format!("{s:?} is not key=value"))?;
    let v = v
        .parse()
        .map_err(|_| format!("{s:?}: the value must be an integer"))?;
    Ok((k.to_string(), v))
}

pub fn run(a: Args) -> CliResult {
    let proved = algorithms::find(&a.algorithm).map(|p| p.synchrony());
    let policy = match (a.scheduler, proved) {
        (Some(PolicyArg::Fsync), _) | (None, Some(algorithm::Synchrony::Fsync)) => Policy::Fsync,
        (Some(PolicyArg::Ssync), _) | (None, Some(algorithm::Synchrony::Ssync)) => Policy::Ssync,
        (Some(PolicyArg::AsyncAdversarial), _) => Policy::AsyncAdversarial,
        (Some(PolicyArg::Sequential), _) => Policy::Sequential,
        (Some(PolicyArg::Permutation), _) => Policy::Permutation,
        (Some(PolicyArg::Bounded), _) => Policy::Bounded,
        (Some(PolicyArg::KAsync), _) => Policy::KAsync,
        (Some(PolicyArg::Async), _) | (None, _) => Policy::Async,
    };
    let shape = match a.shape {
        Shape::Box => StartShape::Box,
        Shape::Tall => StartShape::Tall,
        Shape::Line => StartShape::Line,
        Shape::LinePlusOne => StartShape::LinePlusOne,
    };
    let mut spec = GenSpec::new(&a.algorithm, a.robots, a.seed)
        .spread(a.spread)
        .shape(shape)
        .policy(policy);
    if let Some(space) = a.space {
        spec = spec.space(space);
    }
    if let Some(k) = a.k {
        spec = spec.k(k);
    }
    spec = spec.crash(a.crash);
    if let Some(k) = a.apf {
        spec = spec.axis("apf", k);
    }
    for (k, v) in a.params {
        spec = spec.axis(&k, v);
    }
    if let Some(problem) = a.problem {
        spec.params.insert("problem".into(), problem.into());
    }
    spec.agent = a
        .agent
        .map(|c| c.split_whitespace().map(String::from).collect());
    spec.events = a.events.map(super::explore::EventsArg::events);
    spec.byzantine = a.byzantine;
    spec.byzantine_strategy = a.byzantine_strategy.map(|b| match b {
        ByzantineArg::Random => model::ByzantineStrategy::Random,
        ByzantineArg::Nearest => model::ByzantineStrategy::Nearest,
    });
    let scn = generate(&spec)?;
    // A closed pipe is not worth a panic.
    let _ = std::io::stdout().lock().write_all(scn.to_toml().as_bytes());
    Ok(ExitCode::SUCCESS)
}
