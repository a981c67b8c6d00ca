//! Integration tests of the multi-process runtime: real `launch run` processes over iceoryx2
//! and over the Unix-socket peer (no mocks): success without collisions, one OS process per
//! robot, nothing left in /dev/shm, replay of a recorded run, and two runs at the same time.

use std::path::Path;
use std::process::Command;
use swarm_tests::*;

fn eight_robots_over(transport: &str) {
    let scn = scenario(8, 3, 11);
    let report = run_with(&scn.0, &["--transport".into(), transport.into()]);
    check_run(&report, 8);
    assert_eq!(report["transport"], transport);
}

fn forty_robots_over(transport: &str) {
    let scn = scenario(40, 12, 3);
    let report = run_with(&scn.0, &["--transport".into(), transport.into()]);
    check_run(&report, 40);
    assert_eq!(report["transport"], transport);
    // The default delays interleave Looks and landings: cycles land on stale Looks.
    assert!(report["stale_landings"].as_u64().unwrap() > 0, "{report}");
    // Every stage's moves are attributed, and no robot saw an irregular configuration.
    assert!(
        report["moves_by_label"].as_object().unwrap().len() >= 5,
        "{report}"
    );
    assert_eq!(report["irregular_decisions"], 0);
}

#[test]
fn eight_robots_async() {
    eight_robots_over("iceoryx2");
}

#[test]
fn forty_robots_async() {
    forty_robots_over("iceoryx2");
}

// The Unix-socket peer transport passes the same tests.
#[test]
fn eight_robots_async_over_unix_sockets() {
    eight_robots_over("uds");
}

#[test]
fn forty_robots_async_over_unix_sockets() {
    forty_robots_over("uds");
}

// And so does zenoh, every process a client of the run's router (a Unix socket in the run's
// folder), with no scouting.
#[test]
fn eight_robots_async_over_zenoh() {
    eight_robots_over("zenoh");
}

#[test]
fn forty_robots_async_over_zenoh() {
    forty_robots_over("zenoh");
}

/// Nothing of a zenoh run is left: no process, no socket, no shared memory.
#[test]
fn a_zenoh_run_leaves_nothing_behind() {
    let scn = scenario(8, 3, 5);
    let report = run_with(&scn.0, &["--transport".into(), "zenoh".into()]);
    check_run(&report, 8);
    let launcher = report["processes"]["run_id"]
        .as_str()
        .and_then(|id| id.split('x').next())
        .and_then(|p| p.parse::<u32>().ok())
        .unwrap();
    assert!(domain_entries_of(launcher).is_empty());
    assert!(run_processes_of(launcher).is_empty());
}

/// Faults need processes that the transport re-admits after a restart: refused over the
/// Unix-socket peer, with the reason, before anything starts.
#[test]
fn faults_over_unix_sockets_are_refused_before_the_run() {
    let scn = scenario(8, 3, 5);
    let out = launch([
        std::ffi::OsString::from("run"),
        scn.0.clone().into(),
        "--transport".into(),
        "uds".into(),
        "--fault".into(),
        "crash-restart:target=random:after_moves=3:delay_ms=100".into(),
    ]);
    assert_eq!(
        out.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("--transport uds"));
}

#[test]
fn recorded_run_replays_in_process() {
    let scn = scenario(10, 4, 5);
    let log = TempFile::empty("replay.log");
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
    let bad = TempFile::with("bad.toml", b"seed = 1\n[pattern\n");
    let out = Command::new(bin_dir().join("launch"))
        .arg("run")
        .arg(&bad.0)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("line"));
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

/// A signal while the hatchery is still forking agents (1,000 of them take about a second
/// here): every agent forked so far, reported to the launcher or not, is stopped, and the run's
/// shared memory removed. (The launcher once died of SIGPIPE there, writing orders to the
/// hatchery it had just killed, and left the agents and their files behind.)
#[test]
fn a_run_interrupted_while_its_agents_start_stops_them_all() {
    let scn = scenario(1000, 20, 11);
    for signal in [libc::SIGINT, libc::SIGTERM] {
        let child = Command::new(bin_dir().join("launch"))
            .arg("run")
            .arg(&scn.0)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let pid = child.id();
        wait_until(
            || run_processes_of(pid).len() >= 40,
            "the first agents of the run",
        );
        // SAFETY: signalling our own child process.
        unsafe { libc::kill(pid as i32, signal) };
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{stderr}");
        assert!(stderr.contains("interrupted"), "{stderr}");
        wait_until(
            || run_processes_of(pid).is_empty(),
            "the run's processes to end",
        );
        assert!(
            domain_entries_of(pid).is_empty(),
            "left behind: {} entries",
            domain_entries_of(pid).len()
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
    // Every process of the run holds the run's marker (under the launcher's shared lock), so a
    // run whose launcher died is not cleaned while any of its processes still runs.
    for process in run_processes_of(pid) {
        let holds = std::fs::read_dir(format!("/proc/{process}/fd"))
            .map(|fds| {
                fds.flatten().any(|fd| {
                    std::fs::read_link(fd.path()).is_ok_and(|t| {
                        let t = t.to_string_lossy();
                        t.starts_with(&format!("/dev/shm/robots-run-{pid}x"))
                            && t.ends_with(".launcher")
                    })
                })
            })
            .unwrap_or(true); // it ended meanwhile
        assert!(
            holds,
            "process {process} of the run does not hold its marker"
        );
    }
    child.kill().unwrap(); // SIGKILL: the launcher cannot clean up
    child.wait().unwrap();
    wait_until(
        || run_processes_of(pid).is_empty(),
        "the orphaned processes to die",
    );
    // Its domain is now stale (unless a test running beside this one already cleaned it).
    let small = scenario(6, 2, 31);
    check_run(&run(&small.0, None), 6);
    let left = domain_entries_of(pid);
    assert!(
        left.is_empty(),
        "the next run left the stale domain's {left:?}"
    );
}

#[test]
fn stale_run_clean_up_never_follows_a_planted_link() {
    // A folder of the user's, and a link to it planted in world-writable /dev/shm under a run's
    // name, with a marker naming a dead launcher (by name alone, as an attacker would write it).
    let victim = TempFile::empty("victim-dir");
    std::fs::create_dir(&victim.0).unwrap();
    std::fs::write(victim.0.join("precious.txt"), b"keep me").unwrap();
    let id = format!("{}xplant", std::process::id());
    let link = std::path::PathBuf::from(format!("/dev/shm/robots-run-{id}"));
    let marker = std::path::PathBuf::from(format!("/dev/shm/robots-run-{id}.launcher"));
    let _ = std::fs::remove_file(&link);
    std::os::unix::fs::symlink(&victim.0, &link).unwrap();
    std::fs::write(&marker, "2999999\n").unwrap();
    let small = scenario(6, 2, 41);
    check_run(&run(&small.0, None), 6);
    assert_eq!(
        std::fs::read(victim.0.join("precious.txt")).unwrap(),
        b"keep me",
        "the link's target is untouched"
    );
    // A marker with a made-up token and a dead pid: still nothing of the victim goes.
    std::fs::write(&marker, "2999999 0 12345\n").unwrap();
    check_run(&run(&small.0, None), 6);
    assert_eq!(
        std::fs::read(victim.0.join("precious.txt")).unwrap(),
        b"keep me"
    );
    let _ = std::fs::remove_file(&link);
    let _ = std::fs::remove_file(&marker);
    std::fs::remove_dir_all(&victim.0).unwrap();
}

/// Niceness of a process (field 19 of /proc/PID/stat).
fn nice_of(pid: u32) -> Option<i64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let rest = stat.rsplit_once(')')?.1;
    rest.split_whitespace().nth(16)?.parse().ok()
}

fn command_of(pid: u32) -> String {
    let cmd = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
    String::from_utf8_lossy(&cmd).replace('\0', " ")
}

#[test]
fn agents_run_at_the_niceness_asked_for_and_the_servers_do_not() {
    let scn = slow_scenario("slow-nice.toml");
    let mut child = Command::new(bin_dir().join("launch"))
        .arg("run")
        .arg(&scn.0)
        .args(["--agent-nice", "7"])
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let pid = child.id();
    // Every agent forked, and both servers: 16 robot-agent processes (the hatchery forks them
    // without exec, so they carry its command line; counting processes alone could be met by
    // the hatchery and 15 agents).
    let agents_forked = || {
        run_processes_of(pid)
            .iter()
            .filter(|p| command_of(**p).contains("robot-agent"))
            .count()
    };
    wait_until(
        || agents_forked() >= 16 && run_processes_of(pid).len() >= 18,
        "all processes of the run",
    );
    let procs = run_processes_of(pid);
    let niceness = |role: &str| -> Vec<i64> {
        procs
            .iter()
            .filter(|p| command_of(**p).contains(role))
            .filter_map(|p| nice_of(*p))
            .collect()
    };
    let agents = niceness("robot-agent");
    let servers: Vec<i64> = [niceness("world-server"), niceness("scheduler")].concat();
    // SAFETY: signalling our own child process.
    unsafe { libc::kill(pid as i32, libc::SIGINT) };
    let _ = child.wait();
    assert_eq!(agents.len(), 16, "{agents:?}");
    assert!(agents.iter().all(|&n| n == 7), "{agents:?}");
    // The servers keep the niceness the run was started with (the test's own: CI may run
    // the suite under `nice`).
    let own = nice_of(std::process::id()).expect("the test's own niceness");
    assert_eq!(servers, [own, own]);
}

/// `launch run --json` with a wall limit: the report, whatever the outcome.
fn report_within(scn: &Path, wall_limit_s: u64) -> serde_json::Value {
    let out = Command::new(bin_dir().join("launch"))
        .arg("run")
        .arg(scn)
        .args(["--json", "--wall-limit-s", &wall_limit_s.to_string()])
        .output()
        .expect("launch run");
    let stdout = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(stdout.trim()).unwrap_or_else(|e| {
        panic!(
            "no JSON report ({e}): {stdout}\n{}",
            String::from_utf8_lossy(&out.stderr)
        )
    })
}

/// The descriptors of an agent do not depend on N: at N = 512 every agent holds exactly as
/// many as at N = 8 (before the mailbox file and the hatchery, 2N + 5 each).
#[test]
fn every_agent_holds_as_many_descriptors_at_512_robots_as_at_8() {
    let fds = |n: usize, apf: usize| {
        let report = report_within(&scenario(n, apf, 11).0, 10);
        let p = &report["processes"];
        assert_eq!(p["agent_pids"].as_array().unwrap().len(), n, "{report}");
        let (min, max) = (
            p["agent_fds_min"].as_u64().unwrap(),
            p["agent_fds_max"].as_u64().unwrap(),
        );
        assert!(
            min > 0,
            "no census of the agents' descriptors at N = {n}: {report}"
        );
        assert_eq!(
            min, max,
            "agents hold different descriptor counts at N = {n}"
        );
        max
    };
    let at_8 = fds(8, 3);
    let at_512 = fds(512, 20);
    assert_eq!(at_512, at_8, "descriptors per agent grow with N");
    assert!(at_8 <= 64, "{at_8} descriptors per agent");
}
