//! The deterministic in-process runtime: the same world rules, scheduler policies and robot
//! step as the multi-process system, driven by one seed in one thread, for any registered
//! algorithm. It owns the event loop only; rules live in `model`, the brain in the plug-in.

use algorithm::{activate, Label, Plugin, Problem, Robogram};
use grid::{Iso, Move};
use model::{
    with_collisions, Cycle, Epochs, FinalRobot, Outcome, Quiescence, Report, RobotPhase, RunLog,
    ScheduleEvent, Slot, Step, StepSource, World,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use scenario::{Scenario, ScenarioError};
use std::collections::BTreeMap;
use std::time::Instant;

#[derive(Clone, Debug, Default)]
pub struct SimOptions {
    /// After every change, ask every robot (in a fresh random frame) what it would do, and
    /// record the most robots enabled at once (checks an algorithm's unique-mover claim).
    pub check_unique_mover: bool,
    /// Keep the schedule log (for replay and pictures).
    pub record_log: bool,
}

pub struct SimResult {
    pub report: Report,
    pub log: Option<RunLog>,
}

struct Pending {
    cycle: Cycle,
    mv: Move,
    label: Label,
    seen_version: u64,
}

/// Where an in-process run stands, for live views and progress lines.
pub struct SimProgress<'a> {
    pub world: &'a World,
    pub activations: u64,
    pub epochs: u64,
    /// The label of the last move applied.
    pub label: Option<&'static str>,
}

/// Runs a validated scenario to its end: success, collision, stuck (quiescent but not done) or
/// timeout (activation budget spent). Never hangs: every loop iteration spends budget.
pub fn run_in_process(scn: &Scenario, opts: &SimOptions) -> Result<SimResult, ScenarioError> {
    run_in_process_observed(scn, opts, &mut |_| {})
}

/// How many robots would move now, each asked in a fresh random frame the model allows.
fn enabled_robots(
    world: &World,
    scn: &Scenario,
    robogram: &dyn Robogram,
    rng: &mut ChaCha8Rng,
) -> usize {
    let snap = world.occupied();
    let frames = scn.model.frames();
    (0..world.len())
        .filter(|&r| {
            let frame = frames[rng.gen_range(0..frames.len())];
            activate(
                robogram,
                &snap,
                world.positions()[r],
                world.lights()[r],
                frame,
                &scn.model,
                world.inputs()[r],
            )
            .is_some_and(|a| !a.world_move.is_stay())
        })
        .count()
}

/// `run_in_process`, calling `observe` after every change of configuration.
pub fn run_in_process_observed(
    scn: &Scenario,
    opts: &SimOptions,
    observe: &mut dyn FnMut(&SimProgress),
) -> Result<SimResult, ScenarioError> {
    if scn.policy == model::Policy::Script {
        let mut script = model::Scripted::new(&scn.script);
        return run_steps(scn, opts, &mut script, "in-process", observe);
    }
    let mut demon = scn.demon();
    run_steps(scn, opts, &mut demon, "in-process", observe)
}

/// Runs `scn` with the steps `source` gives (a demon, or a script such as an explorer's
/// counterexample), recording the run log under `runtime`.
pub fn run_steps(
    scn: &Scenario,
    opts: &SimOptions,
    source: &mut dyn StepSource,
    runtime: &str,
    observe: &mut dyn FnMut(&SimProgress),
) -> Result<SimResult, ScenarioError> {
    let started = Instant::now();
    let prepared = scn.prepare_in_process()?;
    let robogram = &*prepared.configured.robogram;
    let labels = prepared.plugin.labels();
    let n = scn.robots();
    let mut world = scn.world(&prepared)?;
    let mut checker = ChaCha8Rng::seed_from_u64(scn.seed ^ 0x5eed_c0de);
    let mut phases = vec![RobotPhase::Idle; n];
    let mut pending: Vec<Option<Pending>> = (0..n).map(|_| None).collect();
    let mut seq = vec![0u64; n];
    let mut cycles_done = vec![0u64; n];
    let mut quiescence = Quiescence::new(n);
    let mut epochs = Epochs::new(n);
    let mut events = Vec::new();
    let mut moves_by_label: BTreeMap<String, u64> = BTreeMap::new();
    let mut activations = 0u64;
    let mut irregular = 0u64;
    let mut stale_landings = 0u64;
    let mut max_enabled = None;
    let mut crashed = Vec::new();
    let budget = scn.activation_budget();
    let mut snapshot = world.occupied();
    let mut snapshot_version = world.version();
    let mut check = |world: &World, max: &mut Option<usize>| {
        let e = enabled_robots(world, scn, robogram, &mut checker);
        *max = Some(max.unwrap_or(0).max(e));
    };
    if opts.check_unique_mover {
        check(&world, &mut max_enabled);
    }

    let (outcome, reason) = loop {
        if quiescence.is_quiescent(world.version()) {
            break quiescence.ending(&world);
        }
        if activations >= budget {
            break (
                Outcome::Timeout,
                format!("activation budget of {budget} spent"),
            );
        }
        let step = source.next_step(&phases, &cycles_done);
        let mut looks: Vec<(Slot, Iso)> = Vec::new();
        let mut lands = Vec::new();
        match step {
            Step::Idle => break (Outcome::Stuck, source.why_idle().to_string()),
            Step::Crash { robot } => {
                let r = robot as usize;
                phases[r] = RobotPhase::Gone;
                pending[r] = None;
                quiescence.crashed(robot);
                epochs.crashed(r);
                crashed.push(robot);
                if opts.record_log {
                    events.push(ScheduleEvent::Crash {
                        robot,
                        version: world.version(),
                    });
                }
                continue;
            }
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
        // Everyone of a round Looks at the same configuration; lights change at the end of
        // each Compute.
        let seen_version = world.version();
        let mut lights = Vec::new();
        for (robot, frame) in looks {
            let r = robot as usize;
            activations += 1;
            seq[r] += 1;
            let cycle = Cycle { robot, seq: seq[r] };
            let act = activate(
                robogram,
                &snapshot,
                world.positions()[r],
                world.lights()[r],
                frame,
                &scn.model,
                world.inputs()[r],
            );
            let (mv, label, light) = match act {
                Some(a) => (a.world_move, a.decision.label, a.decision.light),
                None => (Move::Stay, Label(u8::MAX), None),
            };
            if !labels.get(label.0 as usize).is_some_and(|l| l.regular) {
                irregular += 1;
            }
            quiescence.looked(robot, seen_version, !mv.is_stay());
            phases[r] = RobotPhase::Pending {
                step: !mv.is_stay(),
            };
            pending[r] = Some(Pending {
                cycle,
                mv,
                label,
                seen_version,
            });
            if opts.record_log {
                events.push(ScheduleEvent::Look {
                    cycle,
                    frame: frame.index(),
                    version: seen_version,
                    world_move: mv,
                });
            }
            if let Some(c) = light {
                lights.push((cycle, c));
            }
        }
        for (cycle, color) in lights {
            if world.set_light(cycle.robot, color).unwrap_or(false) && opts.record_log {
                events.push(ScheduleEvent::Light {
                    cycle,
                    color,
                    version_after: world.version(),
                    fingerprint: world.fingerprint(),
                });
            }
        }
        if lands.is_empty() {
            continue;
        }
        let mut batch: Vec<(Slot, Move)> = Vec::with_capacity(lands.len());
        let mut cycles = Vec::with_capacity(lands.len());
        let mut last_label = None;
        for robot in lands {
            let r = robot as usize;
            if let Some(p) = pending[r].take() {
                if p.seen_version < world.version() {
                    stale_landings += 1;
                }
                if !p.mv.is_stay() {
                    let name = labels
                        .get(p.label.0 as usize)
                        .map_or("unlabelled", |l| l.name);
                    *moves_by_label.entry(name.to_string()).or_default() += 1;
                    last_label = Some(name);
                }
                batch.push((robot, p.mv));
                cycles.push(p.cycle);
            }
            quiescence.landed(robot);
            phases[r] = RobotPhase::Idle;
            cycles_done[r] += 1;
            epochs.completed(r);
        }
        let changed = match world.apply(&batch) {
            Ok(c) => c,
            Err(e) => break (Outcome::Stuck, format!("the world refused a batch: {e}")),
        };
        if opts.record_log {
            events.push(ScheduleEvent::Land {
                cycles,
                version_after: world.version(),
                fingerprint: world.fingerprint(),
            });
        }
        if changed {
            if opts.check_unique_mover {
                check(&world, &mut max_enabled);
            }
            observe(&SimProgress {
                world: &world,
                activations,
                epochs: epochs.count(),
                label: last_label,
            });
        }
    };
    let (outcome, reason) = with_collisions(outcome, reason, world.collisions());
    let problem = &*prepared.configured.problem;
    let report = Report {
        success: outcome == Outcome::Success,
        outcome,
        reason,
        algorithm: scn.algorithm.clone(),
        runtime: runtime.into(),
        scheduler: scn.policy.name().to_string(),
        seed: scn.seed,
        robots: n,
        collisions: world.collisions(),
        max_multiplicity_points: world.max_multiplicity_points(),
        moves: world.moves(),
        activations,
        epochs: epochs.count(),
        move_lower_bound: problem.move_lower_bound(&scn.start()),
        // A move along no edge of the space is refused by the world, and irregular.
        irregular_decisions: irregular + world.refused_moves(),
        stale_landings,
        max_enabled,
        moves_by_label,
        landmarks: landmarks(&world),
        crashed,
        wall_ms: started.elapsed().as_secs_f64() * 1e3,
        final_positions: final_robots(&world, problem, scn.model.colors > 0),
    };
    Ok(SimResult {
        report,
        log: opts.record_log.then(|| RunLog {
            scenario: scn.to_toml(),
            runtime: runtime.into(),
            events,
        }),
    })
}

/// Every robot's final vertex, role (as the problem styles it) and light.
pub fn final_robots(world: &World, problem: &dyn Problem, lights: bool) -> Vec<FinalRobot> {
    world
        .positions()
        .iter()
        .zip(world.inputs())
        .zip(world.lights())
        .map(|((p, i), l)| FinalRobot {
            at: [p.x, p.y],
            role: problem.style(*i).role.to_string(),
            light: lights.then_some(*l),
        })
        .collect()
}

/// The problem's landmarks as a report has them.
pub fn landmarks(world: &World) -> BTreeMap<String, [i64; 2]> {
    world
        .landmarks()
        .into_iter()
        .map(|l| (l.name, [l.at.x, l.at.y]))
        .collect()
}

/// The label names of a plug-in by code, for tools that show decisions.
pub fn label_name(plugin: &dyn Plugin, label: Label) -> &'static str {
    plugin
        .labels()
        .get(label.0 as usize)
        .map_or("unlabelled", |l| l.name)
}
