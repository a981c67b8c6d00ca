//! The deterministic in-process runtime: the same world rules, scheduler policies and robot
//! step as the multi-process system, driven by one seed in one thread, for any registered
//! algorithm. It owns the event loop only; rules live in `model`, the brain in the plug-in.

use algorithm::{activate, Label, Plugin, Problem, Robogram};
use grid::{Iso, Move};
use model::{
    with_collisions, CorrectVersions, Cycle, Epochs, FinalRobot, LightShows, MoveError, Outcome,
    Quiescence, Report, RobotPhase, RunLog, ScheduleEvent, Slot, Step, StepSource, World,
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
    /// A light decided and not shown yet (it shows at the Compute or the landing).
    light: Option<u8>,
}

/// The label a Byzantine robot's moves carry (no label of the algorithm's).
const BYZANTINE_LABEL: Label = Label(u8::MAX - 1);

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
    let mut run = Run::new(scn, opts, &prepared)?;
    if opts.check_unique_mover {
        run.check_enabled();
    }
    let budget = scn.activation_budget();
    let (outcome, reason) = loop {
        if run.quiescence.is_quiescent(run.quiet_version()) {
            break run.quiescence.ending(&run.world);
        }
        if run.activations >= budget {
            break (
                Outcome::Timeout,
                format!("activation budget of {budget} spent"),
            );
        }
        let step = source.next_step(&run.phases, &run.cycles_done);
        let landed = match step {
            Step::Idle => break (Outcome::Stuck, source.why_idle().to_string()),
            Step::Crash { robot } => {
                run.crash(robot);
                continue;
            }
            Step::Compute { robot } => {
                run.compute(robot);
                continue;
            }
            Step::Look { robot, frame } => {
                run.looks(&[(robot, frame)], source);
                continue;
            }
            Step::Land { robot } => run.land(&[robot]),
            Step::Round { robots } => {
                run.looks(&robots, source);
                let members: Vec<Slot> = robots.iter().map(|(r, _)| *r).collect();
                run.land(&members)
            }
        };
        match landed {
            Err(e) => break (Outcome::Stuck, format!("the world refused a batch: {e}")),
            Ok(Some(label)) => observe(&SimProgress {
                world: &run.world,
                activations: run.activations,
                epochs: run.epochs.count(),
                label,
            }),
            Ok(None) => {}
        }
    };
    Ok(run.finish(outcome, reason, runtime, started))
}

/// One in-process run under way: the world, what the adversary knows of each robot, the
/// moves computed and not landed, and the counters of the report. One handler per step.
struct Run<'a> {
    scn: &'a Scenario,
    opts: &'a SimOptions,
    robogram: &'a dyn Robogram,
    labels: &'static [algorithm::LabelInfo],
    problem: &'a dyn Problem,
    lights_show: LightShows,
    world: World,
    phases: Vec<RobotPhase>,
    pending: Vec<Option<Pending>>,
    seq: Vec<u64>,
    cycles_done: Vec<u64>,
    quiescence: Quiescence,
    epochs: Epochs,
    events: Vec<ScheduleEvent>,
    moves_by_label: BTreeMap<String, u64>,
    activations: u64,
    irregular: u64,
    stale_landings: u64,
    max_enabled: Option<usize>,
    crashed: Vec<Slot>,
    checker: ChaCha8Rng,
    snapshot: Vec<algorithm::Occupied>,
    snapshot_version: u64,
    /// The clock quiescence is judged by (the world's version, or with Byzantine robots the
    /// correct robots' changes).
    versions: CorrectVersions,
}

impl<'a> Run<'a> {
    fn new(
        scn: &'a Scenario,
        opts: &'a SimOptions,
        prepared: &'a scenario::Prepared,
    ) -> Result<Run<'a>, ScenarioError> {
        let n = scn.robots();
        let world = scn.world(prepared)?;
        Ok(Run {
            scn,
            opts,
            robogram: &*prepared.configured.robogram,
            labels: prepared.plugin.labels(),
            problem: &*prepared.configured.problem,
            lights_show: scn.light_shows(),
            snapshot: world.occupied(),
            snapshot_version: world.version(),
            world,
            phases: vec![RobotPhase::Idle; n],
            pending: (0..n).map(|_| None).collect(),
            seq: vec![0; n],
            cycles_done: vec![0; n],
            quiescence: Quiescence::new(n),
            epochs: Epochs::new(n),
            events: Vec::new(),
            moves_by_label: BTreeMap::new(),
            activations: 0,
            irregular: 0,
            stale_landings: 0,
            max_enabled: None,
            crashed: Vec::new(),
            checker: ChaCha8Rng::seed_from_u64(scn.seed ^ 0x5eed_c0de),
            versions: CorrectVersions::new(n, &scn.byzantine),
        })
        .map(|mut run| {
            for &b in &scn.byzantine {
                run.quiescence.byzantine(b);
            }
            run.versions.observe(&run.world);
            run
        })
    }

    /// The clock quiescence is judged at now.
    fn quiet_version(&self) -> u64 {
        self.versions.now(self.world.version())
    }

    /// A Byzantine robot's Look: the move the source gives, else the scenario's strategy.
    fn byzantine_decision(&self, robot: Slot, source: &mut dyn StepSource) -> Move {
        source.byzantine_move().unwrap_or_else(|| {
            model::byzantine_move(
                self.scn.byzantine_strategy,
                self.scn.model.space,
                self.scn.seed,
                robot,
                self.seq[robot as usize],
                self.world.positions(),
            )
        })
    }

    fn record(&mut self, event: ScheduleEvent) {
        if self.opts.record_log {
            self.events.push(event);
        }
    }

    fn check_enabled(&mut self) {
        let e = enabled_robots(&self.world, self.scn, self.robogram, &mut self.checker);
        self.max_enabled = Some(self.max_enabled.unwrap_or(0).max(e));
    }

    /// These robots Look at the same configuration, each in its frame, and Compute; the
    /// lights they decide show now where the events say so (after every Look of a round).
    fn looks(&mut self, robots: &[(Slot, Iso)], source: &mut dyn StepSource) {
        if self.snapshot_version != self.world.version() {
            self.snapshot = self.world.occupied();
            self.snapshot_version = self.world.version();
        }
        let seen_version = self.world.version();
        let quiet_version = self.quiet_version();
        let mut lit = Vec::new();
        for &(robot, frame) in robots {
            let r = robot as usize;
            self.activations += 1;
            self.seq[r] += 1;
            let cycle = Cycle {
                robot,
                seq: self.seq[r],
            };
            let byzantine = self.scn.is_byzantine(robot);
            let (mv, label, light) = if byzantine {
                (
                    self.byzantine_decision(robot, source),
                    BYZANTINE_LABEL,
                    None,
                )
            } else {
                let act = activate(
                    self.robogram,
                    &self.snapshot,
                    self.world.positions()[r],
                    self.world.lights()[r],
                    frame,
                    &self.scn.model,
                    self.world.inputs()[r],
                );
                match act {
                    Some(a) => (a.world_move, a.decision.label, a.decision.light),
                    None => (Move::Stay, Label(u8::MAX), None),
                }
            };
            if !byzantine && !self.labels.get(label.0 as usize).is_some_and(|l| l.regular) {
                self.irregular += 1;
            }
            // A light still to show is a change still to come.
            let light_to_come = self.lights_show != LightShows::AtLook
                && light.is_some_and(|c| self.world.lights()[r] != c);
            self.quiescence
                .looked(robot, quiet_version, !mv.is_stay() || light_to_come);
            let step = !mv.is_stay();
            self.phases[r] = match self.lights_show {
                LightShows::AtCompute => RobotPhase::Looked { step },
                _ => RobotPhase::Pending { step },
            };
            let shows_now = self.lights_show == LightShows::AtLook;
            self.pending[r] = Some(Pending {
                cycle,
                mv,
                label,
                seen_version,
                light: light.filter(|_| !shows_now),
            });
            self.record(ScheduleEvent::Look {
                cycle,
                frame: frame.index(),
                version: seen_version,
                world_move: mv,
            });
            if let (true, Some(c)) = (shows_now, light) {
                lit.push((cycle, c));
            }
        }
        for (cycle, color) in lit {
            self.show_light(cycle, color);
        }
    }

    fn show_light(&mut self, cycle: Cycle, color: u8) {
        if self.world.set_light(cycle.robot, color).unwrap_or(false) {
            self.versions.observe(&self.world);
            self.record(ScheduleEvent::Light {
                cycle,
                color,
                version_after: self.world.version(),
                fingerprint: self.world.fingerprint(),
            });
        }
    }

    /// Robot `robot`, which Looked, Computes: its light shows.
    fn compute(&mut self, robot: Slot) {
        let r = robot as usize;
        if let RobotPhase::Looked { step } = self.phases[r] {
            self.phases[r] = RobotPhase::Pending { step };
        }
        let Some(p) = self.pending[r].as_mut() else {
            return;
        };
        let (cycle, light) = (p.cycle, p.light.take());
        self.record(ScheduleEvent::Compute { cycle });
        if let Some(color) = light {
            self.show_light(cycle, color);
        }
    }

    /// The adversary crashes `robot`: it never acts again, a move it held never lands.
    fn crash(&mut self, robot: Slot) {
        let r = robot as usize;
        self.phases[r] = RobotPhase::Gone;
        self.pending[r] = None;
        self.quiescence.crashed(robot);
        self.epochs.crashed(r);
        self.crashed.push(robot);
        let version = self.world.version();
        self.record(ScheduleEvent::Crash { robot, version });
    }

    /// The held moves of `robots` land together (lights shown at the landing first). The
    /// label of the last move applied when the configuration changed.
    fn land(&mut self, robots: &[Slot]) -> Result<Option<Option<&'static str>>, MoveError> {
        let mut batch: Vec<(Slot, Move)> = Vec::with_capacity(robots.len());
        let mut cycles = Vec::with_capacity(robots.len());
        let mut last_label = None;
        for &robot in robots {
            let r = robot as usize;
            if let Some(mut p) = self.pending[r].take() {
                if let Some(color) = p.light.take() {
                    self.show_light(p.cycle, color);
                }
                if p.seen_version < self.world.version() {
                    self.stale_landings += 1;
                }
                if !p.mv.is_stay() {
                    let name = match p.label {
                        BYZANTINE_LABEL if self.scn.is_byzantine(robot) => "byzantine",
                        label => self
                            .labels
                            .get(label.0 as usize)
                            .map_or("unlabelled", |l| l.name),
                    };
                    *self.moves_by_label.entry(name.to_string()).or_default() += 1;
                    last_label = Some(name);
                }
                batch.push((robot, p.mv));
                cycles.push(p.cycle);
            }
            self.quiescence.landed(robot);
            self.phases[r] = RobotPhase::Idle;
            self.cycles_done[r] += 1;
            self.epochs.completed(r);
        }
        let changed = self.world.apply(&batch)?;
        self.versions.observe(&self.world);
        self.record(ScheduleEvent::Land {
            cycles,
            version_after: self.world.version(),
            fingerprint: self.world.fingerprint(),
        });
        if !changed {
            return Ok(None);
        }
        if self.opts.check_unique_mover {
            self.check_enabled();
        }
        Ok(Some(last_label))
    }

    fn finish(
        self,
        outcome: Outcome,
        reason: String,
        runtime: &str,
        started: Instant,
    ) -> SimResult {
        let (outcome, reason) = with_collisions(outcome, reason, self.world.collisions());
        let scn = self.scn;
        let world = &self.world;
        let report = Report {
            success: outcome == Outcome::Success,
            outcome,
            reason,
            algorithm: scn.algorithm.clone(),
            runtime: runtime.into(),
            scheduler: scn.policy.name().to_string(),
            seed: scn.seed,
            robots: scn.robots(),
            collisions: world.collisions(),
            max_multiplicity_points: world.max_multiplicity_points(),
            moves: world.moves(),
            activations: self.activations,
            epochs: self.epochs.count(),
            move_lower_bound: self.problem.move_lower_bound(&scn.start()),
            // A move along no edge of the space is refused by the world, and irregular.
            irregular_decisions: self.irregular + world.refused_moves(),
            stale_landings: self.stale_landings,
            max_enabled: self.max_enabled,
            moves_by_label: self.moves_by_label,
            landmarks: landmarks(world),
            crashed: self.crashed,
            byzantine: self.scn.byzantine.clone(),
            wall_ms: started.elapsed().as_secs_f64() * 1e3,
            final_positions: final_robots(world, self.problem, scn.model.colors > 0),
        };
        SimResult {
            report,
            log: self.opts.record_log.then(|| RunLog {
                scenario: scn.to_toml(),
                runtime: runtime.into(),
                events: self.events,
            }),
        }
    }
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
