//! The schedulers added beside FSYNC, SSYNC and ASYNC (sequential, permutation, bounded,
//! k-async) in the multi-process runtime: robot processes succeed under each and the logs
//! replay; the run log shows each scheduler's definition held (one robot per round in turn,
//! passes that hold every robot once, no robot left out k rounds, no robot Looking more than k
//! times inside another's cycle).

use model::{Policy, ScheduleEvent, SequentialOrder};
use std::ffi::OsString;
use swarm_tests::*;

/// A multi-process run of the two-team algorithm (8 robots) under `policy`; its run log.
fn run_under(policy: Policy, k: u32, order: SequentialOrder, name: &str) -> model::RunLog {
    let mut scn = two_teams(8, 2, 4);
    scn.policy = policy;
    scn.k = k;
    scn.order = order;
    let file = scenario_file(&scn, &format!("{name}.toml"));
    let log = TempFile::empty(&format!("{name}.robolog"));
    check_run(&run(&file.0, Some(&log.0)), 8);
    let out = launch_ok([OsString::from("replay"), log.0.clone().into()]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("replay agrees"));
    model::runlog::read_run_log(&log.0).unwrap()
}

/// The robots of each landing, in order.
fn landings(log: &model::RunLog) -> Vec<Vec<u32>> {
    log.events
        .iter()
        .filter_map(|e| match e {
            ScheduleEvent::Land { cycles, .. } => Some(cycles.iter().map(|c| c.robot).collect()),
            _ => None,
        })
        .collect()
}

#[test]
fn sequential_runs_one_robot_at_a_time_in_its_order() {
    let log = run_under(Policy::Sequential, 1, SequentialOrder::RoundRobin, "seq-rr");
    let rounds = landings(&log);
    assert!(rounds.iter().all(|r| r.len() == 1), "one robot per round");
    let turns: Vec<u32> = rounds.concat();
    assert!(
        turns.iter().enumerate().all(|(i, &r)| r == (i % 8) as u32),
        "round-robin: {turns:?}"
    );
    let list = SequentialOrder::Slots(vec![7, 6, 5, 4, 3, 2, 1, 0, 0]);
    let log = run_under(Policy::Sequential, 1, list, "seq-list");
    let turns: Vec<u32> = landings(&log).concat();
    let order = [7, 6, 5, 4, 3, 2, 1, 0, 0];
    assert!(
        turns.iter().enumerate().all(|(i, &r)| r == order[i % 9]),
        "{turns:?}"
    );
}

#[test]
fn permutation_passes_hold_every_robot_once() {
    let log = run_under(Policy::Permutation, 1, SequentialOrder::RoundRobin, "perm");
    let turns: Vec<u32> = landings(&log).concat();
    for pass in turns.chunks_exact(8) {
        let mut sorted = pass.to_vec();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..8).collect::<Vec<u32>>(), "{turns:?}");
    }
}

#[test]
fn bounded_rounds_leave_no_robot_out_for_k_rounds() {
    let log = run_under(Policy::Bounded, 3, SequentialOrder::RoundRobin, "bounded");
    let rounds = landings(&log);
    for window in rounds.windows(3) {
        for r in 0..8 {
            assert!(window.iter().any(|w| w.contains(&r)), "{rounds:?}");
        }
    }
}

/// The in-process run log of the two-team algorithm (8 robots) under `policy`.
fn sim_under(policy: Policy, k: u32) -> model::RunLog {
    let mut scn = two_teams(8, 2, 4);
    scn.policy = policy;
    scn.k = k;
    let opts = sim::SimOptions {
        record_log: true,
        ..Default::default()
    };
    sim::run_in_process(&scn, &opts).unwrap().log.unwrap()
}

#[test]
fn k_async_lets_no_robot_look_more_than_k_times_inside_another_cycle() {
    for k in [1u32, 2] {
        // In process: the log's order is the demon's. (A multi-process log records each Look
        // when its move reaches the world, not when the scheduler activated it, so its order
        // is not the demon's; it is checked to succeed and replay.)
        run_under(Policy::KAsync, k, SequentialOrder::RoundRobin, "k-async");
        let log = sim_under(Policy::KAsync, k);
        // Each robot's cycle under way (from its Look to its landing), and how often each other
        // robot Looked inside it.
        let mut open: Vec<Option<[u32; 8]>> = vec![None; 8];
        for e in &log.events {
            match e {
                ScheduleEvent::Look { cycle, .. } => {
                    let r = cycle.robot as usize;
                    for (p, inside) in open.iter_mut().enumerate() {
                        if let (true, Some(counts)) = (p != r, inside.as_mut()) {
                            counts[r] += 1;
                            assert!(counts[r] <= k, "k = {k}: robot {r} inside {p}'s cycle");
                        }
                    }
                    open[r] = Some([0; 8]);
                }
                ScheduleEvent::Land { cycles, .. } => {
                    for c in cycles {
                        open[c.robot as usize] = None;
                    }
                }
                ScheduleEvent::Drop { cycle } => open[cycle.robot as usize] = None,
                _ => {}
            }
        }
    }
}

#[test]
fn a_scheduler_without_its_k_or_with_an_unfair_order_is_refused_before_the_run() {
    for (body, what) in [
        ("kind = \"bounded\"\nk = 0", "scheduler.k"),
        ("kind = \"k-async\"", "scheduler.k"),
        ("kind = \"sequential\"\norder = [0, 1]", "scheduler.order"),
    ] {
        let text = format!(
            "[scheduler]\n{body}\n[algorithm]\nname = \"compass-gathering\"\n[model]\n\
             axes = \"compass\"\n[[robots]]\nat = [0, 0]\n[[robots]]\nat = [2, 0]\n\
             [[robots]]\nat = [0, 3]\n"
        );
        let f = TempFile::with("bad-scheduler.toml", text.as_bytes());
        for cmd in ["sim", "run", "explore"] {
            let out = launch([OsString::from(cmd), f.0.clone().into()]);
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{cmd} {body}: {err}");
            assert!(err.contains(what), "{cmd} {body}: {err}");
        }
    }
}

/// The final fingerprint `launch replay` reports for a run log.
fn replayed_fingerprint(log: &std::path::Path) -> String {
    let out = launch_ok([OsString::from("replay"), log.into()]);
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    text.split("final fingerprint ")
        .nth(1)
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|| panic!("no fingerprint in {text}"))
}

#[test]
fn a_run_logs_schedule_as_a_script_makes_the_same_run_in_both_runtimes() {
    let scn = two_teams(6, 2, 9);
    let file = scenario_file(&scn, "script-source.toml");
    let source = TempFile::empty("script-source.robolog");
    launch_ok([
        OsString::from("sim"),
        file.0.clone().into(),
        "--log".into(),
        source.0.clone().into(),
    ]);
    let name = source.0.file_name().unwrap().to_string_lossy().into_owned();
    let text = scn.to_toml().replace(
        "kind = \"async\"",
        &format!("kind = \"script\"\nscript = {name:?}"),
    );
    assert!(text.contains("kind = \"script\""), "{text}");
    let scripted = TempFile::with("scripted.toml", text.as_bytes());
    let (in_process, processes) = (
        TempFile::empty("scripted-sim.robolog"),
        TempFile::empty("scripted-run.robolog"),
    );
    launch_ok([
        OsString::from("sim"),
        scripted.0.clone().into(),
        "--log".into(),
        in_process.0.clone().into(),
    ]);
    check_run(&run(&scripted.0, Some(&processes.0)), 6);
    let want = replayed_fingerprint(&source.0);
    assert_eq!(replayed_fingerprint(&in_process.0), want);
    assert_eq!(replayed_fingerprint(&processes.0), want);
}

#[test]
fn a_csv_script_is_followed_step_by_step_and_a_bad_one_is_refused_naming_the_step() {
    let body = |script: &str| {
        format!(
            "[scheduler]\nkind = \"script\"\n{script}\n[algorithm]\nname = \"compass-gathering\"\n\
             [model]\naxes = \"compass\"\n[[robots]]\nat = [0, 0]\n[[robots]]\nat = [2, 0]\n\
             [[robots]]\nat = [0, 3]\n"
        )
    };
    // By hand: robots 1 and 0 Look at the start; 1 steps left (to [1, 0]), then 0 stays (it
    // is the smallest robot); robot 2 Looks after both and steps down.
    let steps = "look,0,0\\nlook,1,0\\nland,1\\nland,0\\nlook,2,0\\nland,2\\n";
    let f = TempFile::with(
        "script-inline.toml",
        body(&format!("script = {{ steps = \"{steps}\" }}")).as_bytes(),
    );
    let out = launch([OsString::from("sim"), f.0.clone().into(), "--json".into()]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(out.status.code(), Some(1), "not gathered yet: {v}");
    assert_eq!(v["reason"], "the script has no step left", "{v}");
    assert_eq!(v["moves"], 2, "{v}");
    let at: Vec<(i64, i64)> = v["final"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| (r["at"][0].as_i64().unwrap(), r["at"][1].as_i64().unwrap()))
        .collect();
    assert_eq!(at, [(0, 0), (1, 0), (0, 2)], "{v}");
    // A restarted scheduler could not know how far the script went.
    let crash = TempFile::with(
        "script-crash.toml",
        format!(
            "{}[[faults]]\nkind = \"crash-scheduler\"\nat_ms = 1\n",
            body(&format!("script = {{ steps = \"{steps}\" }}"))
        )
        .as_bytes(),
    );
    let out = launch([OsString::from("run"), crash.0.clone().into()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("faults[0].kind") && err.contains("script"),
        "{err}"
    );
    for (script, why) in [
        (
            "script = { steps = \"look,5,0\" }",
            "robot 5 is not one of the 3",
        ),
        ("script = { steps = \"land,0\" }", "no move to land"),
        ("script = { steps = \"look,0,0\\nlook,0,0\" }", "step 2"),
        (
            "script = { steps = \"look,0,3\" }",
            "frame 3 is not one the model allows",
        ),
        ("script = { steps = \"jump,0\" }", "line 1"),
        ("script = \"no-such-script.csv\"", "no-such-script.csv"),
        ("", "script needs script"),
    ] {
        let f = TempFile::with("bad-script.toml", body(script).as_bytes());
        for cmd in ["sim", "run"] {
            let out = launch([OsString::from(cmd), f.0.clone().into()]);
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{script}: {err}");
            assert!(
                err.contains("scheduler.script") && err.contains(why),
                "{script}: {err}"
            );
        }
    }
}

/// A ring of 10 with the stand-up rendezvous (P06) from {0, 4} under FSYNC, the adversary
/// crashing `crash` robots.
fn p06_text(crash: u32) -> String {
    format!(
        "seed = 3\n[scheduler]\nkind = \"fsync\"\ncrash = {crash}\n[algorithm]\n\
         name = \"ring-standup-rendezvous\"\n[model]\nspace = {{ ring = 10 }}\n\
         multiplicity = \"none\"\n[[robots]]\nat = 0\n[[robots]]\nat = 4\n"
    )
}

/// `[scheduler] crash`: the adversary crashes robots in robot processes as in process. P06's
/// rendezvous meets although one robot is crashed (as its paper and the explorer say), the
/// report and the run log name the crashed robot, the log replays, and as a script it remakes
/// the same run in process. A crash count above the robot count is refused in every tool.
#[test]
fn the_adversary_crashes_robot_processes_and_the_run_names_and_replays_them() {
    let f = TempFile::with("p06-crash.toml", p06_text(1).as_bytes());
    let log = TempFile::empty("p06-crash.robolog");
    let report = run(&f.0, Some(&log.0));
    check_run(&report, 2);
    let crashed = report["crashed"].as_array().expect("the crashed robots");
    assert_eq!(crashed.len(), 1, "{report}");
    let events = model::runlog::read_run_log(&log.0).unwrap().events;
    let at = events
        .iter()
        .position(|e| matches!(e, ScheduleEvent::Crash { .. }))
        .expect("a crash event");
    let victim = crashed[0].as_u64().unwrap() as u32;
    assert!(
        events[at..].iter().all(|e| match e {
            ScheduleEvent::Look { cycle, .. } => cycle.robot != victim,
            _ => true,
        }),
        "robot {victim} Looks after its crash"
    );
    let out = launch_ok([OsString::from("replay"), log.0.clone().into()]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("replay agrees"));
    let name = log.0.file_name().unwrap().to_string_lossy().into_owned();
    let scripted = p06_text(1).replace(
        "kind = \"fsync\"\ncrash = 1",
        &format!("kind = \"script\"\nscript = {name:?}"),
    );
    let scripted = TempFile::with("p06-scripted.toml", scripted.as_bytes());
    let again = TempFile::empty("p06-scripted.robolog");
    launch_ok([
        OsString::from("sim"),
        scripted.0.clone().into(),
        "--log".into(),
        again.0.clone().into(),
    ]);
    assert_eq!(replayed_fingerprint(&again.0), replayed_fingerprint(&log.0));
    let bad = TempFile::with("p06-crash-3.toml", p06_text(3).as_bytes());
    for cmd in ["sim", "run", "explore"] {
        let out = launch([OsString::from(cmd), bad.0.clone().into()]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{cmd}: {err}");
        assert!(err.contains("scheduler.crash"), "{cmd}: {err}");
    }
}

/// P07's luminous gathering on a ring of 7 from {0, 1, 2}, ASYNC with these events.
fn p07_text(events: &str) -> String {
    format!(
        "seed = 5\n[scheduler]\nkind = \"async\"\nevents = \"{events}\"\n[algorithm]\n\
         name = \"ring-gathering-luminous-async\"\n[model]\nspace = {{ ring = 7 }}\n\
         multiplicity = \"none\"\nvisibility = 1\ncolors = 3\n\
         [[robots]]\nat = 0\n[[robots]]\nat = 1\n[[robots]]\nat = 2\n"
    )
}

/// The cycle trace shows each cycle's Compute event (an instant on the world-server's row of
/// its robot, inside the cycle) where Compute is an event of its own, and none where not.
fn compute_events_in_the_trace(trace: &std::path::Path, events: &str) {
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(trace).unwrap()).unwrap();
    let all = doc["traceEvents"].as_array().unwrap();
    let key = |e: &serde_json::Value| (e["args"]["slot"].as_u64(), e["args"]["seq"].as_u64());
    let cycles: std::collections::HashMap<_, _> = all
        .iter()
        .filter(|e| e["name"] == "cycle")
        .map(|e| {
            let ts = e["ts"].as_f64().unwrap();
            (key(e), (ts, ts + e["dur"].as_f64().unwrap()))
        })
        .collect();
    let computes: Vec<&serde_json::Value> = all
        .iter()
        .filter(|e| e["name"] == "compute_event")
        .collect();
    if events == "look+compute+move" {
        assert!(!cycles.is_empty());
        assert_eq!(computes.len(), cycles.len(), "one Compute event a cycle");
        for c in computes {
            let (start, end) = cycles[&key(c)];
            let at = c["ts"].as_f64().unwrap();
            assert!(
                start <= at && at <= end,
                "{c} inside its cycle {start}..{end}"
            );
        }
    } else {
        assert!(computes.is_empty(), "{events}: no Compute event of its own");
    }
}

/// `[scheduler] events`: with Look, Compute and Move apart, P07 gathers in robot processes as
/// in process (its paper's model); the run logs hold a Compute record for every cycle between
/// its Look and its landing, with any light change right after it; the multi-process log
/// replays and, as a script, remakes the same run in process. With Compute and Move atomic
/// every light change comes right before its landing. Events given to a round scheduler are
/// refused.
#[test]
fn look_compute_and_move_apart_in_both_runtimes() {
    for events in ["look+compute+move", "look+compute-move"] {
        let f = TempFile::with("p07-events.toml", p07_text(events).as_bytes());
        let log = TempFile::empty("p07-events.robolog");
        let trace = TempFile::empty("p07-events-trace.json");
        let report = run_with(
            &f.0,
            &[
                "--log".into(),
                log.0.clone().into(),
                "--trace".into(),
                trace.0.clone().into(),
            ],
        );
        check_run(&report, 3);
        compute_events_in_the_trace(&trace.0, events);
        let sim_log = TempFile::empty("p07-events-sim.robolog");
        let out = launch_ok([
            OsString::from("sim"),
            f.0.clone().into(),
            "--json".into(),
            "--log".into(),
            sim_log.0.clone().into(),
        ]);
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["outcome"], "success", "{events}: {v}");
        for path in [&log.0, &sim_log.0] {
            let events_of = model::runlog::read_run_log(path).unwrap().events;
            let mut computed = std::collections::HashSet::new();
            let mut lights = 0;
            for (i, e) in events_of.iter().enumerate() {
                match e {
                    ScheduleEvent::Compute { cycle } => {
                        assert_eq!(events, "look+compute+move");
                        computed.insert((cycle.robot, cycle.seq));
                    }
                    ScheduleEvent::Light { cycle, .. } => {
                        lights += 1;
                        let before = &events_of[i - 1];
                        match events {
                            "look+compute+move" => assert!(
                                matches!(before, ScheduleEvent::Compute { cycle: c } if c == cycle),
                                "{events}: a light shows at its Compute: {before:?}"
                            ),
                            _ => assert!(
                                matches!(events_of.get(i + 1), Some(ScheduleEvent::Land { cycles, .. }) if cycles.contains(cycle)),
                                "{events}: a light shows at its landing"
                            ),
                        }
                    }
                    ScheduleEvent::Land { cycles, .. } if events == "look+compute+move" => {
                        for c in cycles {
                            assert!(
                                computed.contains(&(c.robot, c.seq)),
                                "lands before its Compute"
                            );
                        }
                    }
                    _ => {}
                }
            }
            assert!(lights > 0, "P07 changes its lights");
        }
        let out = launch_ok([OsString::from("replay"), log.0.clone().into()]);
        assert!(String::from_utf8_lossy(&out.stdout).contains("replay agrees"));
        let name = log.0.file_name().unwrap().to_string_lossy().into_owned();
        let scripted = p07_text(events).replace(
            "kind = \"async\"",
            &format!("kind = \"script\"\nscript = {name:?}"),
        );
        let scripted = TempFile::with("p07-scripted.toml", scripted.as_bytes());
        let again = TempFile::empty("p07-scripted.robolog");
        launch_ok([
            OsString::from("sim"),
            scripted.0.clone().into(),
            "--log".into(),
            again.0.clone().into(),
        ]);
        assert_eq!(
            replayed_fingerprint(&again.0),
            replayed_fingerprint(&log.0),
            "{events}"
        );
    }
    let rounds = p07_text("look+compute+move").replace("kind = \"async\"", "kind = \"fsync\"");
    let bad = TempFile::with("p07-fsync-events.toml", rounds.as_bytes());
    for cmd in ["sim", "run"] {
        let out = launch([OsString::from(cmd), bad.0.clone().into()]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{cmd}: {err}");
        assert!(err.contains("scheduler.events"), "{cmd}: {err}");
    }
}

/// Byzantine robots are refused where the problem states no rule for them (the two-team
/// problem) and given a program of their own, with exit 2 naming the field. Where they are
/// defined, robot processes run them as `sim` does: the Byzantine agent moves by the strategy,
/// the report names it, the goal counts the others, the run ends and its log replays; the
/// explorer finds the Byzantine robot leading the others away for ever (exit 1), and its
/// counterexample replays.
#[test]
fn byzantine_robots_in_every_tool() {
    let mut scn = two_teams(6, 2, 4);
    scn.policy = Policy::Fsync;
    let text = scn
        .to_toml()
        .replace("[scheduler]\n", "[scheduler]\nbyzantine = 1\n");
    let f = TempFile::with("byzantine-two-teams.toml", text.as_bytes());
    for cmd in ["sim", "run", "explore"] {
        let out = launch([OsString::from(cmd), f.0.clone().into()]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{cmd}: {err}");
        assert!(
            err.contains("scheduler.byzantine") && err.contains("no rule"),
            "{cmd}: {err}"
        );
    }
    let compass = |kind: &str, strategy: &str, extra: &str| {
        format!(
            "seed = 4\n[scheduler]\nkind = \"{kind}\"\nbyzantine = [2]\n\
             byzantine_strategy = \"{strategy}\"\n[algorithm]\nname = \"compass-gathering\"\n\
             [model]\naxes = \"compass\"\n[[robots]]\nat = [1, 0]\n[[robots]]\nat = [3, 0]\n\
             [[robots]]\nat = [0, 0]\n{extra}"
        )
    };
    let own = TempFile::with(
        "byzantine-own-agent.toml",
        compass("async", "random", "agent = [\"python3\", \"x.py\"]\n").as_bytes(),
    );
    let out = launch([OsString::from("sim"), own.0.clone().into()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("robots[2].agent"), "{err}");
    for (kind, strategy) in [("async", "nearest"), ("fsync", "random")] {
        let f = TempFile::with(
            "byzantine-compass.toml",
            compass(kind, strategy, "").as_bytes(),
        );
        let log = TempFile::empty("byzantine-compass.robolog");
        let report = run(&f.0, Some(&log.0));
        check_run(&report, 3);
        assert_eq!(report["byzantine"], serde_json::json!([2]), "{report}");
        assert_eq!(report["irregular_decisions"], 0, "{report}");
        let events = model::runlog::read_run_log(&log.0).unwrap().events;
        let moved = events.iter().any(|e| {
            matches!(e, ScheduleEvent::Look { cycle, world_move, .. } if cycle.robot == 2 && !world_move.is_stay())
        });
        assert!(moved, "{kind} {strategy}: the Byzantine robot moved");
        let out = launch_ok([OsString::from("replay"), log.0.clone().into()]);
        assert!(String::from_utf8_lossy(&out.stdout).contains("replay agrees"));
        let out = launch_ok([OsString::from("sim"), f.0.clone().into(), "--json".into()]);
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["byzantine"], serde_json::json!([2]), "{v}");
    }
    let f = TempFile::with(
        "byzantine-explore.toml",
        compass("fsync", "random", "").as_bytes(),
    );
    let written = TempFile::empty("byzantine-counterexample.robolog");
    let out = launch([
        OsString::from("explore"),
        f.0.clone().into(),
        "--policy".into(),
        "fsync".into(),
        "--counterexample".into(),
        written.0.clone().into(),
    ]);
    assert_eq!(
        out.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = launch_ok([OsString::from("replay"), written.0.clone().into()]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("replay agrees"));
}
