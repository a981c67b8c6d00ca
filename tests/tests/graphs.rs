//! Graph spaces through the real tools: a graph file beside its scenario, robot processes over
//! every transport with faults that succeed and replay, pictures with the graph's edges, a
//! symmetric graph's counterexample, gen, batch and the exhaustive check over every start, and
//! bad graphs refused with exit 2, naming the field, before anything starts.

use std::ffi::OsString;
use swarm_tests::*;

/// A tree of 8 nodes (its centre "root"), each node's neighbours in port order.
const TREE: &str = r#"[[node]]
name = "root"
neighbours = ["a", "b", "c"]
[[node]]
name = "a"
neighbours = ["root", "a1", "a2"]
[[node]]
name = "a1"
neighbours = ["a"]
[[node]]
name = "a2"
neighbours = ["a"]
[[node]]
name = "b"
neighbours = ["root", "b1"]
[[node]]
name = "b1"
neighbours = ["b"]
[[node]]
name = "c"
neighbours = ["c1", "root"]
[[node]]
name = "c1"
neighbours = ["c"]
"#;

/// A graph file and a scenario beside it that names it by its file name.
struct GraphScenario {
    _graph: TempFile,
    scenario: TempFile,
}

fn graph_scenario(graph: &str, body: &str) -> GraphScenario {
    let graph = TempFile::with("graph.toml", graph.as_bytes());
    let name = graph.0.file_name().unwrap().to_string_lossy().into_owned();
    let text = body.replace("GRAPH", &name);
    GraphScenario {
        _graph: graph,
        scenario: TempFile::with("graph-scenario.toml", text.as_bytes()),
    }
}

const GATHER_ON_THE_TREE: &str = r#"seed = 5
[algorithm]
name = "graph-center-gathering"
[model]
space = { graph = "GRAPH" }
[[robots]]
at = "a1"
[[robots]]
at = "a2"
[[robots]]
at = "b1"
[[robots]]
at = "c1"
[[robots]]
at = "c"
[[robots]]
at = "b"
[[faults]]
kind = "crash-restart"
target = 1
at_ms = 0
delay_ms = 50
[[faults]]
kind = "pause"
target = 2
at_ms = 0
delay_ms = 50
"#;

fn replay_agrees(log: &std::path::Path) {
    let out = launch_ok([OsString::from("replay"), log.into()]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("replay agrees"));
}

#[test]
fn robot_processes_gather_on_a_graph_over_every_transport_with_faults_and_replay() {
    let scn = graph_scenario(TREE, GATHER_ON_THE_TREE);
    for transport in ["iceoryx2", "uds", "zenoh"] {
        let log = TempFile::empty(&format!("graph-{transport}.robolog"));
        let args: Vec<OsString> = vec![
            "--transport".into(),
            transport.into(),
            "--log".into(),
            log.0.clone().into(),
        ];
        if transport == "uds" {
            // Faults are refused over unix sockets: run that one without.
            let plain =
                graph_scenario(TREE, GATHER_ON_THE_TREE.split("[[faults]]").next().unwrap());
            let report = run_with(&plain.scenario.0, &args);
            check_run(&report, 6);
            replay_agrees(&log.0);
            continue;
        }
        let report = run_with(&scn.scenario.0, &args);
        check_run(&report, 6);
        assert_eq!(report["faults"].as_array().unwrap().len(), 2, "{report}");
        // Everyone on the root, node 0: its point is (0, 0).
        let finals = report["final"].as_array().unwrap();
        assert!(
            finals.iter().all(|f| f["at"][0] == 0 && f["at"][1] == 0),
            "{report}"
        );
        replay_agrees(&log.0);
    }
}

#[test]
fn a_graph_is_drawn_with_its_edges_and_named_nodes() {
    let scn = graph_scenario(TREE, GATHER_ON_THE_TREE);
    let log = TempFile::empty("graph-render.robolog");
    launch_ok([
        OsString::from("sim"),
        scn.scenario.0.clone().into(),
        "--log".into(),
        log.0.clone().into(),
    ]);
    let (svg, html) = (TempFile::empty("graph.svg"), TempFile::empty("graph.html"));
    launch_ok([
        OsString::from("render"),
        log.0.clone().into(),
        "--svg".into(),
        svg.0.clone().into(),
        "--out".into(),
        html.0.clone().into(),
        "--frame".into(),
        "0".into(),
    ]);
    let drawn = std::fs::read_to_string(&svg.0).unwrap();
    assert!(drawn.contains(r#"class="edges""#), "{drawn}");
    assert_eq!(
        drawn.matches("<line ").count(),
        7,
        "a tree of 8 nodes has 7 edges"
    );
    assert!(drawn.contains(">a2</text>"));
    let player = std::fs::read_to_string(&html.0).unwrap();
    assert!(player.contains("\"graph_layout\""));
}

/// a - b - c - d whose reversal keeps every port: b and c look alike.
const MIRRORED_PATH: &str = r#"[[node]]
name = "a"
neighbours = ["b"]
[[node]]
name = "b"
neighbours = ["a", "c"]
[[node]]
name = "c"
neighbours = ["d", "b"]
[[node]]
name = "d"
neighbours = ["c"]
"#;

#[test]
fn on_a_symmetric_graph_the_robots_split_and_the_counterexample_replays_and_renders() {
    let scn = graph_scenario(
        MIRRORED_PATH,
        "[algorithm]\nname = \"graph-center-gathering\"\n[model]\nspace = { graph = \"GRAPH\" }\n\
         [[robots]]\nat = \"a\"\n[[robots]]\nat = \"d\"\n",
    );
    let cx = TempFile::empty("graph-split.robolog");
    let out = launch([
        OsString::from("explore"),
        scn.scenario.0.clone().into(),
        "--counterexample".into(),
        cx.0.clone().into(),
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{text}");
    assert!(text.contains("2 symmetries"), "{text}");
    assert!(
        text.contains("no terminal state outside the goal     VIOLATED"),
        "{text}"
    );
    replay_agrees(&cx.0);
    let svg = TempFile::empty("graph-split.svg");
    launch_ok([
        OsString::from("render"),
        cx.0.clone().into(),
        "--svg".into(),
        svg.0.clone().into(),
    ]);
    // Every start of two robots: 4 up to the swap, 1 of them gathers (by hand).
    let rows = TempFile::empty("graph-starts.csv");
    let out = launch([
        OsString::from("explore"),
        scn.scenario.0.clone().into(),
        "--all-starts".into(),
        "--out".into(),
        rows.0.clone().into(),
    ]);
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(
        said.contains("4 starts") && said.contains("3 violated"),
        "{said}"
    );
}

#[test]
fn gen_and_batch_place_robots_on_a_graph() {
    let graph = TempFile::with("gen-graph.toml", TREE.as_bytes());
    let space = format!("graph:{}", graph.0.display());
    let out = launch_ok([
        "gen",
        "--algorithm",
        "graph-center-gathering",
        "--robots",
        "5",
        "--space",
        &space,
    ]);
    let scn = TempFile::with("gen-graph-scn.toml", &out.stdout);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("[[model.space.graph.node]]"),
        "the graph goes inline: {text}"
    );
    let sim = launch_ok([OsString::from("sim"), scn.0.clone().into(), "--json".into()]);
    let v: serde_json::Value = serde_json::from_slice(&sim.stdout).unwrap();
    assert_eq!(v["success"], true, "{v}");
    // Too many robots, and a graph file that is not one.
    let out = launch([
        "gen",
        "--algorithm",
        "graph-center-gathering",
        "--robots",
        "9",
        "--space",
        &space,
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("do not fit the 8 nodes"));
    let bad = TempFile::with(
        "gen-bad-graph.toml",
        b"[[node]]\nname = \"a\"\nneighbours = [\"zz\"]\n",
    );
    let out = launch([
        "gen",
        "--algorithm",
        "graph-center-gathering",
        "--robots",
        "1",
        "--space",
        &format!("graph:{}", bad.0.display()),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("missing node \"zz\""));
    // A batch over the generator's own graph.
    let sweep = TempFile::with(
        "graph-sweep.toml",
        b"base_seed = 1\nreplicates = 2\nalgorithm = [\"graph-center-gathering\"]\nrobots = [3, 6]\n\
          policy = [\"async\", \"fsync\"]\n",
    );
    let results = TempFile::empty("graph-batch.csv");
    let o = launch([
        OsString::from("batch"),
        sweep.0.clone().into(),
        "--out".into(),
        results.0.clone().into(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = std::fs::read_to_string(&results.0).unwrap();
    assert_eq!(rows.lines().count(), 1 + 2 * 2 * 2, "{rows}");
    assert!(!rows.contains(",false,"), "{rows}");
}

#[test]
fn bad_graphs_and_positions_are_refused_naming_the_field() {
    let gather = |robots: &str| {
        format!(
            "[algorithm]\nname = \"graph-center-gathering\"\n[model]\nspace = {{ graph = \"GRAPH\" }}\n{robots}"
        )
    };
    let one = "[[robots]]\nat = \"a\"\n";
    let mut too_large = String::new();
    for v in 0..1025 {
        too_large.push_str(&format!(
            "[[node]]\nname = \"v{v}\"\nneighbours = [\"v{}\", \"v{}\"]\n",
            (v + 1) % 1025,
            (v + 1024) % 1025
        ));
    }
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        (
            "[[node]]\nname = \"a\"\nneighbours = []\n[[node]]\nname = \"b\"\nneighbours = []\n",
            gather(one),
            vec!["model.space.graph", "not connected", "\"b\""],
        ),
        (
            "[[node]]\nname = \"a\"\nneighbours = [\"zz\"]\n",
            gather(one),
            vec!["model.space.graph", "missing node \"zz\""],
        ),
        (
            "[[node]]\nname = \"a\"\nneighbours = [\"b\"]\n[[node]]\nname = \"b\"\nneighbours = []\n",
            gather(one),
            vec!["model.space.graph", "does not list it back"],
        ),
        (&too_large, gather(one), vec!["model.space.graph", "too large", "1024"]),
        ("this is not toml [", gather(one), vec!["model.space.graph"]),
        (TREE, gather("[[robots]]\nat = \"nowhere\"\n"), vec!["robots[0].at", "no node named \"nowhere\""]),
        (TREE, gather("[[robots]]\nat = 3\n"), vec!["robots[0].at", "node's name"]),
        (
            TREE,
            "[algorithm]\nname = \"compass-gathering\"\n[model]\nspace = { graph = \"GRAPH\" }\n\
             axes = \"compass\"\n[[robots]]\nat = \"a\"\n"
                .into(),
            vec!["model", "does not run in a graph"],
        ),
        (
            TREE,
            gather("[[robots]]\nat = \"a\"\nagent = [\"python3\", \"robot.py\"]\n"),
            vec!["robots[0].agent", "do not run in a graph"],
        ),
    ];
    for (graph, body, what) in &cases {
        let scn = graph_scenario(graph, body);
        for cmd in [&["sim"][..], &["run"], &["explore"]] {
            refused_saying(cmd, &scn.scenario.0, what);
        }
    }
    // A graph file that is not there.
    let missing = TempFile::with(
        "graph-missing.toml",
        gather(one)
            .replace("GRAPH", "no-such-graph.toml")
            .as_bytes(),
    );
    refused_saying(
        &["sim"],
        &missing.0,
        &["model.space.graph", "no-such-graph.toml"],
    );
}
