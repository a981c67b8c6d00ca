//! `launch explore` end to end: a start passes, a planted defect fails with a counterexample
//! that `launch replay` confirms and `launch render` draws, a sweep over every start writes and
//! resumes its rows, the benchmark's reference engine agrees on the count, and bad input exits 2.

use std::ffi::OsString;
use std::process::Command;
use swarm_tests::*;

fn json(out: &std::process::Output) -> serde_json::Value {
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "{e}: {}\n{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
    })
}

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn a_start_of_the_repaired_algorithm_passes_under_every_semantics() {
    let scn = scenario_file(&two_teams(5, 2, 4), "explore-ok.toml");
    for policy in ["async", "ssync", "fsync"] {
        let out = launch_ok([
            OsString::from("explore"),
            scn.0.clone().into(),
            "--policy".into(),
            policy.into(),
            "--json".into(),
        ]);
        let v = json(&out);
        let r = &v["report"];
        assert_eq!(r["violated"], false, "{policy}: {v}");
        assert_eq!(r["complete"], true, "{policy}: {v}");
        assert!(r["states"].as_u64().unwrap() > 1, "{v}");
        assert_eq!(r["verdicts"].as_array().unwrap().len(), 6);
        assert!(v["counterexample_file"].is_null());
    }
}

#[test]
fn a_planted_defect_gives_a_counterexample_that_replays_and_renders() {
    let mut scn = two_teams(5, 1, 6);
    scn.params
        .insert("planted_defect".into(), "paper-stage5".into());
    let file = scenario_file(&scn, "explore-bad.toml");
    let log = TempFile::empty("explore-cx.robolog");
    let out = launch([
        OsString::from("explore"),
        file.0.clone().into(),
        "--no-reduction".into(),
        "--counterexample".into(),
        log.0.clone().into(),
    ]);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("VIOLATED"), "{text}");
    assert!(text.contains("counterexample (lasso"), "{text}");
    let replayed = launch_ok([OsString::from("replay"), log.0.clone().into()]);
    let said = String::from_utf8_lossy(&replayed.stdout);
    assert!(said.contains("two-teams"), "{said}");
    let html = TempFile::empty("explore-cx.html");
    launch_ok([
        OsString::from("render"),
        log.0.clone().into(),
        "--out".into(),
        html.0.clone().into(),
    ]);
    let page = std::fs::read_to_string(&html.0).unwrap();
    assert!(page.contains("<svg") || page.contains("<html"), "no player");
}

#[test]
fn without_a_name_the_counterexample_never_replaces_a_file() {
    let mut scn = two_teams(7, 2, 71);
    scn.params
        .insert("planted_defect".into(), "several-line-movers".into());
    let file = scenario_file(&scn, "explore-movers.toml");
    let dir = std::env::temp_dir().join(format!("robots-explore-cwd-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir(&dir).unwrap();
    let users = dir.join("counterexample-1.robolog");
    std::fs::write(&users, b"the user's own file").unwrap();
    let out = Command::new(bin_dir().join("launch"))
        .args([OsString::from("explore"), file.0.clone().into()])
        .current_dir(&dir)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    assert_eq!(std::fs::read(&users).unwrap(), b"the user's own file");
    let written = dir.join("counterexample-2.robolog");
    assert!(written.exists(), "{}", String::from_utf8_lossy(&out.stdout));
    launch_ok([OsString::from("replay"), written.into()]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn every_start_of_a_family_is_explored_and_the_sweep_resumes() {
    let rows = TempFile::empty("explore-rows.csv");
    let args = |threads: &str| -> Vec<OsString> {
        [
            "explore",
            "--all-starts",
            "--robots",
            "5",
            "--param",
            "apf=2",
            "--box",
            "3",
            "--threads",
            threads,
            "--json",
            "--out",
        ]
        .iter()
        .map(OsString::from)
        .chain([rows.0.clone().into()])
        .collect()
    };
    let first = json(&launch_ok(args("2")));
    let starts = first["starts"].as_u64().unwrap();
    assert!(starts > 10, "{first}");
    assert_eq!(first["explored_now"].as_u64(), Some(starts));
    assert_eq!(first["violated"], 0);
    let text = std::fs::read_to_string(&rows.0).unwrap();
    assert_eq!(
        text.lines().count() as u64,
        starts + 1,
        "a header and a row per start"
    );
    // Cut the last row short, as a crash would: the resumed sweep redoes only that start.
    let cut = text.len() - 5;
    std::fs::write(&rows.0, &text.as_bytes()[..cut]).unwrap();
    let again = json(&launch_ok(args("1")));
    assert_eq!(again["explored_now"], 1, "{again}");
    assert_eq!(again["from_before"].as_u64(), Some(starts - 1));
    let resumed = std::fs::read_to_string(&rows.0).unwrap();
    assert_eq!(resumed.lines().count(), text.lines().count());
}

#[test]
fn the_reference_engine_finds_the_same_states() {
    let out = launch_ok(["bench", "--explore", "--quick", "--json"]);
    let v = json(&out);
    let reference = v["reference"].as_array().unwrap();
    assert_eq!(reference.len(), 2, "{v}");
    assert_eq!(reference[0]["states"], reference[1]["states"], "{v}");
    for row in v["rows"].as_array().unwrap() {
        assert_eq!(row["violated"], 0, "{row}");
        assert_eq!(row["incomplete"], 0, "{row}");
    }
}

#[test]
fn bad_input_is_refused_with_exit_2() {
    let ok = scenario_file(&two_teams(5, 2, 4), "explore-limits.toml");
    // Two gather robots: the algorithm's precondition refuses the start.
    let refused = TempFile::with(
        "explore-refused.toml",
        br#"seed = 1
[algorithm]
name = "two-teams"
pattern = [[0, 1], [1, 3]]
[[robots]]
at = [3, 0]
team = "apf"
[[robots]]
at = [3, 3]
team = "apf"
[[robots]]
at = [0, 1]
team = "gather"
[[robots]]
at = [4, 2]
team = "gather"
"#,
    );
    // A model the algorithm cannot run under (it needs multiplicity detection).
    let mut blind = two_teams(5, 2, 4);
    blind.model.multiplicity = algorithm::Multiplicity::None;
    let blind = scenario_file(&blind, "explore-blind.toml");
    let cases: Vec<(Vec<OsString>, &str)> = vec![
        (vec![refused.0.clone().into()], "explore-refused.toml"),
        (vec![blind.0.clone().into()], "multiplicity"),
        (
            vec![ok.0.clone().into(), "--max-states".into(), "0".into()],
            "--max-states",
        ),
        (
            vec![ok.0.clone().into(), "--box-limit".into(), "0".into()],
            "--box-limit",
        ),
        (
            vec!["--all-starts".into(), "--robots".into(), "5".into()],
            "--out",
        ),
    ];
    for (args, needle) in cases {
        let mut all = vec![OsString::from("explore")];
        all.extend(args);
        let out = launch(&all);
        assert_eq!(out.status.code(), Some(2), "{all:?}: {}", stderr(&out));
        assert!(stderr(&out).contains(needle), "{all:?}: {}", stderr(&out));
    }
    // A results file that is not an explorer's: left untouched, exit 2.
    let foreign = TempFile::with("explore-foreign.csv", b"key,value\n1,2\n");
    let out = launch(five_robot_family("3", &foreign.0));
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert_eq!(std::fs::read(&foreign.0).unwrap(), b"key,value\n1,2\n");
}

/// `explore --all-starts` of the five-robot two-team family with two APF robots in a
/// `side` × `side` box, its rows into `out`.
fn five_robot_family(side: &str, out: &std::path::Path) -> Vec<OsString> {
    [
        "explore",
        "--all-starts",
        "--robots",
        "5",
        "--param",
        "apf=2",
        "--box",
        side,
        "--out",
    ]
    .iter()
    .map(OsString::from)
    .chain([out.into()])
    .collect()
}

#[test]
fn a_family_too_large_to_enumerate_is_refused_from_its_count_at_once() {
    let rows = TempFile::empty("explore-huge-rows.csv");
    for side in ["1000", "9223372036854775807"] {
        let out = launch(five_robot_family(side, &rows.0));
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "--box {side}: {err}");
        assert!(
            err.contains("placements") || err.contains("not a box"),
            "{err}"
        );
        assert!(!rows.0.exists(), "rows written for a refused family");
    }
}
