//! Integration tests of the multi-process runtime: real `launch run` processes over iceoryx2
//! (no mocks): success without collisions, one OS process per robot, nothing left in /dev/shm,
//! replay of a recorded run, and two runs at the same time.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// The folder with the workspace's executables, built once for this test binary.
fn bin_dir() -> &'static Path {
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

fn scenario(robots: usize, apf: usize, seed: u64) -> tempfile_path::TempFile {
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
    tempfile_path::TempFile::with(&format!("scn-{robots}-{seed}.toml"), &out.stdout)
}

/// A file in the temp folder, removed on drop.
mod tempfile_path {
    use std::path::PathBuf;
    pub struct TempFile(pub PathBuf);
    impl TempFile {
        pub fn with(name: &str, bytes: &[u8]) -> TempFile {
            let p = std::env::temp_dir().join(format!("robots-test-{}-{name}", std::process::id()));
            std::fs::write(&p, bytes).expect("writing a temp file");
            TempFile(p)
        }
        pub fn empty(name: &str) -> TempFile {
            TempFile(
                std::env::temp_dir().join(format!("robots-test-{}-{name}", std::process::id())),
            )
        }
    }
    impl Drop for TempFile {
        fn drop(&mut self) {
            let _ = std::fs::remove_file(&self.0);
        }
    }
}

fn run(scn: &Path, log: Option<&Path>) -> serde_json::Value {
    let mut cmd = Command::new(bin_dir().join("launch"));
    cmd.arg("run").arg(scn).arg("--json");
    if let Some(l) = log {
        cmd.arg("--log").arg(l);
    }
    let out = cmd.output().expect("launch run");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "launch run failed: {stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_str(stdout.trim()).expect("one JSON report")
}

fn check_run(report: &serde_json::Value, robots: usize) {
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

#[test]
fn eight_robots_async() {
    let scn = scenario(8, 3, 11);
    check_run(&run(&scn.0, None), 8);
}

#[test]
fn forty_robots_async() {
    let scn = scenario(40, 12, 3);
    let report = run(&scn.0, None);
    check_run(&report, 40);
    // The default delays interleave Looks and landings: cycles land on stale Looks.
    assert!(report["stale_landings"].as_u64().unwrap() > 0, "{report}");
    // Every stage's moves are attributed, and no robot saw an irregular configuration.
    assert!(
        report["moves_by_stage"].as_object().unwrap().len() >= 5,
        "{report}"
    );
    assert_eq!(report["irregular_decisions"], 0);
}

#[test]
fn recorded_run_replays_in_process() {
    let scn = scenario(10, 4, 5);
    let log = tempfile_path::TempFile::empty("replay.log");
    check_run(&run(&scn.0, Some(&log.0)), 10);
    let out = Command::new(bin_dir().join("launch"))
        .arg("replay")
        .arg(&log.0)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("replay agrees"));
}

#[test]
fn two_runs_at_the_same_time_both_succeed() {
    let a = scenario(9, 3, 21);
    let b = scenario(9, 2, 22);
    let spawn = |p: &Path| {
        Command::new(bin_dir().join("launch"))
            .arg("run")
            .arg(p)
            .arg("--json")
            .stdout(std::process::Stdio::piped())
            .spawn()
            .unwrap()
    };
    let (ca, cb) = (spawn(&a.0), spawn(&b.0));
    for c in [ca, cb] {
        let out = c.wait_with_output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stdout)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        check_run(&v, 9);
    }
}

#[test]
fn default_experiment_runs_without_arguments() {
    let out = Command::new(bin_dir().join("launch"))
        .args(["run", "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    check_run(&v, v["robots"].as_u64().unwrap() as usize);
}

#[test]
fn invalid_scenario_exits_with_2() {
    let bad = tempfile_path::TempFile::with("bad.toml", b"seed = 1\n[pattern\n");
    let out = Command::new(bin_dir().join("launch"))
        .arg("run")
        .arg(&bad.0)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("line"));
}

/// `/dev/shm` entries of runs started by the launcher with this pid.
fn domain_entries_of(launcher: u32) -> Vec<String> {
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
fn run_processes_of(launcher: u32) -> Vec<u32> {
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

/// A run slowed down by long injected delays, so that it is still going when signalled.
fn slow_scenario(name: &str) -> tempfile_path::TempFile {
    let out = Command::new(bin_dir().join("launch"))
        .args(["gen", "--robots", "16", "--apf", "5", "--seed", "9"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).replace(
        "kind = \"async\"",
        "kind = \"async\"\nlook_delay = { dist = \"uniform\", min_us = 20000, max_us = 40000 }",
    );
    tempfile_path::TempFile::with(name, text.as_bytes())
}

fn wait_until(mut cond: impl FnMut() -> bool, what: &str) {
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(20);
    while !cond() {
        assert!(
            std::time::Instant::now() < deadline,
            "timed out waiting for {what}"
        );
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
}

#[test]
fn interrupted_run_stops_everything_and_leaves_no_shared_memory() {
    for signal in [libc::SIGINT, libc::SIGTERM] {
        let scn = slow_scenario(&format!("slow-{signal}.toml"));
        let mut child = Command::new(bin_dir().join("launch"))
            .arg("run")
            .arg(&scn.0)
            .spawn()
            .unwrap();
        let pid = child.id();
        wait_until(
            || run_processes_of(pid).len() >= 18,
            "all processes of the run",
        );
        std::thread::sleep(std::time::Duration::from_millis(500));
        // SAFETY: signalling our own child process.
        unsafe { libc::kill(pid as i32, signal) };
        let status = child.wait().unwrap();
        assert_eq!(
            status.code(),
            Some(1),
            "an interrupted run is not a success"
        );
        wait_until(
            || run_processes_of(pid).is_empty(),
            "the run's processes to end",
        );
        assert!(
            domain_entries_of(pid).is_empty(),
            "left behind: {:?}",
            domain_entries_of(pid)
        );
    }
}

#[test]
fn a_killed_launchers_run_dies_and_is_cleaned_by_the_next_run() {
    let scn = slow_scenario("slow-kill.toml");
    let mut child = Command::new(bin_dir().join("launch"))
        .arg("run")
        .arg(&scn.0)
        .spawn()
        .unwrap();
    let pid = child.id();
    wait_until(
        || run_processes_of(pid).len() >= 18,
        "all processes of the run",
    );
    child.kill().unwrap(); // SIGKILL: the launcher cannot clean up
    child.wait().unwrap();
    wait_until(
        || run_processes_of(pid).is_empty(),
        "the orphaned processes to die",
    );
    // Its domain is now stale (unless a test running beside this one already cleaned it).
    let small = scenario(6, 2, 31);
    check_run(&run(&small.0, None), 6);
    assert!(
        domain_entries_of(pid).is_empty(),
        "the next run removed the stale domain"
    );
}
