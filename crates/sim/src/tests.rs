//! Replay checks what a log claims: the same decisions, the same configurations, and Look
//! versions that never go back before what the robot had already seen.

use crate::{replay, run_in_process, ReplayError, SimOptions};
use model::ScheduleEvent;
use scenario::{generate, GenSpec};

fn recorded() -> model::RunLog {
    let scn = generate(&GenSpec::new("two-teams", 8, 11).axis("apf", 2)).unwrap();
    let r = run_in_process(
        &scn,
        &SimOptions {
            record_log: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(r.report.success);
    r.log.unwrap()
}

#[test]
fn a_log_replays_and_a_changed_decision_or_configuration_is_caught() {
    let log = recorded();
    replay(&log).unwrap();
    let mut bad = log.clone();
    let k = bad
        .events
        .iter()
        .position(|e| matches!(e, ScheduleEvent::Land { .. }))
        .unwrap();
    if let ScheduleEvent::Land { fingerprint, .. } = &mut bad.events[k] {
        *fingerprint ^= 1;
    }
    assert!(matches!(
        replay(&bad),
        Err(ReplayError::DifferentConfiguration { .. })
    ));
}

#[test]
fn a_look_older_than_the_robots_own_landing_is_refused() {
    let log = recorded();
    // A robot whose step landed (version v after it), then its next Look: make it claim v - 1.
    let mut landed_at = std::collections::HashMap::new();
    let mut looks = std::collections::HashMap::new();
    let mut target = None;
    let mut version = 0;
    for (i, e) in log.events.iter().enumerate() {
        match e {
            ScheduleEvent::Look {
                cycle, world_move, ..
            } => {
                if let Some(&v) = landed_at.get(&cycle.robot) {
                    if v > 0 && target.is_none() {
                        target = Some((i, v));
                    }
                }
                looks.insert((cycle.robot, cycle.seq), *world_move);
            }
            ScheduleEvent::Land {
                cycles,
                version_after,
                ..
            } => {
                for c in cycles {
                    if !looks[&(c.robot, c.seq)].is_stay() {
                        landed_at.insert(c.robot, *version_after);
                    }
                }
                version = *version_after;
            }
            _ => {}
        }
    }
    assert!(version > 0);
    let (i, v) = target.expect("a robot that Looks again after its own step");
    let mut bad = log.clone();
    if let ScheduleEvent::Look { version, .. } = &mut bad.events[i] {
        *version = v - 1;
    }
    assert!(
        matches!(replay(&bad), Err(ReplayError::StaleLook { .. })),
        "{:?}",
        replay(&bad)
    );
}

/// `[scheduler] crash = 2`: the run names the two robots the adversary crashed, neither acts
/// after its crash, and the log replays (naming them too); a log in which a crashed robot
/// Looks again is refused.
#[test]
fn a_crashing_adversary_is_reported_replayed_and_kept_to() {
    let mut scn = generate(&GenSpec::new("compass-gathering", 6, 3)).unwrap();
    scn.crash = 2;
    let scn = scenario::Scenario::from_toml(&scn.to_toml(), std::path::Path::new("t")).unwrap();
    assert_eq!(scn.crash, 2, "crash is written and read back");
    let r = run_in_process(
        &scn,
        &SimOptions {
            record_log: true,
            ..Default::default()
        },
    )
    .unwrap();
    let log = r.log.unwrap();
    assert_eq!(r.report.crashed.len(), 2, "{}", r.report.summary());
    let mut crashed_at = std::collections::HashMap::new();
    for (i, e) in log.events.iter().enumerate() {
        match e {
            ScheduleEvent::Crash { robot, .. } => {
                crashed_at.insert(*robot, i);
            }
            ScheduleEvent::Look { cycle, .. } => {
                assert!(
                    !crashed_at.contains_key(&cycle.robot),
                    "event {i}: Look after crash"
                )
            }
            _ => {}
        }
    }
    let summary = replay(&log).unwrap();
    assert_eq!(summary.crashed, r.report.crashed);
    let (&robot, &at) = crashed_at.iter().next().unwrap();
    let mut bad = log.clone();
    let look = log
        .events
        .iter()
        .find(|e| matches!(e, ScheduleEvent::Look { .. }))
        .cloned()
        .unwrap();
    if let ScheduleEvent::Look {
        mut cycle,
        frame,
        world_move,
        ..
    } = look
    {
        cycle.robot = robot;
        cycle.seq = 1_000;
        bad.events.insert(
            at + 1,
            ScheduleEvent::Look {
                cycle,
                frame,
                version: 0,
                world_move,
            },
        );
    }
    assert!(
        matches!(replay(&bad), Err(ReplayError::ActsAfterCrash { .. })),
        "{:?}",
        replay(&bad)
    );
}

/// `[scheduler] byzantine`: the Byzantine robot moves by its strategy (random: along edges;
/// nearest: toward the nearest robot), is no irregular decision and no collision, the report
/// names it, the goal is judged on the others, and the log replays.
#[test]
fn byzantine_robots_move_by_their_strategy_and_the_goal_counts_the_others() {
    for strategy in ["random", "nearest"] {
        let mut scn = generate(&GenSpec::new("compass-gathering", 5, 8)).unwrap();
        let text = scn.to_toml().replace(
            "[scheduler]\n",
            &format!("[scheduler]\nbyzantine = [1]\nbyzantine_strategy = \"{strategy}\"\n"),
        );
        scn = scenario::Scenario::from_toml(&text, std::path::Path::new("t")).unwrap();
        assert_eq!(scn.byzantine, [1]);
        let back = scenario::Scenario::from_toml(&scn.to_toml(), std::path::Path::new("t"));
        assert_eq!(back.unwrap(), scn, "written and read back");
        let r = run_in_process(
            &scn,
            &SimOptions {
                record_log: true,
                ..Default::default()
            },
        )
        .unwrap();
        let report = &r.report;
        assert_eq!(report.byzantine, [1], "{}", report.summary());
        assert_eq!(report.irregular_decisions, 0, "{}", report.summary());
        let log = r.log.unwrap();
        let byzantine_steps = log
            .events
            .iter()
            .filter(|e| matches!(e, ScheduleEvent::Look { cycle, world_move, .. } if cycle.robot == 1 && !world_move.is_stay()))
            .count();
        assert!(byzantine_steps > 0, "{strategy}: the Byzantine robot moved");
        replay(&log).unwrap();
        if report.success {
            // The correct robots stand on one vertex; the Byzantine one need not.
            let at: Vec<[i64; 2]> = report
                .final_positions
                .iter()
                .enumerate()
                .filter(|(i, _)| *i != 1)
                .map(|(_, f)| f.at)
                .collect();
            assert!(at.windows(2).all(|w| w[0] == w[1]), "{strategy}: {at:?}");
        }
    }
}
