//! Cycle tracing of a real multi-process run: the Chrome trace file is valid trace event JSON,
//! every applied move has a complete chain of stage spans, and the stages add up to the cycle.

use serde_json::Value;
use std::collections::HashMap;
use swarm_tests::*;

const STAGES: [&str; 13] = [
    "look_delay",
    "activation_queue",
    "activation_transport",
    "look",
    "compute",
    "move_send",
    "move_transport",
    "note_transport",
    "land_hold",
    "land_queue",
    "land_transport",
    "apply",
    "publish",
];

fn traced_run(transport: &str) {
    let scn = scenario(10, 3, 8);
    let trace = TempFile::empty(&format!("trace-{transport}.json"));
    let report = run_with(
        &scn.0,
        &[
            "--trace".into(),
            trace.0.clone().into(),
            "--latency".into(),
            "--transport".into(),
            transport.into(),
        ],
    );
    check_run(&report, 10);
    let text = std::fs::read_to_string(&trace.0).expect("the trace file exists");
    let doc: Value = serde_json::from_str(&text).expect("the trace is JSON");
    let events = doc["traceEvents"].as_array().expect("a traceEvents array");
    // Every event is a well-formed trace event: complete spans or metadata.
    for e in events {
        let ph = e["ph"].as_str().expect("ph");
        assert!(ph == "X" || ph == "M", "{e}");
        assert!(
            e["pid"].as_u64().is_some() && e["tid"].as_u64().is_some(),
            "{e}"
        );
        assert!(e["name"].as_str().is_some(), "{e}");
        if ph == "X" {
            assert!(e["ts"].as_f64().unwrap() >= 0.0, "{e}");
            assert!(e["dur"].as_f64().unwrap() >= 0.0, "{e}");
        }
    }
    // One track per process: the world-server, the scheduler and each agent are named.
    let names: Vec<&str> = events
        .iter()
        .filter(|e| e["name"] == "process_name")
        .map(|e| e["args"]["name"].as_str().unwrap())
        .collect();
    assert!(
        names.contains(&"world-server") && names.contains(&"scheduler"),
        "{names:?}"
    );
    assert!(
        names
            .iter()
            .filter(|n| n.starts_with("robot-agent"))
            .count()
            == 10,
        "{names:?}"
    );

    let mut stages: HashMap<(u64, u64), Vec<&Value>> = HashMap::new();
    let mut cycles = Vec::new();
    for e in events.iter().filter(|e| e["ph"] == "X") {
        let key = (
            e["args"]["slot"].as_u64().unwrap(),
            e["args"]["seq"].as_u64().unwrap(),
        );
        if e["name"] == "cycle" {
            cycles.push((key, e));
        } else {
            stages.entry(key).or_default().push(e);
        }
    }
    let steps = cycles
        .iter()
        .filter(|(_, c)| c["args"]["outcome"] == "step")
        .count() as u64;
    assert_eq!(
        steps,
        report["moves"].as_u64().unwrap(),
        "every applied move has its cycle"
    );
    for (key, c) in &cycles {
        let spans = &stages[key];
        let mut got: Vec<&str> = spans.iter().map(|s| s["name"].as_str().unwrap()).collect();
        got.sort_unstable();
        let mut want = STAGES.to_vec();
        want.sort_unstable();
        assert_eq!(got, want, "cycle {key:?} has a complete chain of spans");
        // The spans follow each other: each starts where the one before it ended.
        let mut ordered: Vec<&Value> = spans.clone();
        ordered.sort_by_key(|s| STAGES.iter().position(|n| *n == s["name"]).unwrap());
        let start = c["ts"].as_f64().unwrap();
        let mut at = start;
        for s in &ordered {
            assert!(
                (s["ts"].as_f64().unwrap() - at).abs() < 0.01,
                "{key:?}: {s} starts at {at}"
            );
            at += s["dur"].as_f64().unwrap();
        }
        let sum: f64 = ordered.iter().map(|s| s["dur"].as_f64().unwrap()).sum();
        let total = c["dur"].as_f64().unwrap();
        assert!(
            (sum - total).abs() < 0.01,
            "{key:?}: stages {sum} µs, cycle {total} µs"
        );
    }
    // The report carries the percentiles; injected delay is apart from the system's latency.
    let lat = &report["latency"];
    assert_eq!(lat["stages"].as_array().unwrap().len(), 13);
    assert_eq!(
        lat["complete_cycles"].as_u64().unwrap(),
        cycles.len() as u64
    );
    let injected: Vec<&str> = lat["stages"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|s| s["injected"] == true)
        .map(|s| s["name"].as_str().unwrap())
        .collect();
    assert_eq!(injected, ["look_delay", "land_hold"]);
    assert!(
        lat["cycle_latency"]["p50_us"].as_f64().unwrap()
            <= lat["total"]["p50_us"].as_f64().unwrap()
    );
    assert!(lat["cycle_latency"]["p50_us"].as_f64().unwrap() > 0.0);
}

#[test]
fn traced_run_over_iceoryx2_has_a_complete_chain_per_move() {
    traced_run("iceoryx2");
}

#[test]
fn traced_run_over_unix_sockets_has_a_complete_chain_per_move() {
    traced_run("uds");
}
