//! The explorer on the built-in algorithms: the repaired two-team algorithm passes small
//! instances, planted defects are found with counterexamples that replay, the reduction agrees
//! with the plain count where it must, and random runs' schedules are paths of the graph.

use crate::{explore, Explorer, Options, Semantics};
use model::ScheduleEvent;
use scenario::{generate, GenSpec, Scenario};

fn opts(semantics: Semantics, reduction: bool) -> Options {
    Options {
        semantics,
        max_states: 2_000_000,
        box_limit: 40,
        reduction,
        crash: 0,
        events: model::CycleEvents::LookComputeThenMove,
        k: 1,
    }
}

fn two_teams(robots: usize, apf: i64, seed: u64) -> Scenario {
    generate(&GenSpec::new("two-teams", robots, seed).axis("apf", apf)).unwrap()
}

#[test]
fn the_repaired_algorithm_passes_small_instances_under_every_semantics() {
    for seed in 0..3 {
        let scn = two_teams(5, 2, seed);
        for semantics in [Semantics::Async, Semantics::Ssync, Semantics::Fsync] {
            let r = explore(&scn, opts(semantics, true), &mut |_, _| {})
                .unwrap()
                .report;
            assert!(r.complete, "{}", r.text());
            assert!(!r.violated, "seed {seed} {semantics:?}:\n{}", r.text());
            assert!(r.states > 1);
        }
    }
}

#[test]
fn reduction_finds_the_same_verdicts_with_fewer_states() {
    let scn = two_teams(5, 2, 7);
    let plain = explore(&scn, opts(Semantics::Async, false), &mut |_, _| {})
        .unwrap()
        .report;
    let reduced = explore(&scn, opts(Semantics::Async, true), &mut |_, _| {})
        .unwrap()
        .report;
    assert!(
        reduced.states <= plain.states,
        "{} vs {}",
        reduced.states,
        plain.states
    );
    let holds = |r: &crate::ExploreReport| r.verdicts.iter().map(|v| v.holds).collect::<Vec<_>>();
    assert_eq!(holds(&plain), holds(&reduced));
}

#[test]
fn a_random_runs_schedule_is_a_path_of_the_explored_graph() {
    let scn = two_teams(5, 2, 3);
    let prepared = scn.prepare().unwrap();
    let mut x = Explorer::new(&scn, prepared, opts(Semantics::Async, true));
    x.run(&mut |_, _| {});
    for seed in 0..5 {
        let mut run = scn.clone();
        run.seed = seed;
        let r = sim::run_in_process(
            &run,
            &sim::SimOptions {
                record_log: true,
                ..Default::default()
            },
        )
        .unwrap();
        let steps: Vec<model::Step> = r
            .log
            .unwrap()
            .events
            .iter()
            .filter_map(|e| match e {
                ScheduleEvent::Look { cycle, frame, .. } => Some(model::Step::Look {
                    robot: cycle.robot,
                    frame: grid::Iso::from_index(*frame).unwrap(),
                }),
                ScheduleEvent::Land { cycles, .. } => Some(model::Step::Land {
                    robot: cycles[0].robot,
                }),
                _ => None,
            })
            .collect();
        x.follows(&steps)
            .unwrap_or_else(|e| panic!("seed {seed}: {e}"));
    }
}

/// The instance with a planted defect, and the same instance unbroken.
fn planted(robots: usize, apf: i64, seed: u64, defect: &str) -> (Scenario, Scenario) {
    let good = two_teams(robots, apf, seed);
    let mut bad = good.clone();
    bad.params.insert("planted_defect".into(), defect.into());
    (bad, good)
}

/// Explores `bad` and `good`: `bad` violates `property` with a counterexample of `kind` whose
/// run log replays; `good` passes.
fn found(bad: &Scenario, good: &Scenario, property: &str, kind: &str) {
    let e = explore(bad, opts(Semantics::Async, false), &mut |_, _| {}).unwrap();
    let v = e
        .report
        .verdicts
        .iter()
        .find(|v| v.property == property)
        .unwrap();
    assert!(!v.holds, "{}", e.report.text());
    let c = e.report.counterexample.as_ref().unwrap();
    assert_eq!(c.kind, kind, "{}", e.report.text());
    let log = e.counterexample.unwrap();
    assert_eq!(log.runtime, "explore");
    let replayed = sim::replay(&log).unwrap();
    assert_eq!(replayed.looks + replayed.landings, c.steps.len());
    let ok = explore(good, opts(Semantics::Async, false), &mut |_, _| {}).unwrap();
    assert!(!ok.report.violated, "{}", ok.report.text());
}

#[test]
fn several_movers_in_stage_4_are_found_with_a_collision_that_replays() {
    let (bad, good) = planted(7, 2, 71, "several-line-movers");
    found(&bad, &good, "at most one robot enabled", "path");
    found(&bad, &good, "no collision", "path");
}

#[test]
fn the_papers_stage_5_merge_is_found_as_a_fair_livelock() {
    let (bad, good) = planted(5, 1, 6, "paper-stage5");
    found(&bad, &good, "no fair livelock outside the goal", "lasso");
}

#[test]
fn the_papers_stage_5_merge_also_loses_the_frame() {
    let (bad, good) = planted(5, 1, 3, "paper-stage5");
    found(&bad, &good, "no irregular decision", "path");
}

/// A hand-made Stage-3 start whose robots other than the tail are mirror symmetric (P10):
/// three gather robots and two APF robots.
fn mirrored_stage_3(tail_x: i64) -> Scenario {
    let mut scn = two_teams(5, 2, 1);
    scn.positions = [(0, 0), (4, 0), (1, 1), (3, 1), (tail_x, 7)]
        .map(grid::Point::from)
        .to_vec();
    scn.inputs = [0, 0, 1, 1, 0].map(algorithm::Input).to_vec();
    scn.params.insert(
        "pattern".into(),
        algorithm::params::points_value(&[grid::Point::new(0, 0), grid::Point::new(1, 0)]),
    );
    scn
}

#[test]
fn skipping_the_mirror_precondition_is_found() {
    let good = mirrored_stage_3(0);
    let mut bad = good.clone();
    bad.params
        .insert("planted_defect".into(), "skip-mirror-check".into());
    good.prepare().unwrap();
    found(&bad, &good, "no irregular decision", "path");
}

#[test]
fn separate_look_compute_and_move_events_on_a_hand_computed_instance() {
    // One compass-gathering robot with status lights: it has arrived and its light turns 3.
    // Look and Compute as one event: (idle, 0) -> (held stay, 3) -> (idle, 3) -> (held, 3):
    // 3 states. Apart: (idle, 0) -> (looked, will show 3, shows 0) -> (held, 3) -> (idle, 3)
    // -> (looked, will show 3, shows 3) -> (held, 3): 5 states.
    let text = "[algorithm]\nname = \"compass-gathering\"\nstatus_lights = true\n[model]\n\
                axes = \"compass\"\nmultiplicity = \"none\"\ncolors = 4\n[[robots]]\nat = [0, 0]\n";
    let scn = Scenario::from_toml(text, std::path::Path::new("<test>")).unwrap();
    let one = explore(&scn, opts(Semantics::Async, true), &mut |_, _| {})
        .unwrap()
        .report;
    assert_eq!(one.states, 3, "{}", one.text());
    let apart = Options {
        events: model::CycleEvents::Separate,
        ..opts(Semantics::Async, true)
    };
    let r = explore(&scn, apart, &mut |_, _| {}).unwrap().report;
    assert_eq!(r.states, 5, "{}", r.text());
    assert!(!r.violated && !one.violated);
    // Compute and Move as one event: (idle, 0) -> (held stay, shows 0, will show 3) ->
    // (idle, 3) -> (held stay, 3) -> (idle, 3): 4 states.
    let late = Options {
        events: model::CycleEvents::LookThenComputeMove,
        ..opts(Semantics::Async, true)
    };
    let r = explore(&scn, late, &mut |_, _| {}).unwrap().report;
    assert_eq!(r.states, 4, "{}", r.text());
    assert!(!r.violated);
    // Only ASYNC cycles have events to separate.
    let fsync = Options {
        events: model::CycleEvents::Separate,
        ..opts(Semantics::Fsync, true)
    };
    assert!(crate::check_limits(1, &fsync).is_err());
}

/// Compass gathering with robot 0 at (0, 0) (the smallest: it never moves) and the others one
/// step away, each reaching (0, 0) at its first cycle; `robots` of them (2 or 3).
fn compass_pair(robots: usize) -> Scenario {
    let mut text = String::from(
        "[algorithm]\nname = \"compass-gathering\"\n[model]\naxes = \"compass\"\n\
         [[robots]]\nat = [0, 0]\n[[robots]]\nat = [1, 0]\n",
    );
    if robots == 3 {
        text.push_str("[[robots]]\nat = [0, 1]\n");
    }
    Scenario::from_toml(&text, std::path::Path::new("<test>")).unwrap()
}

#[test]
fn the_permutation_adversary_on_hand_counted_instances() {
    // Two robots. A state is robot 1 away (A) or home (H), and the robots that acted in the
    // pass under way (a full pass starts a new one): (A, {}), (A, {0}), (H, {1}) in the first
    // pass, then (H, {}), (H, {0}), (H, {1}). 5 states; a transition per robot not yet in the
    // pass: 2 + 1 + 1 + 2 + 1 = 7.
    let r = explore(
        &compass_pair(2),
        opts(Semantics::Permutation, true),
        &mut |_, _| {},
    )
    .unwrap()
    .report;
    assert_eq!((r.states, r.transitions), (5, 7), "{}", r.text());
    assert!(!r.violated, "{}", r.text());
    // Three robots: in the first pass the configuration follows the pass (6 states not yet
    // gathered: {}, {0}, {1}, {2}, {0, 1}, {0, 2}), then every pass set but the full one with
    // all gathered (7). 13 states; transitions 3 + 2 + 2 + 2 + 1 + 1 = 11 and
    // 3 + 3 * 2 + 3 * 1 = 12: 23.
    let r = explore(
        &compass_pair(3),
        opts(Semantics::Permutation, true),
        &mut |_, _| {},
    )
    .unwrap()
    .report;
    assert_eq!((r.states, r.transitions), (13, 23), "{}", r.text());
    // Sequential (no pass kept): 4 configurations, 3 transitions each.
    let r = explore(
        &compass_pair(3),
        opts(Semantics::Sequential, true),
        &mut |_, _| {},
    )
    .unwrap()
    .report;
    assert_eq!((r.states, r.transitions), (4, 12), "{}", r.text());
}

#[test]
fn the_bounded_adversary_on_hand_counted_instances() {
    // Two robots, k = 2: a state is robot 1 away or home and which robot sat out the last
    // round (it must act in the next). From (A, -) rounds {0}, {1}, {0, 1} lead to (A, 1 out),
    // (H, 0 out), (H, -); from (A, 1 out) rounds {1}, {0, 1}; from (H, 0 out) {0}, {0, 1}; from
    // (H, -) all three, one to (H, 1 out); from there {1}, {0, 1}. 5 states,
    // 3 + 2 + 2 + 3 + 2 = 12 transitions.
    let bounded = |k| Options {
        k,
        ..opts(Semantics::Bounded, true)
    };
    let r = explore(&compass_pair(2), bounded(2), &mut |_, _| {})
        .unwrap()
        .report;
    assert_eq!((r.states, r.transitions), (5, 12), "{}", r.text());
    assert_eq!(r.k, Some(2));
    // k = 1 is FSYNC: start, gathered (and its self-loop).
    let one = explore(&compass_pair(2), bounded(1), &mut |_, _| {})
        .unwrap()
        .report;
    let fsync = explore(
        &compass_pair(2),
        opts(Semantics::Fsync, true),
        &mut |_, _| {},
    )
    .unwrap()
    .report;
    assert_eq!((one.states, one.transitions), (2, 2), "{}", one.text());
    assert_eq!((fsync.states, fsync.transitions), (2, 2));
    assert!(crate::check_limits(2, &bounded(0)).is_err());
}

/// The demon's permutation and bounded schedules (with and without a crash) are paths of the
/// explorer's graphs of the same scheduler: one definition, checked from both sides.
#[test]
fn the_demons_permutation_and_bounded_schedules_are_paths_of_the_explored_graphs() {
    for (policy, semantics, k) in [
        (model::Policy::Permutation, Semantics::Permutation, 1),
        (model::Policy::Bounded, Semantics::Bounded, 2),
    ] {
        for crash in [0u32, 1] {
            let mut scn = two_teams(5, 2, 3);
            scn.policy = policy;
            scn.k = k;
            scn.crash = crash;
            let prepared = scn.prepare().unwrap();
            let o = Options {
                k,
                crash: crash as usize,
                ..opts(semantics, true)
            };
            let mut x = Explorer::new(&scn, prepared, o);
            x.run(&mut |_, _| {});
            for seed in 0..5 {
                let mut run = scn.clone();
                run.seed = seed;
                let opts = sim::SimOptions {
                    record_log: true,
                    ..Default::default()
                };
                let log = sim::run_in_process(&run, &opts).unwrap().log.unwrap();
                let steps = scenario::script::from_run_log(&log, true).unwrap();
                let crashes = steps
                    .iter()
                    .filter(|s| matches!(s, model::Step::Crash { .. }))
                    .count();
                assert_eq!(crashes, crash as usize, "seed {seed}");
                x.follows(&steps)
                    .unwrap_or_else(|e| panic!("{policy:?} crash {crash} seed {seed}: {e}"));
            }
        }
    }
}

fn byzantine_scenario(space: &str, at: [(i64, i64); 3]) -> Scenario {
    let robots: String = at
        .iter()
        .map(|(x, y)| format!("[[robots]]\nat = [{x}, {y}]\n"))
        .collect();
    let text = format!(
        "[scheduler]\nkind = \"fsync\"\nbyzantine = [2]\n[algorithm]\nname = \"compass-gathering\"\n\
         [model]\naxes = \"compass\"\n{space}\n{robots}"
    );
    Scenario::from_toml(&text, std::path::Path::new("<test>")).unwrap()
}

#[test]
fn a_byzantine_robot_moves_every_way_and_the_goal_counts_the_correct_robots() {
    // A 3 x 1 grid: correct robots at x = 0 (the smallest: it never moves) and x = 2, the
    // Byzantine robot 2 at x = 1. Each FSYNC round robot 1 steps left and robot 2 goes to any
    // node next to it or stays. States (robot 1's x, robot 2's x): (2, 1); (1, 0..2); (0, 0..2):
    // 7. Transitions, one per move robot 2 has (2 at an end, 3 in the middle):
    // 3 + (2 + 3 + 2) + (2 + 3 + 2) = 17. The correct robots always gather.
    let scn = byzantine_scenario("space = { grid = [3, 1] }", [(0, 0), (2, 0), (1, 0)]);
    let r = explore(&scn, opts(Semantics::Fsync, true), &mut |_, _| {})
        .unwrap()
        .report;
    assert_eq!((r.states, r.transitions), (7, 17), "{}", r.text());
    assert!(r.complete && !r.violated, "{}", r.text());
    // On the infinite grid the Byzantine robot, the smallest, walks left for ever and the
    // correct robots chase it without meeting: a fair livelock, whose counterexample replays
    // with the adversary's moves.
    let scn = byzantine_scenario("", [(1, 0), (3, 0), (0, 0)]);
    let e = explore(&scn, opts(Semantics::Fsync, true), &mut |_, _| {}).unwrap();
    assert!(e.report.violated, "{}", e.report.text());
    let log = e.counterexample.expect("a counterexample");
    sim::replay(&log).unwrap();
}

#[test]
fn the_k_async_adversary_on_a_hand_counted_instance() {
    // compass_pair(2): robot 0 always stays, robot 1 steps left once (A, then home H). Plain
    // ASYNC: robot 0 idle or holding its stay, robot 1 idle or holding its move, at A or H: 8
    // states, 2 transitions each (each robot Looks or lands): 16. With k = 1 a state also holds
    // whether each robot has Looked inside the other's cycle under way, and a second such Look
    // is not allowed. At A: (idle, idle), (holding, idle), (idle, holding), both holding with
    // 1's Look inside 0's cycle or 0's inside 1's, and (idle, holding) with 0's Look inside
    // 1's cycle spent: 6. At H the same 6, and (holding, idle) with 1's Look inside 0's cycle
    // spent (1 landed since): 7. 13 states; the 3 with a Look spent have one transition, the
    // others 2: 23.
    let plain = explore(
        &compass_pair(2),
        opts(Semantics::Async, true),
        &mut |_, _| {},
    )
    .unwrap()
    .report;
    assert_eq!(
        (plain.states, plain.transitions),
        (8, 16),
        "{}",
        plain.text()
    );
    let one = Options {
        k: 1,
        ..opts(Semantics::KAsync, true)
    };
    let r = explore(&compass_pair(2), one, &mut |_, _| {})
        .unwrap()
        .report;
    assert_eq!((r.states, r.transitions), (13, 23), "{}", r.text());
    assert!(!r.violated && r.k == Some(1), "{}", r.text());
    // The demon's k-async schedules are paths of the graph.
    let mut scn = compass_pair(3);
    scn.policy = model::Policy::KAsync;
    scn.k = 1;
    let prepared = scn.prepare().unwrap();
    let mut x = Explorer::new(
        &scn,
        prepared,
        Options {
            k: 1,
            ..opts(Semantics::KAsync, true)
        },
    );
    x.run(&mut |_, _| {});
    for seed in 0..10 {
        let mut run = scn.clone();
        run.seed = seed;
        let o = sim::SimOptions {
            record_log: true,
            ..Default::default()
        };
        let log = sim::run_in_process(&run, &o).unwrap().log.unwrap();
        let steps = scenario::script::from_run_log(&log, false).unwrap();
        x.follows(&steps)
            .unwrap_or_else(|e| panic!("seed {seed}: {e}"));
    }
}

/// Every state of an exploration in search order, the graph's edges, and whether the search
/// ended with the narrow codec.
fn explored(scn: &Scenario, o: Options, narrow: bool) -> (bool, Vec<crate::State>, Vec<u32>) {
    let mut x = Explorer::new(scn, scn.prepare().unwrap(), o);
    x.codec.narrow = narrow;
    x.run(&mut |_, _| {});
    assert!(x.truncated.is_none());
    let states = (0..x.states() as u32).map(|i| x.state(i)).collect();
    (x.codec.narrow, states, x.edges.clone())
}

#[test]
fn one_byte_coordinates_explore_the_graph_two_do_and_give_way_to_two_where_they_do_not_fit() {
    // The same states in the same order, the same representatives and edges.
    let scn = two_teams(5, 2, 3);
    let (narrow, a, ea) = explored(&scn, opts(Semantics::Async, true), true);
    let (_, b, eb) = explored(&scn, opts(Semantics::Async, true), false);
    assert!(narrow, "a 5 x 5 start fits one byte a coordinate");
    assert!(a.len() > 100);
    assert_eq!((a, ea), (b, eb));
    // Two compass robots 200 apart: the start does not fit one byte, the search starts again
    // with two and finds what a wide search finds (the far robot walks home: 200 cycles).
    let text = "[algorithm]\nname = \"compass-gathering\"\n[model]\naxes = \"compass\"\n\
                [[robots]]\nat = [0, 0]\n[[robots]]\nat = [200, 0]\n";
    let far = Scenario::from_toml(text, std::path::Path::new("<test>")).unwrap();
    let wide_box = Options {
        box_limit: 400,
        ..opts(Semantics::Async, true)
    };
    let (narrow, a, ea) = explored(&far, wide_box.clone(), true);
    let (_, b, eb) = explored(&far, wide_box, false);
    assert!(!narrow, "200 does not fit a signed byte");
    assert!(a.len() > 200, "{}", a.len());
    assert_eq!((a, ea), (b, eb));
}
