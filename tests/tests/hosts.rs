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

/// A worker process that is killed and reaped when dropped, even when a test fails early.
struct KilledOnDrop(std::process::Child);

impl std::ops::Deref for KilledOnDrop {
    type Target = std::process::Child;
    fn deref(&self) -> &std::process::Child {
        &self.0
    }
}

impl std::ops::DerefMut for KilledOnDrop {
    fn deref_mut(&mut self) -> &mut std::process::Child {
        &mut self.0
    }
}

impl Drop for KilledOnDrop {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn worker_on_loopback(secret: &Path) -> (KilledOnDrop, String, TempFile) {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let log = TempFile::empty("worker.log");
    let child = Command::new(bin_dir().join("launch"))
        .args(["worker", "--listen", &endpoint, "--secret-file"])
        .arg(secret)
        .env("RUST_LOG", "info")
        .stderr(std::fs::File::create(&log.0).unwrap())
        .spawn()
        .unwrap();
    let child = KilledOnDrop(child);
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

/// A stranger that can reach a worker's TCP port: a plain zenoh client of the worker's router,
/// without the host secret. It answers every order with a forged claim, keeps every order it
/// hears, and learns the run and the worker from their liveliness tokens.
struct Stranger {
    session: zenoh::Session,
    heard: std::sync::Arc<std::sync::Mutex<Vec<Vec<u8>>>>,
    replied: std::sync::Arc<std::sync::atomic::AtomicUsize>,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    answering: Option<std::thread::JoinHandle<()>>,
}

impl Stranger {
    fn connect(endpoint: &str) -> Stranger {
        use std::sync::atomic::Ordering;
        use zenoh::Wait;
        let mut c = zenoh::Config::default();
        for (k, v) in [
            ("mode", "\"client\"".to_string()),
            ("scouting/multicast/enabled", "false".into()),
            ("scouting/gossip/enabled", "false".into()),
            ("connect/endpoints", format!("[{endpoint:?}]")),
        ] {
            c.insert_json5(k, &v).unwrap();
        }
        let session = zenoh::open(c).wait().unwrap();
        let queryable = session
            .declare_queryable("robots/host/*/order")
            .complete(true)
            .wait()
            .unwrap();
        let heard = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let replied = std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0));
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let (h, r, s) = (heard.clone(), replied.clone(), stop.clone());
        let answering = std::thread::spawn(move || {
            while !s.load(Ordering::Relaxed) {
                let Ok(Some(q)) = queryable.recv_timeout(std::time::Duration::from_millis(20))
                else {
                    continue;
                };
                let body = q.payload().map(|p| p.to_bytes().into_owned());
                h.lock().unwrap().push(body.unwrap_or_default());
                // A forged claim that would send the launcher's router to the stranger.
                let forged = br#"{"Claimed":{"connect":"tcp/127.0.0.1:9"}}"#.to_vec();
                if q.reply(q.key_expr().clone(), forged).wait().is_ok() {
                    r.fetch_add(1, Ordering::Relaxed);
                }
            }
        });
        Stranger {
            session,
            heard,
            replied,
            stop,
            answering: Some(answering),
        }
    }

    /// The names under `prefix` of the liveliness tokens seen now.
    fn tokens(&self, prefix: &str) -> Vec<String> {
        use zenoh::Wait;
        let replies = self
            .session
            .liveliness()
            .get(format!("{prefix}/*"))
            .timeout(std::time::Duration::from_millis(500))
            .wait()
            .unwrap();
        let mut out = Vec::new();
        while let Ok(r) = replies.recv() {
            if let Ok(s) = r.into_result() {
                out.push(
                    s.key_expr()
                        .as_str()
                        .rsplit('/')
                        .next()
                        .unwrap()
                        .to_string(),
                );
            }
        }
        out
    }

    fn put(&self, key: String, bytes: Vec<u8>) {
        use zenoh::Wait;
        self.session.put(key, bytes).wait().unwrap();
    }

    /// Sends `order` to worker `zid` and waits for whatever comes back (the stranger cannot
    /// open a sealed answer; the worker's log says what it did).
    fn replay(&self, zid: &str, order: &[u8]) {
        use zenoh::Wait;
        let replies = self
            .session
            .get(format!("robots/host/{zid}/order"))
            .payload(order.to_vec())
            .target(zenoh::query::QueryTarget::All)
            .timeout(std::time::Duration::from_secs(2))
            .wait()
            .unwrap();
        while replies.recv().is_ok() {}
    }
}

impl Drop for Stranger {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        if let Some(t) = self.answering.take() {
            let _ = t.join();
        }
    }
}

/// A slowed 8-robot run across the hosts file `hosts`, started in the background.
fn slowed_run_across(hosts: &Path, seed: u64) -> (std::process::Child, TempFile) {
    let mut slowed = two_teams(8, 3, seed);
    slowed.look_delay = model::Delay::Uniform {
        min_us: 2_000,
        max_us: 4_000,
    };
    let scn = scenario_file(&slowed, "stranger.toml");
    let run = Command::new(bin_dir().join("launch"))
        .arg("run")
        .arg(&scn.0)
        .args(["--json", "--hosts"])
        .arg(hosts)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    (run, scn)
}

fn report_of(run: std::process::Child) -> serde_json::Value {
    let out = run.wait_with_output().unwrap();
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "{e}: {}\n{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
    })
}

#[test]
fn a_stranger_on_a_workers_port_can_neither_read_the_orders_nor_steer_or_end_the_run() {
    let secret = secret_file("stranger.secret", "the-worker-secret-0123456789");
    let (mut worker, endpoint, log) = worker_on_loopback(&secret.0);
    let stranger = Stranger::connect(&endpoint);
    let hosts = hosts_file(&secret.0, &[&endpoint]);
    let (run, _scn) = slowed_run_across(&hosts.0, 31);
    let mut runs = Vec::new();
    wait_until(
        || {
            runs = stranger.tokens("robots/launcher");
            !runs.is_empty()
        },
        "the launcher's liveliness token",
    );
    let (run_id, zid) = (runs[0].clone(), stranger.tokens("robots/host")[0].clone());
    // While the run goes on: forged agent ends (the events' old, unsealed form) and a forged
    // snapshot saying the run is over, on the keys the roles listen to.
    let finished = messages::SnapshotHeader {
        version: 1 << 40,
        finished: 1,
        robots: 8,
        connected: 1,
        ..Default::default()
    };
    for k in 0..50u32 {
        let ended = format!(
            r#"{{"run":"{run_id}","slot":{},"status":"signal: 9"}}"#,
            k % 8
        );
        stranger.put(format!("robots/host/{zid}/events"), ended.into_bytes());
        stranger.put(
            format!("robots/r{run_id}/snapshot"),
            bytemuck::bytes_of(&finished).to_vec(),
        );
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let v = report_of(run);
    assert_eq!(
        v["outcome"],
        "success",
        "{v}\n{}",
        std::fs::read_to_string(&log.0).unwrap()
    );
    check_run(&v, 8);
    assert!(v["faults"].as_array().unwrap().is_empty(), "{v}");
    // It heard the orders (and answered each with a forged claim), but can read none.
    let heard = stranger.heard.lock().unwrap().clone();
    assert!(heard.len() >= 3, "{} orders heard", heard.len());
    assert!(stranger.replied.load(std::sync::atomic::Ordering::Relaxed) >= 3);
    for order in &heard {
        let text = String::from_utf8_lossy(order);
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        let fields: Vec<&String> = v.as_object().unwrap().keys().collect();
        assert_eq!(fields, ["nonce", "sealed"], "{text}");
        for plain in ["Start", "key", "setup", &run_id] {
            assert!(!text.contains(plain), "{plain} readable in {text}");
        }
    }
    drop(stranger);
    let _ = worker.kill();
    let _ = worker.wait();
}

#[test]
fn recorded_orders_replayed_to_the_same_a_restarted_or_another_worker_are_refused() {
    let secret = secret_file("replay.secret", "the-worker-secret-0123456789");
    let (mut worker, endpoint, log) = worker_on_loopback(&secret.0);
    let stranger = Stranger::connect(&endpoint);
    let hosts = hosts_file(&secret.0, &[&endpoint]);
    let (run, _scn) = slowed_run_across(&hosts.0, 32);
    check_run(&report_of(run), 8);
    let recorded = stranger.heard.lock().unwrap().clone();
    assert!(recorded.len() >= 3, "{} orders recorded", recorded.len());
    let zid = stranger.tokens("robots/host")[0].clone();
    // The same worker: every recorded order again, in order (challenge, probe, start, ...).
    for order in &recorded {
        stranger.replay(&zid, order);
    }
    let text = std::fs::read_to_string(&log.0).unwrap();
    assert_eq!(text.matches("agents started").count(), 1, "{text}");
    assert!(text.contains("a copy"), "{text}");
    drop(stranger);
    // A restarted worker on the same endpoint, and another worker: refused, nothing started.
    let _ = worker.kill();
    let _ = worker.wait();
    let (mut other, other_at, other_log) = worker_on_loopback(&secret.0);
    let stranger = Stranger::connect(&other_at);
    let other_zid = stranger.tokens("robots/host")[0].clone();
    for order in &recorded {
        stranger.replay(&other_zid, order);
    }
    let text = std::fs::read_to_string(&other_log.0).unwrap();
    assert!(!text.contains("agents started"), "{text}");
    assert!(text.contains("not this one"), "{text}");
    // And it is not held: the real launcher's run succeeds on it.
    let hosts = hosts_file(&secret.0, &[&other_at]);
    let (run, _scn) = slowed_run_across(&hosts.0, 33);
    check_run(&report_of(run), 8);
    drop(stranger);
    let _ = other.kill();
    let _ = other.wait();
}

/// How a TCP connection from host `from` to `port` on host `to` of `net` fares.
#[derive(Debug, PartialEq)]
enum Reach {
    Open,
    Refused,
    Dropped,
}

fn reach(net: &NamespaceNet, from: usize, to: usize, port: u16) -> Reach {
    let script = format!("exec 3<>/dev/tcp/{}/{port}", net.address(to));
    let out = net
        .command(from, Path::new("timeout"))
        .args(["1", "bash", "-c", &script])
        .output()
        .unwrap();
    match out.status.code() {
        Some(0) => Reach::Open,
        Some(124) => Reach::Dropped,
        _ => Reach::Refused,
    }
}

/// The nftables tables in host `h` of `net`.
fn tables_in(net: &NamespaceNet, h: usize) -> Vec<String> {
    let out = net
        .command(h, Path::new("nft"))
        .args(["list", "tables"])
        .output()
        .unwrap();
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(str::to_string)
        .collect()
}

#[test]
fn a_partition_cuts_only_the_workers_own_traffic_and_does_not_outlive_the_worker() {
    let Some(net) = test_net(2) else {
        return;
    };
    let secret = secret_file("partition.secret", "namespaced-secret-0123456789");
    let mut worker = worker_in(&net, 1, WORKER_PORT, &secret.0);
    // Another service of the worker's host, on a port of its own (a host's SSH, say).
    let bystander = worker_in(&net, 1, WORKER_PORT + 1, &secret.0);
    let hosts = hosts_file(&secret.0, &[&worker.endpoint]);
    let mut slowed = two_teams(8, 3, 41);
    slowed.look_delay = model::Delay::Uniform {
        min_us: 2_000,
        max_us: 4_000,
    };
    let scn = scenario_file(&slowed, "partition.toml");
    let run = net
        .command(0, &bin_dir().join("launch"))
        .arg("run")
        .arg(&scn.0)
        .args([
            "--json",
            "--fault",
            "partition:host=0:ms=6000:at_ms=0",
            "--hosts",
        ])
        .arg(&hosts.0)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    wait_until(
        || reach(&net, 0, 1, WORKER_PORT) == Reach::Dropped,
        "the partition of the worker",
    );
    assert_eq!(
        reach(&net, 0, 1, WORKER_PORT + 1),
        Reach::Open,
        "the partition cut another service of the host"
    );
    // The worker dies mid-partition: its rules stop matching on their own within the lease
    // (its port, where nothing listens now, refuses instead of dropping).
    worker.child.kill().unwrap();
    worker.child.wait().unwrap();
    let killed = std::time::Instant::now();
    wait_until(
        || reach(&net, 0, 1, WORKER_PORT) == Reach::Refused,
        "the dead worker's rules to expire",
    );
    let lease = launch::hosts::network::FAULT_LEASE;
    assert!(killed.elapsed() < lease + std::time::Duration::from_secs(3));
    let left = tables_in(&net, 1);
    assert!(
        left.iter().any(|t| t.contains("robots_worker_")),
        "{left:?}"
    );
    // A worker started on the endpoint removes what its predecessor left.
    let again = worker_in(&net, 1, WORKER_PORT, &secret.0);
    let left = tables_in(&net, 1);
    assert!(
        left.iter().all(|t| !t.contains("robots_worker_")),
        "{left:?}"
    );
    let out = run.wait_with_output().unwrap();
    assert_ne!(out.status.code(), Some(0), "the run lost its worker");
    drop((again, bystander, worker));
    let names = net.names();
    drop(net);
    let left: Vec<String> = namespaces()
        .into_iter()
        .filter(|n| names.contains(n))
        .collect();
    assert!(left.is_empty(), "namespaces left: {left:?}");
}

#[test]
fn a_workers_agents_hold_no_host_secret_and_what_they_fork_ends_with_the_run() {
    let secret_text = "the-worker-secret-0123456789";
    let secret = secret_file("env.secret", secret_text);
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let log = TempFile::empty("env-worker.log");
    // The worker takes its secret from the environment.
    let worker = KilledOnDrop(
        Command::new(bin_dir().join("launch"))
            .args(["worker", "--listen", &endpoint])
            .env(launch::hosts::HOST_SECRET_ENV, secret_text)
            .env("RUST_LOG", "info")
            .stderr(std::fs::File::create(&log.0).unwrap())
            .spawn()
            .unwrap(),
    );
    wait_until(
        || std::fs::read_to_string(&log.0).is_ok_and(|l| l.contains("listening on")),
        "the worker to listen",
    );
    // Each agent is a shell that forks a child in its group and one in a session of its own,
    // notes whether it sees the secret, then becomes the robot agent.
    let pids = TempFile::empty("forked.pids");
    let seen = TempFile::empty("secret.seen");
    let script = format!(
        "sleep 600 & echo $! >> {p}; setsid sleep 600 & echo $! >> {p}; \
         tr '\\0' '\\n' < /proc/$$/environ | grep -c {env} >> {s}; exec {agent} \"$@\"",
        p = pids.0.display(),
        s = seen.0.display(),
        env = launch::hosts::HOST_SECRET_ENV,
        agent = bin_dir().join("robot-agent").display()
    );
    let mut scn = two_teams(8, 3, 51);
    let command = vec!["sh".to_string(), "-c".into(), script, "sh".into()];
    scn.agent_commands = vec![Some(command); 8];
    let scn = scenario_file(&scn, "forking.toml");
    let hosts = hosts_file(&secret.0, &[&endpoint]);
    let v = run_with(&scn.0, &["--hosts".into(), hosts.0.clone().into()]);
    check_run(&v, 8);
    let seen = std::fs::read_to_string(&seen.0).unwrap();
    assert_eq!(
        seen.lines().collect::<Vec<_>>(),
        ["0"; 8],
        "secret seen: {seen}"
    );
    let forked: Vec<u32> = std::fs::read_to_string(&pids.0)
        .unwrap()
        .lines()
        .map(|l| l.parse().unwrap())
        .collect();
    assert_eq!(forked.len(), 16);
    let alive = |p: &u32| {
        std::fs::read_to_string(format!("/proc/{p}/stat")).is_ok_and(|s| {
            !s.rsplit(')')
                .next()
                .unwrap_or("")
                .trim_start()
                .starts_with('Z')
        })
    };
    wait_until(
        || !forked.iter().any(alive),
        "what the agents forked to end with the run",
    );
    drop(worker);
}

/// Runs `scn` on one loopback worker (all its `robots` there): it succeeds, and its log replays.
fn runs_on_one_worker_and_replays(scn: &TempFile, robots: usize, name: &str) {
    let secret = secret_file(
        &format!("{name}.secret"),
        &format!("the-{name}-worker-secret-0123456789"),
    );
    let (_worker, endpoint, _log) = worker_on_loopback(&secret.0);
    let hosts = hosts_file(&secret.0, &[&endpoint]);
    let log = TempFile::empty(&format!("{name}-hosts.robolog"));
    let v = run_with(
        &scn.0,
        &[
            "--hosts".into(),
            hosts.0.clone().into(),
            "--log".into(),
            log.0.clone().into(),
        ],
    );
    check_run(&v, robots);
    assert_eq!(v["hosts"][0]["robots"], robots, "{v}");
    let out = launch_ok(["replay".as_ref(), log.0.as_os_str()]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("replay agrees"));
}

#[test]
fn a_ring_run_across_hosts_succeeds_and_replays() {
    let mut text = String::from(
        "seed = 5\n[algorithm]\nname = \"ring-gathering-luminous-async\"\n[model]\n\
         space = { ring = 9 }\nmultiplicity = \"none\"\nvisibility = 1\ncolors = 3\n",
    );
    for at in [0, 0, 1, 2, 2, 3, 4, 4] {
        text.push_str(&format!("[[robots]]\nat = {at}\n"));
    }
    let scn = TempFile::with("ring-hosts.toml", text.as_bytes());
    runs_on_one_worker_and_replays(&scn, 8, "ring");
}

#[test]
fn a_graph_run_across_hosts_succeeds_and_replays() {
    // The generator's own graph (a spider of 10 nodes), written inline into the scenario.
    let out = launch_ok([
        "gen",
        "--algorithm",
        "graph-center-gathering",
        "--robots",
        "6",
        "--seed",
        "2",
    ]);
    let scn = TempFile::with("graph-hosts.toml", &out.stdout);
    runs_on_one_worker_and_replays(&scn, 6, "graph");
}
