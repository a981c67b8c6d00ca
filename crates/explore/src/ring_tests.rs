//! The ring algorithms of the literature against their published verdicts
//! (`docs/algorithms/ring.md`): every start of each family under FSYNC, the verdicts with and
//! without reduction, and the shared graph's counts beside Simulant's.

use crate::starts::{all_starts, start_group};
use crate::{explore, shared_graph, Options, Semantics, SharedGraph};
use scenario::Scenario;
use std::path::Path;

fn opts(reduction: bool) -> Options {
    Options {
        semantics: Semantics::Fsync,
        max_states: 1_000_000,
        box_limit: 64,
        reduction,
        crash: 0,
        events: model::CycleEvents::LookComputeThenMove,
        k: 1,
    }
}

/// A scenario of `algorithm` on a ring of `n` nodes with robots at `nodes` (and `robot` keys).
pub(crate) fn ring_scenario(
    algorithm: &str,
    extra: &str,
    model: &str,
    n: u32,
    robots: &[(i64, &str)],
) -> Scenario {
    let mut text = format!(
        "[scheduler]\nkind = \"fsync\"\n[algorithm]\nname = \"{algorithm}\"\n{extra}\n[model]\n\
         space = {{ ring = {n} }}\n{model}\n"
    );
    for (at, keys) in robots {
        text.push_str(&format!("[[robots]]\nat = {at}\n{keys}\n"));
    }
    Scenario::from_toml(&text, Path::new("<ring test>")).unwrap()
}

const P04_MODEL: &str = "multiplicity = \"strong\"";
const P03_MODEL: &str = "multiplicity = \"strong\"\nvisibility = 1\ncolors = 2";

/// P04's published family: N = 4..12, {0, b, c} with 0 <= b <= c < N, the periodic start out.
fn p04_family(reading: &str) -> Vec<(u32, Scenario)> {
    let extra = format!("reading = \"{reading}\"");
    let mut v = Vec::new();
    for n in 4..=12u32 {
        for b in 0..n as i64 {
            for c in b..n as i64 {
                let periodic = n % 3 == 0 && b == n as i64 / 3 && c == 2 * n as i64 / 3;
                if periodic {
                    continue;
                }
                let r = [(0, ""), (b, ""), (c, "")];
                v.push((
                    n,
                    ring_scenario("ring-gathering-3", &extra, P04_MODEL, n, &r),
                ));
            }
        }
    }
    v
}

fn holds(scn: &Scenario, reduction: bool) -> Vec<bool> {
    let r = explore(scn, opts(reduction), &mut |_, _| {})
        .unwrap()
        .report;
    assert!(r.complete, "{}", r.text());
    r.verdicts.iter().map(|v| v.holds).collect()
}

#[test]
fn ring_gathering_3_gathers_from_all_351_starts_and_the_literal_reading_stalls_at_4() {
    let family = p04_family("strategy");
    assert_eq!(family.len(), 351);
    for (n, scn) in &family {
        let r = explore(scn, opts(true), &mut |_, _| {}).unwrap().report;
        assert!(
            r.complete && !r.violated,
            "N = {n} {:?}:\n{}",
            scn.positions,
            r.text()
        );
    }
    // The literal reading: the pair stays, the single robot is equidistant and stays.
    let stall = ring_scenario(
        "ring-gathering-3",
        "reading = \"literal\"",
        P04_MODEL,
        4,
        &[(0, ""), (0, ""), (2, "")],
    );
    let r = explore(&stall, opts(true), &mut |_, _| {}).unwrap().report;
    assert!(r.violated);
    assert_eq!(r.states, 1, "a one-state stall:\n{}", r.text());
    let failed: Vec<&str> = r
        .verdicts
        .iter()
        .filter(|v| !v.holds)
        .map(|v| v.property)
        .collect();
    assert_eq!(failed, ["no terminal state outside the goal"]);
}

#[test]
fn ring_exploration_luminous_explores_from_all_40_starts() {
    let mut count = 0;
    for n in 3..=12u32 {
        for colours in [
            ["", "", ""],
            ["light = 1", "", ""],
            ["", "", "light = 1"],
            ["light = 1", "", "light = 1"],
        ] {
            let r: Vec<(i64, &str)> = (0..3).map(|k| (k, colours[k as usize])).collect();
            let scn = ring_scenario("ring-exploration-luminous", "", P03_MODEL, n, &r);
            let rep = explore(&scn, opts(true), &mut |_, _| {}).unwrap().report;
            assert!(
                rep.complete && !rep.violated,
                "N = {n} {colours:?}:\n{}",
                rep.text()
            );
            count += 1;
        }
    }
    assert_eq!(count, 40);
}

#[test]
fn reduced_and_unreduced_ring_explorations_agree_and_the_reduced_graph_is_never_larger() {
    for (_, scn) in p04_family("strategy").iter().step_by(7) {
        assert_eq!(holds(scn, true), holds(scn, false), "{:?}", scn.positions);
        let plain = shared_graph(std::slice::from_ref(scn), &opts(false)).unwrap();
        let reduced = shared_graph(std::slice::from_ref(scn), &opts(true)).unwrap();
        assert!(reduced.states <= plain.states);
    }
    let stall = ring_scenario(
        "ring-gathering-3",
        "reading = \"literal\"",
        P04_MODEL,
        4,
        &[(0, ""), (0, ""), (2, "")],
    );
    assert_eq!(holds(&stall, true), holds(&stall, false));
    for n in 3..=12 {
        for scn in p03_starts(n) {
            assert_eq!(holds(&scn, true), holds(&scn, false), "P03 N = {n}");
            let plain = shared_graph(std::slice::from_ref(&scn), &opts(false)).unwrap();
            let reduced = shared_graph(std::slice::from_ref(&scn), &opts(true)).unwrap();
            assert!(reduced.states <= plain.states);
        }
    }
    // P07 under ASYNC, robots told apart (fairness is per robot).
    let model = "multiplicity = \"none\"\nvisibility = 1\ncolors = 3";
    for (n, nodes) in [(5, &[0, 1, 2][..]), (7, &[0, 1, 2]), (5, &[0, 0, 1, 2])] {
        let r: Vec<(i64, &str)> = nodes.iter().map(|&x| (x, "")).collect();
        let scn = ring_scenario("ring-gathering-luminous-async", "", model, n, &r);
        let async_opts = |reduction| Options {
            semantics: Semantics::Async,
            ..opts(reduction)
        };
        let a = explore(&scn, async_opts(true), &mut |_, _| {})
            .unwrap()
            .report;
        let b = explore(&scn, async_opts(false), &mut |_, _| {})
            .unwrap()
            .report;
        assert!(
            a.complete && b.complete && !a.violated && !b.violated,
            "{}\n{}",
            a.text(),
            b.text()
        );
        assert!(a.states <= b.states);
    }
}

/// The shared graph of each N's starts (one per class, as `--all-starts` enumerates them).
pub(crate) fn shared_per_n(
    algorithm: &str,
    extra: &str,
    model: &str,
    robots: &[(i64, &str)],
    sizes: std::ops::RangeInclusive<u32>,
) -> Vec<(u32, SharedGraph)> {
    sizes
        .map(|n| {
            let template = ring_scenario(algorithm, extra, model, n, robots);
            let starts = all_starts(&template, 1, &start_group(&template.model)).unwrap();
            let scns: Vec<Scenario> = starts.into_iter().map(|s| s.scenario).collect();
            (n, shared_graph(&scns, &opts(true)).unwrap())
        })
        .collect()
}

#[test]
fn the_shared_graphs_of_the_ring_families() {
    let p04 = shared_per_n(
        "ring-gathering-3",
        "",
        P04_MODEL,
        &[(0, ""), (1, ""), (2, "")],
        4..=12,
    );
    let states: usize = p04.iter().map(|(_, g)| g.states).sum();
    let edges: usize = p04.iter().map(|(_, g)| g.edges).sum();
    eprintln!(
        "P04 per N: {p04:?}\nP04 total: {states} states, {edges} edges in {} graphs",
        p04.len()
    );
    assert!(states > 0 && edges >= states - p04.len());
}

/// P03's family for one N: robots on nodes 0, 1, 2 coloured WWW, GWW, WWG, GWG.
fn p03_starts(n: u32) -> Vec<Scenario> {
    [
        ["", "", ""],
        ["light = 1", "", ""],
        ["", "", "light = 1"],
        ["light = 1", "", "light = 1"],
    ]
    .iter()
    .map(|c| {
        let r: Vec<(i64, &str)> = (0..3).map(|k| (k, c[k as usize])).collect();
        ring_scenario("ring-exploration-luminous", "", P03_MODEL, n, &r)
    })
    .collect()
}

#[test]
fn the_shared_graphs_of_the_exploration_family() {
    let per_n: Vec<(u32, SharedGraph)> = (3..=12)
        .map(|n| (n, shared_graph(&p03_starts(n), &opts(true)).unwrap()))
        .collect();
    let states: usize = per_n.iter().map(|(_, g)| g.states).sum();
    let edges: usize = per_n.iter().map(|(_, g)| g.edges).sum();
    eprintln!(
        "P03 per N: {per_n:?}\nP03 total: {states} states, {edges} edges in {} graphs",
        per_n.len()
    );
}

const P06_MODEL: &str = "multiplicity = \"none\"";

fn crash_opts(crash: usize) -> Options {
    Options {
        crash,
        ..opts(true)
    }
}

#[test]
fn the_crash_adversary_on_a_hand_computed_instance() {
    // {0, 2} on a ring of 8, at most one crash. The classes (robots interchangeable, up to D_8):
    // {0, 2}; gathered; {0 crashed, 2}; {0 crashed, 1}; gathered with one crashed. Transitions
    // generated: the start's two crashes and its round, the gathered state's two crashes and
    // its round, and one round from each of the three crashed states.
    let scn = ring_scenario(
        "ring-standup-rendezvous",
        "",
        P06_MODEL,
        8,
        &[(0, ""), (2, "")],
    );
    let r = explore(&scn, crash_opts(1), &mut |_, _| {}).unwrap().report;
    assert!(r.complete && !r.violated, "{}", r.text());
    assert_eq!((r.states, r.transitions), (5, 9), "{}", r.text());
    let none = explore(&scn, crash_opts(0), &mut |_, _| {}).unwrap().report;
    assert_eq!(none.states, 2);
}

#[test]
fn ring_standup_rendezvous_meets_from_all_40_starts_despite_one_crash() {
    let mut count = 0;
    let mut graph = SharedGraph::default();
    for n in (6..=20u32).step_by(2) {
        let starts: Vec<Scenario> = (2..n as i64)
            .step_by(2)
            .filter(|d| 2 * d != n as i64)
            .map(|d| {
                ring_scenario(
                    "ring-standup-rendezvous",
                    "",
                    P06_MODEL,
                    n,
                    &[(0, ""), (d, "")],
                )
            })
            .collect();
        for scn in &starts {
            let r = explore(scn, crash_opts(1), &mut |_, _| {}).unwrap().report;
            assert!(
                r.complete && !r.violated,
                "N = {n} {:?}:\n{}",
                scn.positions,
                r.text()
            );
            // Reduced and unreduced, with the crashes: the same verdicts.
            let plain = explore(
                scn,
                Options {
                    crash: 1,
                    ..opts(false)
                },
                &mut |_, _| {},
            );
            let plain = plain.unwrap().report;
            let holds =
                |r: &crate::ExploreReport| r.verdicts.iter().map(|v| v.holds).collect::<Vec<_>>();
            assert_eq!(holds(&r), holds(&plain));
            assert!(r.states <= plain.states);
            count += 1;
        }
        let g = shared_graph(&starts, &crash_opts(1)).unwrap();
        graph.starts += g.starts;
        graph.states += g.states;
        graph.edges += g.edges;
    }
    assert_eq!(count, 40);
    eprintln!("P06 with one crash: {graph:?}");
    // A crash breaks P04: the pair stays as a tower while its single robot is crashed.
    let p04 = ring_scenario(
        "ring-gathering-3",
        "",
        P04_MODEL,
        8,
        &[(0, ""), (1, ""), (4, "")],
    );
    let broken = explore(&p04, crash_opts(1), &mut |_, _| {}).unwrap();
    assert!(broken.report.violated);
    // Its counterexample holds the crash as a step of the runtimes: the log names the crashed
    // robot and replays.
    let log = broken.counterexample.expect("a counterexample");
    let crashed = model::journal::crashed_robots(&log.events);
    assert_eq!(crashed.len(), 1, "{:?}", log.events);
    let replayed = sim::replay(&log).unwrap();
    assert_eq!(replayed.crashed, crashed);
}

#[test]
fn ring_gathering_luminous_async_gathers_from_its_5_starts_with_look_compute_and_move_apart() {
    let model = "multiplicity = \"none\"\nvisibility = 1\ncolors = 3";
    let starts: [(u32, &[i64]); 5] = [
        (5, &[0, 1, 2]),
        (6, &[0, 1, 2]),
        (7, &[0, 1, 2]),
        (5, &[0, 0, 1, 2]),
        (5, &[0, 1, 1, 2]),
    ];
    // Under each grouping of a cycle's events (the paper's is three apart): all 5 gather.
    for events in model::CycleEvents::ALL {
        let (mut states, mut transitions) = (0, 0);
        for (n, nodes) in starts {
            let r: Vec<(i64, &str)> = nodes.iter().map(|&x| (x, "")).collect();
            let scn = ring_scenario("ring-gathering-luminous-async", "", model, n, &r);
            let o = Options {
                semantics: Semantics::Async,
                events,
                ..opts(true)
            };
            let rep = explore(&scn, o, &mut |_, _| {}).unwrap().report;
            assert!(
                rep.complete && !rep.violated,
                "{events:?} N = {n} {nodes:?}:\n{}",
                rep.text()
            );
            states += rep.states;
            transitions += rep.transitions;
        }
        eprintln!(
            "P07 {}: {states} states, {transitions} transitions",
            events.name()
        );
    }
}

/// P03 under the convention of Simulant's ring model as its public code shows it
/// (`packages/core/src/models/ring.ts`: every configuration carries its round number, so no two
/// rounds share a state) and its graph builder (a goal state is not expanded): the execution
/// tree unrolled by round from the starts, robots told apart, no symmetry, a state per (round,
/// configuration), an edge per parent link and one from a root to each start. States and
/// edges: per N, and in all.
fn p03_by_rounds(n: u32) -> (usize, usize) {
    use crate::Explorer;
    use std::collections::{HashMap, HashSet};
    let mut index: HashMap<Vec<u8>, usize> = HashMap::new();
    let mut succ: Vec<HashSet<usize>> = Vec::new();
    let mut goal: Vec<bool> = Vec::new();
    let mut roots = HashSet::new();
    for scn in p03_starts(n) {
        let prepared = scn.prepare_in_process().unwrap();
        let mut x = Explorer::new(&scn, prepared, opts(false));
        x.run(&mut |_, _| {});
        let ids: Vec<usize> = (0..x.states() as u32)
            .map(|i| {
                let next = index.len();
                let id = *index.entry(x.wide_key(i)).or_insert(next);
                if id == succ.len() {
                    succ.push(HashSet::new());
                    goal.push(false);
                }
                id
            })
            .collect();
        roots.insert(ids[0]);
        for (i, &v) in ids.iter().enumerate() {
            goal[v] = x.goal[i];
            for e in &x.edges[x.edge_start[i] as usize..x.edge_start[i + 1] as usize] {
                succ[v].insert(ids[*e as usize]);
            }
        }
    }
    let mut level = roots;
    let (mut states, mut edges) = (level.len(), level.len());
    while !level.is_empty() {
        let mut next = HashSet::new();
        for &v in level.iter().filter(|&&v| !goal[v]) {
            edges += succ[v].len();
            next.extend(succ[v].iter().copied());
        }
        states += next.len();
        level = next;
    }
    (states, edges)
}

#[test]
fn p03_by_rounds_comes_within_3_states_of_simulants_count() {
    let (states, edges): (usize, usize) = (3..=12)
        .map(p03_by_rounds)
        .fold((0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
    // Simulant: 290 states and 290 edges; a tree has as many edges as states here.
    assert_eq!((states, edges), (287, 287));
}
