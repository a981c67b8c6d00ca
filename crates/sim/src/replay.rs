//! Replay: re-executes a run log in-process with the same world rules and the same algorithm,
//! checking every recorded decision, Look version and configuration. Works for logs of every
//! runtime and the explorer. It decides nothing itself; robots that are other programs
//! (`Plugin::decides_in_process` false) are re-decided by their program as a decision service
//! where one program decides for all; otherwise (robots with programs of their own) the
//! recorded moves are the decisions, and the world rules, Look versions and configurations
//! are still checked.

use algorithm::Occupied;
use algorithm::{activate, Label};
use grid::{Iso, Move, Point};
use model::{RunLog, ScheduleEvent, Slot, World};
use scenario::{Scenario, ScenarioError};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum ReplayError {
    #[error("the run log's scenario is refused: {0}")]
    Scenario(#[from] ScenarioError),
    #[error("event {index}: robot {robot} is not in the scenario")]
    UnknownRobot { index: usize, robot: Slot },
    #[error("event {index}: Look at version {version}, which is no longer (or not yet) known")]
    UnknownVersion { index: usize, version: u64 },
    #[error(
        "event {index}: robot {robot} Looks at version {version}, older than {earliest}, which \
         it had already seen (its last Look or its last landing)"
    )]
    StaleLook {
        index: usize,
        robot: Slot,
        version: u64,
        earliest: u64,
    },
    #[error(
        "event {index}: robot {robot} computes {replayed} on replay but the log says {logged}"
    )]
    DifferentDecision {
        index: usize,
        robot: Slot,
        replayed: Move,
        logged: Move,
    },
    #[error(
        "event {index}: robot {robot} sets light {logged} in the log but {replayed:?} on replay"
    )]
    DifferentLight {
        index: usize,
        robot: Slot,
        replayed: Option<u8>,
        logged: u8,
    },
    #[error("event {index}: cycle {robot}#{seq} lands without a Look")]
    LandWithoutLook { index: usize, robot: Slot, seq: u64 },
    #[error("event {index}: the replayed world reached version {replayed} with fingerprint {replayed_fp:#x}, the log says version {logged} with {logged_fp:#x}")]
    DifferentConfiguration {
        index: usize,
        replayed: u64,
        logged: u64,
        replayed_fp: u64,
        logged_fp: u64,
    },
    #[error("event {index}: cycle {robot}#{seq} Computes without a Look")]
    ComputeWithoutLook { index: usize, robot: Slot, seq: u64 },
    #[error("event {index}: robot {robot} acts or crashes after it crashed")]
    ActsAfterCrash { index: usize, robot: Slot },
    #[error("event {index}: {message}")]
    World { index: usize, message: String },
}

/// What a replay confirmed.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct ReplaySummary {
    pub algorithm: String,
    pub events: usize,
    pub looks: usize,
    pub landings: usize,
    pub configurations: u64,
    pub final_fingerprint: u64,
    /// The robots the adversary crashed, in order.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub crashed: Vec<Slot>,
}

/// Whether the replayed world is where the log says event `index` left it.
fn same_configuration(
    index: usize,
    world: &World,
    version: u64,
    fingerprint: u64,
) -> Result<(), ReplayError> {
    if world.version() != version || world.fingerprint() != fingerprint {
        return Err(ReplayError::DifferentConfiguration {
            index,
            replayed: world.version(),
            logged: version,
            replayed_fp: world.fingerprint(),
            logged_fp: fingerprint,
        });
    }
    Ok(())
}

/// One change of configuration met during a replay, as pictures need it.
pub struct ReplayStep<'a> {
    /// The world after the change.
    pub world: &'a World,
    /// The robots that stepped, with their move and the label of their decision.
    pub moved: &'a [(Slot, Move, Label)],
    /// Robots put elsewhere by a transient fault.
    pub teleported: &'a [(Slot, Point)],
    /// A robot whose light changed (the end of its Compute), and the new colour.
    pub lit: Option<(Slot, u8)>,
}

/// The scenario a run log carries, validated exactly like a scenario file.
pub fn log_scenario(log: &RunLog, origin: &Path) -> Result<Scenario, ScenarioError> {
    Scenario::from_toml(&log.scenario, origin)
}

/// The algorithm as replay re-decides it: a registered robogram, or the robots' one program
/// as a decision service; robots with programs of their own are not re-decided.
fn prepare_to_redecide(scn: &Scenario) -> Result<scenario::Prepared, ScenarioError> {
    let p = scn.prepare()?;
    if p.plugin.decides_in_process() || scn.agent_command(0).is_none() {
        return Ok(p);
    }
    match scn.prepare_in_process() {
        Err(ScenarioError::Invalid { .. }) => Ok(p),
        other => other,
    }
}

/// Re-executes a schedule log in-process: every Look recomputes its decision from the
/// configuration of the version it saw and must agree with the log; every change must produce
/// the logged configuration.
pub fn replay(log: &RunLog) -> Result<ReplaySummary, ReplayError> {
    replay_observed(log, &mut |_| {})
}

/// Snapshots, positions and lights of every version met: a multi-process log records a Look
/// when its move reaches the world, possibly after later versions.
type History = BTreeMap<u64, (Vec<Occupied>, Vec<Point>, Vec<u8>)>;

fn remember(history: &mut History, world: &World) {
    history.entry(world.version()).or_insert_with(|| {
        (
            world.occupied(),
            world.positions().to_vec(),
            world.lights().to_vec(),
        )
    });
}

/// `replay`, calling `observe` after every landing or transient fault that changed the
/// configuration.
pub fn replay_observed(
    log: &RunLog,
    observe: &mut dyn FnMut(&ReplayStep),
) -> Result<ReplaySummary, ReplayError> {
    let scn = log_scenario(log, Path::new("<run log>"))?;
    let prepared = prepare_to_redecide(&scn)?;
    let robogram = &*prepared.configured.robogram;
    let decides = prepared.plugin.decides_in_process() || prepared.service.is_some();
    let mut world = scn.world(&prepared)?;
    let n = world.len();
    let mut history = History::new();
    remember(&mut history, &world);
    // Per robot: the newest version it has seen (its last Look, or its own last landing).
    let mut seen = vec![0u64; n];
    let mut pending: BTreeMap<(Slot, u64), (Move, Label, Option<u8>)> = BTreeMap::new();
    let (mut looks, mut landings) = (0, 0);
    let mut crashed: Vec<Slot> = Vec::new();
    let world_err = |index: usize| {
        move |e: model::MoveError| ReplayError::World {
            index,
            message: e.to_string(),
        }
    };
    for (index, ev) in log.events.iter().enumerate() {
        match ev {
            ScheduleEvent::Look {
                cycle,
                frame,
                version,
                world_move,
            } => {
                let r = cycle.robot as usize;
                if r >= n {
                    return Err(ReplayError::UnknownRobot {
                        index,
                        robot: cycle.robot,
                    });
                }
                if crashed.contains(&cycle.robot) {
                    return Err(ReplayError::ActsAfterCrash {
                        index,
                        robot: cycle.robot,
                    });
                }
                if *version < seen[r] {
                    return Err(ReplayError::StaleLook {
                        index,
                        robot: cycle.robot,
                        version: *version,
                        earliest: seen[r],
                    });
                }
                let (snap, pos, lights) =
                    history.get(version).ok_or(ReplayError::UnknownVersion {
                        index,
                        version: *version,
                    })?;
                seen[r] = *version;
                let frame = Iso::from_index(*frame).unwrap_or(Iso::IDENTITY);
                if scn.is_byzantine(cycle.robot) {
                    // The adversary moves a Byzantine robot as it likes: any move along an edge.
                    if scn.model.space.step(pos[r], *world_move).is_none() {
                        return Err(ReplayError::World {
                            index,
                            message: format!(
                                "Byzantine robot {} moves {world_move} along no edge",
                                cycle.robot
                            ),
                        });
                    }
                    pending.insert((cycle.robot, cycle.seq), (*world_move, Label(0), None));
                    looks += 1;
                    continue;
                }
                if !decides {
                    // Robots that are other programs: the recorded move is the decision, and
                    // the light (if any) the recorded one.
                    pending.insert((cycle.robot, cycle.seq), (*world_move, Label(0), None));
                    looks += 1;
                    continue;
                }
                let (mv, label, light) = activate(
                    robogram,
                    snap,
                    pos[r],
                    lights[r],
                    frame,
                    &scn.model,
                    world.inputs()[r],
                )
                .map(|a| (a.world_move, a.decision.label, a.decision.light))
                .unwrap_or((Move::Stay, Label(u8::MAX), None));
                if mv != *world_move {
                    return Err(ReplayError::DifferentDecision {
                        index,
                        robot: cycle.robot,
                        replayed: mv,
                        logged: *world_move,
                    });
                }
                pending.insert((cycle.robot, cycle.seq), (mv, label, light));
                looks += 1;
            }
            ScheduleEvent::Light {
                cycle,
                color,
                version_after,
                fingerprint,
            } => {
                let replayed = match decides {
                    true => pending.get(&(cycle.robot, cycle.seq)).and_then(|p| p.2),
                    false => pending.get(&(cycle.robot, cycle.seq)).map(|_| *color),
                };
                if replayed != Some(*color) {
                    return Err(ReplayError::DifferentLight {
                        index,
                        robot: cycle.robot,
                        replayed,
                        logged: *color,
                    });
                }
                world
                    .set_light(cycle.robot, *color)
                    .map_err(world_err(index))?;
                same_configuration(index, &world, *version_after, *fingerprint)?;
                remember(&mut history, &world);
                observe(&ReplayStep {
                    world: &world,
                    moved: &[],
                    teleported: &[],
                    lit: Some((cycle.robot, *color)),
                });
            }
            ScheduleEvent::Compute { cycle } => {
                if !pending.contains_key(&(cycle.robot, cycle.seq)) {
                    return Err(ReplayError::ComputeWithoutLook {
                        index,
                        robot: cycle.robot,
                        seq: cycle.seq,
                    });
                }
            }
            ScheduleEvent::Crash { robot, .. } => {
                if *robot as usize >= n {
                    return Err(ReplayError::UnknownRobot {
                        index,
                        robot: *robot,
                    });
                }
                if crashed.contains(robot) {
                    return Err(ReplayError::ActsAfterCrash {
                        index,
                        robot: *robot,
                    });
                }
                // A move it held never lands.
                pending.retain(|(r, _), _| r != robot);
                crashed.push(*robot);
            }
            ScheduleEvent::Drop { cycle } => {
                pending
                    .remove(&(cycle.robot, cycle.seq))
                    .ok_or(ReplayError::LandWithoutLook {
                        index,
                        robot: cycle.robot,
                        seq: cycle.seq,
                    })?;
            }
            ScheduleEvent::Teleport {
                robots,
                version_after,
                fingerprint,
            } => {
                world.teleport(robots).map_err(world_err(index))?;
                same_configuration(index, &world, *version_after, *fingerprint)?;
                remember(&mut history, &world);
                observe(&ReplayStep {
                    world: &world,
                    moved: &[],
                    teleported: robots,
                    lit: None,
                });
            }
            ScheduleEvent::Land {
                cycles,
                version_after,
                fingerprint,
            } => {
                let mut batch = Vec::with_capacity(cycles.len());
                let mut moved = Vec::new();
                for c in cycles {
                    let (mv, label, _) =
                        pending
                            .remove(&(c.robot, c.seq))
                            .ok_or(ReplayError::LandWithoutLook {
                                index,
                                robot: c.robot,
                                seq: c.seq,
                            })?;
                    batch.push((c.robot, mv));
                    if !mv.is_stay() {
                        moved.push((c.robot, mv, label));
                    }
                }
                let changed = world.apply(&batch).map_err(world_err(index))?;
                same_configuration(index, &world, *version_after, *fingerprint)?;
                remember(&mut history, &world);
                for &(robot, mv) in &batch {
                    if !mv.is_stay() {
                        seen[robot as usize] = world.version();
                    }
                }
                landings += 1;
                if changed {
                    observe(&ReplayStep {
                        world: &world,
                        moved: &moved,
                        teleported: &[],
                        lit: None,
                    });
                }
            }
        }
    }
    Ok(ReplaySummary {
        algorithm: scn.algorithm.clone(),
        events: log.events.len(),
        looks,
        landings,
        configurations: world.version(),
        final_fingerprint: world.fingerprint(),
        crashed,
    })
}
