//! Robots written in Python (`python/robots_agent`) as their own processes: an all-Python run,
//! a mixed run that ends as the all-Rust run of the same start, a crash-restart of a Python
//! robot, traces and replay, bad agent commands, and the package's own pytest suite, which
//! checks its decoding and frames against byte layouts and cases this file produces from the
//! Rust types (`python/tests/fixtures`, rewritten with `ROBOTS_BLESS=1`).

use std::path::{Path, PathBuf};
use std::process::Command;
use swarm_tests::*;

const EXAMPLE: &str = "robots_agent.examples.compass_gathering";

fn py_command(py: &Path) -> Vec<String> {
    vec![py.display().to_string(), "-m".into(), EXAMPLE.into()]
}

fn scenario_with_agents(
    n: usize,
    seed: u64,
    py: &Path,
    python: impl Fn(usize) -> bool,
) -> TempFile {
    let mut doc = compass_start(n, seed);
    let cmd = toml::Value::Array(py_command(py).into_iter().map(toml::Value::from).collect());
    for (k, r) in doc["robots"].as_array_mut().unwrap().iter_mut().enumerate() {
        if python(k) {
            r.as_table_mut()
                .unwrap()
                .insert("agent".into(), cmd.clone());
        }
    }
    TempFile::with(
        &format!("py-{n}-{seed}.toml"),
        toml::to_string(&doc).unwrap().as_bytes(),
    )
}

fn run_report(scn: &Path, extra: &[&str]) -> serde_json::Value {
    let args: Vec<std::ffi::OsString> = extra.iter().map(Into::into).collect();
    run_with(scn, &args)
}

fn clean(report: &serde_json::Value) {
    for k in [
        "refused_moves",
        "forged_moves",
        "forged_control",
        "forged_landings",
    ] {
        assert_eq!(report["integrity"][k], 0, "{k}: {report}");
    }
}

#[test]
fn every_robot_in_python_gathers_as_the_rust_robots_do() {
    let Some(py) = python_env() else { return };
    let all_py = scenario_with_agents(7, 3, &py, |_| true);
    let report = run_report(&all_py.0, &[]);
    check_run(&report, 7);
    clean(&report);
    let rust = run(&scenario_with_agents(7, 3, &py, |_| false).0, None);
    check_run(&rust, 7);
    // Compass gathering makes exactly Σ |r − m|₁ moves (m the smallest robot), whoever
    // computes them and whatever the schedule.
    assert_eq!(report["moves"], rust["moves"]);
    assert_eq!(report["final"], rust["final"]);
    assert_eq!(report["moves_by_label"], rust["moves_by_label"]);
}

#[test]
fn a_mixed_run_ends_as_the_all_rust_run_of_the_same_start() {
    let Some(py) = python_env() else { return };
    let mixed = run_report(&scenario_with_agents(10, 5, &py, |k| k % 2 == 0).0, &[]);
    check_run(&mixed, 10);
    clean(&mixed);
    let rust = run(&scenario_with_agents(10, 5, &py, |_| false).0, None);
    for k in [
        "success",
        "outcome",
        "moves",
        "final",
        "moves_by_label",
        "collisions",
    ] {
        assert_eq!(mixed[k], rust[k], "{k}");
    }
}

#[test]
fn a_python_robot_crashed_and_restarted_carries_on() {
    let Some(py) = python_env() else { return };
    let scn = scenario_with_agents(8, 7, &py, |_| true);
    let report = run_report(
        &scn.0,
        &[
            "--fault",
            "crash-restart:target=2:after_moves=3:delay_ms=150",
        ],
    );
    check_run(&report, 8);
    let effect = report["faults"][0]["effect"].as_str().unwrap();
    assert!(effect.contains("restarted as pid"), "{report}");
}

/// The slot of the lexicographically smallest start of `launch gen --algorithm
/// compass-gathering --robots n --seed seed`: the gathering vertex, whose robot never moves.
fn gathering_slot(n: usize, seed: u64) -> usize {
    let doc = compass_start(n, seed);
    let at = |r: &toml::Value| -> (i64, i64) {
        let a = r["at"].as_array().unwrap();
        (a[0].as_integer().unwrap(), a[1].as_integer().unwrap())
    };
    let robots = doc["robots"].as_array().unwrap();
    (0..robots.len()).min_by_key(|&k| at(&robots[k])).unwrap()
}

#[test]
fn python_robots_are_traced_and_their_run_replays() {
    let Some(py) = python_env() else { return };
    // Three Python robots that all move: the robot at the gathering vertex only ever stays, and
    // a run can end before one of its null cycles lands (then its track has no cycle span).
    let still = gathering_slot(6, 9);
    let python = |k: usize| k != still && k < 4;
    let scn = scenario_with_agents(6, 9, &py, python);
    let log = TempFile::empty("py.log");
    let trace = TempFile::empty("py-trace.json");
    let report = run_report(
        &scn.0,
        &[
            "--log",
            log.0.to_str().unwrap(),
            "--trace",
            trace.0.to_str().unwrap(),
        ],
    );
    check_run(&report, 6);
    let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(&trace.0).unwrap()).unwrap();
    let events = doc["traceEvents"].as_array().unwrap();
    let cycles = events.iter().filter(|e| e["name"] == "cycle").count() as u64;
    let (moves, activations) = (
        report["moves"].as_u64().unwrap(),
        report["activations"].as_u64().unwrap(),
    );
    assert!(
        (moves..=activations).contains(&cycles),
        "{cycles} cycle spans for {moves} moves and {activations} activations"
    );
    // Python robots' cycles are there: a cycle span on the track of each robot's process.
    let pids: Vec<u64> = report["processes"]["agent_pids"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p.as_u64().unwrap())
        .collect();
    let python_pids: Vec<u64> = (0..6).filter(|&k| python(k)).map(|k| pids[k]).collect();
    assert_eq!(python_pids.len(), 3);
    for pid in &python_pids {
        assert!(
            events.iter().any(|e| e["pid"].as_u64() == Some(*pid)),
            "no trace events on Python robot {pid}'s track"
        );
    }
    // Every stage of a Python robot's cycles is stamped (compute included).
    let computes = events
        .iter()
        .filter(|e| e["name"] == "compute" && e["dur"].as_f64().is_some_and(|d| d > 0.0))
        .count();
    assert!(computes > 0, "no compute stage was stamped");
    // Replay re-decides every recorded Look with the Rust compass gathering and agrees.
    let out = launch(["replay".as_ref(), log.0.as_os_str()]);
    assert!(
        out.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn a_missing_or_empty_agent_command_is_refused_with_exit_2() {
    let scn = TempFile::with(
        "bad-agent.toml",
        b"[algorithm]\nname = \"compass-gathering\"\n[model]\naxes = \"compass\"\n\
          [[robots]]\nat = [0, 0]\n[[robots]]\nat = [1, 0]\nagent = [\"no-such-robot-program\"]\n",
    );
    let out = launch(["run".as_ref(), scn.0.as_os_str()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("robots[1].agent") && err.contains("no-such-robot-program"),
        "{err}"
    );
    let empty = TempFile::with(
        "empty-agent.toml",
        b"[agents]\ncommand = []\n[algorithm]\nname = \"compass-gathering\"\n[model]\naxes = \"compass\"\n\
          [[robots]]\nat = [0, 0]\n",
    );
    let out = launch(["run".as_ref(), empty.0.as_os_str()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("agents.command"));
    // An argument too long for exec: refused before anything starts, exit 2, naming it.
    let long = format!(
        "[agents]\ncommand = [\"true\", \"{}\"]\n[algorithm]\nname = \"compass-gathering\"\n\
         [model]\naxes = \"compass\"\n[[robots]]\nat = [0, 0]\n",
        "x".repeat(200_000)
    );
    let long = TempFile::with("long-agent.toml", long.as_bytes());
    let out = launch(["run".as_ref(), long.0.as_os_str()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("agents.command[1]") && err.contains("longer"),
        "{err}"
    );
}

/// An `external` start: robots the project has no robogram for, gathering with a compass.
fn external_scenario(n: usize, seed: u64, agents: Option<&[String]>) -> TempFile {
    let out = launch_ok([
        "gen",
        "--algorithm",
        "external",
        "--robots",
        &n.to_string(),
        "--seed",
        &seed.to_string(),
    ]);
    let mut doc: toml::Table = toml::from_str(&String::from_utf8_lossy(&out.stdout)).unwrap();
    let mut algorithm = toml::Table::new();
    algorithm.insert("name".into(), "external".into());
    algorithm.insert("goal".into(), "gathering".into());
    doc.insert("algorithm".into(), toml::Value::Table(algorithm));
    let mut model = toml::Table::new();
    model.insert("axes".into(), "compass".into());
    model.insert("multiplicity".into(), "none".into());
    doc.insert("model".into(), toml::Value::Table(model));
    if let Some(cmd) = agents {
        let mut a = toml::Table::new();
        let cmd = cmd.iter().map(|s| toml::Value::from(s.as_str())).collect();
        a.insert("command".into(), toml::Value::Array(cmd));
        doc.insert("agents".into(), toml::Value::Table(a));
    }
    TempFile::with(
        &format!("ext-{n}-{seed}.toml"),
        toml::to_string(&doc).unwrap().as_bytes(),
    )
}

#[test]
fn an_algorithm_only_python_knows_runs_replays_and_is_refused_without_its_program() {
    let Some(py) = python_env() else { return };
    let cmd = vec![
        py.display().to_string(),
        "-m".into(),
        "robots_agent.examples.gather_top_right".into(),
    ];
    let scn = external_scenario(7, 4, Some(&cmd));
    let log = TempFile::empty("ext.log");
    let report = run_report(&scn.0, &["--log", log.0.to_str().unwrap()]);
    check_run(&report, 7);
    clean(&report);
    assert!(report["moves"].as_u64().unwrap() > 0);
    // Replay re-decides every recorded Look through the program (a decision service) and
    // checks the world rules, versions and configurations.
    let out = launch(["replay".as_ref(), log.0.as_os_str()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Without a program, the tools that decide in-process refuse it, naming the field; so does
    // a run whose robots have no agent command.
    let bare = external_scenario(3, 4, None);
    let out = launch(["sim".as_ref(), bare.0.as_os_str()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("agents.command"));
    let out = launch(["run".as_ref(), bare.0.as_os_str()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("robots[0].agent"));
}

/// The fixture file `name` must hold `text`; `ROBOTS_BLESS=1` rewrites it.
fn fixture(name: &str, text: String) {
    let path: PathBuf = workspace_root().join("python/tests/fixtures").join(name);
    if std::env::var("ROBOTS_BLESS").is_ok_and(|v| v == "1") {
        std::fs::write(&path, &text).unwrap();
    }
    let on_disk = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        on_disk == text,
        "{} is not what the Rust side produces: rerun with ROBOTS_BLESS=1 and check the Python \
         package still passes",
        path.display()
    );
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[test]
fn the_python_fixtures_hold_the_rust_byte_layouts_and_frames() {
    use messages::*;
    let m = MoveMsg {
        slot: 7,
        pid: 4242,
        kind: MOVE_KIND_MOVE,
        dir: 3,
        frame: 6,
        label: 2,
        light: NO_LIGHT,
        _pad: [0; 3],
        seq: 0x0102_0304_0506_0708,
        seen_version: 99,
        activation_decided_ns: 11,
        look_delay_us: 12,
        activation_sent_ns: 13,
        activation_received_ns: 14,
        snapshot_published_ns: 15,
        compute_start_ns: 16,
        compute_end_ns: 17,
        sent_ns: 18,
        tag: core::array::from_fn(|i| i as u8 * 3),
    };
    let a = Activation {
        seq: 77,
        sent_ns: 1_000_000_007,
        decided_ns: 1_000_000_001,
        look_delay_us: 150,
        frame: 5,
        _pad: [0; 3],
    };
    let h = SnapshotHead {
        header: SnapshotHeader {
            version: 31,
            published_ns: 32,
            finished: 1,
            occupied: 3,
            robots: 4,
            connected: 1,
        },
        stamp: 0xdead_beef,
        cells: 7,
        _pad: 0,
    };
    let c = Cell {
        x: -5,
        y: i64::MAX,
        count: 2,
        lights: 0b101,
    };
    let wire = serde_json::json!({
        "MoveMsg": {"hex": hex(bytemuck::bytes_of(&m)), "fields": {
            "slot": 7, "pid": 4242, "kind": 0, "dir": 3, "frame": 6, "label": 2, "light": 255,
            "seq": 0x0102_0304_0506_0708u64, "seen_version": 99, "activation_decided_ns": 11,
            "look_delay_us": 12, "activation_sent_ns": 13, "activation_received_ns": 14,
            "snapshot_published_ns": 15, "compute_start_ns": 16, "compute_end_ns": 17,
            "sent_ns": 18}},
        "Activation": {"hex": hex(bytemuck::bytes_of(&a)), "fields": {
            "seq": 77, "sent_ns": 1_000_000_007u64, "decided_ns": 1_000_000_001u64,
            "look_delay_us": 150, "frame": 5}},
        "SnapshotHead": {"hex": hex(bytemuck::bytes_of(&h)), "fields": {
            "stamp": 0xdead_beefu64, "cells": 7}},
        "SnapshotHeader": {"hex": hex(bytemuck::bytes_of(&h.header)), "fields": {
            "version": 31, "published_ns": 32, "finished": 1, "occupied": 3, "robots": 4,
            "connected": 1}},
        "Cell": {"hex": hex(bytemuck::bytes_of(&c)), "fields": {
            "x": -5, "y": i64::MAX, "count": 2, "lights": 5}},
        "binding_tag": {
            "key": "00112233445566778899aabbccddeeff00112233445566778899aabbccddeeff",
            "slot": 9, "binding": "0x0123456789abcdef0011223344556677",
            "tag": hex(&auth::binding_tag(
                &auth::Key::from_hex("00112233445566778899aabbccddeeff00112233445566778899aabbccddeeff").unwrap(),
                9, 0x0123_4567_89ab_cdef_0011_2233_4455_6677))},
    });
    fixture(
        "wire.json",
        serde_json::to_string_pretty(&wire).unwrap() + "\n",
    );
    fixture("frames.json", frames_fixture());
}

/// Frames and Looks as the Rust side computes them: every frame on sample points, every move
/// mapped back to the world, and `observe` on one snapshot under every multiplicity mode, two
/// visibilities, lights on and off, and every frame.
fn frames_fixture() -> String {
    use algorithm::{observe, ModelOptions, Multiplicity, Occupied, Visibility};
    use grid::{Iso, Move, Point};
    let mut apply = Vec::new();
    let mut to_world = Vec::new();
    for f in Iso::all() {
        for p in [Point::new(1, 2), Point::new(-3, 1), Point::new(0, -4)] {
            let q = f.apply(p);
            apply.push(serde_json::json!([f.index(), p.x, p.y, q.x, q.y]));
        }
        for mv in Move::ALL {
            to_world.push(serde_json::json!([
                f.index(),
                mv.code(),
                f.inverse().apply_move(mv).code()
            ]));
        }
    }
    let snapshot = [
        (0, 0, 1, 1),
        (2, 1, 3, 4),
        (-1, 4, 1, 2),
        (5, 5, 2, 0),
        (2, -2, 1, 8),
    ];
    let occupied: Vec<Occupied> = snapshot
        .iter()
        .map(|&(x, y, count, lights)| Occupied {
            at: Point::new(x, y),
            count,
            lights,
        })
        .collect();
    let mut looks = Vec::new();
    for (mult, mname) in [
        (Multiplicity::None, "none"),
        (Multiplicity::Weak, "weak"),
        (Multiplicity::Strong, "strong"),
    ] {
        for radius in [None, Some(3u64)] {
            for colors in [0u8, 4] {
                let model = ModelOptions {
                    multiplicity: mult,
                    visibility: radius.map_or(Visibility::Unlimited, Visibility::Radius),
                    colors,
                    ..ModelOptions::default()
                };
                for f in Iso::all() {
                    let look = observe(&occupied, Point::new(2, 1), 3, f, &model).unwrap();
                    let cells: Vec<_> = look
                        .cells()
                        .iter()
                        .map(|c| serde_json::json!([c.at.x, c.at.y, c.count, c.lights]))
                        .collect();
                    looks.push(serde_json::json!({
                        "multiplicity": mname, "radius": radius, "colors": colors,
                        "frame": f.index(), "cells": cells, "light": look.light()}));
                }
            }
        }
    }
    let doc = serde_json::json!({
        "snapshot": snapshot.iter().map(|&(x, y, c, l)| serde_json::json!([x, y, c, l])).collect::<Vec<_>>(),
        "me": [2, 1], "my_light": 3,
        "apply": apply, "to_world": to_world, "looks": looks,
        "space_looks": space_looks()});
    serde_json::to_string_pretty(&doc).unwrap() + "\n"
}

/// Looks in the other spaces: a ring (seen whole and myopically), the line, a finite grid's
/// walls, in every frame each space offers, with what the Look shows of the space.
fn space_looks() -> Vec<serde_json::Value> {
    use algorithm::{observe, ModelOptions, Occupied, Visibility};
    use grid::{Dir, Point, Space};
    let cells = |v: &[(i64, i64)]| -> Vec<Occupied> {
        v.iter()
            .map(|&(x, y)| Occupied {
                at: Point::new(x, y),
                count: 1,
                lights: 0,
            })
            .collect()
    };
    let cases = [
        (
            Space::Ring { n: 8 },
            None,
            cells(&[(0, 0), (1, 0), (4, 0), (6, 0)]),
            Point::new(1, 0),
        ),
        (
            Space::Ring { n: 8 },
            Some(1),
            cells(&[(0, 0), (1, 0), (4, 0), (7, 0)]),
            Point::new(0, 0),
        ),
        (
            Space::Line,
            Some(3),
            cells(&[(-2, 0), (1, 0), (5, 0)]),
            Point::new(1, 0),
        ),
        (
            Space::FiniteGrid { w: 4, h: 3 },
            Some(2),
            cells(&[(0, 1), (2, 2), (3, 0)]),
            Point::new(0, 1),
        ),
        (
            Space::FiniteGrid { w: 4, h: 3 },
            None,
            cells(&[(0, 1), (2, 2), (3, 0)]),
            Point::new(2, 2),
        ),
    ];
    let mut out = Vec::new();
    for (space, radius, snapshot, me) in cases {
        let model = ModelOptions {
            space,
            visibility: radius.map_or(Visibility::Unlimited, Visibility::Radius),
            ..ModelOptions::default()
        };
        for &f in model.frames() {
            let look = observe(&snapshot, me, 0, f, &model).unwrap();
            let room: Vec<Option<u64>> = [Dir::Up, Dir::Down, Dir::Left, Dir::Right]
                .map(|d| look.room(d))
                .to_vec();
            out.push(serde_json::json!({
                "space": serde_json::to_value(space).unwrap(), "radius": radius,
                "snapshot": snapshot.iter().map(|o| [o.at.x, o.at.y, 1, 0]).collect::<Vec<_>>(),
                "me": [me.x, me.y], "frame": f.index(),
                "cells": look.cells().iter().map(|c| [c.at.x, c.at.y]).collect::<Vec<_>>(),
                "ring_nodes": look.ring_nodes(), "room": room}));
        }
    }
    out
}

#[test]
fn the_python_package_passes_its_own_tests() {
    let Some(py) = python_env() else { return };
    let out = Command::new(&py)
        .args(["-m", "pytest", "-q"])
        .arg(workspace_root().join("python/tests"))
        .current_dir(workspace_root().join("python"))
        .output()
        .expect("running pytest");
    assert!(
        out.status.success(),
        "pytest failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn a_python_robot_runs_on_a_finite_grid_and_on_the_line() {
    let Some(py) = python_env() else { return };
    for (space, robots) in [
        (
            "space = { grid = [5, 4] }",
            "[[robots]]\nat = [0, 3]\n[[robots]]\nat = [4, 0]\n[[robots]]\nat = [2, 2]\n",
        ),
        (
            "space = \"line\"",
            "[[robots]]\nat = -3\n[[robots]]\nat = 4\n[[robots]]\nat = 9\n",
        ),
    ] {
        let text = format!(
            "[algorithm]\nname = \"external\"\ngoal = \"gathering\"\n[model]\n{space}\n\
             axes = \"compass\"\nmultiplicity = \"none\"\n[agents]\ncommand = [\"{}\", \"-m\", \
             \"robots_agent.examples.compass_gathering\"]\n{robots}",
            py.display()
        );
        let scn = TempFile::with("python-space.toml", text.as_bytes());
        let report = run_report(&scn.0, &[]);
        check_run(&report, 3);
        assert_eq!(report["irregular_decisions"], 0, "{report}");
        clean(&report);
    }
}
