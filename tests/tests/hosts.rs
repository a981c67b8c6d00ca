//! Runs across hosts, with real hosts made on one machine: network namespaces joined by veth
//! pairs and a bridge, a launcher in one and `launch worker`s in others, 40 robots across them,
//! with network faults; and a worker that refuses a launcher without the host secret.

use std::os::unix::fs::PermissionsExt;
use std::path::Path;
use std::process::Command;
use swarm_tests::netns::{namespaces, test_net, worker_in, NamespaceNet, WorkerInNamespace};
use swarm_tests::*;

/// The worker's port inside each test namespace (each namespace has its own ports).
const WORKER_PORT: u16 = 7447;

fn secret_file(name: &str, secret: &str) -> TempFile {
    let f = TempFile::with(name, secret.as_bytes());
    std::fs::set_permissions(&f.0, std::fs::Permissions::from_mode(0o600)).unwrap();
    f
}

fn hosts_file(secret: &Path, endpoints: &[&str]) -> TempFile {
    let mut s = format!("secret_file = {:?}\n", secret.to_str().unwrap());
    for e in endpoints {
        s.push_str(&format!("[[workers]]\nendpoint = {e:?}\n"));
    }
    TempFile::with("hosts.toml", s.as_bytes())
}

/// A free TCP port on loopback (for a worker outside namespaces).
fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    l.local_addr().unwrap().port()
}

fn worker_on_loopback(secret: &Path) -> (std::process::Child, String, TempFile) {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let log = TempFile::empty("worker.log");
    let child = Command::new(bin_dir().join("launch"))
        .args(["worker", "--listen", &endpoint, "--secret-file"])
        .arg(secret)
        .stderr(std::fs::File::create(&log.0).unwrap())
        .spawn()
        .unwrap();
    wait_until(
        || std::fs::read_to_string(&log.0).is_ok_and(|l| l.contains("listening on")),
        "the worker to listen",
    );
    (child, endpoint, log)
}

#[test]
fn a_worker_refuses_a_launcher_without_the_host_secret() {
    let right = secret_file("right.secret", "the-worker-secret-0123456789");
    let wrong = secret_file("wrong.secret", "not-the-secret-9876543210abc");
    let (mut worker, endpoint, _log) = worker_on_loopback(&right.0);
    let scn = scenario(8, 3, 5);
    let refused = hosts_file(&wrong.0, &[&endpoint]);
    let out = launch([
        "run".as_ref(),
        scn.0.as_os_str(),
        "--json".as_ref(),
        "--hosts".as_ref(),
        refused.0.as_os_str(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("refused") && err.contains("secret"), "{err}");
    // The same worker serves a launcher that has the secret, so the refusal was the secret's.
    let accepted = hosts_file(&right.0, &[&endpoint]);
    let v = run_with(&scn.0, &["--hosts".into(), accepted.0.clone().into()]);
    check_run(&v, 8);
    assert_eq!(v["hosts"][0]["robots"], 8, "{v}");
    let _ = worker.kill();
    let _ = worker.wait();
}

#[test]
fn a_secret_on_the_command_line_is_not_accepted_and_one_others_can_read_is_refused() {
    let open = TempFile::with("open.secret", b"a-secret-others-can-read-0123");
    let out = launch([
        "worker".as_ref(),
        "--listen".as_ref(),
        "tcp/127.0.0.1:1".as_ref(),
        "--secret-file".as_ref(),
        open.0.as_os_str(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("chmod 600"), "{err}");
    let out = launch(["worker", "--listen", "tcp/127.0.0.1:1", "--secret", "x"]);
    assert_eq!(out.status.code(), Some(2));
}

/// A test network of three hosts: the launcher in host 0, a worker in each of hosts 1 and 2.
struct ThreeHosts {
    workers: Vec<WorkerInNamespace>,
    hosts: TempFile,
    _secret: TempFile,
    net: NamespaceNet,
}

fn three_hosts() -> Option<ThreeHosts> {
    let net = test_net(3)?;
    let secret = secret_file("net.secret", "namespaced-secret-0123456789");
    let workers: Vec<WorkerInNamespace> = (1..3)
        .map(|h| worker_in(&net, h, WORKER_PORT, &secret.0))
        .collect();
    let endpoints: Vec<&str> = workers.iter().map(|w| w.endpoint.as_str()).collect();
    let hosts = hosts_file(&secret.0, &endpoints);
    Some(ThreeHosts {
        workers,
        hosts,
        _secret: secret,
        net,
    })
}

impl ThreeHosts {
    /// `launch run` in host 0; the JSON report and the exit status.
    fn run(&self, scn: &Path, extra: &[&str]) -> (serde_json::Value, i32) {
        let out = self
            .net
            .command(0, &bin_dir().join("launch"))
            .arg("run")
            .arg(scn)
            .arg("--json")
            .arg("--hosts")
            .arg(&self.hosts.0)
            .args(extra)
            .output()
            .unwrap();
        let v = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
            panic!(
                "{e}: {}\n{}\nworkers:\n{}",
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr),
                self.workers.iter().map(|w| w.log()).collect::<String>()
            )
        });
        (v, out.status.code().unwrap_or(-1))
    }

    /// Stops the workers and removes the network; checks nothing of it is left.
    fn remove(self) {
        let names = self.net.names();
        drop(self.workers);
        drop(self.net);
        let left: Vec<String> = namespaces()
            .into_iter()
            .filter(|n| names.contains(n))
            .collect();
        assert!(left.is_empty(), "namespaces left: {left:?}");
    }
}

/// Every cycle lands at most once, the steps the journal records are the run's moves, and
/// the log replays.
fn applied_once(log: &Path, moves: u64) {
    assert_eq!(steps_landed_once(log), moves);
    let out = launch(["replay".as_ref(), log.as_os_str()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn run_processes_left(report: &serde_json::Value) {
    let id = report["processes"]["run_id"].as_str().unwrap();
    let launcher: u32 = id.split('x').next().unwrap().parse().unwrap();
    assert!(domain_entries_of(launcher).is_empty());
    assert!(run_processes_of(launcher).is_empty());
}

#[test]
fn forty_robots_across_three_namespaces() {
    let Some(net) = three_hosts() else {
        return;
    };
    let scn = scenario(40, 8, 21);
    let log = TempFile::empty("hosts.log");
    let (v, code) = net.run(&scn.0, &["--log", log.0.to_str().unwrap()]);
    assert_eq!(code, 0, "{v}");
    check_run(&v, 40);
    let hosts = v["hosts"].as_array().unwrap();
    assert_eq!(hosts.len(), 2, "{v}");
    for h in hosts {
        assert_eq!(h["robots"], 20, "{v}");
        assert_eq!(h["agent_pids"].as_array().unwrap().len(), 20, "{v}");
        assert!(h["cpu_ms_agents"].as_f64().unwrap() > 0.0, "{v}");
        assert!(h.get("lost").is_none(), "{v}");
    }
    assert_eq!(v["transport"], "zenoh");
    applied_once(&log.0, v["moves"].as_u64().unwrap());
    run_processes_left(&v);
    net.remove();
}

#[test]
fn network_faults_across_namespaces_end_in_success_or_say_why() {
    let Some(net) = three_hosts() else {
        return;
    };
    let scn = scenario(40, 8, 22);
    for faults in [
        &[
            "net-delay:host=0:ms=5:jitter_ms=2:at_ms=0",
            "net-loss:host=1:percent=2:at_ms=0",
        ][..],
        &["partition:host=0:ms=500:after_moves=20"][..],
    ] {
        let log = TempFile::empty("netfaults.log");
        let mut args = vec!["--log", log.0.to_str().unwrap()];
        for f in faults {
            args.extend(["--fault", f]);
        }
        let (v, code) = net.run(&scn.0, &args);
        assert!(
            code == 0 || (v["outcome"] == "stuck" && !v["reason"].as_str().unwrap().is_empty()),
            "{v}"
        );
        assert_eq!(v["faults"].as_array().unwrap().len(), faults.len(), "{v}");
        let applied: Vec<&str> = v["hosts"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|h| h["network"].as_array().unwrap())
            .map(|e| e.as_str().unwrap())
            .collect();
        assert_eq!(applied.len(), faults.len(), "{v}");
        applied_once(&log.0, v["moves"].as_u64().unwrap());
        run_processes_left(&v);
        eprintln!(
            "{faults:?}: {} in {} ms, {} moves",
            v["outcome"], v["wall_ms"], v["moves"]
        );
    }
    net.remove();
}

#[test]
fn a_network_fault_needs_hosts_and_a_host_that_exists() {
    let scn = scenario(8, 3, 5);
    let out = launch([
        "run".as_ref(),
        scn.0.as_os_str(),
        "--fault".as_ref(),
        "net-loss:percent=5:at_ms=0".as_ref(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--hosts"), "{err}");
    let out = launch([
        "run".as_ref(),
        scn.0.as_os_str(),
        "--fault".as_ref(),
        "net-loss:at_ms=0".as_ref(),
    ]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("percent"));
}

#[test]
fn a_worker_lost_mid_run_is_reported_with_its_robots_crash_stopped() {
    let secret = secret_file("lost.secret", "the-worker-secret-0123456789");
    let (kept, kept_at, _l1) = worker_on_loopback(&secret.0);
    let (mut lost, lost_at, lost_log) = worker_on_loopback(&secret.0);
    let hosts = hosts_file(&secret.0, &[&kept_at, &lost_at]);
    let mut slowed = two_teams(16, 5, 9);
    slowed.look_delay = model::Delay::Uniform {
        min_us: 2_000,
        max_us: 4_000,
    };
    let scn = scenario_file(&slowed, "lost.toml");
    let run = Command::new(bin_dir().join("launch"))
        .arg("run")
        .arg(&scn.0)
        .args(["--json", "--hosts"])
        .arg(&hosts.0)
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // The worker's agents run once it has answered the start order.
    let pids_of_lost = || -> Vec<u32> {
        let me = lost.id();
        std::fs::read_dir("/proc")
            .unwrap()
            .flatten()
            .filter_map(|e| e.file_name().to_string_lossy().parse::<u32>().ok())
            .filter(|p| {
                std::fs::read_to_string(format!("/proc/{p}/stat"))
                    .ok()
                    .and_then(|s| {
                        s.rsplit(')')
                            .next()?
                            .split_whitespace()
                            .nth(1)?
                            .parse()
                            .ok()
                    })
                    == Some(me)
            })
            .collect()
    };
    wait_until(|| pids_of_lost().len() == 8, "the lost worker's agents");
    let agents = pids_of_lost();
    std::thread::sleep(std::time::Duration::from_millis(300));
    lost.kill().unwrap();
    lost.wait().unwrap();
    let out = run.wait_with_output().unwrap();
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    eprintln!("ended {} after {} ms", v["outcome"], v["wall_ms"]);
    assert_eq!(v["outcome"], "stuck", "{v}");
    assert!(
        v["reason"].as_str().unwrap().contains("crash-stopped"),
        "{v}"
    );
    assert!(v["hosts"][0].get("lost").is_none(), "{v}");
    assert!(
        v["hosts"][1]["lost"].as_str().unwrap().contains(&lost_at),
        "{v}\n{}",
        std::fs::read_to_string(&lost_log.0).unwrap_or_default()
    );
    // The lost worker's agents died with it.
    wait_until(
        || {
            agents.iter().all(|p| {
                std::fs::read_to_string(format!("/proc/{p}/stat")).map_or(true, |s| {
                    s.rsplit(')')
                        .next()
                        .unwrap_or("")
                        .trim_start()
                        .starts_with('Z')
                })
            })
        },
        "the lost worker's agents to end",
    );
    let mut kept = kept;
    let _ = kept.kill();
    let _ = kept.wait();
}
