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

/// The schedule a run log records: under ASYNC each Look and each landing; under the round
/// policies each landing with the Looks of its round. A log with faults is refused: its
/// schedule alone would not make the same run.
pub fn from_run_log(log: &model::RunLog, rounds: bool) -> Result<Vec<Step>, String> {
    let mut steps = Vec::new();
    let mut looks: Vec<(Slot, Iso)> = Vec::new();
    for e in &log.events {
        match e {
            ScheduleEvent::Look { cycle, frame, .. } => {
                let f = Iso::from_index(*frame).ok_or("a Look in no frame")?;
                if rounds {
                    looks.push((cycle.robot, f));
                } else {
                    steps.push(Step::Look {
                        robot: cycle.robot,
                        frame: f,
                    });
                }
            }
            ScheduleEvent::Land { cycles, .. } if rounds => {
                let robots: Vec<(Slot, Iso)> = cycles
                    .iter()
                    .filter_map(|c| looks.iter().find(|l| l.0 == c.robot).copied())
                    .collect();
                looks.retain(|l| !cycles.iter().any(|c| c.robot == l.0));
                steps.push(Step::Round { robots });
            }
            ScheduleEvent::Land { cycles, .. } => {
                for c in cycles {
                    steps.push(Step::Land { robot: c.robot });
                }
            }
            ScheduleEvent::Light { .. } => {}
            ScheduleEvent::Compute { cycle } => steps.push(Step::Compute { robot: cycle.robot }),
            ScheduleEvent::Crash { robot, .. } => {
                // A round's robots Look and land in one step: a crash comes between rounds.
                steps.push(Step::Crash { robot: *robot });
            }
            ScheduleEvent::Drop { .. } | ScheduleEvent::Teleport { .. } => {
                return Err(
                    "the run log has faults: its schedule alone does not make that run".into(),
                )
            }
        }
    }
    // A round whose robots Looked and would all stay ends a run before it lands: still a
    // round of the schedule (without it the replayed run would not see the ending).
    if rounds && !looks.is_empty() {
        steps.push(Step::Round { robots: looks });
    }
    Ok(steps)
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
}
