//! Every tool works for every registered algorithm: gen, sim, replay, render, run over both
//! transports with a trace and a fault, batch with an algorithm axis, plot; lights survive
//! activations, a world-server restart and replay; bad algorithm or model input exits 2.

use std::ffi::OsString;
use swarm_tests::*;

fn names() -> Vec<&'static str> {
    algorithms::all().iter().map(|p| p.name()).collect()
}

/// The robot count nearest to `n` that `algorithm` takes (ring algorithms take 2 or 3).
fn robots_for(algorithm: &str, n: usize) -> usize {
    algorithms::find(algorithm).unwrap().robot_count().fit(n)
}

/// A generated scenario of `algorithm` with `robots_for(algorithm, robots)` robots, through
/// `launch gen` (which writes the scheduler the algorithm is proved under).
fn gen(algorithm: &str, robots: usize, seed: u64) -> TempFile {
    let robots = robots_for(algorithm, robots);
    let mut args: Vec<String> = vec![
        "gen".into(),
        "--algorithm".into(),
        algorithm.into(),
        "--robots".into(),
        robots.to_string(),
        "--seed".into(),
        seed.to_string(),
    ];
    let plugin = algorithms::find(algorithm).unwrap();
    for a in plugin.gen_axes().iter().filter(|a| a.required) {
        args.push("--param".into());
        args.push(format!("{}={}", a.key, robots / 3));
    }
    let out = launch_ok(&args);
    TempFile::with(&format!("{algorithm}-{robots}-{seed}.toml"), &out.stdout)
}

fn json(out: &std::process::Output) -> serde_json::Value {
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "{e}: {}\n{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
    })
}

#[test]
fn sim_replay_and_render_work_for_every_algorithm() {
    for name in names() {
        let scn = gen(name, 9, 5);
        let log = TempFile::empty(&format!("{name}.log"));
        let out = launch_ok([
            OsString::from("sim"),
            scn.0.clone().into(),
            "--json".into(),
            "--log".into(),
            log.0.clone().into(),
        ]);
        let v = json(&out);
        assert_eq!(v["success"], true, "{name}: {v}");
        assert_eq!(v["algorithm"], name);
        let out = launch_ok([OsString::from("replay"), log.0.clone().into()]);
        assert!(String::from_utf8_lossy(&out.stdout).contains(name));
        let html = TempFile::empty(&format!("{name}.html"));
        let svg = TempFile::empty(&format!("{name}.svg"));
        launch_ok([
            OsString::from("render"),
            log.0.clone().into(),
            "--out".into(),
            html.0.clone().into(),
            "--svg".into(),
            svg.0.clone().into(),
        ]);
        let text = std::fs::read_to_string(&svg.0).unwrap();
        roxmltree::Document::parse(&text).expect("well-formed SVG");
        assert!(std::fs::read_to_string(&html.0).unwrap().contains(name));
    }
}

#[test]
fn run_over_every_transport_with_a_trace_and_a_fault_works_for_every_algorithm() {
    for name in names() {
        let scn = gen(name, 10, 8);
        let n = robots_for(name, 10);
        for transport in ["iceoryx2", "uds", "zenoh"] {
            let trace = TempFile::empty(&format!("{name}-{transport}.json"));
            let v = run_with(
                &scn.0,
                &[
                    "--transport".into(),
                    transport.into(),
                    "--trace".into(),
                    trace.0.clone().into(),
                    "--latency".into(),
                ],
            );
            check_run(&v, n);
            assert_eq!(v["algorithm"], name);
            assert!(v["latency"]["cycle_latency"].is_object(), "{v}");
            let t: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(&trace.0).unwrap()).unwrap();
            assert!(!t["traceEvents"].as_array().unwrap().is_empty());
        }
        let log = TempFile::empty(&format!("{name}-fault.log"));
        let v = run_with(
            &scn.0,
            &[
                "--fault".into(),
                // At once: a ring algorithm's whole run can be one round of moves.
                "crash-restart:target=random:at_ms=0:delay_ms=100".into(),
                "--log".into(),
                log.0.clone().into(),
            ],
        );
        check_run(&v, n);
        assert!(
            v["faults"][0]["effect"]
                .as_str()
                .unwrap()
                .contains("restarted"),
            "{v}"
        );
        launch_ok([OsString::from("replay"), log.0.clone().into()]);
    }
}

#[test]
fn a_batch_with_an_algorithm_axis_and_its_plots() {
    let sweep = TempFile::with(
        "algos-sweep.toml",
        b"replicates = 2\nrobots = [8, 10]\nalgorithm = [\"two-teams\", \"compass-gathering\"]\napf = [2]\n",
    );
    let out = TempFile::empty("algos.csv");
    let o = launch([
        OsString::from("batch"),
        sweep.0.clone().into(),
        "--out".into(),
        out.0.clone().into(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&out.0).unwrap();
    assert_eq!(text.lines().count(), 1 + 2 * 2 * 2, "{text}");
    assert!(text.contains("compass-gathering") && text.contains("apf=2"));
    let summary = String::from_utf8_lossy(&o.stdout);
    assert!(summary.contains("compass-gathering") && summary.contains("two-teams"));
    let dir = TempFile::empty("algos-plots");
    launch_ok([
        OsString::from("plot"),
        out.0.clone().into(),
        "--out".into(),
        dir.0.clone().into(),
    ]);
    assert!(dir.0.join("moves_vs_n.svg").is_file());
    std::fs::remove_dir_all(&dir.0).unwrap();
}

/// Compass gathering with status lights (a value, not an edited file).
fn lit_scenario(seed: u64) -> scenario::Scenario {
    let spec = scenario::GenSpec::new("compass-gathering", 9, seed);
    let mut scn = scenario::generate(&spec).unwrap();
    scn.params.insert("status_lights".into(), true.into());
    scn.model.colors = 4;
    scn
}

#[test]
fn lights_persist_across_activations_a_world_server_restart_and_replay() {
    let scn = lit_scenario(3);
    let r = sim::run_in_process(
        &scn,
        &sim::SimOptions {
            record_log: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(r.report.success, "{}", r.report.reason);
    // Every robot ends showing "arrived": its light was set and kept.
    assert!(r.report.final_positions.iter().all(|f| f.light == Some(3)));
    let log = r.log.unwrap();
    assert!(log
        .events
        .iter()
        .any(|e| matches!(e, model::ScheduleEvent::Light { .. })));
    sim::replay(&log).unwrap();
    // The same over processes, with the world-server killed and recovered from its journal.
    let file = scenario_file(&scn, "lit.toml");
    let log = TempFile::empty("lit.log");
    let v = run_with(
        &file.0,
        &[
            "--fault".into(),
            "crash-world-server:after_moves=10:delay_ms=100".into(),
            "--log".into(),
            log.0.clone().into(),
        ],
    );
    check_run(&v, 9);
    let lights: Vec<u64> = v["final"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["light"].as_u64().unwrap())
        .collect();
    assert!(lights.iter().all(|&l| l == 3), "{v}");
    launch_ok([OsString::from("replay"), log.0.clone().into()]);
}

#[test]
fn bad_algorithm_and_model_input_exits_2_naming_the_field() {
    let base = lit_scenario(1);
    let mut cases: Vec<(&str, scenario::ScenarioFile)> = Vec::new();
    let mut f = base.to_file();
    if let Some(t) = f.algorithm.as_mut() {
        t.insert("name".into(), "four-teams".into());
    }
    cases.push(("four-teams", f));
    let mut f = base.to_file();
    f.model
        .get_or_insert_default()
        .insert("axis".into(), "compass".into());
    cases.push(("model.axis", f));
    let mut f = base.to_file();
    f.model
        .get_or_insert_default()
        .insert("axes".into(), "chirality".into());
    cases.push(("axes = \"compass\"", f));
    let mut f = base.to_file();
    f.model
        .get_or_insert_default()
        .insert("colors".into(), 2.into());
    cases.push(("algorithm.status_lights", f));
    let mut f = base.to_file();
    f.model
        .get_or_insert_default()
        .insert("multiplicity".into(), "some".into());
    cases.push(("model.multiplicity", f));
    for (expect, file) in cases {
        let t = TempFile::with("bad-model.toml", toml::to_string(&file).unwrap().as_bytes());
        let o = launch([OsString::from("sim"), t.0.clone().into()]);
        assert_eq!(o.status.code(), Some(2), "{expect}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(expect), "{expect}: {err}");
    }
    let o = launch(["gen", "--algorithm", "nope", "--robots", "5"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("nope"));
    let o = launch_ok(["algorithms", "--json"]);
    let v = json(&o);
    // Every registered algorithm, and `external` (robots that are other programs).
    assert_eq!(v.as_array().unwrap().len(), algorithms::all().len() + 1);
    assert_eq!(v.as_array().unwrap().last().unwrap()["name"], "external");
}

#[test]
fn the_live_terminal_view_works_for_every_algorithm() {
    for name in names() {
        let scn = gen(name, 8, 4);
        let out = launch_ok([
            OsString::from("sim"),
            scn.0.clone().into(),
            "--watch".into(),
            "--watch-delay-ms".into(),
            "0".into(),
        ]);
        let view = String::from_utf8_lossy(&out.stderr);
        let n = robots_for(name, 8);
        assert!(
            view.contains(&format!("{n} robots of {name}")),
            "{name}: {view}"
        );
        assert!(String::from_utf8_lossy(&out.stdout).contains("outcome: success"));
    }
}
