//! Exhaustive exploration of small instances: every ASYNC (or SSYNC, FSYNC) schedule of one
//! start, checked for safety (collisions, the multiplicity bound, unique movers, irregular
//! decisions) and liveness (no terminal state and no fair livelock outside the goal), with the
//! shortest counterexample written as a run log the runtimes replay. It runs the real algorithm
//! and the real world rules; it never re-models either.

mod edge_labels;
mod engine;
mod liveness;
pub mod starts;
mod state;
mod witness;

pub use engine::{Explorer, Options, Semantics};

#[cfg(test)]
mod graph_tests;
#[cfg(test)]
mod ring_tests;
#[cfg(test)]
mod tests;
pub use state::State;
pub use witness::describe;

use model::RunLog;
use scenario::{Scenario, ScenarioError};
use serde::Serialize;
use std::time::Instant;

/// How states are identified, in words: "translation + 8 isometries", "the ring's 16
/// symmetries", "nothing", with ", robots interchangeable" under FSYNC anonymity.
fn reduction_text(scn: &Scenario, reduction: bool, group: usize, anonymous: bool) -> String {
    let space = scn.model.space;
    let base = match (space.is_translation_invariant(), reduction) {
        (true, true) => format!("translation + {group} isometries"),
        (true, false) => "translation".into(),
        (false, true) => format!("the {}'s {group} symmetries", space.kind().name()),
        (false, false) => "nothing (no reduction)".into(),
    };
    if anonymous {
        format!("{base}, robots interchangeable")
    } else {
        base
    }
}

/// The most robots one exploration takes (edge labels hold a robot set in 32 bits).
pub const MAX_ROBOTS: usize = 31;
/// The most robots under SSYNC, whose rounds are every non-empty subset (2^n per state).
pub const MAX_SSYNC_ROBOTS: usize = 12;
/// The largest k of the bounded scheduler (each robot's rounds since it acted is a byte).
pub const MAX_BOUNDED_K: u32 = 64;
/// The widest box limit (coordinates are stored in 16 bits).
pub const MAX_BOX_LIMIT: i64 = 16_384;
/// The largest state limit (a few dozen bytes per state: this is about the machine's memory).
pub const MAX_STATES_LIMIT: usize = 400_000_000;

/// Refuses an exploration that would be unbounded or that the encoding cannot hold: the
/// message names the option.
pub fn check_limits(robots: usize, opts: &Options) -> Result<(), String> {
    if opts.max_states == 0 || opts.box_limit <= 0 {
        return Err(
            "--max-states and --box-limit must be positive: an exploration without \
                    limits may never end"
                .into(),
        );
    }
    if opts.max_states > MAX_STATES_LIMIT {
        return Err(format!(
            "--max-states {} is above the most this explorer stores ({MAX_STATES_LIMIT})",
            opts.max_states
        ));
    }
    if opts.events != model::CycleEvents::default() && !opts.semantics.is_async() {
        return Err(format!(
            "--events {} separates the events of ASYNC cycles: give --policy async",
            opts.events.name()
        ));
    }
    if opts.crash > robots {
        return Err(format!(
            "--crash {}: the adversary cannot crash more robots than the {robots} there are",
            opts.crash
        ));
    }
    if opts.box_limit > MAX_BOX_LIMIT {
        return Err(format!(
            "--box-limit {} is above {MAX_BOX_LIMIT}",
            opts.box_limit
        ));
    }
    if robots > MAX_ROBOTS {
        return Err(format!(
            "{robots} robots: the explorer takes at most {MAX_ROBOTS}"
        ));
    }
    if matches!(opts.semantics, Semantics::Bounded | Semantics::KAsync)
        && !(1..=MAX_BOUNDED_K).contains(&opts.k)
    {
        return Err(format!(
            "--k {}: the {} scheduler's k is 1 to {MAX_BOUNDED_K}",
            opts.k,
            opts.semantics.name()
        ));
    }
    if matches!(opts.semantics, Semantics::Ssync | Semantics::Bounded) && robots > MAX_SSYNC_ROBOTS
    {
        return Err(format!(
            "{robots} robots under SSYNC: every subset is a round (2^{robots} per state); the \
             explorer takes at most {MAX_SSYNC_ROBOTS}"
        ));
    }
    Ok(())
}

/// The properties, in the order reports list them.
pub const PROPERTIES: [&str; 6] = [
    "no collision",
    "multiplicity bound",
    "at most one robot enabled",
    "no irregular decision",
    "no terminal state outside the goal",
    "no fair livelock outside the goal",
];

#[derive(Clone, Debug, Serialize)]
pub struct Verdict {
    pub property: &'static str,
    /// Whether the property was checked (the multiplicity bound and the unique mover only where
    /// the algorithm claims them).
    pub checked: bool,
    pub holds: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub detail: Option<String>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Counterexample {
    pub property: &'static str,
    /// "path" (to a violating state) or "lasso" (to a fair cycle, then the cycle twice).
    pub kind: &'static str,
    pub steps: Vec<String>,
}

#[derive(Clone, Debug, Serialize)]
pub struct ExploreReport {
    pub algorithm: String,
    pub robots: usize,
    pub semantics: Semantics,
    /// "translation" or "translation + N isometries".
    pub reduction: String,
    /// The most robots the adversary may crash (0: none).
    pub crash: usize,
    /// The bounded scheduler's k.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub k: Option<u32>,
    /// Whether Look, Compute and Move were separate events.
    pub separate_events: bool,
    /// How ASYNC cycles made up events ("look-compute+move", "look+compute+move",
    /// "look+compute-move").
    pub events: &'static str,
    /// Distinct states (after the reduction).
    pub states: usize,
    /// Transitions generated (edges of the graph, to new or known states).
    pub transitions: u64,
    /// The breadth-first depth reached.
    pub depth: u32,
    pub seconds: f64,
    pub states_per_s: f64,
    /// The process's peak resident memory, and the explorer's own bytes per stored state.
    pub peak_rss_kib: u64,
    pub bytes_per_state: f64,
    /// Whether every reachable state was explored; if not, why.
    pub complete: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub incomplete_because: Option<String>,
    /// States not expanded because their robots spread beyond the box limit.
    pub beyond_box: u64,
    pub verdicts: Vec<Verdict>,
    pub violated: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub counterexample: Option<Counterexample>,
}

/// An exploration's report and, when a property fails, the counterexample's run log.
pub struct Exploration {
    pub report: ExploreReport,
    pub counterexample: Option<RunLog>,
}

/// The process's peak resident set size in KiB.
pub fn peak_rss_kib() -> u64 {
    // SAFETY: an all-zero rusage is a valid value to write into.
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: `ru` is a valid rusage to write into.
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut ru) };
    ru.ru_maxrss as u64
}

/// Explores `scn` (validated) under `opts`; `progress` is called at each new depth with the
/// states so far.
pub fn explore(
    scn: &Scenario,
    opts: Options,
    progress: &mut dyn FnMut(usize, u32),
) -> Result<Exploration, ScenarioError> {
    let prepared = scn.prepare_in_process()?;
    let started = Instant::now();
    let problem = prepared.configured.problem.clone();
    let mut x = Explorer::new(scn, prepared, opts.clone());
    x.run(progress);
    let livelock = if x.truncated.is_none() {
        liveness::fair_livelock(&x)
    } else {
        None
    };
    let seconds = started.elapsed().as_secs_f64();
    let checked = |p: &str| match p {
        "multiplicity bound" => problem.multiplicity_bound().is_some(),
        "at most one robot enabled" => problem.claims_unique_mover(),
        // Liveness needs the whole graph.
        "no terminal state outside the goal" | "no fair livelock outside the goal" => {
            x.truncated.is_none() && x.boxed_out == 0
        }
        _ => true,
    };
    let mut verdicts = Vec::new();
    for p in PROPERTIES {
        let v = x.violations.iter().find(|v| v.property == p);
        let (holds, detail) = match (p, v, &livelock) {
            (_, Some(v), _) => (false, Some(v.detail.clone())),
            ("no fair livelock outside the goal", None, Some(l)) => (
                false,
                Some(format!(
                    "a fair cycle of {} transitions outside the goal, entered at depth {}",
                    l.walk.len(),
                    witness::tree_path(&x, l.entry).len()
                )),
            ),
            _ => (true, None),
        };
        verdicts.push(Verdict {
            property: p,
            checked: checked(p) || !holds,
            holds,
            detail,
        });
    }
    // The counterexample: the first violation in the order above (each is breadth-first, so
    // the shortest of its kind), else the livelock.
    let first = PROPERTIES
        .iter()
        .find_map(|p| x.violations.iter().find(|v| v.property == *p).cloned());
    let (counterexample, log) = match (first, livelock) {
        (Some(v), _) => {
            let path = witness::tree_path(&x, v.state);
            let start = x.start_state();
            let (walk, _) = witness::steps_along(&mut x, start, &path)
                .map_err(|e| invalid("counterexample", e))?;
            let log = witness::run_log(&x, &walk).map_err(|e| invalid("counterexample", e))?;
            let c = Counterexample {
                property: v.property,
                kind: "path",
                steps: walk.steps.iter().map(engine::step_text).collect(),
            };
            (Some(c), Some(log))
        }
        (None, Some(l)) => {
            let path = witness::tree_path(&x, l.entry);
            let start = x.start_state();
            let (mut walk, at) = witness::steps_along(&mut x, start, &path)
                .map_err(|e| invalid("counterexample", e))?;
            let (once, at) = witness::steps_along(&mut x, at, &l.walk)
                .map_err(|e| invalid("counterexample", e))?;
            let (twice, _) = witness::steps_along(&mut x, at, &l.walk)
                .map_err(|e| invalid("counterexample", e))?;
            walk.extend(once);
            walk.extend(twice);
            let log = witness::run_log(&x, &walk).map_err(|e| invalid("counterexample", e))?;
            let c = Counterexample {
                property: "no fair livelock outside the goal",
                kind: "lasso",
                steps: walk.steps.iter().map(engine::step_text).collect(),
            };
            (Some(c), Some(log))
        }
        (None, None) => (None, None),
    };
    let states = x.states();
    let stride = x.codec.stride();
    let per_state = stride as f64
        + 4.0 // parent
        + 2.0 // goal and terminal flags
        + 5.0 // hash table slot and control byte, amortised
        + 4.0 // edge offset
        + x.edges.len() as f64 * (4 + x.edge_labels.width()) as f64 / states.max(1) as f64;
    Ok(Exploration {
        report: ExploreReport {
            algorithm: scn.algorithm.clone(),
            robots: scn.robots(),
            semantics: opts.semantics,
            reduction: reduction_text(scn, opts.reduction, x.group.len(), x.codec.anonymous),
            crash: opts.crash,
            k: matches!(opts.semantics, Semantics::Bounded | Semantics::KAsync).then_some(opts.k),
            separate_events: opts.events == model::CycleEvents::Separate,
            events: opts.events.name(),
            states,
            transitions: x.transitions,
            depth: x.depth,
            seconds,
            states_per_s: states as f64 / seconds.max(1e-9),
            peak_rss_kib: peak_rss_kib(),
            bytes_per_state: per_state,
            complete: x.truncated.is_none() && x.boxed_out == 0,
            incomplete_because: x.truncated.clone().or_else(|| {
                (x.boxed_out > 0).then(|| {
                    format!(
                        "{} states spread beyond the box limit of {} and were not expanded",
                        x.boxed_out, opts.box_limit
                    )
                })
            }),
            beyond_box: x.boxed_out,
            violated: verdicts.iter().any(|v| !v.holds),
            verdicts,
            counterexample,
        },
        counterexample: log,
    })
}

fn invalid(field: &str, message: String) -> ScenarioError {
    ScenarioError::Invalid {
        path: "<explore>".into(),
        field: field.into(),
        message,
    }
}

impl ExploreReport {
    /// The human form.
    pub fn text(&self) -> String {
        let mut crash = match self.crash {
            0 => String::new(),
            f => format!(", the adversary crashes up to {f}"),
        };
        if self.separate_events {
            crash.push_str(", Look, Compute and Move apart");
        } else if self.events == model::CycleEvents::LookThenComputeMove.name() {
            crash.push_str(", Compute and Move one event");
        }
        if let Some(k) = self.k {
            crash = format!(" (k = {k}){crash}");
        }
        let mut s = format!(
            "{} robots of {}, {} semantics{crash}, states up to {}\n\
             states {}  transitions {}  depth {}  {:.2} s  ({:.0} states/s)\n\
             peak memory {} KiB, {:.0} bytes per stored state\n",
            self.robots,
            self.algorithm,
            self.semantics.name(),
            self.reduction,
            self.states,
            self.transitions,
            self.depth,
            self.seconds,
            self.states_per_s,
            self.peak_rss_kib,
            self.bytes_per_state,
        );
        if let Some(why) = &self.incomplete_because {
            s.push_str(&format!("INCOMPLETE: {why}\n"));
        }
        for v in &self.verdicts {
            let mark = match (v.checked, v.holds) {
                (false, _) => "not checked",
                (true, true) => "holds",
                (true, false) => "VIOLATED",
            };
            s.push_str(&format!("  {:<38} {mark}", v.property));
            if let Some(d) = &v.detail {
                s.push_str(&format!(": {d}"));
            }
            s.push('\n');
        }
        if let Some(c) = &self.counterexample {
            s.push_str(&format!(
                "counterexample ({}, {} steps) for `{}`\n",
                c.kind,
                c.steps.len(),
                c.property
            ));
        }
        s
    }
}

/// The distinct states and edges of one graph shared by a family of starts (Simulant's
/// convention for its published counts): the union, over the starts, of the classes each
/// reaches and of each expanded class's distinct successor classes. The classes are the
/// explorer's own (its reduction), so the union is the graph a search from all the starts at
/// once would build.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct SharedGraph {
    pub starts: usize,
    pub states: usize,
    pub edges: usize,
}

/// Explores every start of `family` (one space, one model) and counts their shared graph.
/// `Err` names a start whose exploration was incomplete (a limit) or refused.
pub fn shared_graph(family: &[Scenario], opts: &Options) -> Result<SharedGraph, String> {
    use std::collections::{HashMap, HashSet};
    // Each class once, by key; edges as pairs of class numbers.
    let mut classes: HashMap<Box<[u8]>, u32> = HashMap::new();
    let mut edges: HashSet<(u32, u32)> = HashSet::new();
    for (k, scn) in family.iter().enumerate() {
        let prepared = scn.prepare_in_process().map_err(|e| e.to_string())?;
        let mut x = Explorer::new(scn, prepared, opts.clone());
        x.run(&mut |_, _| {});
        if let Some(why) = &x.truncated {
            return Err(format!("start {k}: {why}"));
        }
        let mut class = |key: &[u8]| -> u32 {
            let next = classes.len() as u32;
            *classes.entry(key.into()).or_insert(next)
        };
        let ids: Vec<u32> = (0..x.states() as u32)
            .map(|id| class(&x.wide_key(id)))
            .collect();
        for (id, &from) in ids.iter().enumerate() {
            let (a, b) = (x.edge_start[id], x.edge_start[id + 1]);
            for &to in &x.edges[a as usize..b as usize] {
                edges.insert((from, ids[to as usize]));
            }
        }
    }
    let states = classes.len();
    Ok(SharedGraph {
        starts: family.len(),
        states,
        edges: edges.len(),
    })
}
