//! Fuzz targets for every file format (scenario TOML, graph TOML, schedule script CSV, sweep
//! TOML, run log, Chrome trace JSON, batch results CSV, journal): valid files mutated by a seeded byte mutator. In the library,
//! no input may panic; through the command line, every mutated file must end with exit 0, 1 or
//! 2 (never a panic or a signal) under a memory limit. `FUZZ_CASES` raises the counts.

use proptest::prelude::*;
use std::ffi::OsString;
use std::os::unix::process::CommandExt;
use swarm_tests::fuzz::{apply, cases, Edit};
use swarm_tests::*;

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(at, bit)| Edit::Flip { at, bit }),
        (any::<usize>(), any::<u8>()).prop_map(|(at, byte)| Edit::Insert { at, byte }),
        (any::<usize>(), any::<usize>()).prop_map(|(at, len)| Edit::Delete { at, len }),
        any::<usize>().prop_map(|at| Edit::Truncate { at }),
        (any::<usize>(), any::<usize>()).prop_map(|(at, len)| Edit::Duplicate { at, len }),
        (any::<usize>(), any::<u8>()).prop_map(|(at, which)| Edit::Extreme { at, which }),
    ]
}

fn edits() -> impl Strategy<Value = Vec<Edit>> {
    proptest::collection::vec(edit(), 1..6)
}

/// The seed files: one valid file of each format, made by real runs.
struct Seeds {
    scenario: Vec<u8>,
    /// A scenario in another space (a ring of luminous robots with towers).
    ring_scenario: Vec<u8>,
    /// A graph file (the 8-node tree of `scenarios/graph/`), and a scenario with one inline.
    graph: Vec<u8>,
    graph_scenario: Vec<u8>,
    sweep: Vec<u8>,
    run_log: Vec<u8>,
    trace: Vec<u8>,
    results: Vec<u8>,
    journal: Vec<u8>,
}

fn seeds() -> &'static Seeds {
    static SEEDS: std::sync::OnceLock<Seeds> = std::sync::OnceLock::new();
    SEEDS.get_or_init(|| {
        let mut scn = two_teams(8, 2, 3);
        scn.faults = vec![scenario::faults::validate(
            &scenario::faults::parse_cli("teleport:target=1:at_ms=5:to=3,4").unwrap(),
            8,
        )
        .unwrap()];
        let scenario = scn.to_toml().into_bytes();
        let log = TempFile::empty("fuzz-seed.log");
        let r = sim::run_in_process(
            &scn,
            &sim::SimOptions {
                record_log: true,
                ..Default::default()
            },
        )
        .unwrap();
        model::runlog::write_run_log(&log.0, r.log.as_ref().unwrap()).unwrap();
        let run_log = std::fs::read(&log.0).unwrap();
        let journal_file = TempFile::empty("fuzz-seed.journal");
        let mut j = model::journal::JournalWriter::open(&journal_file.0).unwrap();
        for e in &r.log.as_ref().unwrap().events {
            j.append(e).unwrap();
        }
        j.flush().unwrap();
        drop(j);
        let journal = std::fs::read(&journal_file.0).unwrap();
        let sweep =
            b"base_seed = 1\nreplicates = 1\nrobots = [8]\napf = [2]\nmax_activations = 5000\n"
                .to_vec();
        let sweep_file = TempFile::with("fuzz-seed-sweep.toml", &sweep);
        let results_file = TempFile::empty("fuzz-seed.csv");
        launch_ok([
            OsString::from("batch"),
            sweep_file.0.clone().into(),
            "--out".into(),
            results_file.0.clone().into(),
        ]);
        let results = std::fs::read(&results_file.0).unwrap();
        let scn_file = scenario_file(&two_teams(6, 2, 1), "fuzz-seed-run.toml");
        let trace_file = TempFile::empty("fuzz-seed-trace.json");
        launch_ok([
            OsString::from("run"),
            scn_file.0.clone().into(),
            "--trace".into(),
            trace_file.0.clone().into(),
        ]);
        let trace = std::fs::read(&trace_file.0).unwrap();
        let ring_scenario =
            b"seed = 2\n[algorithm]\nname = \"ring-gathering-luminous-async\"\n[model]\n\
            space = { ring = 9 }\nmultiplicity = \"none\"\nvisibility = 1\ncolors = 3\n\
            [[robots]]\nat = 0\n[[robots]]\nat = 1\n[[robots]]\nat = 1\n[[robots]]\nat = 2\n"
                .to_vec();
        let graph = b"[[node]]\nname = \"root\"\nneighbours = [\"a\", \"b\", \"c\"]\n\
            [[node]]\nname = \"a\"\nneighbours = [\"root\", \"a1\"]\n\
            [[node]]\nname = \"a1\"\nneighbours = [\"a\"]\n\
            [[node]]\nname = \"b\"\nneighbours = [\"root\"]\n\
            [[node]]\nname = \"c\"\nneighbours = [\"root\"]\n"
            .to_vec();
        let graph_scenario = launch_ok([
            "gen",
            "--algorithm",
            "graph-center-gathering",
            "--robots",
            "4",
        ])
        .stdout;
        Seeds {
            scenario,
            ring_scenario,
            graph,
            graph_scenario,
            sweep,
            run_log,
            trace,
            results,
            journal,
        }
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), ..ProptestConfig::default() })]

    #[test]
    fn scenario_files_never_panic(e in edits()) {
        let bytes = apply(&seeds().scenario, &e);
        let text = String::from_utf8_lossy(&bytes);
        if let Ok(scn) = scenario::Scenario::from_toml(&text, std::path::Path::new("fuzz")) {
            // A scenario that validates must also run: briefly.
            let mut scn = scn;
            scn.max_activations = Some(2000);
            let _ = sim::run_in_process(&scn, &sim::SimOptions::default());
        }
    }

    #[test]
    fn scenario_files_in_other_spaces_never_panic(e in edits()) {
        let bytes = apply(&seeds().ring_scenario, &e);
        let text = String::from_utf8_lossy(&bytes);
        if let Ok(mut scn) = scenario::Scenario::from_toml(&text, std::path::Path::new("fuzz")) {
            scn.max_activations = Some(2000);
            let _ = sim::run_in_process(&scn, &sim::SimOptions::default());
        }
    }

    #[test]
    fn graph_files_never_panic(e in edits()) {
        let graph = TempFile::with("fuzz-graph.toml", &apply(&seeds().graph, &e));
        let name = graph.0.file_name().unwrap().to_string_lossy().into_owned();
        let text = format!(
            "[algorithm]\nname = \"graph-center-gathering\"\n[model]\nspace = {{ graph = {name:?} }}\n\
             [[robots]]\nat = \"a1\"\n[[robots]]\nat = \"c\"\n"
        );
        let origin = graph.0.with_file_name("fuzz-graph-scenario.toml");
        if let Ok(mut scn) = scenario::Scenario::from_toml(&text, &origin) {
            scn.max_activations = Some(2000);
            let _ = sim::run_in_process(&scn, &sim::SimOptions::default());
        }
    }

    #[test]
    fn scenario_files_with_a_graph_inline_never_panic(e in edits()) {
        let bytes = apply(&seeds().graph_scenario, &e);
        let text = String::from_utf8_lossy(&bytes);
        if let Ok(mut scn) = scenario::Scenario::from_toml(&text, std::path::Path::new("fuzz")) {
            scn.max_activations = Some(2000);
            let _ = sim::run_in_process(&scn, &sim::SimOptions::default());
        }
    }

    #[test]
    fn schedule_scripts_never_panic(e in edits()) {
        let seed = b"event,robots,frames\nlook,0,0\nlook,1,0\nland,1\ncrash,0\nlook,2,0\nland,2\n";
        let bytes = apply(seed, &e);
        if let Ok(steps) = scenario::script::parse_csv(&String::from_utf8_lossy(&bytes)) {
            let mut scn: scenario::Scenario = scenario::Scenario::from_toml(
                "[algorithm]\nname = \"compass-gathering\"\n[model]\naxes = \"compass\"\n\
                 [[robots]]\nat = [0, 0]\n[[robots]]\nat = [2, 0]\n[[robots]]\nat = [0, 3]\n",
                std::path::Path::new("fuzz"),
            )
            .unwrap();
            if model::check_script(&steps, 3, scn.model.frames(), false).is_ok() {
                scn.policy = model::Policy::Script;
                scn.script = steps;
                let _ = sim::run_in_process(&scn, &sim::SimOptions::default());
            }
        }
    }

    #[test]
    fn sweep_files_never_panic(e in edits()) {
        let bytes = apply(&seeds().sweep, &e);
        let _ = scenario::sweep::Sweep::from_toml(&String::from_utf8_lossy(&bytes), std::path::Path::new("fuzz"));
    }

    #[test]
    fn run_logs_never_panic(e in edits()) {
        let bytes = apply(&seeds().run_log, &e);
        let f = TempFile::with("fuzz.log", &bytes);
        if let Ok(log) = model::runlog::read_run_log(&f.0) {
            let _ = sim::replay(&log);
            let _ = sim::frames::run_frames(&log);
        }
    }

    #[test]
    fn traces_never_panic(e in edits()) {
        let bytes = apply(&seeds().trace, &e);
        let _ = viz::plot::trace_stages(&String::from_utf8_lossy(&bytes));
    }

    #[test]
    fn results_files_never_panic(e in edits()) {
        let bytes = apply(&seeds().results, &e);
        if let Ok((rows, _)) = scenario::results::parse_rows(&bytes) {
            let _ = launch::batch::summarize(&rows);
        }
    }

    #[test]
    fn journals_never_panic(e in edits()) {
        let bytes = apply(&seeds().journal, &e);
        let f = TempFile::with("fuzz.journal", &bytes);
        if let Ok(j) = model::journal::read_journal(&f.0) {
            let scn = two_teams(8, 2, 3);
            let prepared = scn.prepare().unwrap();
            let _ = model::journal::rebuild(scn.world(&prepared).unwrap(), &j.events);
        }
    }
}

/// The most memory a command may take while reading a mutated file.
const MEMORY_LIMIT: u64 = 2 << 30;

/// Runs `launch ARGS` under the memory limit; its exit code (a signal or panic fails).
fn exit_code(args: &[OsString]) -> i32 {
    let mut cmd = std::process::Command::new(bin_dir().join("launch"));
    cmd.args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null());
    // SAFETY: setrlimit in the child before exec, on a valid rlimit.
    unsafe {
        cmd.pre_exec(|| {
            let lim = libc::rlimit {
                rlim_cur: MEMORY_LIMIT,
                rlim_max: MEMORY_LIMIT,
            };
            libc::setrlimit(libc::RLIMIT_AS, &lim);
            Ok(())
        });
    }
    let status = cmd.status().unwrap();
    status
        .code()
        .unwrap_or_else(|| panic!("`launch {args:?}` was killed by a signal: {status}"))
}

#[test]
fn the_command_line_ends_every_mutated_file_with_0_1_or_2() {
    use proptest::strategy::ValueTree;
    use proptest::test_runner::TestRunner;
    let mut runner = TestRunner::deterministic();
    let per_format = (cases() / 16).max(8);
    let s = seeds();
    let formats: [(&str, &[u8]); 5] = [
        ("scenario.toml", &s.scenario),
        ("sweep.toml", &s.sweep),
        ("run.log", &s.run_log),
        ("trace.json", &s.trace),
        ("results.csv", &s.results),
    ];
    for (name, seed) in formats {
        for k in 0..per_format {
            let e = edits().new_tree(&mut runner).unwrap().current();
            let f = TempFile::with(name, &apply(seed, &e));
            let out = TempFile::empty(&format!("fuzz-out-{k}"));
            let args: Vec<OsString> = match name {
                "scenario.toml" => vec!["sim".into(), f.0.clone().into()],
                "sweep.toml" => vec![
                    "batch".into(),
                    f.0.clone().into(),
                    "--out".into(),
                    out.0.clone().into(),
                ],
                "run.log" => vec![
                    "render".into(),
                    f.0.clone().into(),
                    "--svg".into(),
                    out.0.clone().into(),
                ],
                "trace.json" => {
                    let results = TempFile::with("fuzz-valid.csv", &s.results);
                    let code = exit_code(&[
                        "plot".into(),
                        results.0.clone().into(),
                        "--out".into(),
                        out.0.clone().into(),
                        "--trace".into(),
                        f.0.clone().into(),
                    ]);
                    let _ = std::fs::remove_dir_all(&out.0);
                    assert!(matches!(code, 0..=2), "plot --trace {e:?}: exit {code}");
                    continue;
                }
                _ => vec![
                    "plot".into(),
                    f.0.clone().into(),
                    "--out".into(),
                    out.0.clone().into(),
                ],
            };
            let code = exit_code(&args);
            let _ = std::fs::remove_dir_all(&out.0);
            assert!(matches!(code, 0..=2), "{name} {e:?}: exit {code}");
        }
    }
}
