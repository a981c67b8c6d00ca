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
