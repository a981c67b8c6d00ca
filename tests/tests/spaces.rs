//! Spaces other than the infinite grid through the real tools: ring runs of robot processes
//! with faults that succeed and replay, every transport on a ring, a ring's counterexample
//! that replays and renders, the exhaustive check on a finite grid and the line, and bad
//! spaces and positions refused with exit 2, naming the field, before anything starts.

use std::ffi::OsString;
use swarm_tests::*;

/// The 12-robot ring scenario: P07's gathering on a ring of 9 nodes, towers on a block of 5.
const RING_12: &str = r#"seed = 3
[algorithm]
name = "ring-gathering-luminous-async"
[model]
space = { ring = 9 }
multiplicity = "none"
visibility = 1
colors = 3
[[faults]]
kind = "crash-restart"
target = 3
at_ms = 5
delay_ms = 100
[[faults]]
kind = "pause"
target = 7
at_ms = 2
delay_ms = 100
"#;

fn ring_12() -> TempFile {
    let mut text = RING_12.to_string();
    for at in [0, 0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 4] {
        text.push_str(&format!("[[robots]]\nat = {at}\n"));
    }
    TempFile::with("ring-12.toml", text.as_bytes())
}

fn replay_agrees(log: &std::path::Path) {
    let out = launch_ok([OsString::from("replay"), log.into()]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("replay agrees"));
}

#[test]
fn a_ring_run_of_12_robot_processes_with_faults_succeeds_and_replays() {
    let scn = ring_12();
    let log = TempFile::empty("ring-12.robolog");
    let report = run(&scn.0, Some(&log.0));
    check_run(&report, 12);
    let faults = report["faults"].as_array().unwrap();
    assert_eq!(faults.len(), 2, "{report}");
    // Every final position is a node of the ring, and all on one.
    let finals = report["final"].as_array().unwrap();
    let at: Vec<i64> = finals
        .iter()
        .map(|f| f["at"][0].as_i64().unwrap())
        .collect();
    assert!(at.iter().all(|x| (0..9).contains(x)), "{at:?}");
    assert!(at.windows(2).all(|w| w[0] == w[1]), "{at:?}");
    replay_agrees(&log.0);
}

#[test]
fn a_ring_runs_over_every_transport() {
    let scn = TempFile::with(
        "ring-p04.toml",
        b"[scheduler]\nkind = \"fsync\"\n[algorithm]\nname = \"ring-gathering-3\"\n[model]\n\
          space = { ring = 8 }\nmultiplicity = \"strong\"\n[[robots]]\nat = 0\n[[robots]]\nat = 1\n\
          [[robots]]\nat = 4\n",
    );
    for transport in ["iceoryx2", "uds", "zenoh"] {
        let log = TempFile::empty(&format!("ring-{transport}.robolog"));
        let report = run_with(
            &scn.0,
            &[
                "--transport".into(),
                transport.into(),
                "--log".into(),
                log.0.clone().into(),
            ],
        );
        check_run(&report, 3);
        replay_agrees(&log.0);
    }
}

#[test]
fn the_literal_readings_stall_is_a_counterexample_that_replays_and_renders() {
    let scn = TempFile::with(
        "ring-literal.toml",
        b"[scheduler]\nkind = \"fsync\"\n[algorithm]\nname = \"ring-gathering-3\"\nreading = \"literal\"\n\
          [model]\nspace = { ring = 4 }\nmultiplicity = \"strong\"\n[[robots]]\nat = 0\n\
          [[robots]]\nat = 0\n[[robots]]\nat = 2\n",
    );
    let cx = TempFile::empty("ring-literal.robolog");
    let out = launch([
        OsString::from("explore"),
        scn.0.clone().into(),
        "--policy".into(),
        "fsync".into(),
        "--counterexample".into(),
        cx.0.clone().into(),
    ]);
    assert_eq!(out.status.code(), Some(1));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("no terminal state outside the goal     VIOLATED"),
        "{text}"
    );
    replay_agrees(&cx.0);
    let svg = TempFile::empty("ring-literal.svg");
    launch_ok([
        OsString::from("render"),
        cx.0.clone().into(),
        "--svg".into(),
        svg.0.clone().into(),
    ]);
    let drawn = std::fs::read_to_string(&svg.0).unwrap();
    assert!(
        drawn.contains(r#"class="ring""#),
        "a ring is drawn as a circle"
    );
}

#[test]
fn compass_gathering_is_checked_on_every_start_of_a_finite_grid_and_on_the_line() {
    let scn = TempFile::with(
        "finite-grid.toml",
        b"[algorithm]\nname = \"compass-gathering\"\n[model]\nspace = { grid = [3, 3] }\n\
          axes = \"compass\"\nmultiplicity = \"none\"\n[[robots]]\nat = [0, 0]\n[[robots]]\n\
          at = [2, 1]\n[[robots]]\nat = [1, 2]\n",
    );
    let rows = TempFile::empty("finite-grid-rows.csv");
    let out = launch_ok([
        OsString::from("explore"),
        "--all-starts".into(),
        scn.0.clone().into(),
        "--out".into(),
        rows.0.clone().into(),
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    // C(9, 3) placements, none identified: a compass leaves no symmetry.
    assert!(
        text.contains("84 starts") && text.contains("0 violated"),
        "{text}"
    );
    let line = TempFile::with(
        "line.toml",
        b"[algorithm]\nname = \"compass-gathering\"\n[model]\nspace = \"line\"\naxes = \"compass\"\n\
          multiplicity = \"none\"\n[[robots]]\nat = 0\n[[robots]]\nat = 2\n[[robots]]\nat = 5\n",
    );
    let out = launch_ok([OsString::from("explore"), line.0.clone().into()]);
    assert!(!String::from_utf8_lossy(&out.stdout).contains("VIOLATED"));
    check_run(&run(&line.0, None), 3);
}

#[test]
fn bad_spaces_and_positions_are_refused_naming_the_field() {
    let p04 = |space: &str, robots: &str| {
        format!(
            "[algorithm]\nname = \"ring-gathering-3\"\n[model]\nspace = {space}\n\
             multiplicity = \"strong\"\n{robots}"
        )
    };
    let three = "[[robots]]\nat = 0\n[[robots]]\nat = 1\n[[robots]]\nat = 2\n";
    let cases: Vec<(String, Vec<&str>)> = vec![
        (p04("{ ring = 2 }", three), vec!["model.space", "from 3"]),
        (p04("{ ring = 8 }", "[[robots]]\nat = 0\n[[robots]]\nat = 1\n[[robots]]\nat = 9\n"), vec!["robots[2].at", "not on the ring of 8"]),
        (p04("{ ring = 8 }", "[[robots]]\nat = [0, 0]\n[[robots]]\nat = 1\n[[robots]]\nat = 2\n"), vec!["robots[0].at", "node number"]),
        (p04("{ graph = \"g.toml\" }", three), vec!["model.space", "graph"]),
        (p04("\"grid\"", "[[robots]]\nat = [0, 0]\n[[robots]]\nat = [1, 0]\n[[robots]]\nat = [2, 0]\n"), vec!["model", "does not run in a grid"]),
        (
            "[algorithm]\nname = \"compass-gathering\"\n[model]\nspace = { grid = [3, 2] }\naxes = \"compass\"\n\
             [[robots]]\nat = [0, 0]\n[[robots]]\nat = [3, 1]\n"
                .into(),
            vec!["robots[1].at", "outside the finite grid 3 x 2"],
        ),
        (
            p04("{ ring = 8 }", &format!("{three}[[faults]]\nkind = \"teleport\"\ntarget = 0\nat_ms = 5\nto = [3, 1]\n")),
            vec!["faults[0].to", "not a node of the ring of 8 nodes"],
        ),
    ];
    for (k, (text, what)) in cases.iter().enumerate() {
        let f = TempFile::with(&format!("bad-space-{k}.toml"), text.as_bytes());
        for cmd in [&["sim"][..], &["run"], &["explore"]] {
            refused_saying(cmd, &f.0, what);
        }
    }
}

#[test]
fn gen_places_robots_in_the_space_asked_for_or_says_it_cannot() {
    for (algorithm, robots, space) in [
        ("compass-gathering", "5", "grid:4x3"),
        ("compass-gathering", "5", "line"),
        ("ring-gathering-3", "3", "ring:11"),
        ("ring-gathering-luminous-async", "9", "ring:9"),
    ] {
        let out = launch_ok([
            "gen",
            "--algorithm",
            algorithm,
            "--robots",
            robots,
            "--space",
            space,
        ]);
        let scn = TempFile::with("gen-space.toml", &out.stdout);
        let sim = launch_ok([OsString::from("sim"), scn.0.clone().into(), "--json".into()]);
        let v: serde_json::Value = serde_json::from_slice(&sim.stdout).unwrap();
        assert_eq!(v["success"], true, "{algorithm} in {space}: {v}");
    }
    for (algorithm, robots, space, why) in [
        (
            "compass-gathering",
            "4",
            "ring:7",
            "no smallest robot on a ring",
        ),
        ("compass-gathering", "40", "grid:3x3", "do not fit"),
        ("bose-apf", "6", "line", "does not place robots in a line"),
        ("ring-gathering-3", "3", "line", "rings only"),
    ] {
        let out = launch([
            "gen",
            "--algorithm",
            algorithm,
            "--robots",
            robots,
            "--space",
            space,
        ]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{algorithm} {space}: {err}");
        assert!(err.contains(why), "{algorithm} {space}: {err}");
    }
}

#[test]
fn luminous_fsync_rounds_run_as_processes_as_they_do_in_process() {
    // Lights decided in a round show when the round lands: before, a robot Looking after
    // another's Compute saw the new colour, and this run got stuck in most tries.
    for seed in 1..=4 {
        let out = launch_ok([
            "gen",
            "--algorithm",
            "ring-exploration-luminous",
            "--robots",
            "3",
            "--seed",
            &seed.to_string(),
        ]);
        let scn = TempFile::with(&format!("p03-{seed}.toml"), &out.stdout);
        let log = TempFile::empty(&format!("p03-{seed}.robolog"));
        check_run(&run(&scn.0, Some(&log.0)), 3);
        replay_agrees(&log.0);
    }
}
