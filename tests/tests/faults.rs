//! Fault-injection experiments on real processes: crash-restart, pause, crash-stop, transient
//! faults, lost and duplicated moves, and a forged move from a process outside the run.

use model::{Delay, ScheduleEvent};
use scenario::faults::FaultEntry;
use scenario::Scenario;
use sim::{run_in_process, SimOptions};
use std::collections::HashMap;
use std::path::Path;
use std::process::Command;
use swarm_tests::*;

/// Faults as a scenario's `[[faults]]` tables (values, not validated here).
fn fault_entries(faults: &str) -> Vec<FaultEntry> {
    #[derive(serde::Deserialize)]
    struct List {
        #[serde(default)]
        faults: Vec<FaultEntry>,
    }
    toml::from_str::<List>(faults).unwrap().faults
}

/// A generated two-team scenario (built as a value) with this look delay and these faults.
fn scenario_with(
    robots: usize,
    apf: usize,
    seed: u64,
    look_delay: Option<Delay>,
    faults: &str,
) -> TempFile {
    let mut scn = two_teams(robots, apf, seed);
    if let Some(d) = look_delay {
        scn.look_delay = d;
    }
    let mut file = scn.to_file();
    file.faults = fault_entries(faults);
    let text = toml::to_string(&file).unwrap();
    TempFile::with(
        &format!("faults-{robots}-{seed}-{}.toml", faults.len()),
        text.as_bytes(),
    )
}

/// The transports that carry faults (they re-admit restarted processes): every fault test runs
/// over each.
const FAULT_TRANSPORTS: [&str; 2] = ["iceoryx2", "zenoh"];

fn uniform(min_us: u64, max_us: u64) -> Option<Delay> {
    Some(Delay::Uniform { min_us, max_us })
}

fn run_json(scn: &Path, extra: &[&str]) -> (serde_json::Value, i32) {
    let out = Command::new(bin_dir().join("launch"))
        .arg("run")
        .arg(scn)
        .arg("--json")
        .args(extra)
        .output()
        .unwrap();
    if !out.status.success() {
        eprintln!("launch stderr:\n{}", String::from_utf8_lossy(&out.stderr));
    }
    let v = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "{e}: {}\n{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
    });
    (v, out.status.code().unwrap_or(-1))
}

fn replay_agrees(log: &Path) {
    let out = Command::new(bin_dir().join("launch"))
        .arg("replay")
        .arg(log)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn crash_restart_of_random_agents_several_times_still_succeeds() {
    for transport in FAULT_TRANSPORTS {
        let faults = r#"
    [[faults]]
    kind = "crash-restart"
    target = "random"
    at_ms = 20
    delay_ms = 100
    [[faults]]
    kind = "crash-restart"
    target = "random"
    at_ms = 150
    delay_ms = 50
    [[faults]]
    kind = "crash-restart"
    target = "random"
    after_moves = 60
    delay_ms = 80
    "#;
        let scn = scenario_with(12, 4, 8, uniform(0, 2000), faults);
        let log = TempFile::empty("restart.log");
        let (v, code) = run_json(
            &scn.0,
            &["--log", log.0.to_str().unwrap(), "--transport", transport],
        );
        assert_eq!(code, 0, "{v}");
        check_run(&v, 12);
        let fired = v["faults"].as_array().unwrap();
        assert_eq!(fired.len(), 3, "{v}");
        assert!(
            fired
                .iter()
                .all(|f| f["effect"].as_str().unwrap().contains("restarted as pid")),
            "{v}"
        );
        replay_agrees(&log.0);
    }
}

#[test]
fn a_pause_longer_than_the_rest_needs_is_just_a_long_delay() {
    for transport in FAULT_TRANSPORTS {
        let faults = "[[faults]]\nkind = \"pause\"\ntarget = 2\nat_ms = 5\ndelay_ms = 1500\n";
        let scn = scenario_with(10, 3, 4, None, faults);
        let (v, code) = run_json(&scn.0, &["--transport", transport]);
        assert_eq!(code, 0, "{v}");
        check_run(&v, 10);
        assert!(
            v["faults"][0]["effect"]
                .as_str()
                .unwrap()
                .contains("resumed"),
            "{v}"
        );
    }
}

#[test]
fn crash_stop_of_the_robot_that_must_move_is_reported_stuck() {
    // The unique mover of the start is fixed by the configuration: find it in-process.
    let base = scenario_with(10, 3, 6, None, "");
    let scn = Scenario::from_path(&base.0).unwrap();
    let sim = run_in_process(
        &scn,
        &SimOptions {
            check_unique_mover: false,
            record_log: true,
        },
    )
    .unwrap();
    let events = sim.log.unwrap().events;
    let mut moves = HashMap::new();
    let mut mover = None;
    for e in &events {
        match e {
            ScheduleEvent::Look {
                cycle, world_move, ..
            } => {
                moves.insert((cycle.robot, cycle.seq), *world_move);
            }
            ScheduleEvent::Land { cycles, .. } => {
                mover = cycles
                    .iter()
                    .find(|c| !moves[&(c.robot, c.seq)].is_stay())
                    .map(|c| c.robot);
                if mover.is_some() {
                    break;
                }
            }
            _ => {}
        }
    }
    let mover = mover.unwrap();
    let faults = format!("[[faults]]\nkind = \"crash-stop\"\ntarget = {mover}\nat_ms = 0\n");
    let slow = uniform(20000, 40000);
    let scn = scenario_with(10, 3, 6, slow, &faults);
    for transport in FAULT_TRANSPORTS {
        let (v, code) = run_json(&scn.0, &["--transport", transport]);
        assert_eq!(code, 1, "{v}");
        assert_eq!(v["outcome"], "stuck", "{v}");
        let reason = v["reason"].as_str().unwrap();
        assert!(
            reason.contains("every robot stays") && reason.contains("crash-stopped"),
            "{reason}"
        );
        assert_eq!(v["faults"][0]["kind"], "crash-stop");
    }
}

#[test]
fn duplicated_moves_are_applied_once_and_lost_moves_are_null_moves() {
    for transport in FAULT_TRANSPORTS {
        let faults = r#"
    [[faults]]
    kind = "duplicate-move"
    target = "random"
    probability = 0.2
    count = 15
    [[faults]]
    kind = "drop-move"
    target = "random"
    probability = 0.2
    count = 5
    "#;
        let scn = scenario_with(9, 3, 12, None, faults);
        let log = TempFile::empty("dup.log");
        let (v, code) = run_json(
            &scn.0,
            &["--log", log.0.to_str().unwrap(), "--transport", transport],
        );
        assert_eq!(code, 0, "{v}");
        check_run(&v, 9);
        let fired = v["faults"].as_array().unwrap();
        let dups = fired
            .iter()
            .filter(|f| f["kind"] == "duplicate-move")
            .count() as u64;
        let drops = fired.iter().filter(|f| f["kind"] == "drop-move").count() as u64;
        assert_eq!((dups, drops), (15, 5), "{v}");
        // A duplicated landing after the first is refused (two duplicate faults on one robot
        // before its next landing make one duplicate); each lost move became a null move.
        assert!(
            v["integrity"]["refused_moves"].as_u64().unwrap() >= 1,
            "{v}"
        );
        assert_eq!(
            v["integrity"]["dropped_moves"].as_u64().unwrap(),
            drops,
            "{v}"
        );
        // The log replays: every applied move was applied exactly once, in the same order.
        replay_agrees(&log.0);
    }
}

#[test]
fn a_transient_fault_is_reported_with_the_outcome_and_replays() {
    for transport in FAULT_TRANSPORTS {
        let faults = "[[faults]]\nkind = \"teleport\"\ntarget = 0\nat_ms = 20\nto = [40, 40]\n\
                      [[faults]]\nkind = \"swap\"\ntarget = 1\nwith = 2\nat_ms = 60\n";
        let scn = scenario_with(10, 3, 14, None, faults);
        let log = TempFile::empty("teleport.log");
        let (v, code) = run_json(
            &scn.0,
            &[
                "--log",
                log.0.to_str().unwrap(),
                "--stall-ms",
                "2000",
                "--wall-limit-s",
                "20",
                "--transport",
                transport,
            ],
        );
        assert!(code == 0 || code == 1, "{v}");
        // The algorithm is not self-stabilising: after a transient fault any outcome is possible,
        // collisions included. What must hold: the outcome is the one the recorded run reached.
        // Replaying its log in-process gives its final configuration, which must be the reported
        // one, and the goal and collisions there decide the outcome.
        let run_log = model::runlog::read_run_log(&log.0).unwrap();
        let frames = sim::frames::run_frames(&run_log).unwrap();
        let last = frames.positions_at(frames.len() - 1);
        let reported: Vec<[i64; 2]> = v["final"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| [f["at"][0].as_i64().unwrap(), f["at"][1].as_i64().unwrap()])
            .collect();
        assert_eq!(
            last.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>(),
            reported,
            "{v}"
        );
        let collided = frames.steps.iter().any(|s| s.collision);
        let outcome = v["outcome"].as_str().unwrap();
        assert_eq!(outcome == "collision", collided, "{v}");
        if outcome == "success" {
            assert!(frames.goal_reached, "{v}");
        }
        assert_eq!(v["integrity"]["teleports"], 2, "{v}");
        let faults = v["faults"].as_array().unwrap();
        assert_eq!(faults.len(), 2, "{v}");
        let after = faults[0]["configuration_after"].as_array().unwrap();
        assert_eq!(after.len(), 10);
        assert_eq!(after[0], serde_json::json!([40, 40]), "{v}");
        replay_agrees(&log.0);
    }
}

/// Starts a slowed 8-robot run over `transport` and waits until its processes run; returns
/// the launcher and the run's id (from its marker).
fn start_slow_run(transport: &str) -> (std::process::Child, String) {
    let slow = uniform(8000, 12000);
    let scn = scenario_with(8, 3, 2, slow, "");
    let child = Command::new(bin_dir().join("launch"))
        .arg("run")
        .arg(&scn.0)
        .args(["--json", "--transport", transport])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let launcher = child.id();
    let mut id = None;
    wait_until(
        || {
            id = std::fs::read_dir("/dev/shm")
                .unwrap()
                .flatten()
                .find_map(|e| {
                    let name = e.file_name().to_string_lossy().into_owned();
                    let rid = name
                        .strip_prefix("robots-run-")?
                        .strip_suffix(".launcher")?
                        .to_string();
                    let marker = std::fs::read_to_string(e.path()).ok()?;
                    let pid = marker.split_whitespace().next()?;
                    (pid == launcher.to_string()).then_some(rid)
                });
            id.is_some() && run_processes_of(launcher).len() >= 10
        },
        "the run to start",
    );
    std::thread::sleep(std::time::Duration::from_millis(300));
    // Keep the scenario file alive until the launcher has read it.
    drop(scn);
    (child, id.unwrap())
}

fn finished_report(child: std::process::Child) -> serde_json::Value {
    let out = child.wait_with_output().unwrap();
    serde_json::from_slice(&out.stdout).unwrap()
}

/// A forged control message for slot 3, as an intruder without the run key would write it.
fn forged_restart() -> messages::ControlMsg {
    messages::ControlMsg {
        kind: messages::CONTROL_RESTARTED,
        slot: 3,
        counter: 1_000,
        ..Default::default()
    }
}

/// The run succeeded, and refused every forged move and a forged control message.
fn intruder_was_refused(v: &serde_json::Value) {
    assert_eq!(v["outcome"], "success", "{v}");
    let i = &v["integrity"];
    assert!(i["forged_moves"].as_u64().unwrap() >= 20, "{v}");
    assert!(i["forged_control"].as_u64().unwrap() >= 1, "{v}");
}

#[test]
fn a_hijack_attempt_over_iceoryx2_is_refused_and_reported_and_the_run_succeeds() {
    let (child, id) = start_slow_run("iceoryx2");
    let domain = messages::Domain::for_run(&id);
    let bus = messages::Bus::new(&domain, messages::Role::Agent(9999), 8).unwrap();
    // An idle reader on the moves service: it subscribes and never reads.
    let idle = bus.moves_subscriber().unwrap();
    let ports = bus.agent_ports(7).unwrap();
    let control = bus.injector_ports(false).unwrap();
    for seq in 0..20u64 {
        // "Slot 3 restarted", then a hello and moves for slot 3 from our own port.
        messages::transport::send(&control.control, forged_restart()).unwrap();
        control.mailboxes.ring_world();
        messages::transport::notify(&control.scheduler).unwrap();
        let hello = messages::MoveMsg {
            slot: 3,
            kind: messages::MOVE_KIND_HELLO,
            tag: [seq as u8; 16],
            ..Default::default()
        };
        messages::transport::send(&ports.moves, hello).unwrap();
        let forged = messages::MoveMsg {
            slot: 3,
            kind: messages::MOVE_KIND_MOVE,
            dir: 1,
            seq: 1_000_000 + seq,
            ..Default::default()
        };
        messages::transport::send(&ports.moves, forged).unwrap();
        ports.mailboxes.ring_world();
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let v = finished_report(child);
    drop((idle, ports, control));
    drop(bus);
    intruder_was_refused(&v);
    // The intruder's node is reported by its pid (it could have taken free port slots).
    let foreign = v["integrity"]["foreign_processes"].as_array().unwrap();
    assert!(
        foreign
            .iter()
            .any(|p| p.as_u64() == Some(std::process::id() as u64)),
        "{v}"
    );
}

#[test]
fn a_hijack_attempt_over_unix_sockets_is_refused_and_the_run_succeeds() {
    let (child, id) = start_slow_run("uds");
    let domain = messages::Domain::for_run(&id);
    // An intruder introduces itself as the agent of slot 3 (without the slot's proof) to the
    // world-server and the scheduler, and sends control frames and moves.
    let mut intruder = messages::uds::UdsAgent::connect(domain.root(), 3, [0; 16]).unwrap();
    let mut injector = messages::uds::UdsInjector::new(domain.root(), false);
    use messages::{AgentLink, InjectorLink};
    for seq in 0..20u64 {
        injector.control(forged_restart()).unwrap();
        let forged = messages::MoveMsg {
            slot: 3,
            kind: messages::MOVE_KIND_MOVE,
            dir: 1,
            seq: 1_000_000 + seq,
            ..Default::default()
        };
        intruder.send_move(forged).unwrap();
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let v = finished_report(child);
    drop(intruder);
    intruder_was_refused(&v);
}

#[test]
fn a_hijack_attempt_over_zenoh_is_refused_and_reported_and_the_run_succeeds() {
    let (child, id) = start_slow_run("zenoh");
    let mut domain = messages::Domain::for_run(&id);
    use messages::{AgentLink, InjectorLink};
    // A stranger on the run's router, without the run's zenoh key: everything it publishes is
    // dropped before any role reads it (nothing reaches the world to be counted).
    domain.bus_key = Some(messages::auth::Key([7; 32]));
    let mut stranger = messages::zenoh_bus::ZenohAgent::open(&domain, 3).unwrap();
    let mut stranger_injector = messages::zenoh_bus::ZenohInjector::open(&domain, false).unwrap();
    for seq in 0..20u64 {
        stranger_injector.control(forged_restart()).unwrap();
        let forged = messages::MoveMsg {
            slot: 3,
            kind: messages::MOVE_KIND_MOVE,
            dir: 1,
            seq: 2_000_000 + seq,
            ..Default::default()
        };
        stranger.send_move(forged).unwrap();
    }
    // An intruder that has the run's zenoh key (a process of the run's user that reads the
    // agents' setup file) joins as a second "agent" of slot 3: a zenoh sample names no sender,
    // so only the slot's proof tells it apart; it sends control and moves.
    let setup = std::env::temp_dir()
        .join(format!("robots-run-{id}"))
        .join("agent-setup.json");
    let setup: serde_json::Value = serde_json::from_slice(&std::fs::read(&setup).unwrap()).unwrap();
    domain.bus_key = messages::auth::Key::from_hex(setup["bus_key"].as_str().unwrap());
    let mut intruder = messages::zenoh_bus::ZenohAgent::open(&domain, 3).unwrap();
    let mut injector = messages::zenoh_bus::ZenohInjector::open(&domain, false).unwrap();
    for seq in 0..20u64 {
        injector.control(forged_restart()).unwrap();
        let forged = messages::MoveMsg {
            slot: 3,
            kind: messages::MOVE_KIND_MOVE,
            dir: 1,
            seq: 1_000_000 + seq,
            ..Default::default()
        };
        intruder.send_move(forged).unwrap();
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let v = finished_report(child);
    drop((intruder, injector, stranger, stranger_injector));
    intruder_was_refused(&v);
    // The stranger's 20 moves never reached the world (only the intruder's are counted).
    assert!(v["integrity"]["forged_moves"].as_u64().unwrap() < 40, "{v}");
}

#[test]
fn bad_fault_descriptions_are_refused_with_the_field() {
    let scn = scenario_with(
        8,
        3,
        2,
        None,
        "[[faults]]\nkind = \"crash-stop\"\ntarget = 99\nat_ms = 1\n",
    );
    let out = Command::new(bin_dir().join("launch"))
        .arg("run")
        .arg(&scn.0)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("faults[0].target") && err.contains("99"),
        "{err}"
    );
    let out = Command::new(bin_dir().join("launch"))
        .args(["run", "--fault", "pause:target=1"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("exactly one trigger"));
}

#[test]
fn the_scheduler_killed_mid_run_and_restarted_carries_on() {
    for transport in FAULT_TRANSPORTS {
        let faults = "[[faults]]\nkind = \"crash-scheduler\"\nafter_moves = 40\ndelay_ms = 150\n";
        let scn = scenario_with(12, 4, 3, uniform(0, 1000), faults);
        let log = TempFile::empty("sched.log");
        let (v, code) = run_json(
            &scn.0,
            &["--log", log.0.to_str().unwrap(), "--transport", transport],
        );
        assert_eq!(code, 0, "{v}");
        check_run(&v, 12);
        let effect = v["faults"][0]["effect"].as_str().unwrap();
        assert!(
            effect.contains("SIGKILL to the scheduler") && effect.contains("restarted as pid"),
            "{v}"
        );
        // The journal is written by the world-server, so the crash lost nothing of the run log.
        replay_agrees(&log.0);
    }
}

#[test]
fn the_world_server_killed_mid_run_recovers_from_its_journal() {
    for transport in FAULT_TRANSPORTS {
        let faults =
            "[[faults]]\nkind = \"crash-world-server\"\nafter_moves = 40\ndelay_ms = 200\n";
        let scn = scenario_with(12, 4, 3, uniform(0, 1000), faults);
        let log = TempFile::empty("world.log");
        let (v, code) = run_json(
            &scn.0,
            &["--log", log.0.to_str().unwrap(), "--transport", transport],
        );
        assert_eq!(code, 0, "{v}");
        check_run(&v, 12);
        let effect = v["faults"][0]["effect"].as_str().unwrap();
        assert!(
            effect.contains("SIGKILL to the world-server") && effect.contains("restarted as pid"),
            "{v}"
        );
        // The journal shows every applied move exactly once: no cycle lands twice, and the steps it
        // records are exactly the moves the run made.
        assert_eq!(
            steps_landed_once(&log.0),
            v["moves"].as_u64().unwrap(),
            "{v}"
        );
        replay_agrees(&log.0);
    }
}
