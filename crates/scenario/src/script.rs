//! Schedules given step by step (`[scheduler] kind = "script"`): the CSV form a user writes
//! (or a paper's figure is transcribed into), and the schedule of a run log. Reads and writes
//! the form only; whether a script can be run is `model::check_script`'s.
//!
//! CSV, one step a line (blank lines and `#` comments skipped, an optional header line
//! `event,robots,frames`): `look,R,F` (robot R Looks and Computes in frame F, an isometry
//! index 0..7), `land,R` (its move lands), `round,R1 R2 ...,F1 F2 ...` (those robots' whole
//! cycles, together), `compute,R` (robot R, which Looked, Computes: with `[scheduler] events =
//! "look+compute+move"`), `crash,R` (the adversary crashes robot R: it never acts again).

use grid::Iso;
use model::{ScheduleEvent, Slot, Step};

/// The most steps a script may have.
pub const MAX_SCRIPT_STEPS: usize = 1_000_000;

fn slot(text: &str) -> Result<Slot, String> {
    text.trim()
        .parse()
        .map_err(|_| format!("{text:?} is not a robot number"))
}

fn frame(text: &str) -> Result<Iso, String> {
    text.trim()
        .parse::<u8>()
        .ok()
        .and_then(Iso::from_index)
        .ok_or_else(|| format!("{text:?} is not a frame (0 to 7)"))
}

/// Parses the CSV form; the error names the line (1-based).
pub fn parse_csv(text: &str) -> Result<Vec<Step>, String> {
    let mut steps = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() || (i == 0 && line.starts_with("event")) {
            continue;
        }
        if steps.len() == MAX_SCRIPT_STEPS {
            return Err(format!("more than {MAX_SCRIPT_STEPS} steps"));
        }
        let at = |why: String| format!("line {}: {why}", i + 1);
        let fields: Vec<&str> = line.split(',').collect();
        let step = match fields.as_slice() {
            ["look", r, f] => Step::Look {
                robot: slot(r).map_err(at)?,
                frame: frame(f).map_err(at)?,
            },
            ["land", r] => Step::Land {
                robot: slot(r).map_err(at)?,
            },
            ["crash", r] => Step::Crash {
                robot: slot(r).map_err(at)?,
            },
            ["compute", r] => Step::Compute {
                robot: slot(r).map_err(at)?,
            },
            ["round", rs, fs] => {
                let robots: Vec<Slot> = rs
                    .split_whitespace()
                    .map(slot)
                    .collect::<Result<_, _>>()
                    .map_err(at)?;
                let frames: Vec<Iso> = fs
                    .split_whitespace()
                    .map(frame)
                    .collect::<Result<_, _>>()
                    .map_err(at)?;
                if robots.len() != frames.len() || robots.is_empty() {
                    return Err(at(format!(
                        "a round of {} robots needs as many frames, not {}",
                        robots.len(),
                        frames.len()
                    )));
                }
                Step::Round {
                    robots: robots.into_iter().zip(frames).collect(),
                }
            }
            _ => {
                return Err(at(format!(
                    "{line:?} is not `look,R,F`, `compute,R`, `land,R`, `round,R1 R2,F1 F2` or `crash,R`"
                )))
            }
        };
        steps.push(step);
    }
    Ok(steps)
}

/// The CSV form of `steps` (what `parse_csv` reads back).
pub fn to_csv(steps: &[Step]) -> String {
    let mut out = String::new();
    for step in steps {
        let line = match step {
            Step::Look { robot, frame } => format!("look,{robot},{}", frame.index()),
            Step::Land { robot } => format!("land,{robot}"),
            Step::Crash { robot } => format!("crash,{robot}"),
            Step::Compute { robot } => format!("compute,{robot}"),
            Step::Round { robots } => {
                let rs: Vec<String> = robots.iter().map(|r| r.0.to_string()).collect();
                let fs: Vec<String> = robots.iter().map(|r| r.1.index().to_string()).collect();
                format!("round,{},{}", rs.join(" "), fs.join(" "))
            }
            Step::Idle => continue,
        };
        out.push_str(&line);
        out.push('\n');
    }
    out
}

/// The schedule a run log records: under ASYNC each Look, Compute and landing; under the round
/// policies each landing with the Looks of its round. A log with faults is refused: its
/// schedule alone would not make the same run.
pub fn from_run_log(log: &model::RunLog, rounds: bool) -> Result<Vec<Step>, String> {
    if log.events.iter().any(|e| {
        matches!(
            e,
            ScheduleEvent::Drop { .. } | ScheduleEvent::Teleport { .. }
        )
    }) {
        return Err("the run log has faults: its schedule alone does not make that run".into());
    }
    match rounds {
        true => round_steps(log),
        false => async_steps(log),
    }
}

fn frame_of(index: u8) -> Result<Iso, String> {
    Iso::from_index(index).ok_or_else(|| "a Look in no frame".to_string())
}

/// Rounds: each landing with the Looks of its round, and the last round's Looks if it ended
/// the run before landing (its robots would all stay).
fn round_steps(log: &model::RunLog) -> Result<Vec<Step>, String> {
    let mut steps = Vec::new();
    let mut looks: Vec<(Slot, Iso)> = Vec::new();
    for e in &log.events {
        match e {
            ScheduleEvent::Look { cycle, frame, .. } => {
                looks.push((cycle.robot, frame_of(*frame)?))
            }
            ScheduleEvent::Land { cycles, .. } => {
                let robots: Vec<(Slot, Iso)> = cycles
                    .iter()
                    .filter_map(|c| looks.iter().find(|l| l.0 == c.robot).copied())
                    .collect();
                looks.retain(|l| !cycles.iter().any(|c| c.robot == l.0));
                steps.push(Step::Round { robots });
            }
            // A round's robots Look and land in one step: a crash comes between rounds.
            ScheduleEvent::Crash { robot, .. } => steps.push(Step::Crash { robot: *robot }),
            ScheduleEvent::Compute { cycle } => steps.push(Step::Compute { robot: cycle.robot }),
            _ => {}
        }
    }
    if !looks.is_empty() {
        steps.push(Step::Round { robots: looks });
    }
    Ok(steps)
}

/// ASYNC: every step in the log's order, except that a Look of an older version than the
/// world's at its record goes where its robot Looked: just before the change that took the
/// world away from the version it saw. A multi-process log records a Look when its move
/// reaches the world, possibly after later changes; taken there, the Look would see those
/// changes and decide otherwise.
fn async_steps(log: &model::RunLog) -> Result<Vec<Step>, String> {
    use std::collections::HashMap;
    // Keys: event i has 2(i + 1); a Look placed just before the event with key k has k - 1.
    let key_of = |i: usize| 2 * (i as u64 + 1);
    // The key of the change that took the world away from each version.
    let mut left_at: HashMap<u64, u64> = HashMap::new();
    let mut version = 0u64;
    for (i, e) in log.events.iter().enumerate() {
        if let ScheduleEvent::Land { version_after, .. }
        | ScheduleEvent::Light { version_after, .. } = e
        {
            if *version_after != version {
                left_at.insert(version, key_of(i));
                version = *version_after;
            }
        }
    }
    let mut keyed: Vec<(u64, Step)> = Vec::new();
    let mut version = 0u64;
    for (i, e) in log.events.iter().enumerate() {
        let key = key_of(i);
        match e {
            ScheduleEvent::Look {
                cycle,
                frame,
                version: seen,
                ..
            } => {
                let place = match left_at.get(seen) {
                    Some(&left) if *seen != version => left - 1,
                    _ => key,
                };
                let step = Step::Look {
                    robot: cycle.robot,
                    frame: frame_of(*frame)?,
                };
                keyed.push((place, step));
            }
            ScheduleEvent::Land {
                cycles,
                version_after,
                ..
            } => {
                keyed.extend(cycles.iter().map(|c| (key, Step::Land { robot: c.robot })));
                version = *version_after;
            }
            ScheduleEvent::Light { version_after, .. } => version = *version_after,
            ScheduleEvent::Compute { cycle } => {
                keyed.push((key, Step::Compute { robot: cycle.robot }))
            }
            ScheduleEvent::Crash { robot, .. } => keyed.push((key, Step::Crash { robot: *robot })),
            ScheduleEvent::Drop { .. } | ScheduleEvent::Teleport { .. } => {}
        }
    }
    keyed.sort_by_key(|(k, _)| *k);
    Ok(keyed.into_iter().map(|(_, s)| s).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_csv_form_round_trips_and_names_the_bad_line() {
        let text = "event,robots,frames\nlook,0,3\n# a comment\ncompute,0\nland,0\n\
                    round,1 2,0 4\ncrash,2\n";
        let steps = parse_csv(text).unwrap();
        assert_eq!(steps.len(), 5);
        assert_eq!(steps[1], Step::Compute { robot: 0 });
        assert_eq!(steps[4], Step::Crash { robot: 2 });
        assert_eq!(parse_csv(&to_csv(&steps)).unwrap(), steps);
        for (bad, why) in [
            ("look,0\n", "line 1"),
            ("land,x\n", "not a robot number"),
            ("look,0,9\n", "not a frame"),
            ("round,0 1,0\n", "needs as many frames"),
            ("look,0,0\njump,1\n", "line 2"),
        ] {
            let e = parse_csv(bad).unwrap_err();
            assert!(e.contains(why), "{bad:?}: {e}");
        }
    }

    /// A multi-process log records robot 1's Look after robot 0's landing although it saw the
    /// version before it: as a script the Look comes before that landing.
    #[test]
    fn a_look_goes_where_its_robot_looked_not_where_its_move_arrived() {
        let look = |robot, version| ScheduleEvent::Look {
            cycle: model::Cycle { robot, seq: 1 },
            frame: 0,
            version,
            world_move: grid::Move::LEFT,
        };
        let land = |robot, version_after| ScheduleEvent::Land {
            cycles: vec![model::Cycle { robot, seq: 1 }],
            version_after,
            fingerprint: 0,
        };
        let log = model::RunLog {
            scenario: String::new(),
            runtime: "multi-process".into(),
            events: vec![look(0, 0), land(0, 1), look(1, 0), land(1, 2)],
        };
        let f = Iso::IDENTITY;
        assert_eq!(
            from_run_log(&log, false).unwrap(),
            [
                Step::Look { robot: 0, frame: f },
                Step::Look { robot: 1, frame: f },
                Step::Land { robot: 0 },
                Step::Land { robot: 1 },
            ]
        );
    }
}
