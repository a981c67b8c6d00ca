//! The deterministic in-process runtime: the same world rules, scheduler policies and robot
//! step as the multi-process system, driven by one seed in one thread. Also replays run logs.
//! It owns the event loop only; rules live in world-server, policies in scheduler.

use crate::bounds::move_lower_bound;
use crate::report::{FinalRobot, Outcome, Report};
use crate::scenario::Scenario;
use algorithm::{PatternError, PatternPlan, Stage, TwoTeams};
use grid::{Iso, Move};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robot_agent::activate;
use scheduler::{Cycle, Demon, RobotPhase, ScheduleEvent, Step};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::time::Instant;
use thiserror::Error;
use world_server::{Epochs, Goal, Occupied, Slot, World};

#[derive(Clone, Debug, Default)]
pub struct SimOptions {
    /// After every change, ask every robot (in a fresh random frame) what it would do, and
    /// record the most robots enabled at once (the spec's unique-mover invariant).
    pub check_unique_mover: bool,
    /// Keep the schedule log (for replay and pictures).
    pub record_log: bool,
}

/// A run's schedule log with the scenario it ran, as written to run-log files.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunLog {
    pub scenario: Scenario,
    pub runtime: String,
    pub events: Vec<ScheduleEvent>,
}

pub struct SimResult {
    pub report: Report,
    pub log: Option<RunLog>,
}

struct Pending {
    cycle: Cycle,
    mv: Move,
    stage: Stage,
    seen_version: u64,
}

/// Where an in-process run stands, for live views and progress lines.
pub struct SimProgress<'a> {
    pub world: &'a World,
    pub activations: u64,
    pub epochs: u64,
    /// The stage of the last move applied.
    pub stage: Option<Stage>,
}

/// Runs a validated scenario to its end: success, collision, stuck (quiescent but not done) or
/// timeout (activation budget spent). Never hangs: every loop iteration spends budget.
pub fn run_in_process(scn: &Scenario, opts: &SimOptions) -> Result<SimResult, PatternError> {
    run_in_process_observed(scn, opts, &mut |_| {})
}

/// `run_in_process`, calling `observe` after every change of configuration.
pub fn run_in_process_observed(
    scn: &Scenario,
    opts: &SimOptions,
    observe: &mut dyn FnMut(&SimProgress),
) -> Result<SimResult, PatternError> {
    let started = Instant::now();
    let plan = PatternPlan::new(&scn.pattern)?;
    let robogram = TwoTeams::new(plan);
    let n = scn.robots();
    let mut world = World::new(scn.positions.clone(), scn.teams.clone());
    let mut demon = Demon::new(scn.policy, scn.seed, scn.ssync_probability);
    let mut checker = ChaCha8Rng::seed_from_u64(scn.seed ^ 0x5eed_c0de);
    let mut phases = vec![RobotPhase::Idle; n];
    let mut pending: Vec<Option<Pending>> = (0..n).map(|_| None).collect();
    let mut seq = vec![0u64; n];
    let mut cycles_done = vec![0u64; n];
    // The world version at which each robot last Looked and chose to stay.
    let mut stayed_at: Vec<Option<u64>> = vec![None; n];
    let mut epochs = Epochs::new(n);
    let mut events = Vec::new();
    let mut moves_by_stage: BTreeMap<String, u64> = BTreeMap::new();
    let mut activations = 0u64;
    let mut irregular = 0u64;
    let mut stale_landings = 0u64;
    let mut max_enabled = None;
    let budget = scn.activation_budget();
    let mut snapshot = world.occupied();
    let mut snapshot_version = world.version();

    let check =
        |world: &World, snap: &[Occupied], rng: &mut ChaCha8Rng, max: &mut Option<usize>| {
            let enabled = (0..world.len())
                .filter(|&r| {
                    let frame = Iso::from_index(rng.gen_range(0..8)).unwrap_or(Iso::IDENTITY);
                    activate(
                        &robogram,
                        snap,
                        world.positions()[r],
                        frame,
                        world.teams()[r],
                    )
                    .is_some_and(|a| !a.world_move.is_stay())
                })
                .count();
            *max = Some(max.unwrap_or(0).max(enabled));
        };
    if opts.check_unique_mover {
        check(&world, &snapshot, &mut checker, &mut max_enabled);
    }

    let (outcome, reason) = loop {
        let quiescent = !pending.iter().flatten().any(|p| !p.mv.is_stay())
            && stayed_at.iter().all(|v| *v == Some(world.version()));
        if quiescent {
            break match world.goal(&scn.pattern) {
                Goal::Reached { .. } => (
                    Outcome::Success,
                    "goal reached and every robot activated since stays put".to_string(),
                ),
                Goal::NotYet { reason } => (
                    Outcome::Stuck,
                    format!("every robot stays but the goal is not reached: {reason}"),
                ),
            };
        }
        if activations >= budget {
            break (
                Outcome::Timeout,
                format!("activation budget of {budget} spent"),
            );
        }
        let step = demon.next(&phases, &cycles_done);
        let mut looks = Vec::new();
        let mut lands = Vec::new();
        match step {
            Step::Idle => break (Outcome::Stuck, "no robot can be activated".to_string()),
            Step::Look { robot, frame } => looks.push((robot, frame)),
            Step::Land { robot } => lands.push(robot),
            Step::Round { robots } => {
                lands.extend(robots.iter().map(|(r, _)| *r));
                looks = robots;
            }
        }
        if snapshot_version != world.version() {
            snapshot = world.occupied();
            snapshot_version = world.version();
        }
        for (robot, frame) in looks {
            let r = robot as usize;
            activations += 1;
            seq[r] += 1;
            let cycle = Cycle { robot, seq: seq[r] };
            let act = activate(
                &robogram,
                &snapshot,
                world.positions()[r],
                frame,
                world.teams()[r],
            );
            let (mv, stage) = match act {
                Some(a) => (a.world_move, a.decision.stage),
                None => (Move::Stay, Stage::Undefined),
            };
            if !stage.is_regular() {
                irregular += 1;
            }
            stayed_at[r] = mv.is_stay().then_some(world.version());
            phases[r] = RobotPhase::Pending {
                step: !mv.is_stay(),
            };
            pending[r] = Some(Pending {
                cycle,
                mv,
                stage,
                seen_version: world.version(),
            });
            if opts.record_log {
                events.push(ScheduleEvent::Look {
                    cycle,
                    frame: frame.index(),
                    version: world.version(),
                    world_move: mv,
                });
            }
        }
        if lands.is_empty() {
            continue;
        }
        let mut batch: Vec<(Slot, Move)> = Vec::with_capacity(lands.len());
        let mut cycles = Vec::with_capacity(lands.len());
        let mut last_stage = None;
        for robot in lands {
            let r = robot as usize;
            if let Some(p) = pending[r].take() {
                if p.seen_version < world.version() {
                    stale_landings += 1;
                }
                if !p.mv.is_stay() {
                    *moves_by_stage
                        .entry(p.stage.name().to_string())
                        .or_default() += 1;
                    last_stage = Some(p.stage);
                }
                batch.push((robot, p.mv));
                cycles.push(p.cycle);
            }
            phases[r] = RobotPhase::Idle;
            cycles_done[r] += 1;
            epochs.completed(r);
        }
        let changed = world.apply(&batch).unwrap_or(false);
        if opts.record_log {
            events.push(ScheduleEvent::Land {
                cycles,
                version_after: world.version(),
                fingerprint: world.fingerprint(),
            });
        }
        if changed && opts.check_unique_mover {
            let snap = world.occupied();
            check(&world, &snap, &mut checker, &mut max_enabled);
        }
        if changed {
            observe(&SimProgress {
                world: &world,
                activations,
                epochs: epochs.count(),
                stage: last_stage,
            });
        }
    };
    let outcome = if world.collisions() > 0 {
        Outcome::Collision
    } else {
        outcome
    };
    let reason = if outcome == Outcome::Collision {
        format!(
            "{} collision(s); the run then ended: {reason}",
            world.collisions()
        )
    } else {
        reason
    };
    let report = Report {
        success: outcome == Outcome::Success,
        outcome,
        reason,
        runtime: "in-process".into(),
        scheduler: scn.policy.name().to_string(),
        seed: scn.seed,
        robots: n,
        collisions: world.collisions(),
        max_multiplicity_points: world.max_multiplicity_points(),
        moves: world.moves(),
        activations,
        epochs: epochs.count(),
        move_lower_bound: move_lower_bound(&scn.positions, &scn.teams, &scn.pattern),
        irregular_decisions: irregular,
        stale_landings,
        max_enabled,
        moves_by_stage,
        gathering_vertex: world.gathering().map(|g| [g.x, g.y]),
        wall_ms: started.elapsed().as_secs_f64() * 1e3,
        final_positions: final_positions(&world),
    };
    Ok(SimResult {
        report,
        log: opts.record_log.then(|| RunLog {
            scenario: scn.clone(),
            runtime: "in-process".into(),
            events,
        }),
    })
}

pub fn final_positions(world: &World) -> Vec<FinalRobot> {
    world
        .positions()
        .iter()
        .zip(world.teams())
        .map(|(p, t)| FinalRobot {
            at: [p.x, p.y],
            team: *t,
        })
        .collect()
}

#[derive(Debug, Error, PartialEq, Eq)]
pub enum ReplayError {
    #[error("event {index}: robot {robot} is not in the scenario")]
    UnknownRobot { index: usize, robot: Slot },
    #[error("event {index}: Look at version {version}, which is no longer (or not yet) known")]
    UnknownVersion { index: usize, version: u64 },
    #[error(
        "event {index}: robot {robot} computes {replayed} on replay but the log says {logged}"
    )]
    DifferentDecision {
        index: usize,
        robot: Slot,
        replayed: Move,
        logged: Move,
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
    #[error("event {index}: {message}")]
    World { index: usize, message: String },
}

/// What a replay confirmed.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct ReplaySummary {
    pub events: usize,
    pub looks: usize,
    pub landings: usize,
    pub configurations: u64,
    pub final_fingerprint: u64,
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
    /// The robots that stepped, with their move and the stage their Look recognised.
    pub moved: &'a [(Slot, Move, Stage)],
    /// Robots put elsewhere by a transient fault.
    pub teleported: &'a [(Slot, grid::Point)],
}

/// Re-executes a schedule log in-process: every Look recomputes its move from the configuration
/// of the version it saw and must agree with the log; every landing must produce the logged
/// configuration. Works for logs of either runtime.
pub fn replay(log: &RunLog) -> Result<ReplaySummary, ReplayError> {
    replay_observed(log, &mut |_| {})
}

/// `replay`, calling `observe` after every landing or transient fault that changed the
/// configuration.
pub fn replay_observed(
    log: &RunLog,
    observe: &mut dyn FnMut(&ReplayStep),
) -> Result<ReplaySummary, ReplayError> {
    let scn = &log.scenario;
    let plan = PatternPlan::new(&scn.pattern).map_err(|e| ReplayError::World {
        index: 0,
        message: e.to_string(),
    })?;
    let robogram = TwoTeams::new(plan);
    let mut world = World::new(scn.positions.clone(), scn.teams.clone());
    // Snapshots and positions by version: a multi-process log records a Look when its move
    // reaches the world, possibly after later versions, so every version is kept.
    let mut history: BTreeMap<u64, (Vec<Occupied>, Vec<grid::Point>)> = BTreeMap::new();
    history.insert(
        world.version(),
        (world.occupied(), world.positions().to_vec()),
    );
    let mut pending: BTreeMap<(Slot, u64), (Move, Stage)> = BTreeMap::new();
    let (mut looks, mut landings) = (0, 0);
    for (index, ev) in log.events.iter().enumerate() {
        match ev {
            ScheduleEvent::Look {
                cycle,
                frame,
                version,
                world_move,
            } => {
                let r = cycle.robot as usize;
                if r >= world.len() {
                    return Err(ReplayError::UnknownRobot {
                        index,
                        robot: cycle.robot,
                    });
                }
                let (snap, pos) = history.get(version).ok_or(ReplayError::UnknownVersion {
                    index,
                    version: *version,
                })?;
                let frame = Iso::from_index(*frame).unwrap_or(Iso::IDENTITY);
                let (mv, stage) = activate(&robogram, snap, pos[r], frame, world.teams()[r])
                    .map(|a| (a.world_move, a.decision.stage))
                    .unwrap_or((Move::Stay, Stage::Undefined));
                if mv != *world_move {
                    return Err(ReplayError::DifferentDecision {
                        index,
                        robot: cycle.robot,
                        replayed: mv,
                        logged: *world_move,
                    });
                }
                pending.insert((cycle.robot, cycle.seq), (mv, stage));
                looks += 1;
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
                for &(slot, to) in robots {
                    world.teleport(slot, to).map_err(|e| ReplayError::World {
                        index,
                        message: e.to_string(),
                    })?;
                }
                same_configuration(index, &world, *version_after, *fingerprint)?;
                history
                    .entry(world.version())
                    .or_insert_with(|| (world.occupied(), world.positions().to_vec()));
                observe(&ReplayStep {
                    world: &world,
                    moved: &[],
                    teleported: robots,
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
                    let (mv, stage) =
                        pending
                            .remove(&(c.robot, c.seq))
                            .ok_or(ReplayError::LandWithoutLook {
                                index,
                                robot: c.robot,
                                seq: c.seq,
                            })?;
                    batch.push((c.robot, mv));
                    if !mv.is_stay() {
                        moved.push((c.robot, mv, stage));
                    }
                }
                let changed = world.apply(&batch).map_err(|e| ReplayError::World {
                    index,
                    message: e.to_string(),
                })?;
                same_configuration(index, &world, *version_after, *fingerprint)?;
                history
                    .entry(world.version())
                    .or_insert_with(|| (world.occupied(), world.positions().to_vec()));
                landings += 1;
                if changed {
                    observe(&ReplayStep {
                        world: &world,
                        moved: &moved,
                        teleported: &[],
                    });
                }
            }
        }
    }
    Ok(ReplaySummary {
        events: log.events.len(),
        looks,
        landings,
        configurations: world.version(),
        final_fingerprint: world.fingerprint(),
    })
}

#[cfg(test)]
mod tests {
    use algorithm::Stage;

    #[test]
    fn policy_names_are_the_serde_names() {
        use scheduler::Policy;
        for p in [
            Policy::Fsync,
            Policy::Ssync,
            Policy::Async,
            Policy::AsyncAdversarial,
        ] {
            assert_eq!(serde_json::to_value(p).unwrap(), p.name());
        }
    }

    #[test]
    fn report_stage_names_are_the_serde_names() {
        for s in Stage::ALL {
            assert_eq!(serde_json::to_value(s).unwrap(), s.name());
        }
    }
}
