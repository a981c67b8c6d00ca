//! The plug-in traits. A `Plugin` is one registered algorithm: it parses its own parameters and
//! each robot's private input, and configures a `Robogram` (the robot's brain, a pure function
//! of a Look) and a `Problem` (what the world and the tools ask: goal, collisions,
//! preconditions, bounds, pictures). A generator of valid starts comes with it.

use crate::decision::{Decision, LabelInfo};
use crate::look::{observe, Occupied};
use crate::model::{ModelOptions, Requirements};
use crate::params::{ParamError, ParamInfo, Table};
use crate::Look;
use grid::{Iso, Move, Point};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::sync::Arc;

/// A robot's private input, if the algorithm has one (the two-team algorithm's team): parsed by
/// the plug-in from the robot's scenario table, handed to that robot's Compute only, never
/// shown to other robots. Opaque to the tools: a code the plug-in defines (0 when unused).
#[derive(
    Copy, Clone, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize,
)]
pub struct Input(pub u32);

/// The robot's brain (Pactole's "robogram"): a pure function of one Look and the robot's
/// private input. It takes `&self` and returns a value: there is nowhere to keep state between
/// activations (the one state the model allows, a light, comes back in the Look).
pub trait Robogram: Send + Sync {
    fn decide(&self, look: &Look, input: Input) -> Decision;

    /// The decisions of several Looks, in order: a program asked over a pipe answers them in
    /// one round trip (`decide::ServiceRobogram`); the default asks `decide` for each.
    fn decide_all(&self, asks: &[(&Look, Input)]) -> Vec<Decision> {
        asks.iter().map(|&(l, i)| self.decide(l, i)).collect()
    }
}

/// Whether a configuration is the problem's goal.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Goal {
    Reached,
    NotYet { reason: String },
}

impl Goal {
    /// The gathering goal: every robot on one vertex.
    pub fn all_on_one_vertex(positions: &[Point]) -> Goal {
        if positions.windows(2).all(|w| w[0] == w[1]) {
            Goal::Reached
        } else {
            Goal::NotYet {
                reason: "the robots are not on one vertex".into(),
            }
        }
    }
}

/// A robot that changed vertex in one applied batch (or a transient fault).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct Moved {
    pub slot: u32,
    pub from: Point,
    pub to: Point,
}

/// A vertex the problem names for reports and pictures (the two-team gathering vertex).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Landmark {
    pub name: String,
    pub at: Point,
}

/// The omniscient judge of one run: it may look at every robot's input (robots cannot). The
/// world asks it after every change which meetings are collisions; it keeps whatever it needs
/// (a vertex fixed by the first meeting, say) and is rebuilt by replaying the same changes.
pub trait Referee: Send + Sync {
    /// The start: how many collisions it already holds. `count` tells how many robots stand on
    /// a vertex.
    fn start(&mut self, positions: &[Point], count: &dyn Fn(Point) -> u32) -> u64;
    /// After one batch of moves (or a transient fault): how many collisions this change made.
    fn judge(&mut self, moved: &[Moved], count: &dyn Fn(Point) -> u32) -> u64;
    /// Whether the robots stand in the problem's goal.
    fn goal(&self, positions: &[Point]) -> Goal;
    fn landmarks(&self) -> Vec<Landmark> {
        Vec::new()
    }
    /// What the referee remembers beyond the positions (vertices the run's history fixed, such
    /// as a gathering vertex): explorers store it with each state, and `restore` puts it back.
    /// Its judgements must depend on nothing else but the positions and the inputs.
    fn memory(&self) -> Vec<Point> {
        Vec::new()
    }
    fn restore(&mut self, _memory: &[Point]) {}
    fn box_clone(&self) -> Box<dyn Referee>;
}

impl Clone for Box<dyn Referee> {
    fn clone(&self) -> Self {
        self.box_clone()
    }
}

/// The referee of gathering where robots may meet anywhere (towers are no collision): the goal
/// is every robot on one vertex. Shared by every plug-in whose problem is that.
#[derive(Clone, Copy, Debug, Default)]
pub struct GatherAnywhere;

impl Referee for GatherAnywhere {
    fn start(&mut self, _: &[Point], _: &dyn Fn(Point) -> u32) -> u64 {
        0
    }

    fn judge(&mut self, _: &[Moved], _: &dyn Fn(Point) -> u32) -> u64 {
        0
    }

    fn goal(&self, positions: &[Point]) -> Goal {
        Goal::all_on_one_vertex(positions)
    }

    fn box_clone(&self) -> Box<dyn Referee> {
        Box::new(*self)
    }
}

/// A start configuration as the problem is asked about it.
#[derive(Copy, Clone, Debug)]
pub struct Start<'a> {
    pub positions: &'a [Point],
    pub inputs: &'a [Input],
    pub model: &'a ModelOptions,
}

/// Why the algorithm refuses a start: the scenario field to blame, and the reason.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Refusal {
    pub field: String,
    pub reason: String,
}

/// How pictures draw a robot of one input.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct Style {
    /// The role's name (legends, reports' final positions).
    pub role: &'static str,
    /// A CSS colour.
    pub fill: &'static str,
    /// One character for the terminal view.
    pub glyph: char,
    /// An ANSI colour code for the terminal view (e.g. 34 blue).
    pub ansi: u8,
}

/// The problem's side of a configured algorithm.
pub trait Problem: Send + Sync {
    /// The preconditions on a start the robots cannot check themselves (asymmetry, team sizes,
    /// not mid-run, ...). Generic checks (distinct starts, coordinates in range) are done first.
    fn check_start(&self, start: &Start) -> Result<(), Refusal>;
    /// A fresh judge for a run whose robots have these inputs.
    fn referee(&self, inputs: &[Input]) -> Box<dyn Referee>;
    /// A lower bound on the moves any algorithm needs from this start, if one is known.
    fn move_lower_bound(&self, _start: &Start) -> Option<u64> {
        None
    }
    /// How pictures draw a robot of this input.
    fn style(&self, _input: Input) -> Style {
        Style {
            role: "robot",
            fill: "#3366cc",
            glyph: 'o',
            ansi: 34,
        }
    }
    /// Where pictures show the problem's targets in world coordinates, for a run that ended in
    /// `final_positions` (pattern formation: the formed pattern).
    fn targets(
        &self,
        _final_positions: &[Point],
        _inputs: &[Input],
        _goal: &Goal,
    ) -> Option<Vec<Point>> {
        None
    }
    /// The algorithm claims that at most one robot is enabled (would move) in every reachable
    /// configuration; explorers and campaigns check it.
    fn claims_unique_mover(&self) -> bool {
        false
    }
    /// The most vertices holding several robots at once that the algorithm claims in any
    /// reachable configuration, if it claims a bound; explorers and campaigns check it.
    fn multiplicity_bound(&self) -> Option<usize> {
        None
    }
    /// A terminating problem: reaching the goal is not enough, the run must also end (every
    /// robot's Compute stays). Explorers then count a fair cycle inside the goal as a livelock.
    fn terminating(&self) -> bool {
        false
    }
    /// The problem's goal and collisions mean something for the correct robots alone (the
    /// correct robots gather), so Byzantine robots may be added: their referee is
    /// `CorrectRobots` over this one. False where the paper states no such rule.
    fn has_byzantine_rule(&self) -> bool {
        false
    }
}

/// The referee of a run: the problem's, asked about the correct robots only where the slots in
/// `byzantine` are Byzantine (`CorrectRobots`). Every runtime builds its referee here.
pub fn referee_for(problem: &dyn Problem, inputs: &[Input], byzantine: &[u32]) -> Box<dyn Referee> {
    match byzantine.is_empty() {
        true => problem.referee(inputs),
        false => Box::new(CorrectRobots::new(problem, inputs, byzantine)),
    }
}

/// The referee of a run with Byzantine robots: the problem's own referee, asked about the
/// correct robots only (their positions, their meetings, their inputs), as the Byzantine
/// papers state their goals. A Byzantine robot meeting anyone is no collision.
pub struct CorrectRobots {
    inner: Box<dyn Referee>,
    /// Per slot: its place among the correct robots, or `None` for a Byzantine robot.
    index: Vec<Option<u32>>,
    positions: Vec<Point>,
}

impl CorrectRobots {
    /// `problem`'s referee for the robots with `inputs`, of which the slots in `byzantine` are
    /// Byzantine.
    pub fn new(problem: &dyn Problem, inputs: &[Input], byzantine: &[u32]) -> CorrectRobots {
        let mut index = Vec::with_capacity(inputs.len());
        let mut correct_inputs = Vec::new();
        for (slot, input) in inputs.iter().enumerate() {
            if byzantine.contains(&(slot as u32)) {
                index.push(None);
            } else {
                index.push(Some(correct_inputs.len() as u32));
                correct_inputs.push(*input);
            }
        }
        CorrectRobots {
            inner: problem.referee(&correct_inputs),
            index,
            positions: Vec::new(),
        }
    }

    fn correct(&self, positions: &[Point]) -> Vec<Point> {
        positions
            .iter()
            .zip(&self.index)
            .filter(|(_, i)| i.is_some())
            .map(|(p, _)| *p)
            .collect()
    }

    fn counts(&self) -> std::collections::HashMap<Point, u32> {
        let mut counts = std::collections::HashMap::new();
        for p in self.correct(&self.positions) {
            *counts.entry(p).or_insert(0) += 1;
        }
        counts
    }
}

impl Referee for CorrectRobots {
    fn start(&mut self, positions: &[Point], _: &dyn Fn(Point) -> u32) -> u64 {
        self.positions = positions.to_vec();
        let counts = self.counts();
        let correct = self.correct(positions);
        self.inner
            .start(&correct, &|p| counts.get(&p).copied().unwrap_or(0))
    }

    fn judge(&mut self, moved: &[Moved], _: &dyn Fn(Point) -> u32) -> u64 {
        for m in moved {
            if let Some(p) = self.positions.get_mut(m.slot as usize) {
                *p = m.to;
            }
        }
        let counts = self.counts();
        let correct: Vec<Moved> = moved
            .iter()
            .filter_map(|m| {
                let slot = (*self.index.get(m.slot as usize)?)?;
                Some(Moved { slot, ..*m })
            })
            .collect();
        if correct.is_empty() {
            return 0;
        }
        self.inner
            .judge(&correct, &|p| counts.get(&p).copied().unwrap_or(0))
    }

    fn goal(&self, positions: &[Point]) -> Goal {
        self.inner.goal(&self.correct(positions))
    }

    fn landmarks(&self) -> Vec<Landmark> {
        self.inner.landmarks()
    }

    fn memory(&self) -> Vec<Point> {
        self.inner.memory()
    }

    fn restore(&mut self, memory: &[Point]) {
        self.inner.restore(memory)
    }

    fn box_clone(&self) -> Box<dyn Referee> {
        Box::new(CorrectRobots {
            inner: self.inner.box_clone(),
            index: self.index.clone(),
            positions: self.positions.clone(),
        })
    }
}

/// A configured algorithm: the robot's brain and the problem's side, built from one scenario.
#[derive(Clone)]
pub struct Configured {
    pub robogram: Arc<dyn Robogram>,
    pub problem: Arc<dyn Problem>,
}

/// The shape of generated start configurations (every generator understands these).
#[derive(Copy, Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StartShape {
    /// Uniform in a `spread × spread` box.
    Box,
    /// Uniform in a tall `spread/2 × spread·2` box.
    Tall,
    /// All robots on one horizontal line (with gaps).
    Line,
    /// A compact line with one robot off it.
    LinePlusOne,
}

/// What `launch gen` and `launch batch` ask a generator for.
#[derive(Clone, Debug, PartialEq)]
pub struct GenRequest {
    pub robots: usize,
    pub seed: u64,
    /// Side of the start box; 0 picks one from the robot count.
    pub spread: i64,
    pub shape: StartShape,
    /// The algorithm's own generator axes (`Plugin::gen_axes`), e.g. the two-team APF size.
    pub axes: BTreeMap<String, i64>,
    /// The space to generate in (`None`: the generator's own default); a generator that cannot
    /// place robots in it says so.
    pub space: Option<grid::Space>,
}

impl GenRequest {
    pub fn new(robots: usize, seed: u64) -> GenRequest {
        GenRequest {
            robots,
            seed,
            spread: 0,
            shape: StartShape::Box,
            axes: BTreeMap::new(),
            space: None,
        }
    }

    pub fn axis(&self, key: &str) -> Option<i64> {
        self.axes.get(key).copied()
    }
}

/// A generated valid start: the positions, each robot's input, and the scenario's
/// `[algorithm]` parameters and model that go with it.
#[derive(Clone, Debug, PartialEq)]
pub struct Generated {
    pub positions: Vec<Point>,
    pub inputs: Vec<Input>,
    pub params: Table,
    pub model: ModelOptions,
}

/// The synchrony an algorithm's correctness is proved under (its paper's scheduler): a run
/// under a weaker adversary is outside its claim. Ordered from the strongest synchrony.
#[derive(Copy, Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Synchrony {
    Fsync,
    Ssync,
    Async,
}

impl Synchrony {
    pub fn name(self) -> &'static str {
        match self {
            Synchrony::Fsync => "fsync",
            Synchrony::Ssync => "ssync",
            Synchrony::Async => "async",
        }
    }
}

/// How many robots an algorithm takes.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum RobotCount {
    AtLeast(usize),
    Exactly(usize),
}

impl RobotCount {
    /// The count nearest to `n` that the algorithm takes.
    pub fn fit(self, n: usize) -> usize {
        match self {
            RobotCount::AtLeast(k) => n.max(k),
            RobotCount::Exactly(k) => k,
        }
    }

    pub fn describe(self) -> String {
        match self {
            RobotCount::AtLeast(k) => format!("at least {k}"),
            RobotCount::Exactly(k) => format!("exactly {k}"),
        }
    }
}

/// One registered algorithm. Adding an algorithm is one module implementing this plus one
/// registry line; nothing else in the workspace names it.
pub trait Plugin: Send + Sync {
    /// The scenario's `[algorithm] name`.
    fn name(&self) -> &'static str;
    /// One line for `launch algorithms`.
    fn summary(&self) -> &'static str;
    /// The keys of `[algorithm]` besides `name`.
    fn params(&self) -> &'static [ParamInfo];
    /// The keys of each `[[robots]]` table besides `at` (the robot's private input).
    fn robot_keys(&self) -> &'static [ParamInfo] {
        &[]
    }
    /// The labels its decisions carry, indexed by `Label`.
    fn labels(&self) -> &'static [LabelInfo];
    /// The least the model must give it.
    fn requires(&self) -> Requirements;
    /// A robot's private input from its scenario table (without `at`).
    fn input(&self, robot: &Table) -> Result<Input, ParamError>;
    /// The robot table that gives `input` (for writing scenarios back).
    fn input_table(&self, _input: Input) -> Table {
        Table::new()
    }
    /// The algorithm for these parameters under this model, or why they are refused.
    fn configure(&self, params: &Table, model: &ModelOptions) -> Result<Configured, ParamError>;
    /// The generator's own axes (batch sweeps may list them).
    fn gen_axes(&self) -> &'static [ParamInfo] {
        &[]
    }
    /// A random valid start (seeded), or why none can be made for this request.
    fn generate(&self, req: &GenRequest) -> Result<Generated, String>;
    /// Algorithms of one start family read the same scenario form (the same generator
    /// parameters, robot tables and model), so one's generated start is a valid start of the
    /// other: `launch batch` runs them on the same starts. `None`: a family of its own.
    fn start_family(&self) -> Option<&'static str> {
        None
    }
    /// Whether its robogram decides here. False for robots that are other programs: only the
    /// multi-process runtime, with an agent command per robot, runs them; replay takes the
    /// recorded moves as the decisions.
    fn decides_in_process(&self) -> bool {
        true
    }
    /// The colour a robot of this input shows at the start (lights only; 0 unless the
    /// algorithm's robots start with given colours).
    fn starting_light(&self, _input: Input) -> u8 {
        0
    }
    /// The synchrony its correctness is proved under (`launch gen` writes it; campaigns run it
    /// under this adversary and the weaker ones only where it claims them).
    fn synchrony(&self) -> Synchrony {
        Synchrony::Async
    }
    /// How many robots it takes.
    fn robot_count(&self) -> RobotCount {
        RobotCount::AtLeast(1)
    }
    /// Whether a robot's input only picks its starting colour (its robogram never reads the
    /// input, its referee never judges by it): robots are then interchangeable once started,
    /// and explorers under FSYNC identify states up to a permutation of the robots.
    fn input_is_only_a_starting_light(&self) -> bool {
        false
    }
    /// Whether several robots may start on one node (ring algorithms' towers); otherwise
    /// start positions must be distinct.
    fn allows_towers_at_start(&self) -> bool {
        false
    }
}

/// What one activation produced: the move in world coordinates and the decision.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct Activation {
    pub world_move: Move,
    pub decision: Decision,
}

/// Look, Compute, and express the move in world coordinates: the one robot step both runtimes,
/// replay and the explorer share. `None` when the snapshot does not hold the robot's vertex.
#[allow(clippy::too_many_arguments)]
pub fn activate(
    robogram: &dyn Robogram,
    snapshot: &[Occupied],
    me: Point,
    my_light: u8,
    frame: Iso,
    model: &ModelOptions,
    input: Input,
) -> Option<Activation> {
    let look = observe(snapshot, me, my_light, frame, model)?;
    Some(finish(robogram.decide(&look, input), frame, model))
}

/// One Look of `activate_all`: the observer, its light, the frame, its input.
#[derive(Copy, Clone, Debug)]
pub struct Ask {
    pub me: Point,
    pub light: u8,
    pub frame: Iso,
    pub input: Input,
}

/// `activate` for several robots (or frames) on one snapshot, the robogram asked once for all
/// of them (`Robogram::decide_all`).
pub fn activate_all(
    robogram: &dyn Robogram,
    snapshot: &[Occupied],
    asks: &[Ask],
    model: &ModelOptions,
) -> Vec<Option<Activation>> {
    let looks: Vec<Option<Look>> = asks
        .iter()
        .map(|a| observe(snapshot, a.me, a.light, a.frame, model))
        .collect();
    let seen: Vec<(&Look, Input)> = looks
        .iter()
        .zip(asks)
        .filter_map(|(l, a)| l.as_ref().map(|l| (l, a.input)))
        .collect();
    let mut decisions = robogram.decide_all(&seen).into_iter();
    looks
        .iter()
        .zip(asks)
        .map(|(l, a)| {
            l.as_ref()?;
            let d = decisions.next()?;
            Some(finish(d, a.frame, model))
        })
        .collect()
}

/// A decision as the world takes it: a colour the model lacks is no change; the move in world
/// coordinates.
fn finish(mut decision: Decision, frame: Iso, model: &ModelOptions) -> Activation {
    if model.colors == 0 {
        decision.light = None;
    } else if let Some(c) = decision.light {
        // A colour the model does not have is no colour change.
        decision.light = (c < model.colors).then_some(c);
    }
    Activation {
        world_move: frame.inverse().apply_move(decision.mv),
        decision,
    }
}
