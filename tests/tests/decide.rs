//! Robot programs as decision services (`--decide`, docs/wire-abi.md): the Python compass
//! gathering (and its mirror, gather-top-right) gives the Rust robogram's results in `sim`,
//! `batch` and `explore`; so does a second implementation in C; a planted Python bug is found by
//! `explore` and its counterexample replays through the program and renders; a program that
//! crashes, hangs, answers garbage or two decisions for one Look ends the tool with exit 1 and
//! leaves nothing running.

use std::path::{Path, PathBuf};
use swarm_tests::*;

/// The same start with robots that are `command`, solving compass gathering's problem.
fn as_program(start: &toml::Table, command: &[String], name: &str) -> TempFile {
    let mut doc = start.clone();
    let mut algorithm = toml::Table::new();
    algorithm.insert("name".into(), "external".into());
    algorithm.insert("problem".into(), "compass-gathering".into());
    doc.insert("algorithm".into(), toml::Value::Table(algorithm));
    let mut agents = toml::Table::new();
    let cmd = command
        .iter()
        .map(|s| toml::Value::from(s.as_str()))
        .collect();
    agents.insert("command".into(), toml::Value::Array(cmd));
    doc.insert("agents".into(), toml::Value::Table(agents));
    TempFile::with(name, toml::to_string(&doc).unwrap().as_bytes())
}

fn file_of(doc: &toml::Table, name: &str) -> TempFile {
    TempFile::with(name, toml::to_string(doc).unwrap().as_bytes())
}

fn python_module(py: &Path, module: &str) -> Vec<String> {
    vec![py.display().to_string(), "-m".into(), module.into()]
}

fn python_file(py: &Path, file: &str, args: &[&str]) -> Vec<String> {
    let path = workspace_root().join("tests/programs").join(file);
    let mut v = vec![py.display().to_string(), path.display().to_string()];
    v.extend(args.iter().map(|s| s.to_string()));
    v
}

fn json_of(out: &std::process::Output) -> serde_json::Value {
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "{e}: {}\n{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
    })
}

/// An exploration's counts and verdicts (what does not depend on the machine).
fn explored(scn: &Path, extra: &[&str]) -> serde_json::Value {
    let cx = TempFile::empty("decide-cx.robolog");
    let mut args: Vec<std::ffi::OsString> = vec!["explore".into(), scn.into(), "--json".into()];
    args.extend(["--counterexample".into(), cx.0.clone().into_os_string()]);
    args.extend(extra.iter().map(Into::into));
    let r = json_of(&launch(args))["report"].clone();
    serde_json::json!({
        "states": r["states"], "transitions": r["transitions"], "depth": r["depth"],
        "verdicts": r["verdicts"], "complete": r["complete"],
    })
}

/// A run's counts, labels named by index (external robots have generic label names).
fn simulated(scn: &Path) -> serde_json::Value {
    let r = json_of(&launch([
        "sim".as_ref(),
        scn.as_os_str(),
        "--json".as_ref(),
    ]));
    let labels: Vec<u64> = r["moves_by_label"]
        .as_object()
        .map(|m| m.values().filter_map(|v| v.as_u64()).collect())
        .unwrap_or_default();
    serde_json::json!({
        "outcome": r["outcome"], "moves": r["moves"], "activations": r["activations"],
        "epochs": r["epochs"], "stale": r["stale_landings"], "final": r["final"],
        "label_counts": labels.len(),
    })
}

/// Points reflected through the origin: the largest robot becomes the smallest.
fn mirrored(start: &toml::Table) -> toml::Table {
    let mut doc = start.clone();
    for r in doc["robots"].as_array_mut().unwrap() {
        let at = r["at"].as_array().unwrap();
        let (x, y) = (at[0].as_integer().unwrap(), at[1].as_integer().unwrap());
        r.as_table_mut().unwrap().insert(
            "at".into(),
            toml::Value::Array(vec![(-x).into(), (-y).into()]),
        );
    }
    doc
}

#[test]
fn python_compass_gathering_explores_and_runs_as_the_rust_robogram() {
    let Some(py) = python_env() else { return };
    let compass = python_module(&py, "robots_agent.examples.compass_gathering");
    for (n, seed) in [(3, 1), (4, 2), (5, 3)] {
        let start = compass_start(n, seed);
        let rust = file_of(&start, &format!("decide-rust-{n}.toml"));
        let python = as_program(&start, &compass, &format!("decide-py-{n}.toml"));
        for policy in ["async", "ssync", "fsync"] {
            let extra = ["--policy", policy];
            let (a, b) = (explored(&rust.0, &extra), explored(&python.0, &extra));
            assert_eq!(a, b, "{n} robots, {policy}");
            assert!(a["states"].as_u64().unwrap() > 2, "{a}");
        }
        assert_eq!(simulated(&rust.0), simulated(&python.0), "{n} robots");
        // gather-top-right on the mirrored start is compass gathering seen upside down.
        let top_right = python_module(&py, "robots_agent.examples.gather_top_right");
        let mirror = as_program(
            &mirrored(&start),
            &top_right,
            &format!("decide-tr-{n}.toml"),
        );
        assert_eq!(
            explored(&rust.0, &[]),
            explored(&mirror.0, &[]),
            "{n} mirrored"
        );
    }
}

#[test]
fn a_batch_runs_a_python_program_on_the_starts_of_the_rust_algorithm() {
    let Some(py) = python_env() else { return };
    let program = workspace_root().join("python/robots_agent/examples/compass_gathering.py");
    // The sweep's `external:PROGRAM` runs a `.py` file with `python3`: the venv's, first on PATH.
    let sweep = TempFile::with(
        "decide-sweep.toml",
        format!(
            "replicates = 6\nrobots = [4, 6]\npolicy = [\"async\", \"ssync\"]\nalgorithm = \
             [\"compass-gathering\", \"external:{},problem=compass-gathering\"]\n",
            program.display()
        )
        .as_bytes(),
    );
    let rows = TempFile::empty("decide-batch.csv");
    let path = format!(
        "{}:{}",
        py.parent().unwrap().display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let out = std::process::Command::new(bin_dir().join("launch"))
        .args(["batch".as_ref(), sweep.0.as_os_str(), "--json".as_ref()])
        .arg("--out")
        .arg(&rows.0)
        .env("PATH", path)
        .output()
        .unwrap();
    let summary = json_of(&out);
    let groups = summary.as_array().expect("one summary per parameter point");
    let stats = |g: &serde_json::Value| {
        let p = &g["point"];
        serde_json::json!([
            p["robots"],
            p["policy"],
            g["runs"],
            g["success_rate"],
            g["moves_median"],
            g["moves_p90"],
            g["epochs_median"]
        ])
    };
    let (rust, python): (Vec<_>, Vec<_>) = groups
        .iter()
        .partition(|g| g["point"]["algorithm"] == "compass-gathering");
    assert_eq!(rust.len(), 4, "{summary}");
    let rust: Vec<_> = rust.into_iter().map(stats).collect();
    let python: Vec<_> = python.into_iter().map(stats).collect();
    assert_eq!(rust, python);
}

#[test]
fn a_second_language_c_with_libc_only_explores_as_the_rust_robogram() {
    let dir = TempFile::empty("decide-c-build");
    std::fs::create_dir_all(&dir.0).unwrap();
    let exe: PathBuf = dir.0.join("compass_gathering");
    let cc = std::process::Command::new("cc")
        .args(["-O2", "-Wall", "-Werror", "-o"])
        .arg(&exe)
        .arg(workspace_root().join("c/compass_gathering.c"))
        .status()
        .expect("a C compiler (cc)");
    assert!(cc.success());
    let start = compass_start(5, 7);
    let rust = file_of(&start, "decide-c-rust.toml");
    let c = as_program(&start, &[exe.display().to_string()], "decide-c.toml");
    assert_eq!(explored(&rust.0, &[]), explored(&c.0, &[]));
    assert_eq!(simulated(&rust.0), simulated(&c.0));
    let _ = std::fs::remove_dir_all(&dir.0);
}

/// Robots of the program `command` on a 3-robot start of the APF problem (no two robots on
/// one vertex), with a compass.
fn apf_start(command: &[String], seed: u64) -> TempFile {
    let out = launch_ok([
        "gen",
        "--algorithm",
        "external",
        "--problem",
        "bose-apf",
        "--robots",
        "3",
        "--seed",
        &seed.to_string(),
        "--agent",
        &command.join(" "),
    ]);
    let mut doc: toml::Table = toml::from_str(&String::from_utf8_lossy(&out.stdout)).unwrap();
    doc["model"]
        .as_table_mut()
        .unwrap()
        .insert("axes".into(), "compass".into());
    file_of(&doc, &format!("decide-apf-{seed}.toml"))
}

#[test]
fn a_planted_python_bug_is_found_and_its_counterexample_replays_through_the_program() {
    let Some(py) = python_env() else { return };
    let command = python_file(&py, "step_next_to_the_smallest.py", &[]);
    let scn = apf_start(&command, 1);
    // Random schedules miss it: two robots must Look before either steps.
    for seed in 0..8 {
        let mut doc: toml::Table =
            toml::from_str(&std::fs::read_to_string(&scn.0).unwrap()).unwrap();
        doc.insert("seed".into(), seed.into());
        let one = file_of(&doc, "decide-apf-seed.toml");
        let r = json_of(&launch([
            "sim".as_ref(),
            one.0.as_os_str(),
            "--json".as_ref(),
        ]));
        assert_eq!(r["collisions"], 0, "seed {seed}: {r}");
    }
    let explore = |extra: &[&str]| {
        let cx = TempFile::empty("decide-bug.robolog");
        let mut args: Vec<std::ffi::OsString> = vec!["explore".into(), scn.0.clone().into()];
        args.extend(["--counterexample".into(), cx.0.clone().into_os_string()]);
        args.extend(extra.iter().map(Into::into));
        let out = launch(args);
        (out, cx)
    };
    // One robot at a time, it never collides (nor forms the pattern: the rule only gathers
    // next to the smallest robot); under ASYNC some schedule collides.
    let (out, _) = explore(&["--policy", "sequential"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("no collision                           holds"),
        "{text}"
    );
    let (out, cx) = explore(&[]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{text}");
    assert!(
        text.contains("no collision                           VIOLATED"),
        "{text}"
    );
    assert!(text.contains("counterexample (path, 16 steps)"), "{text}");
    // The log's scenario names the program: replay asks it again for every recorded Look.
    let out = launch(["replay".as_ref(), cx.0.as_os_str()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("replay agrees"));
    let svg = TempFile::empty("decide-bug.svg");
    launch_ok([
        "render".as_ref(),
        cx.0.as_os_str(),
        "--svg".as_ref(),
        svg.0.as_os_str(),
    ]);
    assert!(std::fs::read_to_string(&svg.0).unwrap().contains("<svg"));
}

#[test]
fn a_program_that_crashes_hangs_answers_garbage_or_is_no_function_ends_the_tool_with_exit_1() {
    let Some(py) = python_env() else { return };
    let start = compass_start(4, 3);
    for (mode, says) in [
        ("crash", "ended (exit status: 3) while deciding the Look ["),
        ("garbage", "answered garbage while deciding the Look ["),
        ("flip", "is not a function: it decided"),
        (
            "hang",
            "did not answer within 10 s while deciding the Look [",
        ),
    ] {
        let command = python_file(&py, "faulty_decider.py", &[mode]);
        let scn = as_program(&start, &command, &format!("decide-{mode}.toml"));
        // A short run asks few Looks twice (one cached answer in 64 is asked again): only the
        // exploration is sure to ask the flipped Look again.
        let tools: &[&str] = if mode == "flip" {
            &["explore"]
        } else {
            &["explore", "sim"]
        };
        for &tool in tools {
            let cx = TempFile::empty("decide-fault.robolog");
            let mut args = vec![tool.as_ref(), scn.0.as_os_str()];
            if tool == "explore" {
                args.extend(["--counterexample".as_ref(), cx.0.as_os_str()]);
            }
            let out = launch(args);
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(1), "{mode} {tool}: {err}");
            assert!(err.contains(says), "{mode} {tool}: {err}");
            let left = std::process::Command::new("pgrep")
                .args(["-f", &format!("faulty_decider.py {mode}")])
                .output()
                .unwrap();
            assert!(
                String::from_utf8_lossy(&left.stdout).trim().is_empty(),
                "{mode} {tool}: a program is left running"
            );
        }
    }
}

/// The rows of `launch explore TEMPLATE --all-starts --box 3` without the machine's seconds.
fn family_rows(template: &Path) -> Vec<String> {
    let rows = TempFile::empty("decide-family.csv");
    let out = launch([
        "explore".as_ref(),
        template.as_os_str(),
        "--all-starts".as_ref(),
        "--box".as_ref(),
        "3".as_ref(),
        "--out".as_ref(),
        rows.0.as_os_str(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&rows.0).unwrap();
    let mut v: Vec<String> = text
        .lines()
        .skip(1)
        .map(|l| {
            // family,start,robots,semantics,states,transitions,depth,seconds,...: drop the
            // family's identity (it names the algorithm) and the seconds.
            let cells: Vec<&str> = l.split(',').collect();
            let n = cells.len();
            let mut kept: Vec<&str> = cells[1..n - 5].to_vec();
            kept.extend(&cells[n - 4..]);
            kept.join(",")
        })
        .collect();
    v.sort();
    v
}

#[test]
fn every_start_of_a_family_explores_through_one_shared_python_service_as_in_rust() {
    let Some(py) = python_env() else { return };
    let start = compass_start(4, 0);
    let rust = file_of(&start, "decide-family-rust.toml");
    let compass = python_module(&py, "robots_agent.examples.compass_gathering");
    let python = as_program(&start, &compass, "decide-family-py.toml");
    let (a, b) = (family_rows(&rust.0), family_rows(&python.0));
    assert!(a.len() > 20, "{}", a.len());
    assert_eq!(a, b);
}
