//! Helpers shared by the integration tests in `tests/`: building and locating the workspace's
//! executables, generating scenarios, running `launch`, and checking a run left nothing behind.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// The folder with the workspace's executables, built once for this test binary.
pub fn bin_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let exe = std::env::current_exe().expect("test executable path");
        let dir = exe
            .parent()
            .and_then(Path::parent)
            .expect("target profile folder")
            .to_path_buf();
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let profile_release = dir.ends_with("release");
        let mut cmd = Command::new(cargo);
        cmd.args([
            "build",
            "--bins",
            "-p",
            "launch",
            "-p",
            "world-server",
            "-p",
            "scheduler",
            "-p",
            "robot-agent",
        ]);
        if profile_release {
            cmd.arg("--release");
        }
        let status = cmd.status().expect("running cargo build");
        assert!(status.success(), "building the binaries failed");
        dir
    })
}

pub fn scenario(robots: usize, apf: usize, seed: u64) -> TempFile {
    let out = Command::new(bin_dir().join("launch"))
        .args([
            "gen",
            "--robots",
            &robots.to_string(),
            "--apf",
            &apf.to_string(),
            "--seed",
            &seed.to_string(),
        ])
        .output()
        .expect("launch gen");
    assert!(out.status.success());
    TempFile::with(&format!("scn-{robots}-{seed}.toml"), &out.stdout)
}

/// A file in the temp folder, removed on drop.
pub mod netns;

pub mod tempfile_path {
    use std::path::PathBuf;
    use std::sync::atomic::{AtomicU64, Ordering};
    pub struct TempFile(pub PathBuf);
    /// Tests of one binary run in parallel: every temp file gets its own number, so that two
    /// tests asking for the same name never share (or delete) each other's file.
    fn unique(name: &str) -> PathBuf {
        static NEXT: AtomicU64 = AtomicU64::new(0);
        let k = NEXT.fetch_add(1, Ordering::Relaxed);
        std::env::temp_dir().join(format!("robots-test-{}-{k}-{name}", std::process::id()))
    }
    impl TempFile {
        pub fn with(name: &str, bytes: &[u8]) -> TempFile {
            let p = unique(name);
            std::fs::write(&p, bytes).expect("writing a temp file");
            TempFile(p)
        }
        pub fn empty(name: &str) -> TempFile {
            TempFile(unique(name))
        }
    }
    impl Drop for TempFile {
        fn drop(&mut self) {
            let _ = std::fs::remove_file(&self.0);
        }
    }
}

pub fn run(scn: &Path, log: Option<&Path>) -> serde_json::Value {
    let mut args: Vec<std::ffi::OsString> = Vec::new();
    if let Some(l) = log {
        args.push("--log".into());
        args.push(l.into());
    }
    run_with(scn, &args)
}

/// `launch run SCN --json ARGS...`; asserts it succeeded and returns the JSON report.
pub fn run_with(scn: &Path, args: &[std::ffi::OsString]) -> serde_json::Value {
    let mut cmd = Command::new(bin_dir().join("launch"));
    cmd.arg("run").arg(scn).arg("--json").args(args);
    let out = cmd.output().expect("launch run");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "launch run failed: {stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_str(stdout.trim()).expect("one JSON report")
}

pub fn check_run(report: &serde_json::Value, robots: usize) {
    assert_eq!(report["success"], true, "{report}");
    assert_eq!(report["outcome"], "success");
    assert_eq!(report["collisions"], 0);
    assert_eq!(report["runtime"], "multi-process");
    let p = &report["processes"];
    let mut pids: Vec<u64> = p["agent_pids"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    pids.push(p["world_server_pid"].as_u64().unwrap());
    pids.push(p["scheduler_pid"].as_u64().unwrap());
    pids.sort_unstable();
    pids.dedup();
    assert_eq!(
        pids.len(),
        robots + 2,
        "one distinct OS process per robot, plus world and scheduler"
    );
    assert!(pids.iter().all(|&p| p > 0));
    // No process of the run is taken for an intruder.
    assert!(
        report["integrity"].get("foreign_processes").is_none(),
        "{report}"
    );
    let id = p["run_id"].as_str().unwrap();
    let leftovers: Vec<String> = std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(&format!("r{id}_")) || n.starts_with(&format!("robots-run-{id}")))
        .collect();
    assert!(
        leftovers.is_empty(),
        "shared memory left behind: {leftovers:?}"
    );
}

/// `/dev/shm` entries of runs started by the launcher with this pid.
pub fn domain_entries_of(launcher: u32) -> Vec<String> {
    std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| {
            n.starts_with(&format!("r{launcher}x"))
                || n.starts_with(&format!("robots-run-{launcher}x"))
        })
        .collect()
}

/// Processes (other than the launcher) that belong to the launcher's run.
pub fn run_processes_of(launcher: u32) -> Vec<u32> {
    let needles = [format!("{launcher}x"), format!("robots-run-{launcher}/")];
    std::fs::read_dir("/proc")
        .unwrap()
        .flatten()
        .filter_map(|e| e.file_name().to_string_lossy().parse::<u32>().ok())
        .filter(|&pid| pid != launcher)
        .filter(|pid| {
            let cmd = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
            let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
            needles.iter().any(|n| cmd.contains(n.as_str()))
        })
        .collect()
}

/// Reads a run log and asserts that no cycle landed twice; the steps (moves that were not
/// null) its landings applied, to be compared with the report's moves.
pub fn steps_landed_once(log: &Path) -> u64 {
    let run_log = model::runlog::read_run_log(log).expect("a run log");
    let mut looks = std::collections::HashMap::new();
    let mut landed = std::collections::HashSet::new();
    let mut steps = 0u64;
    for e in &run_log.events {
        match e {
            model::ScheduleEvent::Look {
                cycle, world_move, ..
            } => {
                looks.insert((cycle.robot, cycle.seq), *world_move);
            }
            model::ScheduleEvent::Land { cycles, .. } => {
                for c in cycles {
                    assert!(landed.insert((c.robot, c.seq)), "cycle {c:?} landed twice");
                    steps += u64::from(!looks[&(c.robot, c.seq)].is_stay());
                }
            }
            _ => {}
        }
    }
    steps
}

/// A generated two-team scenario, as a value.
pub fn two_teams(robots: usize, apf: usize, seed: u64) -> scenario::Scenario {
    let spec = scenario::GenSpec::new("two-teams", robots, seed).axis("apf", apf as i64);
    scenario::generate(&spec).expect("a valid generated scenario")
}

/// A scenario value written to a temp file.
pub fn scenario_file(scn: &scenario::Scenario, name: &str) -> TempFile {
    TempFile::with(name, scn.to_toml().as_bytes())
}

/// A run slowed down by long injected delays, so that it is still going when signalled.
pub fn slow_scenario(name: &str) -> TempFile {
    let mut scn = two_teams(16, 5, 9);
    scn.look_delay = model::Delay::Uniform {
        min_us: 20_000,
        max_us: 40_000,
    };
    scenario_file(&scn, name)
}

pub fn wait_until(mut cond: impl FnMut() -> bool, what: &str) {
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(20);
    while !cond() {
        assert!(
            std::time::Instant::now() < deadline,
            "timed out waiting for {what}"
        );
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
}

pub use tempfile_path::TempFile;

/// Whether the tests run in CI (`CI=true`, which `.ci/run` sets): there, a test may never skip.
pub fn in_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| v == "true" || v == "1")
}

/// `launch ARGS...`, its output (whatever the exit status).
pub fn launch<I, S>(args: I) -> std::process::Output
where
    I: IntoIterator<Item = S>,
    S: AsRef<std::ffi::OsStr>,
{
    Command::new(bin_dir().join("launch"))
        .args(args)
        .output()
        .expect("running launch")
}

/// A compass-gathering start of `n` robots: `launch gen --algorithm compass-gathering
/// --robots n --seed seed`, parsed.
pub fn compass_start(n: usize, seed: u64) -> toml::Table {
    let out = launch_ok([
        "gen",
        "--algorithm",
        "compass-gathering",
        "--robots",
        &n.to_string(),
        "--seed",
        &seed.to_string(),
    ]);
    toml::from_str(&String::from_utf8_lossy(&out.stdout)).unwrap_or_else(|e| panic!("{e}"))
}

/// `launch ARGS...`, asserting that it succeeded.
pub fn launch_ok<I, S>(args: I) -> std::process::Output
where
    I: IntoIterator<Item = S>,
    S: AsRef<std::ffi::OsStr>,
{
    let out = launch(args);
    assert!(
        out.status.success(),
        "launch failed: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// A byte mutator for the file-format fuzz targets: flips, insertions, deletions, truncation,
/// duplicated spans and numbers replaced by extremes, driven by proptest's seeded choices.
pub mod fuzz {
    /// One mutation step, chosen by the numbers a proptest strategy draws.
    #[derive(Clone, Debug)]
    pub enum Edit {
        Flip {
            at: usize,
            bit: u8,
        },
        Insert {
            at: usize,
            byte: u8,
        },
        Delete {
            at: usize,
            len: usize,
        },
        Truncate {
            at: usize,
        },
        Duplicate {
            at: usize,
            len: usize,
        },
        /// Replace the digit run at (or after) `at` with an extreme number.
        Extreme {
            at: usize,
            which: u8,
        },
    }

    const EXTREMES: [&str; 8] = [
        "-9223372036854775808",
        "9223372036854775807",
        "18446744073709551615",
        "0",
        "-1",
        "1e308",
        "4294967296",
        "999999999999",
    ];

    fn pos(at: usize, len: usize) -> usize {
        if len == 0 {
            0
        } else {
            at % len
        }
    }

    pub fn apply(bytes: &[u8], edits: &[Edit]) -> Vec<u8> {
        let mut b = bytes.to_vec();
        for e in edits {
            let n = b.len();
            match *e {
                Edit::Flip { at, bit } if n > 0 => b[pos(at, n)] ^= 1 << (bit % 8),
                Edit::Insert { at, byte } => b.insert(pos(at, n + 1), byte),
                Edit::Delete { at, len } if n > 0 => {
                    let s = pos(at, n);
                    let end = (s + len % 64).min(n);
                    b.drain(s..end);
                }
                Edit::Truncate { at } => b.truncate(pos(at, n + 1)),
                Edit::Duplicate { at, len } if n > 0 => {
                    let s = pos(at, n);
                    let end = (s + len % 256).min(n);
                    let span = b[s..end].to_vec();
                    b.splice(s..s, span);
                }
                Edit::Extreme { at, which } if n > 0 => {
                    let s = pos(at, n);
                    if let Some(d) = b[s..].iter().position(|c| c.is_ascii_digit()) {
                        let start = s + d;
                        let len = b[start..].iter().take_while(|c| c.is_ascii_digit()).count();
                        let x = EXTREMES[which as usize % EXTREMES.len()].as_bytes();
                        b.splice(start..start + len, x.iter().copied());
                    }
                }
                _ => {}
            }
        }
        b
    }

    /// How many cases each fuzz target runs (`FUZZ_CASES` raises it).
    pub fn cases() -> u32 {
        std::env::var("FUZZ_CASES")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(256)
    }
}

/// The workspace's root folder.
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the tests crate lies in the workspace")
        .to_path_buf()
}

/// The Python interpreter of the robots' virtual environment (`target/python-venv`, with
/// `iceoryx2==0.10.0` and the `python/` package), made here when it is missing (`.ci/run` makes
/// it first). `ROBOTS_PYTHON` names another. `None` only off CI on a machine without Python,
/// which the test says; in CI a missing environment fails the test.
pub fn python_env() -> Option<PathBuf> {
    static PY: OnceLock<Option<PathBuf>> = OnceLock::new();
    PY.get_or_init(|| {
        if let Some(p) = std::env::var_os("ROBOTS_PYTHON") {
            return Some(PathBuf::from(p));
        }
        let venv = workspace_root().join("target/python-venv");
        let python = venv.join("bin/python");
        let ready = |py: &Path| {
            Command::new(py)
                .args(["-c", "import iceoryx2, robots_agent, pytest"])
                .status()
                .is_ok_and(|s| s.success())
        };
        if python.exists() && ready(&python) {
            return Some(python);
        }
        let made = Command::new("python3")
            .arg("-m")
            .arg("venv")
            .arg(&venv)
            .status()
            .is_ok_and(|s| s.success())
            && Command::new(&python)
                .args([
                    "-m",
                    "pip",
                    "install",
                    "-q",
                    "iceoryx2==0.10.0",
                    "pytest",
                    "-e",
                ])
                .arg(workspace_root().join("python"))
                .status()
                .is_ok_and(|s| s.success());
        if made && ready(&python) {
            return Some(python);
        }
        assert!(
            !in_ci(),
            "the Python robots' environment could not be built ({})",
            venv.display()
        );
        eprintln!("SKIPPED: no Python 3 with venv and pip here; the Python robot tests need one");
        None
    })
    .clone()
}

/// `launch ARGS FILE` exits 2 and its standard error says each of `what`.
pub fn refused_saying(args: &[&str], file: &Path, what: &[&str]) {
    let mut a: Vec<std::ffi::OsString> = args.iter().map(std::ffi::OsString::from).collect();
    a.push(file.into());
    let out = launch(&a);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    for w in what {
        assert!(err.contains(w), "{args:?}: {err} lacks {w}");
    }
}
