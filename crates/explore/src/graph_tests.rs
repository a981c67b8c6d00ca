//! Graph spaces in the explorer: the families of `graph-center-gathering` on graphs with and
//! without port-preserving automorphisms, counted by hand, with and without reduction.

use crate::starts::{all_starts, start_group};
use crate::{explore, Options, Semantics};
use scenario::Scenario;
use std::path::Path;

fn opts(semantics: Semantics, reduction: bool) -> Options {
    Options {
        semantics,
        max_states: 1_000_000,
        box_limit: 64,
        reduction,
        crash: 0,
        events: model::CycleEvents::LookComputeThenMove,
        k: 1,
    }
}

/// A scenario of graph-center-gathering on the graph `nodes` (name, neighbours in port order)
/// with robots at `at`.
fn graph_scenario(scheduler: &str, nodes: &[(&str, &[&str])], at: &[&str]) -> Scenario {
    let mut text = format!(
        "[scheduler]\nkind = \"{scheduler}\"\n[algorithm]\nname = \"graph-center-gathering\"\n"
    );
    for (name, ns) in nodes {
        let ns: Vec<String> = ns.iter().map(|n| format!("{n:?}")).collect();
        text.push_str(&format!(
            "[[model.space.graph.node]]\nname = {name:?}\nneighbours = [{}]\n",
            ns.join(", ")
        ));
    }
    for a in at {
        text.push_str(&format!("[[robots]]\nat = {a:?}\n"));
    }
    Scenario::from_toml(&text, Path::new("<graph test>")).unwrap()
}

/// a - b - c - d whose reversal keeps every port: b and c look alike.
const MIRRORED_PATH: [(&str, &[&str]); 4] = [
    ("a", &["b"]),
    ("b", &["a", "c"]),
    ("c", &["d", "b"]),
    ("d", &["c"]),
];

/// An oriented 6-cycle: its 6 rotations keep every port.
const CYCLE: [(&str, &[&str]); 6] = [
    ("0", &["1", "5"]),
    ("1", &["2", "0"]),
    ("2", &["3", "1"]),
    ("3", &["4", "2"]),
    ("4", &["5", "3"]),
    ("5", &["0", "4"]),
];

fn succeeds(scn: &Scenario, semantics: Semantics, reduction: bool) -> (bool, usize) {
    let r = explore(scn, opts(semantics, reduction), &mut |_, _| {})
        .unwrap()
        .report;
    assert!(r.complete, "{}", r.text());
    (!r.violated, r.states)
}

#[test]
fn two_robots_on_the_mirrored_path_gather_only_from_the_start_up_to_the_swap_that_shares_a_nearest_centre(
) {
    let template = graph_scenario("async", &MIRRORED_PATH, &["a", "b"]);
    let group = start_group(&template.model);
    assert_eq!(group.len(), 2, "the identity and the swap");
    // C(4, 2) = 6 placements; up to the swap {a,b}~{c,d} and {a,c}~{b,d}: 4 starts.
    let starts = all_starts(&template, 1, &group).unwrap();
    assert_eq!(starts.len(), 4);
    let unreduced = all_starts(&template, 1, &start_group(&template.model)[..1]).unwrap();
    assert_eq!(unreduced.len(), 6);
    // By hand: {a, b} gathers at b; {a, c}, {a, d} and {b, c} end on both centres.
    let gathered: Vec<bool> = starts
        .iter()
        .map(|s| succeeds(&s.scenario, Semantics::Async, true).0)
        .collect();
    assert_eq!(gathered.iter().filter(|&&g| g).count(), 1, "{gathered:?}");
    let gathered_unreduced = unreduced
        .iter()
        .filter(|s| succeeds(&s.scenario, Semantics::Async, false).0)
        .count();
    assert_eq!(gathered_unreduced, 2, "{{a, b}} and {{c, d}}");
}

#[test]
fn reduction_by_automorphisms_keeps_the_verdicts_and_never_grows_the_graph() {
    for semantics in [Semantics::Fsync, Semantics::Ssync, Semantics::Async] {
        for (nodes, at) in [
            (&MIRRORED_PATH[..], &["a", "d"][..]),
            (&MIRRORED_PATH[..], &["a", "b", "d"][..]),
            (&CYCLE[..], &["0", "2"][..]),
            (&CYCLE[..], &["0", "1", "3"][..]),
        ] {
            let scn = graph_scenario("async", nodes, at);
            let (with, reduced) = succeeds(&scn, semantics, true);
            let (without, full) = succeeds(&scn, semantics, false);
            assert_eq!(with, without, "{semantics:?} {at:?}");
            assert!(reduced <= full, "{semantics:?} {at:?}: {reduced} > {full}");
        }
    }
    // On the cycle every node is a centre and alike: robots apart never move, never gather.
    let scn = graph_scenario("async", &CYCLE, &["0", "1", "3"]);
    assert!(!succeeds(&scn, Semantics::Async, true).0);
}

#[test]
fn a_tree_with_one_centre_gathers_from_every_start_under_every_scheduler() {
    let tree: [(&str, &[&str]); 7] = [
        ("r", &["x", "y", "z"]),
        ("x", &["r", "x1"]),
        ("x1", &["x"]),
        ("y", &["r", "y1"]),
        ("y1", &["y"]),
        ("z", &["r"]),
        ("w", &[]),
    ];
    // "w" is not connected: the scenario is refused, naming the node.
    let text = "[algorithm]\nname = \"graph-center-gathering\"\n[[model.space.graph.node]]\n\
                name = \"a\"\nneighbours = []\n[[model.space.graph.node]]\nname = \"w\"\n\
                neighbours = []\n[[robots]]\nat = \"a\"\n";
    let e = Scenario::from_toml(text, Path::new("<graph test>")).unwrap_err();
    assert!(e.to_string().contains("not connected"), "{e}");
    let template = graph_scenario("async", &tree[..6], &["x1", "y1", "z"]);
    let starts = all_starts(&template, 1, &start_group(&template.model)).unwrap();
    assert_eq!(starts.len(), 20, "C(6, 3): no symmetry");
    for semantics in [Semantics::Fsync, Semantics::Ssync, Semantics::Async] {
        for s in &starts {
            assert!(
                succeeds(&s.scenario, semantics, true).0,
                "{semantics:?} {}",
                s.key
            );
        }
    }
}

#[test]
fn the_sequential_adversary_on_a_hand_counted_instance() {
    // Robots 0 at a and 1 at d of the mirrored path. One robot's whole cycle per transition:
    // (a, d) -> (b, d) by robot 0 or (a, c) by robot 1, each -> (b, c); a robot already on a
    // centre stays (a self-loop). 4 states, 2 transitions out of each: 8. SSYNC adds the round
    // of both from each state: 12.
    let scn = graph_scenario("async", &MIRRORED_PATH, &["a", "d"]);
    for (semantics, transitions) in [(Semantics::Sequential, 8), (Semantics::Ssync, 12)] {
        let r = explore(&scn, opts(semantics, true), &mut |_, _| {})
            .unwrap()
            .report;
        assert_eq!((r.states, r.transitions), (4, transitions), "{semantics:?}");
        assert!(r.violated, "they end on both centres");
    }
}
