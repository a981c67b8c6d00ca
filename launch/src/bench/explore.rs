//! `launch bench --explore`: the explorer's throughput and memory on the work (every
//! start of small families, the largest single instances), the reduction on and off, and the
//! same instance explored by stateright's BFS in the same sitting as a reference.

use explore::starts::all_starts;
use explore::{explore, Explorer, Options, Semantics, State};
use scenario::{generate, GenSpec, Scenario};
use serde::Serialize;
use std::fmt::Write;
use std::sync::Mutex;
use std::time::Instant;

/// The box limit of the benchmark's explorations (wide enough for every instance it runs).
const BENCH_BOX_LIMIT: i64 = 64;
/// The most states of one benchmark exploration.
const BENCH_MAX_STATES: usize = 60_000_000;

#[derive(Clone, Debug, Serialize)]
pub struct ExploreRow {
    pub work: String,
    pub reduction: bool,
    pub starts: usize,
    pub states: u64,
    pub transitions: u64,
    pub seconds: f64,
    pub states_per_s: f64,
    pub violated: usize,
    pub incomplete: usize,
    /// The explorer's bytes per stored state (single instances; the largest start of a sweep).
    pub bytes_per_state: f64,
    pub peak_rss_kib: u64,
}

#[derive(Clone, Debug, Serialize)]
pub struct ReferenceRow {
    pub engine: String,
    pub states: u64,
    pub generated: u64,
    pub seconds: f64,
    pub states_per_s: f64,
}

/// One ring family of the literature explored whole (`docs/algorithms/ring.md`): every start
/// of every ring size, and the shared graph's counts (Simulant's convention).
#[derive(Clone, Debug, Serialize)]
pub struct RingFamilyRow {
    pub work: String,
    pub semantics: Semantics,
    pub starts: usize,
    /// Distinct states and edges of the shared graphs, summed over the ring sizes.
    pub states: usize,
    pub edges: usize,
    pub seconds: f64,
    /// The states the per-start explorations stored, per second.
    pub states_per_s: f64,
    pub violated: usize,
    pub peak_rss_kib: u64,
}

#[derive(Clone, Debug, Serialize)]
pub struct ExploreBench {
    pub threads: usize,
    pub rows: Vec<ExploreRow>,
    pub reference: Vec<ReferenceRow>,
    pub rings: Vec<RingFamilyRow>,
}

/// A ring family: for each ring size, the template scenario whose starts `--all-starts`
/// enumerates (`None`: the given starts only).
struct RingFamily {
    work: &'static str,
    semantics: Semantics,
    sizes: std::ops::RangeInclusive<u32>,
    /// The scenario text for ring size N, robots included (the template, or every start).
    scenarios: fn(u32) -> Vec<String>,
    /// Whether the scenarios are templates whose every start is explored.
    templates: bool,
    /// The most robots the adversary may crash.
    crash: usize,
    /// Look, Compute and Move as separate events (ASYNC).
    separate: bool,
}

fn ring_text(algorithm: &str, extra: &str, model: &str, n: u32, robots: &[(i64, &str)]) -> String {
    let mut t = format!(
        "[algorithm]\nname = \"{algorithm}\"\n{extra}\n[model]\nspace = {{ ring = {n} }}\n{model}\n"
    );
    for (at, keys) in robots {
        t.push_str(&format!("[[robots]]\nat = {at}\n{keys}\n"));
    }
    t
}

const RING_FAMILIES: [RingFamily; 8] = [
    RingFamily {
        work: "P04 ring-gathering-3, N = 4..12",
        semantics: Semantics::Fsync,
        sizes: 4..=12,
        scenarios: |n| {
            vec![ring_text(
                "ring-gathering-3",
                "",
                "multiplicity = \"strong\"",
                n,
                &[(0, ""), (1, ""), (2, "")],
            )]
        },
        templates: true,
        crash: 0,
        separate: false,
    },
    RingFamily {
        work: "P04, literal reading, N = 4..12",
        semantics: Semantics::Fsync,
        sizes: 4..=12,
        scenarios: |n| {
            vec![ring_text(
                "ring-gathering-3",
                "reading = \"literal\"",
                "multiplicity = \"strong\"",
                n,
                &[(0, ""), (1, ""), (2, "")],
            )]
        },
        templates: true,
        crash: 0,
        separate: false,
    },
    RingFamily {
        work: "P03 ring-exploration-luminous, N = 3..12",
        semantics: Semantics::Fsync,
        sizes: 3..=12,
        scenarios: |n| {
            let model = "multiplicity = \"strong\"\nvisibility = 1\ncolors = 2";
            [
                ["", "", ""],
                ["light = 1", "", ""],
                ["", "", "light = 1"],
                ["light = 1", "", "light = 1"],
            ]
            .iter()
            .map(|c| {
                let r: Vec<(i64, &str)> = (0..3).map(|k| (k, c[k as usize])).collect();
                ring_text("ring-exploration-luminous", "", model, n, &r)
            })
            .collect()
        },
        templates: false,
        crash: 0,
        separate: false,
    },
    RingFamily {
        work: "P07 ring-gathering-luminous-async, N = 5..7",
        semantics: Semantics::Async,
        sizes: 5..=7,
        scenarios: p07_starts,
        templates: false,
        crash: 0,
        separate: false,
    },
    RingFamily {
        work: "P07, Look, Compute and Move apart",
        semantics: Semantics::Async,
        sizes: 5..=7,
        scenarios: p07_starts,
        templates: false,
        crash: 0,
        separate: true,
    },
    RingFamily {
        work: "P06 ring-standup-rendezvous, one crash",
        semantics: Semantics::Fsync,
        sizes: 6..=20,
        scenarios: |n| {
            if n % 2 == 1 {
                return Vec::new();
            }
            (2..n as i64)
                .step_by(2)
                .filter(|d| 2 * d != n as i64)
                .map(|d| {
                    ring_text(
                        "ring-standup-rendezvous",
                        "",
                        "multiplicity = \"none\"",
                        n,
                        &[(0, ""), (d, "")],
                    )
                })
                .collect()
        },
        templates: false,
        crash: 1,
        separate: false,
    },
    RingFamily {
        work: "P07, N = 9, 5 robots on {0..4}",
        semantics: Semantics::Async,
        sizes: 9..=9,
        scenarios: |n| vec![p07_block(n, 5)],
        templates: false,
        crash: 0,
        separate: false,
    },
    RingFamily {
        work: "P07, N = 11, 7 robots on {0..6}",
        semantics: Semantics::Async,
        sizes: 11..=11,
        scenarios: |n| vec![p07_block(n, 7)],
        templates: false,
        crash: 0,
        separate: false,
    },
];

/// P07's published starts on a ring of `n`: {0, 1, 2}, and at N = 5 also {0, 0, 1, 2} and
/// {0, 1, 1, 2}.
fn p07_starts(n: u32) -> Vec<String> {
    let model = "multiplicity = \"none\"\nvisibility = 1\ncolors = 3";
    let mut v = vec![ring_text(
        "ring-gathering-luminous-async",
        "",
        model,
        n,
        &[(0, ""), (1, ""), (2, "")],
    )];
    if n == 5 {
        for r in [[0, 0, 1, 2], [0, 1, 1, 2]] {
            let r: Vec<(i64, &str)> = r.iter().map(|&x| (x, "")).collect();
            v.push(ring_text("ring-gathering-luminous-async", "", model, n, &r));
        }
    }
    v
}

/// P07 with `k` robots on the block 0..k of a ring of `n`.
fn p07_block(n: u32, k: i64) -> String {
    let robots: Vec<(i64, &str)> = (0..k).map(|x| (x, "")).collect();
    let model = "multiplicity = \"none\"\nvisibility = 1\ncolors = 3";
    ring_text("ring-gathering-luminous-async", "", model, n, &robots)
}

/// Explores one ring family whole and counts its shared graphs.
fn ring_family(f: &RingFamily) -> anyhow::Result<RingFamilyRow> {
    let opts = Options {
        semantics: f.semantics,
        crash: f.crash,
        events: match f.separate {
            true => model::CycleEvents::Separate,
            false => model::CycleEvents::LookComputeThenMove,
        },
        k: 1,
        ..opts(true)
    };
    let (mut starts, mut states, mut edges, mut violated) = (0, 0, 0, 0);
    // The explorations that give the verdicts are timed; counting the union is not.
    let (mut seconds, mut peak, mut explored) = (0.0, 0, 0usize);
    for n in f.sizes.clone() {
        let mut family = Vec::new();
        for text in (f.scenarios)(n) {
            let scn = Scenario::from_toml(&text, std::path::Path::new("<ring family>"))?;
            if f.templates {
                let group = explore::starts::start_group(&scn.model);
                let all = all_starts(&scn, 1, &group).map_err(anyhow::Error::msg)?;
                family.extend(all.into_iter().map(|s| s.scenario));
            } else {
                family.push(scn);
            }
        }
        let timed = Instant::now();
        for scn in &family {
            let r = explore(scn, opts.clone(), &mut |_, _| {})?.report;
            violated += r.violated as usize;
            explored += r.states;
        }
        seconds += timed.elapsed().as_secs_f64();
        peak = peak.max(explore::peak_rss_kib());
        let g = explore::shared_graph(&family, &opts).map_err(anyhow::Error::msg)?;
        starts += g.starts;
        states += g.states;
        edges += g.edges;
    }
    Ok(RingFamilyRow {
        work: f.work.into(),
        semantics: f.semantics,
        starts,
        states,
        edges,
        seconds,
        states_per_s: explored as f64 / seconds.max(1e-9),
        violated,
        peak_rss_kib: peak,
    })
}

fn opts(reduction: bool) -> Options {
    Options {
        semantics: Semantics::Async,
        max_states: BENCH_MAX_STATES,
        box_limit: BENCH_BOX_LIMIT,
        reduction,
        crash: 0,
        events: model::CycleEvents::LookComputeThenMove,
        k: 1,
    }
}

fn two_teams(robots: usize, apf: i64, seed: u64) -> anyhow::Result<Scenario> {
    Ok(generate(
        &GenSpec::new("two-teams", robots, seed).axis("apf", apf),
    )?)
}

/// Every start of `robots` robots (`apf` of them APF) in a `side` box, on `threads` threads.
fn sweep(
    robots: usize,
    apf: i64,
    side: i64,
    reduction: bool,
    threads: usize,
) -> anyhow::Result<ExploreRow> {
    let template = two_teams(robots, apf, 0)?;
    let work = format!(
        "every {}+{} start in a {side}x{side} box",
        robots as i64 - apf,
        apf
    );
    sweep_of(&template, work, side, reduction, threads)
}

/// Every start of `template`'s robots in a `side` box, on `threads` threads.
pub fn sweep_of(
    template: &Scenario,
    work: String,
    side: i64,
    reduction: bool,
    threads: usize,
) -> anyhow::Result<ExploreRow> {
    let starts = all_starts(
        template,
        side,
        &explore::starts::start_group(&template.model),
    )
    .map_err(anyhow::Error::msg)?;
    let began = Instant::now();
    let next = Mutex::new(starts.iter());
    let totals = Mutex::new((0u64, 0u64, 0usize, 0usize, 0f64));
    std::thread::scope(|scope| {
        for _ in 0..threads.max(1) {
            scope.spawn(|| loop {
                let Some(start) = next.lock().ok().and_then(|mut i| i.next()) else {
                    return;
                };
                let Ok(e) = explore(&start.scenario, opts(reduction), &mut |_, _| {}) else {
                    continue;
                };
                let r = e.report;
                if let Ok(mut t) = totals.lock() {
                    t.0 += r.states as u64;
                    t.1 += r.transitions;
                    t.2 += r.violated as usize;
                    t.3 += !r.complete as usize;
                    t.4 = t.4.max(r.bytes_per_state);
                }
            });
        }
    });
    let seconds = began.elapsed().as_secs_f64();
    let (states, transitions, violated, incomplete, bytes) =
        totals.into_inner().unwrap_or_default();
    Ok(ExploreRow {
        work,
        reduction,
        starts: starts.len(),
        states,
        transitions,
        seconds,
        states_per_s: states as f64 / seconds.max(1e-9),
        violated,
        incomplete,
        bytes_per_state: bytes,
        peak_rss_kib: explore::peak_rss_kib(),
    })
}

/// One generated start of `robots` robots, explored on one thread.
fn single(robots: usize, apf: i64, reduction: bool) -> anyhow::Result<ExploreRow> {
    let scn = two_teams(robots, apf, 1)?;
    let r = explore(&scn, opts(reduction), &mut |_, _| {})?.report;
    Ok(ExploreRow {
        work: format!("one {}+{} start (N = {robots})", robots as i64 - apf, apf),
        reduction,
        starts: 1,
        states: r.states as u64,
        transitions: r.transitions,
        seconds: r.seconds,
        states_per_s: r.states_per_s,
        violated: r.violated as usize,
        incomplete: !r.complete as usize,
        bytes_per_state: r.bytes_per_state,
        peak_rss_kib: r.peak_rss_kib,
    })
}

/// The same graph for stateright: a state's successors come from the explorer's own
/// transition function (so both engines explore one graph, up to translation).
struct Reference {
    explorer: Mutex<Explorer<'static>>,
    start: State,
}

impl stateright::Model for Reference {
    type State = State;
    type Action = State;

    fn init_states(&self) -> Vec<State> {
        vec![self.start.clone()]
    }

    fn actions(&self, state: &State, actions: &mut Vec<State>) {
        if let Ok(mut x) = self.explorer.lock() {
            actions.extend(x.successor_states(state));
        }
    }

    fn next_state(&self, _: &State, action: State) -> Option<State> {
        Some(action)
    }

    fn properties(&self) -> Vec<stateright::Property<Self>> {
        vec![stateright::Property::always(
            "robots stay robots",
            |_, s: &State| !s.positions.is_empty(),
        )]
    }
}

/// The single instance explored by stateright's BFS (one thread: the transition function is
/// shared) and by this explorer without reduction, side by side.
fn reference(robots: usize, apf: i64) -> anyhow::Result<Vec<ReferenceRow>> {
    use stateright::{Checker, Model};
    let scn = two_teams(robots, apf, 1)?;
    let prepared = scn.prepare()?;
    // The model must own what it explores for the checker's threads: the one scenario of the
    // benchmark is leaked for the process's lifetime.
    let scn: &'static Scenario = Box::leak(Box::new(scn));
    let x = Explorer::new(scn, prepared, opts(false));
    let start = x.start_state();
    let model = Reference {
        explorer: Mutex::new(x),
        start,
    };
    let began = Instant::now();
    let checker = model.checker().threads(1).spawn_bfs().join();
    let seconds = began.elapsed().as_secs_f64();
    let theirs = ReferenceRow {
        engine: "stateright 0.31 BFS, 1 thread".into(),
        states: checker.unique_state_count() as u64,
        generated: checker.state_count() as u64,
        seconds,
        states_per_s: checker.unique_state_count() as f64 / seconds.max(1e-9),
    };
    let ours = single(robots, apf, false)?;
    Ok(vec![
        theirs,
        ReferenceRow {
            engine: "this explorer, 1 thread".into(),
            states: ours.states,
            generated: ours.transitions,
            seconds: ours.seconds,
            states_per_s: ours.states_per_s,
        },
    ])
}

/// The benchmark. `quick`: small work only (for tests of the benchmark itself).
pub fn explore_bench(quick: bool, threads: usize) -> anyhow::Result<ExploreBench> {
    let mut rows = Vec::new();
    let (reference_n, singles): (usize, &[usize]) = if quick {
        (5, &[5])
    } else {
        (10, &[10, 12, 14])
    };
    if quick {
        rows.push(sweep(5, 2, 3, true, threads)?);
        rows.push(sweep(5, 2, 3, false, threads)?);
    } else {
        rows.push(sweep(5, 2, 5, true, threads)?);
        rows.push(sweep(5, 2, 5, false, threads)?);
        rows.push(sweep(6, 2, 4, true, threads)?);
        rows.push(sweep(6, 3, 4, true, threads)?);
    }
    for &n in singles {
        rows.push(single(n, 3.min(n as i64 - 3), true)?);
        rows.push(single(n, 3.min(n as i64 - 3), false)?);
    }
    let reference = reference(reference_n, 3.min(reference_n as i64 - 3))?;
    let rings = RING_FAMILIES
        .iter()
        .map(ring_family)
        .collect::<anyhow::Result<Vec<_>>>()?;
    Ok(ExploreBench {
        threads,
        rows,
        reference,
        rings,
    })
}

pub fn explore_table(b: &ExploreBench) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "explorer, ASYNC, all 8 frames per Look, a `stay` kept as a held null move; sweeps on {} threads",
        b.threads
    );
    let _ = writeln!(
        out,
        "{:<36} {:>9} {:>7} {:>11} {:>12} {:>8} {:>11} {:>8} {:>6} {:>10}",
        "work",
        "reduction",
        "starts",
        "states",
        "transitions",
        "seconds",
        "states/s",
        "B/state",
        "viol.",
        "peak KiB"
    );
    for r in &b.rows {
        let _ = writeln!(
            out,
            "{:<36} {:>9} {:>7} {:>11} {:>12} {:>8.2} {:>11.0} {:>8.0} {:>6} {:>10}",
            r.work,
            if r.reduction { "8 isos" } else { "transl." },
            r.starts,
            r.states,
            r.transitions,
            r.seconds,
            r.states_per_s,
            r.bytes_per_state,
            r.violated,
            r.peak_rss_kib
        );
    }
    let _ = writeln!(
        out,
        "\nreference, the same single instance up to translation:"
    );
    for r in &b.reference {
        let _ = writeln!(
            out,
            "  {:<32} {:>10} distinct {:>11} generated {:>8.2} s {:>11.0} distinct/s",
            r.engine, r.states, r.generated, r.seconds, r.states_per_s
        );
    }
    let _ = writeln!(
        out,
        "\nring families of the literature: every start explored for its verdicts (seconds, \
         states/s and peak memory of that pass), states and edges of the shared graph per ring size:"
    );
    let _ = writeln!(
        out,
        "{:<44} {:>6} {:>7} {:>7} {:>7} {:>8} {:>10} {:>6} {:>10}",
        "work", "sem.", "starts", "states", "edges", "seconds", "states/s", "viol.", "peak KiB"
    );
    for r in &b.rings {
        let _ = writeln!(
            out,
            "{:<44} {:>6} {:>7} {:>7} {:>7} {:>8.3} {:>10.0} {:>6} {:>10}",
            r.work,
            r.semantics.name(),
            r.starts,
            r.states,
            r.edges,
            r.seconds,
            r.states_per_s,
            r.violated,
            r.peak_rss_kib
        );
    }
    out
}
