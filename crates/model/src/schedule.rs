//! The scheduler's policies ("demons"): FSYNC, SSYNC (random non-empty subsets), random ASYNC,
//! adversarial ASYNC that holds every computed step as long as fairness allows, sequential (one
//! robot's whole cycle at a time), permutation (passes in a fresh order), bounded (every robot
//! at least once every k rounds) and k-ASYNC; each picks who acts next and in which private
//! frame the model allows. The one definition both runtimes use. Seeded; no clocks, no I/O.

use crate::Slot;
use grid::Iso;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Policy {
    /// Every robot, every round: Look together, move together.
    Fsync,
    /// A random non-empty subset per round, each robot in with probability `p`.
    Ssync,
    /// Look and Move are separate events; a uniformly random robot acts next.
    Async,
    /// ASYNC where a computed step is held until every other robot has completed a full cycle
    /// (Look and its own landing) since the step was computed: the longest fair delay.
    AsyncAdversarial,
    /// One robot completes a whole cycle at a time, in the order `[scheduler] order` gives
    /// (round-robin, random, or a list of slots repeated).
    Sequential,
    /// Passes in which every robot completes one whole cycle, one at a time, in an order drawn
    /// anew for each pass.
    Permutation,
    /// Rounds of a non-empty set of robots (each in with probability `ssync_probability`) in
    /// which every robot acts at least once every k rounds (`[scheduler] k`; k = 1 is FSYNC).
    Bounded,
    /// ASYNC in which no robot Looks more than k times while another robot's cycle (from its
    /// Look to its landing) is under way (`[scheduler] k`).
    KAsync,
    /// The steps of a file, in order (`[scheduler] script`), each when it can be taken.
    Script,
}

/// How an ASYNC cycle's Look, Compute and Move make up the adversary's events
/// (`[scheduler] events`).
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub enum CycleEvents {
    /// Look and Compute are one event, the Move another (the default).
    #[default]
    #[serde(rename = "look-compute+move")]
    LookComputeThenMove,
    /// Look, Compute and Move are three events: a light set at Compute shows at the Compute
    /// event, a position at the Move event.
    #[serde(rename = "look+compute+move")]
    Separate,
    /// The Look is one event, Compute and Move together another: the light shows when the
    /// move lands.
    #[serde(rename = "look+compute-move")]
    LookThenComputeMove,
}

impl CycleEvents {
    pub fn name(self) -> &'static str {
        match self {
            CycleEvents::LookComputeThenMove => "look-compute+move",
            CycleEvents::Separate => "look+compute+move",
            CycleEvents::LookThenComputeMove => "look+compute-move",
        }
    }

    pub const ALL: [CycleEvents; 3] = [
        CycleEvents::LookComputeThenMove,
        CycleEvents::Separate,
        CycleEvents::LookThenComputeMove,
    ];

    /// When a light a robot decides shows, under these events and `rounds` (a round's lights
    /// show when the round lands).
    pub fn light_shows(self, rounds: bool) -> LightShows {
        match self {
            _ if rounds => LightShows::AtLanding,
            CycleEvents::LookComputeThenMove => LightShows::AtLook,
            CycleEvents::Separate => LightShows::AtCompute,
            CycleEvents::LookThenComputeMove => LightShows::AtLanding,
        }
    }
}

/// When a decided light becomes visible to the other robots: the one rule both runtimes
/// follow (`CycleEvents::light_shows`).
#[derive(Copy, Clone, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LightShows {
    /// At the end of the Look-Compute event.
    #[default]
    AtLook,
    /// At the robot's Compute event (`Step::Compute`).
    AtCompute,
    /// When its move lands (or its round does).
    AtLanding,
}

/// The order of a sequential scheduler: written "round-robin", "random" or a list of slots.
#[derive(Clone, Debug, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(from = "OrderFields", into = "OrderFields")]
pub enum SequentialOrder {
    /// Slot 0, 1, ..., then again (skipping crashed robots).
    #[default]
    RoundRobin,
    /// Any live robot, uniformly.
    Random,
    /// These slots, in this order, again and again.
    Slots(Vec<Slot>),
}

/// `SequentialOrder` as files write it.
#[derive(Clone, Serialize, Deserialize)]
#[serde(untagged)]
enum OrderFields {
    Named(OrderName),
    Slots(Vec<Slot>),
}

#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OrderName {
    RoundRobin,
    Random,
}

impl From<OrderFields> for SequentialOrder {
    fn from(f: OrderFields) -> SequentialOrder {
        match f {
            OrderFields::Named(OrderName::RoundRobin) => SequentialOrder::RoundRobin,
            OrderFields::Named(OrderName::Random) => SequentialOrder::Random,
            OrderFields::Slots(list) => SequentialOrder::Slots(list),
        }
    }
}

impl From<SequentialOrder> for OrderFields {
    fn from(o: SequentialOrder) -> OrderFields {
        match o {
            SequentialOrder::RoundRobin => OrderFields::Named(OrderName::RoundRobin),
            SequentialOrder::Random => OrderFields::Named(OrderName::Random),
            SequentialOrder::Slots(list) => OrderFields::Slots(list),
        }
    }
}

impl Policy {
    /// The name scenario files and reports use (the serde name).
    pub fn name(self) -> &'static str {
        match self {
            Policy::Fsync => "fsync",
            Policy::Ssync => "ssync",
            Policy::Async => "async",
            Policy::AsyncAdversarial => "async-adversarial",
            Policy::Sequential => "sequential",
            Policy::Permutation => "permutation",
            Policy::Bounded => "bounded",
            Policy::KAsync => "k-async",
            Policy::Script => "script",
        }
    }

    /// Every policy, in the order `launch` lists them.
    pub const ALL: [Policy; 9] = [
        Policy::Fsync,
        Policy::Ssync,
        Policy::Async,
        Policy::AsyncAdversarial,
        Policy::Sequential,
        Policy::Permutation,
        Policy::Bounded,
        Policy::KAsync,
        Policy::Script,
    ];

    /// Whether a cycle's Look and landing are separate steps (others act in between).
    pub fn is_async(self) -> bool {
        matches!(
            self,
            Policy::Async | Policy::AsyncAdversarial | Policy::KAsync
        )
    }

    /// Whether the policy reads `[scheduler] k`.
    pub fn takes_k(self) -> bool {
        matches!(self, Policy::Bounded | Policy::KAsync)
    }
}

/// Where a robot is in its cycle, as the scheduler sees it.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum RobotPhase {
    /// Waiting for its next activation.
    Idle,
    /// Looked and computed; the move waits to land. `step` is false for a null move.
    Pending { step: bool },
    /// Looked, its Compute still to come (Look, Compute and Move as separate events).
    Looked { step: bool },
    /// Activated or scheduled and not yet heard back from: it cannot be chosen now.
    Busy,
    /// Will never be activated again (crashed).
    Gone,
}

/// What happens next.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Step {
    /// These robots Look at the same configuration, each in its frame, and their moves land
    /// together (FSYNC/SSYNC).
    Round { robots: Vec<(Slot, Iso)> },
    /// One robot Looks and computes (ASYNC).
    Look { robot: Slot, frame: Iso },
    /// One robot's pending move lands (ASYNC).
    Land { robot: Slot },
    /// One robot that Looked Computes: the light it decided shows (Look, Compute and Move as
    /// separate events).
    Compute { robot: Slot },
    /// The adversary crashes this robot (`[scheduler] crash`): it keeps its vertex and its
    /// light, is still seen, and never acts again; a move it holds never lands.
    Crash { robot: Slot },
    /// Nobody can act.
    Idle,
}

/// Where a runtime's steps come from: a seeded demon, or a fixed script (an explorer's
/// counterexample, a recorded schedule).
pub trait StepSource {
    fn next_step(&mut self, phases: &[RobotPhase], cycles_done: &[u64]) -> Step;
    /// The move the adversary makes a Byzantine robot take at its Look, where this source
    /// decides it (an explorer's counterexample); `None`: the scenario's strategy decides.
    fn byzantine_move(&mut self) -> Option<grid::Move> {
        None
    }
    /// Why a run this source gives no step to has stopped.
    fn why_idle(&self) -> &'static str {
        "no robot can be activated"
    }
}

impl StepSource for Demon {
    fn next_step(&mut self, phases: &[RobotPhase], cycles_done: &[u64]) -> Step {
        self.next(phases, cycles_done)
    }
}

/// A fixed sequence of steps; `Idle` once it is used up.
#[derive(Clone, Debug, Default)]
pub struct Script {
    steps: std::collections::VecDeque<Step>,
    byzantine: std::collections::VecDeque<grid::Move>,
}

impl Script {
    pub fn new(steps: impl IntoIterator<Item = Step>) -> Script {
        Script {
            steps: steps.into_iter().collect(),
            byzantine: Default::default(),
        }
    }

    /// The moves the Byzantine robots' Looks take, in order.
    pub fn with_byzantine_moves(mut self, moves: impl IntoIterator<Item = grid::Move>) -> Script {
        self.byzantine = moves.into_iter().collect();
        self
    }
}

impl StepSource for Script {
    fn next_step(&mut self, _: &[RobotPhase], _: &[u64]) -> Step {
        self.steps.pop_front().unwrap_or(Step::Idle)
    }

    fn byzantine_move(&mut self) -> Option<grid::Move> {
        self.byzantine.pop_front()
    }
}

/// Whether `step` can be taken now: a Look of an idle robot, the landing of a pending one, a
/// round of idle robots.
pub fn step_fits(step: &Step, phases: &[RobotPhase]) -> bool {
    let is = |r: Slot, want: fn(&RobotPhase) -> bool| phases.get(r as usize).is_some_and(want);
    match step {
        Step::Look { robot, .. } => is(*robot, |p| *p == RobotPhase::Idle),
        Step::Land { robot } => is(*robot, |p| matches!(p, RobotPhase::Pending { .. })),
        Step::Compute { robot } => is(*robot, |p| matches!(p, RobotPhase::Looked { .. })),
        Step::Crash { robot } => is(*robot, |p| {
            matches!(
                p,
                RobotPhase::Idle | RobotPhase::Pending { .. } | RobotPhase::Looked { .. }
            )
        }),
        Step::Round { robots } => {
            !robots.is_empty()
                && robots
                    .iter()
                    .all(|(r, _)| is(*r, |p| *p == RobotPhase::Idle))
        }
        Step::Idle => false,
    }
}

/// Checks a script from the start: every step names robots of the run in frames the model
/// allows, and can be taken when it comes; rounds and ASYNC steps are not mixed, and a round
/// names a robot once. The error names the step (1-based).
///
/// With `separate` (Look, Compute and Move as separate events) a Look leaves its robot to
/// Compute (`compute,R`) before its move may land; without, a script has no Compute step.
pub fn check_script(
    steps: &[Step],
    robots: usize,
    frames: &[Iso],
    separate: bool,
) -> Result<(), String> {
    let mut phases = vec![RobotPhase::Idle; robots];
    let rounds = steps.iter().any(|s| matches!(s, Step::Round { .. }));
    for (i, step) in steps.iter().enumerate() {
        let at = |why: String| format!("step {}: {why}", i + 1);
        let named: Vec<Slot> = match step {
            Step::Look { robot, .. }
            | Step::Land { robot }
            | Step::Crash { robot }
            | Step::Compute { robot } => vec![*robot],
            Step::Round { robots } => robots.iter().map(|r| r.0).collect(),
            Step::Idle => return Err(at("an idle step is no step".into())),
        };
        if matches!(step, Step::Compute { .. }) && !separate {
            return Err(at(
                "a Compute step needs [scheduler] events = \"look+compute+move\"".into(),
            ));
        }
        if let Some(r) = named.iter().find(|&&r| r as usize >= robots) {
            return Err(at(format!("robot {r} is not one of the {robots} robots")));
        }
        let used: Vec<Iso> = match step {
            Step::Look { frame, .. } => vec![*frame],
            Step::Round { robots } => robots.iter().map(|r| r.1).collect(),
            _ => Vec::new(),
        };
        if let Some(f) = used.iter().find(|f| !frames.contains(f)) {
            return Err(at(format!(
                "frame {} is not one the model allows",
                f.index()
            )));
        }
        let is_crash = matches!(step, Step::Crash { .. });
        if !is_crash && rounds != matches!(step, Step::Round { .. }) {
            return Err(at("a script is all rounds or all looks and landings".into()));
        }
        let mut sorted = named.clone();
        sorted.sort_unstable();
        if sorted.windows(2).any(|w| w[0] == w[1]) {
            return Err(at("a round names a robot twice".into()));
        }
        if !step_fits(step, &phases) {
            return Err(at(match step {
                Step::Look { robot, .. } => {
                    format!("robot {robot} Looks with a move still to land")
                }
                Step::Land { robot } => format!("robot {robot} has no move to land"),
                Step::Compute { robot } => format!("robot {robot} has no Look to Compute"),
                Step::Crash { robot } => format!("robot {robot} has crashed already"),
                _ => "impossible".into(),
            }));
        }
        match step {
            Step::Look { robot, .. } if separate => {
                phases[*robot as usize] = RobotPhase::Looked { step: true }
            }
            Step::Look { robot, .. } | Step::Compute { robot } => {
                phases[*robot as usize] = RobotPhase::Pending { step: true }
            }
            Step::Land { robot } => phases[*robot as usize] = RobotPhase::Idle,
            Step::Crash { robot } => phases[*robot as usize] = RobotPhase::Gone,
            _ => {}
        }
    }
    Ok(())
}

/// The steps of a script, one at a time: the next is taken once no robot is busy with the
/// last (a multi-process run then applies them in the script's order, as the in-process one
/// does); `Idle` until then, and once all are taken.
#[derive(Clone, Debug, Default)]
pub struct Scripted {
    steps: std::collections::VecDeque<Step>,
}

impl Scripted {
    pub fn new(steps: &[Step]) -> Scripted {
        Scripted {
            steps: steps.iter().cloned().collect(),
        }
    }
}

impl StepSource for Scripted {
    fn next_step(&mut self, phases: &[RobotPhase], _: &[u64]) -> Step {
        if phases.contains(&RobotPhase::Busy) {
            return Step::Idle;
        }
        match self.steps.front() {
            Some(step) if step_fits(step, phases) => self.steps.pop_front().unwrap_or(Step::Idle),
            _ => Step::Idle,
        }
    }

    fn why_idle(&self) -> &'static str {
        if self.steps.is_empty() {
            "the script has no step left"
        } else {
            "the script's next step cannot be taken"
        }
    }
}

/// `[scheduler] crash = f`: the demon crashes f robots, each at a step drawn uniformly among
/// the first `CRASH_WINDOW_STEPS_PER_ROBOT` x n steps it gives (n robots), so that crashes come
/// while the algorithm is still at work.
pub const CRASH_WINDOW_STEPS_PER_ROBOT: u64 = 2;
/// The crash plan's own stream, apart from the schedule's: with no crash a seed gives the same
/// schedule it always gave.
const CRASH_STREAM: u64 = 0xc4a5_11ed;

/// When a demon crashes robots, and whom: drawn from the seed on its first step.
#[derive(Clone, Debug)]
struct CrashPlan {
    rng: ChaCha8Rng,
    /// Crashes not yet drawn onto steps (all of them before the first step).
    undrawn: u32,
    /// The steps at which the crashes still to come are due, latest first.
    due: Vec<u64>,
    /// Steps given so far.
    given: u64,
}

impl CrashPlan {
    fn new(seed: u64, crashes: u32) -> CrashPlan {
        CrashPlan {
            rng: ChaCha8Rng::seed_from_u64(seed ^ CRASH_STREAM),
            undrawn: crashes,
            due: Vec::new(),
            given: 0,
        }
    }

    /// The robot to crash now, if a crash is due and a robot may crash: under ASYNC one idle
    /// or holding a move, under the round schedulers only between rounds (no robot busy or
    /// holding a move). A due crash with no robot to take waits for the next step.
    fn victim(&mut self, phases: &[RobotPhase], rounds: bool) -> Option<Slot> {
        if self.undrawn > 0 {
            let window = CRASH_WINDOW_STEPS_PER_ROBOT * phases.len().max(1) as u64;
            self.due = (0..self.undrawn)
                .map(|_| self.rng.gen_range(0..window))
                .collect();
            self.due.sort_unstable_by(|a, b| b.cmp(a));
            self.undrawn = 0;
        }
        if self.due.last().is_none_or(|&t| t > self.given) {
            return None;
        }
        let between_rounds = phases
            .iter()
            .all(|p| matches!(p, RobotPhase::Idle | RobotPhase::Gone));
        if rounds && !between_rounds {
            return None;
        }
        let can_crash = |p: &RobotPhase| {
            matches!(
                p,
                RobotPhase::Idle | RobotPhase::Pending { .. } | RobotPhase::Looked { .. }
            )
        };
        let count = phases.iter().filter(|p| can_crash(p)).count();
        if count == 0 {
            return None;
        }
        let k = self.rng.gen_range(0..count);
        let (r, _) = phases
            .iter()
            .enumerate()
            .filter(|(_, p)| can_crash(p))
            .nth(k)?;
        self.due.pop();
        Some(r as Slot)
    }
}

/// A seeded scheduler. It keeps the adversary's own bookkeeping (robots keep none).
#[derive(Clone, Debug)]
pub struct Demon {
    policy: Policy,
    ssync_p: f64,
    rng: ChaCha8Rng,
    /// The private frames the model allows (all 8, the 4 rotations, or the identity).
    frames: &'static [Iso],
    /// Adversarial hold: the robot whose step is held and each robot's cycle count at hold start.
    hold: Option<(Slot, Vec<u64>)>,
    /// `bounded` and `k-async`: their k.
    k: u32,
    order: SequentialOrder,
    /// `sequential`: how many robots it has chosen (the place in its order).
    turns: u64,
    /// `permutation`: the robots still to act in this pass, the next last.
    pass: Vec<Slot>,
    /// `bounded`: rounds since each robot last acted. `k-async`: the step at which each
    /// robot's cycle under way began (its Look), and the steps of each robot's last k Looks.
    since: Vec<u32>,
    looked_at: Vec<u64>,
    recent_looks: Vec<std::collections::VecDeque<u64>>,
    steps: u64,
    /// `[scheduler] crash`: the crashes still to come.
    crashes: Option<CrashPlan>,
    seed: u64,
}

impl Demon {
    pub fn new(policy: Policy, seed: u64, ssync_p: f64, frames: &'static [Iso]) -> Demon {
        Demon {
            policy,
            ssync_p: ssync_p.clamp(0.01, 1.0),
            rng: ChaCha8Rng::seed_from_u64(seed),
            frames: if frames.is_empty() { &Iso::ALL } else { frames },
            hold: None,
            k: 1,
            order: SequentialOrder::RoundRobin,
            turns: 0,
            pass: Vec::new(),
            since: Vec::new(),
            looked_at: Vec::new(),
            recent_looks: Vec::new(),
            steps: 0,
            crashes: None,
            seed,
        }
    }

    /// A demon that also crashes `crashes` robots (see `CRASH_WINDOW_STEPS_PER_ROBOT`).
    pub fn with_crashes(mut self, crashes: u32) -> Demon {
        self.crashes = (crashes > 0).then(|| CrashPlan::new(self.seed, crashes));
        self
    }

    /// The k of `bounded` and `k-async` (at least 1) and the order of `sequential`.
    pub fn with_schedule(mut self, k: u32, order: SequentialOrder) -> Demon {
        self.k = k.max(1);
        self.order = order;
        self
    }

    pub fn policy(&self) -> Policy {
        self.policy
    }

    /// A fresh private frame for an activation.
    pub fn frame(&mut self) -> Iso {
        match self.frames {
            [only] => *only,
            // A `u8` draw, as the run logs of every earlier version were made with: the same
            // seed must give the same frames.
            frames => frames[self.rng.gen_range(0..frames.len() as u8) as usize],
        }
    }

    /// A uniform draw in [0, 1), for delay distributions built on this demon's stream.
    pub fn unit(&mut self) -> f64 {
        self.rng.gen::<f64>()
    }

    /// The next step, given each robot's phase and how many cycles each has completed: a
    /// crash when one is due, else the policy's step.
    pub fn next(&mut self, phases: &[RobotPhase], cycles_done: &[u64]) -> Step {
        let rounds = !self.policy.is_async();
        if let Some(robot) = self.crashes.as_mut().and_then(|c| c.victim(phases, rounds)) {
            return Step::Crash { robot };
        }
        let step = self.policy_step(phases, cycles_done);
        if let (Some(plan), false) = (self.crashes.as_mut(), step == Step::Idle) {
            plan.given += 1;
        }
        step
    }

    fn policy_step(&mut self, phases: &[RobotPhase], cycles_done: &[u64]) -> Step {
        if self.policy == Policy::Async {
            return self.next_async(phases);
        }
        if self.policy == Policy::KAsync {
            return self.next_k_async(phases);
        }
        if self.policy == Policy::Script {
            return Step::Idle; // a script's steps come from `Scripted`, never from a demon
        }
        let alive: Vec<Slot> = phases
            .iter()
            .enumerate()
            .filter(|(_, p)| **p != RobotPhase::Gone)
            .map(|(i, _)| i as Slot)
            .collect();
        let selectable: Vec<Slot> = alive
            .iter()
            .copied()
            .filter(|&r| phases[r as usize] != RobotPhase::Busy)
            .collect();
        if alive.is_empty() || (selectable.is_empty() && self.policy.is_async()) {
            return Step::Idle;
        }
        match self.policy {
            Policy::Fsync => Step::Round {
                robots: alive.iter().map(|&r| (r, self.frame())).collect(),
            },
            Policy::Ssync => {
                let mut chosen: Vec<Slot> = alive
                    .iter()
                    .copied()
                    .filter(|_| self.rng.gen_bool(self.ssync_p))
                    .collect();
                if chosen.is_empty() {
                    chosen.push(alive[self.rng.gen_range(0..alive.len())]);
                }
                Step::Round {
                    robots: chosen.into_iter().map(|r| (r, self.frame())).collect(),
                }
            }
            Policy::Async | Policy::KAsync | Policy::Script => unreachable!("chosen above"),
            Policy::AsyncAdversarial => self.adversarial(&alive, &selectable, phases, cycles_done),
            Policy::Sequential => {
                let r = self.sequential_turn(&alive);
                Step::Round {
                    robots: vec![(r, self.frame())],
                }
            }
            Policy::Permutation => {
                let r = self.permutation_turn(&alive);
                Step::Round {
                    robots: vec![(r, self.frame())],
                }
            }
            Policy::Bounded => self.bounded_round(phases.len(), &alive),
        }
    }

    /// `sequential`: the next robot of the order among the live ones (`alive`, sorted, is not
    /// empty). `turns` is the place in the order the next turn starts from.
    fn sequential_turn(&mut self, alive: &[Slot]) -> Slot {
        let live = |r: Slot| alive.binary_search(&r).is_ok();
        match &self.order {
            SequentialOrder::Random => alive[self.rng.gen_range(0..alive.len())],
            SequentialOrder::Slots(list) if list.iter().any(|&r| live(r)) => {
                let len = list.len() as u64;
                let Some(at) =
                    (self.turns..self.turns + len).find(|&i| live(list[(i % len) as usize]))
                else {
                    unreachable!("the list names a live robot");
                };
                self.turns = at + 1;
                list[(at % len) as usize]
            }
            _ => {
                let from = self.turns;
                let r = alive
                    .iter()
                    .copied()
                    .find(|&r| u64::from(r) >= from)
                    .unwrap_or(alive[0]);
                self.turns = u64::from(r) + 1;
                r
            }
        }
    }

    /// `permutation`: the next robot of this pass; a new pass, in a fresh order, when every
    /// live robot has acted in this one.
    fn permutation_turn(&mut self, alive: &[Slot]) -> Slot {
        self.pass.retain(|r| alive.contains(r));
        if self.pass.is_empty() {
            self.pass = alive.to_vec();
            // Fisher–Yates; the robot to act next is the last.
            for i in (1..self.pass.len()).rev() {
                let j = self.rng.gen_range(0..=i);
                self.pass.swap(i, j);
            }
        }
        self.pass.pop().unwrap_or(alive[0])
    }

    /// `bounded`: a round of every robot that has not acted for k - 1 rounds, and each other
    /// with probability `ssync_p`; never empty.
    fn bounded_round(&mut self, n: usize, alive: &[Slot]) -> Step {
        self.since.resize(n, 0);
        let due = self.k.saturating_sub(1);
        let mut chosen: Vec<Slot> = alive
            .iter()
            .copied()
            .filter(|&r| self.since[r as usize] >= due || self.rng.gen_bool(self.ssync_p))
            .collect();
        if chosen.is_empty() {
            chosen.push(alive[self.rng.gen_range(0..alive.len())]);
        }
        for &r in alive {
            self.since[r as usize] = if chosen.contains(&r) {
                0
            } else {
                self.since[r as usize] + 1
            };
        }
        Step::Round {
            robots: chosen.into_iter().map(|r| (r, self.frame())).collect(),
        }
    }

    /// `k-async`: ASYNC among the robots allowed to act: a robot may Look only if, for every
    /// other robot whose cycle is under way, it has Looked fewer than k times since that
    /// cycle's Look; a pending move may always land.
    fn next_k_async(&mut self, phases: &[RobotPhase]) -> Step {
        let n = phases.len();
        self.looked_at.resize(n, 0);
        self.recent_looks
            .resize(n, std::collections::VecDeque::new());
        let under_way = |p: &RobotPhase| {
            matches!(
                p,
                RobotPhase::Pending { .. } | RobotPhase::Looked { .. } | RobotPhase::Busy
            )
        };
        // The two earliest Looks of cycles under way: robot r is bound by the earliest other.
        let mut earliest = [(u64::MAX, usize::MAX); 2];
        for (p, phase) in phases.iter().enumerate() {
            if under_way(phase) {
                let t = (self.looked_at[p], p);
                if t < earliest[0] {
                    earliest = [t, earliest[0]];
                } else if t < earliest[1] {
                    earliest[1] = t;
                }
            }
        }
        let k = self.k as usize;
        let may_act = |r: usize| match phases[r] {
            RobotPhase::Idle => {
                let bound = if earliest[0].1 == r {
                    earliest[1].0
                } else {
                    earliest[0].0
                };
                self.recent_looks[r].iter().filter(|&&t| t >= bound).count() < k
            }
            RobotPhase::Pending { .. } | RobotPhase::Looked { .. } => true,
            RobotPhase::Busy | RobotPhase::Gone => false,
        };
        let able: Vec<usize> = (0..n).filter(|&r| may_act(r)).collect();
        if able.is_empty() {
            return Step::Idle;
        }
        let r = able[self.rng.gen_range(0..able.len())];
        self.steps += 1;
        let step = self.act(r as Slot, phases);
        if let Step::Look { .. } = step {
            self.looked_at[r] = self.steps;
            let recent = &mut self.recent_looks[r];
            recent.push_back(self.steps);
            if recent.len() > k {
                recent.pop_front();
            }
        }
        step
    }

    /// ASYNC: a robot drawn uniformly among those that can act (idle or pending). The same draw
    /// as picking from the list of them, without building it: the scheduler asks once per step,
    /// and at N = 4096 two lists per step were a third of its CPU.
    fn next_async(&mut self, phases: &[RobotPhase]) -> Step {
        let can_act = |p: &RobotPhase| !matches!(p, RobotPhase::Gone | RobotPhase::Busy);
        let count = phases.iter().filter(|p| can_act(p)).count();
        if count == 0 {
            return Step::Idle;
        }
        let k = self.rng.gen_range(0..count);
        let Some(r) = phases.iter().enumerate().filter(|(_, p)| can_act(p)).nth(k) else {
            unreachable!("the k-th of {count} robots that can act exists");
        };
        self.act(r.0 as Slot, phases)
    }

    fn act(&mut self, r: Slot, phases: &[RobotPhase]) -> Step {
        match phases[r as usize] {
            RobotPhase::Idle => Step::Look {
                robot: r,
                frame: self.frame(),
            },
            RobotPhase::Looked { .. } => Step::Compute { robot: r },
            _ => Step::Land { robot: r },
        }
    }

    fn adversarial(
        &mut self,
        alive: &[Slot],
        selectable: &[Slot],
        phases: &[RobotPhase],
        cycles: &[u64],
    ) -> Step {
        if let Some((held, _)) = &self.hold {
            if phases[*held as usize] != (RobotPhase::Pending { step: true }) {
                self.hold = None;
            }
        }
        if self.hold.is_none() {
            if let Some(&r) = alive
                .iter()
                .find(|&&r| phases[r as usize] == RobotPhase::Pending { step: true })
            {
                self.hold = Some((r, cycles.to_vec()));
            }
        }
        let Some((held, base)) = &self.hold else {
            let r = selectable[self.rng.gen_range(0..selectable.len())];
            return self.act(r, phases);
        };
        let held = *held;
        let behind: Vec<Slot> = alive
            .iter()
            .copied()
            .filter(|&s| s != held && cycles[s as usize] <= base[s as usize])
            .collect();
        if behind.is_empty() {
            self.hold = None;
            return Step::Land { robot: held };
        }
        let ready: Vec<Slot> = behind
            .into_iter()
            .filter(|s| selectable.contains(s))
            .collect();
        if ready.is_empty() {
            return Step::Idle; // the robots still behind are busy: wait for them
        }
        let s = ready[self.rng.gen_range(0..ready.len())];
        self.act(s, phases)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_schedule() {
        let phases = vec![RobotPhase::Idle; 5];
        let cycles = vec![0; 5];
        let mut a = Demon::new(Policy::Async, 9, 0.5, &Iso::ALL);
        let mut b = Demon::new(Policy::Async, 9, 0.5, &Iso::ALL);
        for _ in 0..100 {
            assert_eq!(a.next(&phases, &cycles), b.next(&phases, &cycles));
        }
    }

    proptest::proptest! {
        /// The ASYNC draw without a list is the draw from the list of robots that can act (the
        /// way every earlier run log was made: the same seed must give the same schedule).
        #[test]
        fn the_async_draw_is_the_draw_from_the_list(
            seed in 0u64..1000,
            codes in proptest::collection::vec(0u8..4, 1..40),
        ) {
            let phases: Vec<RobotPhase> = codes
                .iter()
                .map(|c| match c {
                    0 => RobotPhase::Idle,
                    1 => RobotPhase::Pending { step: true },
                    2 => RobotPhase::Busy,
                    _ => RobotPhase::Gone,
                })
                .collect();
            let mut demon = Demon::new(Policy::Async, seed, 0.5, &Iso::ALL);
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            for _ in 0..5 {
                let selectable: Vec<Slot> = (0..phases.len() as Slot)
                    .filter(|&r| !matches!(phases[r as usize], RobotPhase::Busy | RobotPhase::Gone))
                    .collect();
                let expected = if selectable.is_empty() {
                    Step::Idle
                } else {
                    let r = selectable[rng.gen_range(0..selectable.len())];
                    match phases[r as usize] {
                        RobotPhase::Idle => Step::Look {
                            robot: r,
                            frame: Iso::ALL[rng.gen_range(0..Iso::ALL.len() as u8) as usize],
                        },
                        _ => Step::Land { robot: r },
                    }
                };
                proptest::prop_assert_eq!(demon.next(&phases, &[]), expected);
            }
        }
    }

    #[test]
    fn ssync_rounds_are_non_empty_and_fsync_takes_all() {
        let phases = vec![RobotPhase::Idle; 4];
        let cycles = vec![0; 4];
        let mut d = Demon::new(Policy::Ssync, 1, 0.01, &Iso::ALL);
        for _ in 0..50 {
            let Step::Round { robots } = d.next(&phases, &cycles) else {
                panic!()
            };
            assert!(!robots.is_empty());
        }
        let mut f = Demon::new(Policy::Fsync, 1, 0.5, &Iso::ALL);
        let Step::Round { robots } = f.next(&phases, &cycles) else {
            panic!()
        };
        assert_eq!(robots.len(), 4);
    }

    /// The robots of each round a demon gives, over `rounds` rounds.
    fn rounds_of(d: &mut Demon, phases: &[RobotPhase], rounds: usize) -> Vec<Vec<Slot>> {
        let cycles = vec![0; phases.len()];
        (0..rounds)
            .map(|_| match d.next(phases, &cycles) {
                Step::Round { robots } => robots.into_iter().map(|r| r.0).collect(),
                other => panic!("not a round: {other:?}"),
            })
            .collect()
    }

    #[test]
    fn sequential_goes_round_robin_skips_the_crashed_and_follows_a_list() {
        let idle = vec![RobotPhase::Idle; 3];
        let mut d = Demon::new(Policy::Sequential, 1, 0.5, &Iso::ALL);
        assert_eq!(rounds_of(&mut d, &idle, 4), [[0], [1], [2], [0]]);
        let crashed = [RobotPhase::Idle, RobotPhase::Gone, RobotPhase::Idle];
        assert_eq!(rounds_of(&mut d, &crashed, 3), [[2], [0], [2]]);
        let mut l = Demon::new(Policy::Sequential, 1, 0.5, &Iso::ALL)
            .with_schedule(1, SequentialOrder::Slots(vec![2, 0, 0]));
        assert_eq!(rounds_of(&mut l, &idle, 4), [[2], [0], [0], [2]]);
        assert_eq!(
            rounds_of(&mut l, &crashed, 2),
            [[0], [0]],
            "2 crashed: skipped"
        );
        let mut r = Demon::new(Policy::Sequential, 1, 0.5, &Iso::ALL)
            .with_schedule(1, SequentialOrder::Random);
        assert!(rounds_of(&mut r, &idle, 30).iter().all(|x| x.len() == 1));
    }

    #[test]
    fn permutation_passes_hold_every_robot_once() {
        let idle = vec![RobotPhase::Idle; 4];
        let mut d = Demon::new(Policy::Permutation, 5, 0.5, &Iso::ALL);
        let turns: Vec<Slot> = rounds_of(&mut d, &idle, 40).concat();
        let mut orders = std::collections::HashSet::new();
        for pass in turns.chunks(4) {
            let mut sorted = pass.to_vec();
            sorted.sort_unstable();
            assert_eq!(sorted, [0, 1, 2, 3], "{turns:?}");
            orders.insert(pass.to_vec());
        }
        assert!(orders.len() > 1, "a new order each pass");
    }

    #[test]
    fn bounded_rounds_leave_no_robot_out_for_k_rounds() {
        let idle = vec![RobotPhase::Idle; 5];
        for k in 1..5usize {
            let mut d = Demon::new(Policy::Bounded, 7, 0.1, &Iso::ALL)
                .with_schedule(k as u32, SequentialOrder::default());
            let rounds = rounds_of(&mut d, &idle, 60);
            for window in rounds.windows(k) {
                for r in 0..5 {
                    assert!(window.iter().any(|w| w.contains(&r)), "k = {k}: {rounds:?}");
                }
            }
            if k == 1 {
                assert!(rounds.iter().all(|w| w.len() == 5), "k = 1 is FSYNC");
            }
        }
    }

    #[test]
    fn k_async_lets_no_robot_look_more_than_k_times_in_another_cycle() {
        // By hand, k = 1, two robots: 0 Looks; 1 Looks once; 1 lands; now 1 may not Look
        // again before 0 lands, so the only step is 0's landing.
        let mut d = Demon::new(Policy::KAsync, 1, 0.5, &Iso::ALL)
            .with_schedule(1, SequentialOrder::default());
        d.looked_at = vec![0, 0];
        d.steps = 2;
        d.looked_at[0] = 1;
        d.recent_looks = vec![[1].into(), [2].into()];
        let phases = [RobotPhase::Pending { step: true }, RobotPhase::Idle];
        for _ in 0..20 {
            assert_eq!(d.clone().next(&phases, &[0, 1]), Step::Land { robot: 0 });
        }
        // A random run of 3 robots, k = 2: count each robot's Looks inside every other cycle.
        for k in 1..4u32 {
            let mut d = Demon::new(Policy::KAsync, 11, 0.5, &Iso::ALL)
                .with_schedule(k, SequentialOrder::default());
            let mut phases = vec![RobotPhase::Idle; 3];
            let mut inside = [[0u32; 3]; 3];
            for _ in 0..3000 {
                match d.next(&phases, &[0; 3]) {
                    Step::Look { robot, .. } => {
                        let r = robot as usize;
                        for p in 0..3 {
                            if p != r && phases[p] != RobotPhase::Idle {
                                inside[p][r] += 1;
                                assert!(inside[p][r] <= k, "k = {k}");
                            }
                        }
                        phases[r] = RobotPhase::Pending { step: true };
                        inside[r] = [0; 3];
                    }
                    Step::Land { robot } => phases[robot as usize] = RobotPhase::Idle,
                    other => panic!("{other:?}"),
                }
            }
        }
    }

    #[test]
    fn a_script_is_checked_step_by_step_and_waits_for_busy_robots() {
        let f = Iso::IDENTITY;
        let ok = [
            Step::Look { robot: 0, frame: f },
            Step::Look { robot: 1, frame: f },
            Step::Land { robot: 0 },
            Step::Land { robot: 1 },
        ];
        assert_eq!(check_script(&ok, 2, &[f], false), Ok(()));
        let e = check_script(&ok[..3], 1, &[f], false).unwrap_err();
        assert!(
            e.starts_with("step 2") && e.contains("robot 1 is not one"),
            "{e}"
        );
        let e = check_script(&[Step::Land { robot: 0 }], 2, &[f], false).unwrap_err();
        assert!(e.contains("no move to land"), "{e}");
        let e = check_script(&[ok[0].clone(), ok[0].clone()], 2, &[f], false).unwrap_err();
        assert!(
            e.starts_with("step 2") && e.contains("still to land"),
            "{e}"
        );
        let mixed = [
            Step::Round {
                robots: vec![(0, f)],
            },
            ok[0].clone(),
        ];
        assert!(check_script(&mixed, 2, &[f], false)
            .unwrap_err()
            .contains("all rounds"));
        let e = check_script(
            &[Step::Look {
                robot: 0,
                frame: Iso::ALL[3],
            }],
            2,
            &[f],
            false,
        )
        .unwrap_err();
        assert!(e.contains("frame 3"), "{e}");
        // A step waits while its robot is busy, then comes.
        let mut s = Scripted::new(&ok);
        assert_eq!(
            s.next_step(&[RobotPhase::Busy, RobotPhase::Idle], &[]),
            Step::Idle
        );
        assert_eq!(s.next_step(&[RobotPhase::Idle; 2], &[]), ok[0]);
    }

    #[test]
    fn adversary_holds_a_step_until_everyone_else_cycled() {
        let mut d = Demon::new(Policy::AsyncAdversarial, 3, 0.5, &Iso::ALL);
        let mut phases = vec![RobotPhase::Idle; 3];
        phases[0] = RobotPhase::Pending { step: true };
        let mut cycles = vec![0u64; 3];
        let mut landed_0 = false;
        for _ in 0..100 {
            match d.next(&phases, &cycles) {
                Step::Look { robot, .. } => {
                    phases[robot as usize] = RobotPhase::Pending { step: false }
                }
                Step::Land { robot } => {
                    if robot == 0 {
                        assert!(
                            cycles[1] >= 1 && cycles[2] >= 1,
                            "landed before others cycled"
                        );
                        landed_0 = true;
                        break;
                    }
                    phases[robot as usize] = RobotPhase::Idle;
                    cycles[robot as usize] += 1;
                }
                other => panic!("unexpected {other:?}"),
            }
        }
        assert!(landed_0);
    }

    /// Runs a demon for `steps` calls, applying each step to the phases (as a runtime would,
    /// at once); returns the steps.
    fn drive(d: &mut Demon, n: usize, steps: usize) -> Vec<Step> {
        let mut phases = vec![RobotPhase::Idle; n];
        let mut cycles = vec![0u64; n];
        let mut out = Vec::new();
        for _ in 0..steps {
            let step = d.next(&phases, &cycles);
            match &step {
                Step::Look { robot, .. } => {
                    phases[*robot as usize] = RobotPhase::Pending { step: true }
                }
                Step::Land { robot } => {
                    phases[*robot as usize] = RobotPhase::Idle;
                    cycles[*robot as usize] += 1;
                }
                Step::Round { robots } => robots.iter().for_each(|(r, _)| cycles[*r as usize] += 1),
                Step::Crash { robot } => phases[*robot as usize] = RobotPhase::Gone,
                Step::Compute { robot } => {
                    phases[*robot as usize] = RobotPhase::Pending { step: true }
                }
                Step::Idle => {}
            }
            out.push(step);
        }
        out
    }

    fn acting(step: &Step) -> Vec<Slot> {
        match step {
            Step::Look { robot, .. } | Step::Land { robot } => vec![*robot],
            Step::Round { robots } => robots.iter().map(|r| r.0).collect(),
            _ => Vec::new(),
        }
    }

    #[test]
    fn a_crashing_demon_crashes_exactly_f_robots_early_and_never_schedules_them_again() {
        for policy in [
            Policy::Async,
            Policy::Fsync,
            Policy::Sequential,
            Policy::KAsync,
        ] {
            for seed in 0..20 {
                let n = 3;
                let mut d = Demon::new(policy, seed, 0.5, &Iso::ALL)
                    .with_schedule(2, SequentialOrder::RoundRobin)
                    .with_crashes(2);
                let steps = drive(&mut d, n, 200);
                let crashes: Vec<(usize, Slot)> = steps
                    .iter()
                    .enumerate()
                    .filter_map(|(i, s)| match s {
                        Step::Crash { robot } => Some((i, *robot)),
                        _ => None,
                    })
                    .collect();
                assert_eq!(crashes.len(), 2, "{policy:?} seed {seed}: {crashes:?}");
                assert_ne!(
                    crashes[0].1, crashes[1].1,
                    "two robots crash, not one twice"
                );
                // Within the window (8 n policy steps, plus the crash steps themselves).
                let window = CRASH_WINDOW_STEPS_PER_ROBOT as usize * n + 2;
                assert!(crashes[1].0 < window, "{policy:?} seed {seed}: {crashes:?}");
                for &(at, r) in &crashes {
                    assert!(
                        steps[at + 1..].iter().all(|s| !acting(s).contains(&r)),
                        "{policy:?} seed {seed}: robot {r} acts after its crash"
                    );
                }
                let survivor = (0..n as Slot).find(|r| crashes.iter().all(|c| c.1 != *r));
                assert!(steps
                    .iter()
                    .rev()
                    .take(10)
                    .any(|s| survivor.is_some_and(|r| acting(s).contains(&r))));
            }
        }
    }

    /// Hand-computed: FSYNC on two robots, crash = 2. Between rounds only; once both crashed
    /// nobody acts. And a crash plan leaves the schedule's own draws alone: the rounds are the
    /// frames the crash-free demon of the same seed gives.
    #[test]
    fn fsync_with_two_crashes_ends_idle_and_keeps_the_schedules_draws() {
        let mut d = Demon::new(Policy::Fsync, 5, 0.5, &Iso::ALL).with_crashes(2);
        let steps = drive(&mut d, 2, 40);
        let rounds = steps
            .iter()
            .filter(|s| matches!(s, Step::Round { .. }))
            .count();
        assert!(
            rounds < 16,
            "both crashes come within the window: {rounds} rounds"
        );
        assert_eq!(steps.last(), Some(&Step::Idle));
        let mut plain = Demon::new(Policy::Fsync, 5, 0.5, &Iso::ALL);
        let mut alive: Vec<Slot> = vec![0, 1];
        for s in &steps {
            match s {
                Step::Crash { robot } => alive.retain(|r| r != robot),
                Step::Round { robots } => {
                    let phases: Vec<RobotPhase> = (0..2)
                        .map(|r| match alive.contains(&r) {
                            true => RobotPhase::Idle,
                            false => RobotPhase::Gone,
                        })
                        .collect();
                    assert_eq!(
                        plain.next(&phases, &[0, 0]),
                        Step::Round {
                            robots: robots.clone()
                        }
                    );
                }
                _ => {}
            }
        }
        let without = drive(
            &mut Demon::new(Policy::Async, 9, 0.5, &Iso::ALL).with_crashes(0),
            3,
            50,
        );
        let plain = drive(&mut Demon::new(Policy::Async, 9, 0.5, &Iso::ALL), 3, 50);
        assert_eq!(without, plain, "crash = 0 is the plain demon");
    }

    #[test]
    fn a_script_may_crash_a_robot_idle_or_holding_a_move_but_not_twice() {
        let f = Iso::IDENTITY;
        let ok = [
            Step::Look { robot: 0, frame: f },
            Step::Crash { robot: 0 },
            Step::Crash { robot: 1 },
        ];
        assert_eq!(check_script(&ok, 2, &Iso::ALL, false), Ok(()));
        let twice = [Step::Crash { robot: 1 }, Step::Crash { robot: 1 }];
        let e = check_script(&twice, 2, &Iso::ALL, false).unwrap_err();
        assert!(e.contains("step 2") && e.contains("crashed already"), "{e}");
        let acts = [Step::Crash { robot: 0 }, Step::Look { robot: 0, frame: f }];
        assert!(check_script(&acts, 2, &Iso::ALL, false)
            .unwrap_err()
            .contains("step 2"));
        let rounds = [
            Step::Round {
                robots: vec![(0, f), (1, f)],
            },
            Step::Crash { robot: 1 },
            Step::Round {
                robots: vec![(0, f)],
            },
        ];
        assert_eq!(
            check_script(&rounds, 2, &Iso::ALL, false),
            Ok(()),
            "a crash between rounds"
        );
    }

    /// Look, Compute and Move apart: a robot that Looked (phase `Looked`) is given its Compute
    /// before its move may land, under ASYNC and k-ASYNC; a script checks the same order.
    #[test]
    fn a_looked_robot_computes_before_its_move_lands() {
        for policy in [Policy::Async, Policy::KAsync] {
            let mut d =
                Demon::new(policy, 4, 0.5, &Iso::ALL).with_schedule(1, SequentialOrder::RoundRobin);
            let mut phases = vec![RobotPhase::Idle; 2];
            let mut computed = [0u32; 2];
            for _ in 0..200 {
                match d.next(&phases, &[0, 0]) {
                    Step::Look { robot, .. } => {
                        phases[robot as usize] = RobotPhase::Looked { step: true }
                    }
                    Step::Compute { robot } => {
                        assert!(matches!(phases[robot as usize], RobotPhase::Looked { .. }));
                        computed[robot as usize] += 1;
                        phases[robot as usize] = RobotPhase::Pending { step: true };
                    }
                    Step::Land { robot } => {
                        assert_eq!(phases[robot as usize], RobotPhase::Pending { step: true });
                        phases[robot as usize] = RobotPhase::Idle;
                    }
                    other => panic!("{policy:?}: {other:?}"),
                }
            }
            assert!(computed.iter().all(|&c| c > 10), "{policy:?}: {computed:?}");
        }
        let f = Iso::IDENTITY;
        let look = Step::Look { robot: 0, frame: f };
        let (compute, land) = (Step::Compute { robot: 0 }, Step::Land { robot: 0 });
        let ok = [look.clone(), compute.clone(), land.clone()];
        assert_eq!(check_script(&ok, 1, &[f], true), Ok(()));
        let skipped = check_script(&[look.clone(), land.clone()], 1, &[f], true).unwrap_err();
        assert!(
            skipped.contains("step 2") && skipped.contains("no move to land"),
            "{skipped}"
        );
        let early = check_script(std::slice::from_ref(&compute), 1, &[f], true).unwrap_err();
        assert!(early.contains("no Look to Compute"), "{early}");
        let without = check_script(&ok, 1, &[f], false).unwrap_err();
        assert!(without.contains("look+compute+move"), "{without}");
    }
}
