//! Bad input through the command line: every case ends at once with exit 2 and a message that
//! names the problem once, writes nothing half-way and hangs on nothing (FIFOs, folders, huge
//! counts, extreme coordinates, crafted run logs).

use std::ffi::OsString;
use std::time::{Duration, Instant};
use swarm_tests::*;

/// `launch ARGS` must exit 2 within a few seconds; its standard error.
fn refused<I, S>(args: I) -> String
where
    I: IntoIterator<Item = S>,
    S: AsRef<std::ffi::OsStr>,
{
    let t = Instant::now();
    let out = launch(args);
    assert!(
        t.elapsed() < Duration::from_secs(20),
        "it took {:?}",
        t.elapsed()
    );
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "{err}");
    err
}

fn fifo(name: &str) -> TempFile {
    let f = TempFile::empty(name);
    let c = std::ffi::CString::new(f.0.to_str().unwrap()).unwrap();
    // SAFETY: a valid path; creates a FIFO.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    f
}

#[test]
fn a_fifo_as_input_is_refused_at_once_by_every_command() {
    let f = fifo("input-fifo");
    for cmd in ["sim", "replay", "render"] {
        let mut args: Vec<OsString> = vec![cmd.into(), f.0.clone().into()];
        if cmd == "render" {
            args.extend(["--svg".into(), "/tmp/never-written.svg".into()]);
        }
        let err = refused(&args);
        assert!(err.contains("not a regular file"), "{cmd}: {err}");
    }
    let out = TempFile::empty("fifo-plots");
    let err = refused([
        OsString::from("plot"),
        f.0.clone().into(),
        "--out".into(),
        out.0.clone().into(),
    ]);
    assert!(err.contains("not a regular file"), "{err}");
    let sweep = TempFile::with(
        "fifo-sweep.toml",
        b"replicates = 1\nrobots = [8]\napf = [2]\n",
    );
    let err = refused([
        OsString::from("batch"),
        sweep.0.clone().into(),
        "--out".into(),
        f.0.clone().into(),
    ]);
    assert!(err.contains("not a regular file"), "{err}");
}

#[test]
fn huge_counts_and_extreme_coordinates_are_refused() {
    let err = refused(["gen", "--robots", "18446744073709551615", "--apf", "3"]);
    assert!(err.contains("at most"), "{err}");
    let sweep = TempFile::with(
        "huge-sweep.toml",
        b"replicates = 1000000000\nrobots = [8]\napf = [2]\n",
    );
    let out = TempFile::empty("huge.csv");
    let err = refused([
        OsString::from("batch"),
        sweep.0.clone().into(),
        "--out".into(),
        out.0.clone().into(),
    ]);
    assert!(err.contains("more than"), "{err}");
    assert!(!out.0.exists());
    // A start at -2^63, and a teleport far off the grid.
    let mut file = two_teams(8, 2, 1).to_file();
    file.robots[0].at = scenario::At::Point([i64::MIN, 0]);
    let t = TempFile::with("extreme.toml", toml::to_string(&file).unwrap().as_bytes());
    let err = refused([OsString::from("sim"), t.0.clone().into()]);
    assert!(
        err.contains("robots[0].at") && err.contains("out of range"),
        "{err}"
    );
    let t = scenario_file(&two_teams(8, 2, 1), "teleport.toml");
    let err = refused([
        OsString::from("run"),
        t.0.clone().into(),
        "--fault".into(),
        "teleport:target=1:at_ms=1:to=-9223372036854775808,0".into(),
    ]);
    assert!(err.contains("to") && err.contains("out of range"), "{err}");
}

#[test]
fn a_run_log_is_validated_like_a_scenario_file() {
    // A run log whose scenario has more robots than teams, or a robot out of range: refused.
    let scn = two_teams(8, 2, 4);
    let r = sim::run_in_process(
        &scn,
        &sim::SimOptions {
            record_log: true,
            ..Default::default()
        },
    )
    .unwrap();
    let mut log = r.log.unwrap();
    let mut file = scn.to_file();
    file.robots[3].keys.clear();
    log.scenario = toml::to_string(&file).unwrap();
    let f = TempFile::empty("crafted.log");
    model::runlog::write_run_log(&f.0, &log).unwrap();
    let err = refused([OsString::from("replay"), f.0.clone().into()]);
    assert!(err.contains("robots[3].team"), "{err}");
    let svg = TempFile::empty("crafted.svg");
    let err = refused([
        OsString::from("render"),
        f.0.clone().into(),
        "--svg".into(),
        svg.0.clone().into(),
    ]);
    assert!(err.contains("robots[3].team"), "{err}");
    assert!(!svg.0.exists());
}

#[test]
fn outputs_onto_folders_and_files_are_refused_and_leave_nothing_behind() {
    let scn = scenario(8, 2, 6);
    let log = TempFile::empty("out-dir.log");
    launch_ok([
        OsString::from("sim"),
        scn.0.clone().into(),
        "--log".into(),
        log.0.clone().into(),
    ]);
    let dir = TempFile::empty("an-svg-folder");
    std::fs::create_dir(&dir.0).unwrap();
    refused([
        OsString::from("render"),
        log.0.clone().into(),
        "--svg".into(),
        dir.0.clone().into(),
    ]);
    let parent = dir.0.parent().unwrap();
    let leftovers: Vec<String> = std::fs::read_dir(parent)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("an-svg-folder") && n.contains("partial"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    std::fs::remove_dir(&dir.0).unwrap();
    // `plot --out` onto an existing file.
    let sweep = TempFile::with(
        "plot-sweep.toml",
        b"replicates = 1\nrobots = [8]\napf = [2]\n",
    );
    let results = TempFile::empty("plot-results.csv");
    launch_ok([
        OsString::from("batch"),
        sweep.0.clone().into(),
        "--out".into(),
        results.0.clone().into(),
    ]);
    let file = TempFile::with("plot-onto-a-file", b"keep");
    let err = refused([
        OsString::from("plot"),
        results.0.clone().into(),
        "--out".into(),
        file.0.clone().into(),
    ]);
    assert!(err.contains("folder"), "{err}");
    assert_eq!(std::fs::read(&file.0).unwrap(), b"keep");
    // `batch --out` onto a folder.
    let dir = TempFile::empty("batch-folder");
    std::fs::create_dir(&dir.0).unwrap();
    refused([
        OsString::from("batch"),
        sweep.0.clone().into(),
        "--out".into(),
        dir.0.clone().into(),
    ]);
    std::fs::remove_dir(&dir.0).unwrap();
}

#[test]
fn an_error_names_its_cause_once() {
    let err = refused(["sim", "/nonexistent/scenario.toml"]);
    assert_eq!(err.matches("No such file").count(), 1, "{err}");
    let err = refused(["replay", "/nonexistent/run.log"]);
    assert_eq!(err.matches("No such file").count(), 1, "{err}");
}
