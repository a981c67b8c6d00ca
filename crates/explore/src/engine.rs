//! The explorer: a breadth-first search over every schedule of one instance under ASYNC, SSYNC
//! or FSYNC semantics, using the algorithm API's `activate` for Look-Compute and `model::World`
//! for landings, so that the checked rules are the ones the runtimes run. It records the graph
//! for the liveness analysis and checks the safety properties on the way.

use crate::edge_labels::EdgeLabels;
use crate::state::{Codec, State};
use algorithm::{
    activate_all, Ask, Configured, Goal, Input, Label, LabelInfo, Occupied, Plugin, Referee,
};
use grid::{Iso, Move, Point, Symmetry};
use hashbrown::HashTable;
use model::{Slot, Step, World};
use rustc_hash::FxHashMap;
use scenario::{Prepared, Scenario};
use serde::{Deserialize, Serialize};
use std::hash::BuildHasher;
use std::sync::Arc;

/// Which schedules are explored.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Semantics {
    /// A transition is one robot's Look-Compute, or the landing of one robot's held move.
    Async,
    /// A transition is a full cycle of any non-empty set of robots on the same configuration.
    Ssync,
    /// A transition is a full cycle of every robot.
    Fsync,
    /// A transition is a full cycle of any one robot (the `sequential` scheduler, whatever its
    /// order: the explorer lets the adversary pick the robot).
    Sequential,
    /// A transition is a full cycle of one robot that has not acted in the pass under way; a
    /// pass ends when every correct robot has acted in it (the `permutation` scheduler: every
    /// order of every pass).
    Permutation,
    /// A transition is a full cycle of a non-empty set of robots that holds every robot that
    /// has not acted for k - 1 rounds (`Options::k`; the `bounded` scheduler).
    Bounded,
    /// ASYNC transitions in which no robot Looks more than k times while another robot's
    /// cycle is under way (`Options::k`; the `k-async` scheduler).
    #[serde(rename = "k-async")]
    KAsync,
}

impl Semantics {
    pub fn name(self) -> &'static str {
        match self {
            Semantics::Async => "async",
            Semantics::Ssync => "ssync",
            Semantics::Fsync => "fsync",
            Semantics::Sequential => "sequential",
            Semantics::Permutation => "permutation",
            Semantics::Bounded => "bounded",
            Semantics::KAsync => "k-async",
        }
    }

    /// Whether a cycle's Look and landing are separate transitions.
    pub fn is_async(self) -> bool {
        matches!(self, Semantics::Async | Semantics::KAsync)
    }

    /// The scheduler bytes each robot's state holds (`State::sched`): for `permutation` and
    /// `bounded` one, for `k-async` one per robot (its Looks inside each other robot's cycle).
    pub fn schedule_bytes(self, robots: usize) -> usize {
        match self {
            Semantics::Permutation | Semantics::Bounded => 1,
            Semantics::KAsync => robots,
            _ => 0,
        }
    }
}

#[derive(Clone, Debug)]
pub struct Options {
    pub semantics: Semantics,
    /// Stop (and say so) after this many distinct states.
    pub max_states: usize,
    /// States wider or taller than this are not expanded (and are counted): the grid is
    /// infinite, this keeps an exploration finite.
    pub box_limit: i64,
    /// Identify states up to the isometries of the model's frame group, not only translation.
    pub reduction: bool,
    /// Before any step the adversary may crash a correct robot, up to this many in all (a
    /// crashed robot keeps its node, is still seen, and never acts again).
    pub crash: usize,
    /// ASYNC only: how a cycle's Look, Compute and Move make up events: Look and Compute one
    /// event (the default), three events (a light changes at the Compute event, a position at
    /// the Move event), or Compute and Move one event (the light changes at the landing).
    pub events: model::CycleEvents,
    /// `Semantics::Bounded`: every robot acts at least once every k rounds (1 is FSYNC).
    pub k: u32,
}

/// The label of a Compute edge of robot r: no Look and no landing (fairness asks for those).
pub(crate) fn compute_label(r: usize) -> u32 {
    1 << 31 | r as u32
}

/// The label of a Byzantine robot's decisions (none of the algorithm's).
const BYZANTINE_LABEL: Label = Label(u8::MAX - 1);

/// The label of an edge where the adversary crashed a robot: no robot's activity.
pub(crate) const CRASH_LABEL: u32 = u32::MAX;

/// One robot's decision in one frame, as the world sees it.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub(crate) struct Outcome {
    pub mv: Move,
    pub light: Option<u8>,
    pub label: Label,
}

/// A transition from a state: the step a runtime takes, and where it leads.
pub(crate) struct Transition {
    pub step: Step,
    pub next: Next,
}

pub(crate) enum Next {
    /// Only robot `robot`'s phase (and light) change: a Look, or the landing of a null move.
    Change {
        robot: usize,
        phase: Option<Move>,
        light: Option<u8>,
    },
    /// Robots moved: the next state and what the referee saw.
    Moved(State, Effects),
}

impl Next {
    /// The next state from `s`.
    pub fn materialize(self, s: &State) -> (State, Effects) {
        match self {
            Next::Change {
                robot,
                phase,
                light,
            } => {
                let mut next = s.clone();
                next.phases[robot] = phase;
                if let Some(c) = light {
                    next.lights[robot] = c;
                }
                (next, Effects::default())
            }
            Next::Moved(next, fx) => (next, fx),
        }
    }
}

/// What a landing did, judged by the world's referee.
#[derive(Copy, Clone, Debug, Default)]
pub(crate) struct Effects {
    pub collision: bool,
    pub multiplicities: usize,
}

/// Who acted on an edge of the explored graph (for the fairness test): ASYNC
/// `robot << 1 | landed`, SSYNC/FSYNC the set of robots of the round as a bit mask (stored in
/// `EdgeLabels`, a byte each under ASYNC).
pub(crate) type EdgeLabel = u32;

/// A property that failed, where it first did (breadth-first: at the shortest depth).
#[derive(Clone, Debug)]
pub(crate) struct Violation {
    pub property: &'static str,
    /// The state the violation is seen in (after `last`, when a transition caused it).
    pub state: u32,
    pub detail: String,
}

pub struct Explorer<'a> {
    pub(crate) scn: &'a Scenario,
    pub(crate) configured: Configured,
    pub(crate) labels: &'static [LabelInfo],
    pub(crate) plugin: &'static dyn Plugin,
    /// The problem is terminating: a fair cycle inside the goal is a livelock too.
    pub(crate) terminating: bool,
    pub(crate) opts: Options,
    pub(crate) codec: Codec,
    pub(crate) frames: &'static [Iso],
    /// The symmetries of the space states are identified up to (the identity alone without
    /// reduction; translation is always the codec's normalization in the infinite spaces).
    pub(crate) group: Vec<Symmetry>,
    inputs: Vec<Input>,
    lights: bool,
    memo: FxHashMap<Box<[u8]>, Arc<[Outcome]>>,
    memo_key: Vec<u8>,
    /// Canonical keys of the states, `stride` bytes each. A key is itself a state of its class
    /// (the image under the isometry that gives the smallest encoding), and the search expands
    /// it: every state of a class has the same successor classes (see `docs/explore.md`).
    pub(crate) keys: Vec<u8>,
    table: HashTable<u32>,
    hasher: rustc_hash::FxBuildHasher,
    pub(crate) parent: Vec<u32>,
    /// The target of every edge of the explored graph (with `edge_labels`, more than half the
    /// memory of a large exploration).
    pub(crate) edges: Vec<u32>,
    /// The label of every edge, in the order of `edges`.
    pub(crate) edge_labels: EdgeLabels,
    /// Edges of state i: `edges[edge_start[i]..edge_start[i + 1]]` (expanded states only).
    pub(crate) edge_start: Vec<u32>,
    pub(crate) goal: Vec<bool>,
    pub(crate) terminal: Vec<bool>,
    pub(crate) violations: Vec<Violation>,
    pub(crate) transitions: u64,
    pub(crate) depth: u32,
    pub(crate) boxed_out: u64,
    /// A narrow codec met a coordinate it cannot hold (`run` then searches again, wide).
    unencodable: bool,
    pub(crate) truncated: Option<String>,
    goal_referee: Box<dyn Referee>,
    /// The Byzantine robots (bit i: robot i): their moves are the adversary's.
    pub(crate) byzantine: u32,
    /// The program that decides, where the robogram is one: the search stops at its failure.
    service: Option<Arc<decide::ServiceRobogram>>,
}

impl<'a> Explorer<'a> {
    pub fn new(scn: &'a Scenario, prepared: Prepared, opts: Options) -> Explorer<'a> {
        let Prepared {
            plugin,
            configured,
            service,
        } = prepared;
        let labels = plugin.labels();
        let frames = scn.model.frames();
        let space = scn.model.space;
        let group = if opts.reduction {
            space.symmetries(frames)
        } else {
            vec![Symmetry::IDENTITY]
        };
        let goal_referee = scn.referee_of(&*configured.problem);
        // Under FSYNC every robot acts in every round: robots of one input are interchangeable
        // (the referee judges positions and inputs, never slots), and so are robots whose
        // inputs only chose their starting colours.
        let anonymous = opts.reduction
            && opts.semantics == Semantics::Fsync
            && scn.byzantine.is_empty()
            && (plugin.input_is_only_a_starting_light()
                || scn.inputs.windows(2).all(|w| w[0] == w[1]));
        Explorer {
            scn,
            labels,
            plugin,
            terminating: configured.problem.terminating(),
            codec: Codec {
                anonymous,
                pending_light: opts.events != model::CycleEvents::LookComputeThenMove,
                sched: opts.semantics.schedule_bytes(scn.robots()),
                narrow: true,
                ..Codec::new(scn.robots(), space)
            },
            frames,
            group,
            inputs: scn.inputs.clone(),
            lights: scn.model.colors > 0,
            memo: FxHashMap::default(),
            memo_key: Vec::new(),
            keys: Vec::new(),
            table: HashTable::new(),
            hasher: rustc_hash::FxBuildHasher,
            parent: Vec::new(),
            edges: Vec::new(),
            edge_labels: EdgeLabels::new(opts.semantics.is_async()),
            edge_start: Vec::new(),
            goal: Vec::new(),
            terminal: Vec::new(),
            violations: Vec::new(),
            transitions: 0,
            depth: 0,
            boxed_out: 0,
            unencodable: false,
            truncated: None,
            goal_referee,
            byzantine: scn.byzantine.iter().fold(0, |m, &r| m | 1 << r),
            service,
            configured,
            opts,
        }
    }

    pub fn states(&self) -> usize {
        self.parent.len()
    }

    /// The start state: the scenario's positions, lights at 0, every robot idle.
    pub fn start_state(&self) -> State {
        let n = self.scn.robots();
        let w = World::new(
            self.scn.positions.clone(),
            self.inputs.clone(),
            self.scn.referee_of(&*self.configured.problem),
            self.lights,
        );
        let lights = if self.lights {
            self.scn
                .inputs
                .iter()
                .map(|&i| self.plugin.starting_light(i))
                .collect()
        } else {
            vec![0; n]
        };
        State {
            crashed: 0,
            looked: 0,
            pending_lights: if self.codec.pending_light {
                vec![None; n]
            } else {
                Vec::new()
            },
            sched: vec![0; n * self.codec.sched],
            positions: self.scn.positions.clone(),
            lights,
            phases: vec![None; n],
            memory: w.referee_memory(),
        }
        .normalized_in(self.scn.model.space)
    }

    /// The state stored for `id`: its class's canonical image.
    pub fn state(&self, id: u32) -> State {
        self.codec.decode(self.key_of(id))
    }

    /// State `id`'s key in the wide codec: the same for every exploration of the scenario,
    /// whichever codec its search used (one byte a coordinate orders states as two do, so
    /// both pick the same canonical image).
    pub(crate) fn wide_key(&self, id: u32) -> Vec<u8> {
        let wide = Codec {
            narrow: false,
            ..self.codec
        };
        let mut key = vec![0; wide.stride()];
        let fits = wide.encode_image(&self.state(id), Symmetry::IDENTITY, &mut key);
        debug_assert!(fits, "a wide codec holds what a narrow one does");
        key
    }

    pub(crate) fn key_of(&self, id: u32) -> &[u8] {
        let st = self.codec.stride();
        &self.keys[id as usize * st..(id as usize + 1) * st]
    }

    /// The id of the state with canonical key `key`, if it was reached.
    pub(crate) fn lookup(&self, key: &[u8]) -> Option<u32> {
        self.find(key).1
    }

    /// The key's hash, and the id of its state if it was reached.
    fn find(&self, key: &[u8]) -> (u64, Option<u32>) {
        let h = self.hasher.hash_one(key);
        let st = self.codec.stride();
        let keys = &self.keys;
        let id = self
            .table
            .find(h, |&id| {
                &keys[id as usize * st..(id as usize + 1) * st] == key
            })
            .copied();
        (h, id)
    }

    /// Adds a state if its class is new; its id, and whether it was new.
    fn insert(&mut self, key: &[u8], concrete: &State, parent: u32) -> (u32, bool) {
        match self.find(key) {
            (_, Some(id)) => (id, false),
            (h, None) => (self.insert_new(h, key, concrete, parent), true),
        }
    }

    /// Adds a state whose class `find` did not find (`h` is its key's hash); its id.
    fn insert_new(&mut self, h: u64, key: &[u8], concrete: &State, parent: u32) -> u32 {
        let id = self.parent.len() as u32;
        self.keys.extend_from_slice(key);
        let st = self.codec.stride();
        let keys = &self.keys;
        let hasher = &self.hasher;
        self.table.insert_unique(h, id, |&i| {
            hasher.hash_one(&keys[i as usize * st..(i as usize + 1) * st])
        });
        self.parent.push(parent);
        let goal = self.is_goal(concrete);
        self.goal.push(goal);
        self.terminal.push(false);
        id
    }

    fn is_goal(&mut self, s: &State) -> bool {
        self.goal_referee.restore(&s.memory);
        self.goal_referee.goal(&s.positions) == Goal::Reached
    }

    /// A world in state `s` (for landings and the referee's memory).
    pub(crate) fn world(&self, s: &State) -> World {
        World::resume(
            s.positions.clone(),
            self.inputs.clone(),
            if self.lights { &s.lights } else { &[] },
            self.scn.referee_of(&*self.configured.problem),
            &s.memory,
            self.scn.model.space,
        )
    }

    /// Every robot's decision in every allowed frame on the configuration of `s`.
    pub(crate) fn outcomes(&mut self, s: &State) -> Arc<[Outcome]> {
        let mut key = std::mem::take(&mut self.memo_key);
        self.codec.configuration(s, &mut key);
        if let Some(o) = self.memo.get(key.as_slice()) {
            let o = o.clone();
            self.memo_key = key;
            return o;
        }
        let snapshot = occupied(s, self.lights);
        let robogram = &*self.configured.robogram;
        // A Byzantine robot's moves are the adversary's (`for_distinct`): its algorithm is
        // not asked, and its outcomes only hold the place of its frames.
        let is_byzantine = |i: usize| self.byzantine >> i & 1 == 1;
        let mut asks = Vec::with_capacity(s.positions.len() * self.frames.len());
        for (i, &me) in s.positions.iter().enumerate() {
            if is_byzantine(i) {
                continue;
            }
            for &frame in self.frames {
                asks.push(Ask {
                    me,
                    light: s.lights[i],
                    frame,
                    input: self.inputs[i],
                });
            }
        }
        let mut decided = activate_all(robogram, &snapshot, &asks, &self.scn.model).into_iter();
        let mut all: Vec<Outcome> = Vec::with_capacity(s.positions.len() * self.frames.len());
        for i in 0..s.positions.len() {
            for _ in self.frames {
                let a = if is_byzantine(i) {
                    None
                } else {
                    decided.next().flatten()
                };
                all.push(match a {
                    Some(a) => Outcome {
                        mv: a.world_move,
                        light: a.decision.light,
                        label: a.decision.label,
                    },
                    None if is_byzantine(i) => Outcome {
                        mv: Move::Stay,
                        light: None,
                        label: BYZANTINE_LABEL,
                    },
                    None => Outcome {
                        mv: Move::Stay,
                        light: None,
                        label: Label(u8::MAX),
                    },
                });
            }
        }
        let o: Arc<[Outcome]> = all.into();
        self.memo.insert(key.as_slice().into(), o.clone());
        self.memo_key = key;
        o
    }

    /// Calls `f` with each distinct outcome of robot `i` over the frames, with the first frame
    /// that gives it.
    ///
    /// A Byzantine robot's outcomes are the adversary's: every move along an edge at its node
    /// `at`, or staying (in the first frame; its light never changes).
    pub(crate) fn for_distinct(
        &self,
        outcomes: &[Outcome],
        i: usize,
        at: Point,
        mut f: impl FnMut(Iso, Outcome),
    ) {
        if self.byzantine >> i & 1 == 1 {
            for mv in self.scn.model.space.moves_from(at) {
                let label = BYZANTINE_LABEL;
                f(
                    self.frames[0],
                    Outcome {
                        mv,
                        light: None,
                        label,
                    },
                );
            }
            return;
        }
        let k = self.frames.len();
        let mine = &outcomes[i * k..(i + 1) * k];
        for (j, o) in mine.iter().enumerate() {
            if !mine[..j].iter().any(|p| p.mv == o.mv && p.light == o.light) {
                f(self.frames[j], *o);
            }
        }
    }

    /// Lands `batch` (robot, world move) in state `s`: the next state and what the referee saw.
    fn land(
        &self,
        s: &State,
        world: &mut Option<World>,
        batch: &[(Slot, Move)],
        last: bool,
    ) -> (State, Effects) {
        let mut next = s.clone();
        for &(r, _) in batch {
            next.phases[r as usize] = None;
        }
        if batch.iter().all(|(_, m)| m.is_stay()) {
            return (next, Effects::default());
        }
        // The world of `s` is built once per state; the last landing takes it, the others a copy.
        let mut w = match (world.take(), last) {
            (Some(w), true) => w,
            (Some(w), false) => {
                let copy = w.clone();
                *world = Some(w);
                copy
            }
            (None, true) => self.world(s),
            (None, false) => {
                let w = self.world(s);
                *world = Some(w.clone());
                w
            }
        };
        let steps: Vec<(Slot, Move)> = batch
            .iter()
            .copied()
            .filter(|(_, m)| !m.is_stay())
            .collect();
        let ok = w.apply(&steps).is_ok();
        next.positions = w.positions().to_vec();
        next.memory = w.referee_memory();
        (
            next,
            Effects {
                collision: !ok || w.collisions() > 0,
                multiplicities: w.multiplicity_points(),
            },
        )
    }

    /// The states one transition leads to from `s`, up to translation (for a reference engine
    /// that explores the same graph: the benchmark's stateright model).
    pub fn successor_states(&mut self, s: &State) -> Vec<State> {
        self.successors(s)
            .into_iter()
            .map(|(_, next)| next.normalized_in(self.scn.model.space))
            .collect()
    }

    /// Every transition from `s`: the step a runtime would take, the next state, and what a
    /// landing did.
    pub(crate) fn successors(&mut self, s: &State) -> Vec<(Step, State)> {
        let mut out = Vec::new();
        for t in self.transitions_from(s) {
            let (next, _) = t.next.materialize(s);
            out.push((t.step, next));
        }
        out
    }

    /// Every transition from `s`, those that only change one robot's phase (and light) kept
    /// as that change, so that the search builds no state for them.
    pub(crate) fn transitions_from(&mut self, s: &State) -> Vec<Transition> {
        let outcomes = self.outcomes(s);
        self.transitions_with(s, &outcomes)
    }

    /// `transitions_from` with the decisions on `s`'s configuration already known.
    fn transitions_with(&mut self, s: &State, outcomes: &[Outcome]) -> Vec<Transition> {
        let mut out = Vec::with_capacity(s.positions.len() + 1);
        self.transitions_into(s, outcomes, &mut out);
        out
    }

    /// `transitions_with` into `out` (cleared first), reusing its storage.
    fn transitions_into(&mut self, s: &State, outcomes: &[Outcome], out: &mut Vec<Transition>) {
        out.clear();
        self.crashes_into(s, out);
        let n = s.positions.len();
        let mut world = None;
        let mut movers = s
            .phases
            .iter()
            .filter(|p| p.is_some_and(|m| !m.is_stay()))
            .count();
        match self.opts.semantics {
            Semantics::Async | Semantics::KAsync => {
                let k_async = self.opts.semantics == Semantics::KAsync;
                for i in (0..n).filter(|&i| s.crashed >> i & 1 == 0) {
                    if s.looked >> i & 1 == 1 {
                        out.push(Self::compute(s, i));
                        continue;
                    }
                    if k_async && s.phases[i].is_none() && !self.may_look(s, i) {
                        continue;
                    }
                    let first = out.len();
                    self.async_transitions(s, i, outcomes, &mut world, &mut movers, out);
                    if k_async {
                        for t in &mut out[first..] {
                            let next = std::mem::replace(
                                &mut t.next,
                                Next::Moved(s.clone(), Effects::default()),
                            );
                            let (mut next, fx) = next.materialize(s);
                            next.sched = self.k_async_after(s, &t.step);
                            t.next = Next::Moved(next, fx);
                        }
                    }
                }
            }
            Semantics::Ssync
            | Semantics::Fsync
            | Semantics::Sequential
            | Semantics::Permutation
            | Semantics::Bounded => self.rounds(s, outcomes, out),
        }
    }

    /// `k-async`: whether robot `i` may Look in `s`: it has Looked fewer than k times inside
    /// every other robot's cycle under way.
    fn may_look(&self, s: &State, i: usize) -> bool {
        let n = s.positions.len();
        (0..n)
            .filter(|&p| p != i && s.phases[p].is_some())
            .all(|p| u32::from(s.sched[i * n + p]) < self.opts.k)
    }

    /// `k-async`: the Looks each robot made inside each other robot's cycle, after `step`
    /// from `s`: a Look counts inside every other cycle under way and starts its own cycle
    /// (counted from 0); a landing or a crash ends one.
    fn k_async_after(&self, s: &State, step: &Step) -> Vec<u8> {
        let n = s.positions.len();
        let mut sched = s.sched.clone();
        let mut end_cycle = |p: usize| (0..n).for_each(|q| sched[q * n + p] = 0);
        match step {
            Step::Look { robot, .. } => {
                let r = *robot as usize;
                end_cycle(r);
                for p in (0..n).filter(|&p| p != r && s.phases[p].is_some()) {
                    sched[r * n + p] = sched[r * n + p].saturating_add(1);
                }
            }
            Step::Land { robot } => end_cycle(*robot as usize),
            _ => {}
        }
        sched
    }

    /// The ASYNC transitions of robot `i` (correct, not between its Look and its Compute)
    /// from `s`: its Look in each frame giving a distinct outcome, or its held move landing.
    fn async_transitions(
        &mut self,
        s: &State,
        i: usize,
        outcomes: &[Outcome],
        world: &mut Option<World>,
        movers: &mut usize,
        out: &mut Vec<Transition>,
    ) {
        let r = i as Slot;
        match s.phases[i] {
            Some(mv) if s.pending_lights.get(i).is_some_and(Option::is_some) => {
                // Compute and Move as one event: the light shows as it lands.
                let lit = Self::computed(s, i);
                if !mv.is_stay() {
                    *movers -= 1;
                }
                let (next, fx) = self.land(&lit, &mut None, &[(r, mv)], true);
                out.push(Transition {
                    step: Step::Land { robot: r },
                    next: Next::Moved(next, fx),
                });
            }
            Some(mv) if mv.is_stay() => out.push(Transition {
                step: Step::Land { robot: r },
                next: Next::Change {
                    robot: i,
                    phase: None,
                    light: None,
                },
            }),
            Some(mv) => {
                *movers -= 1;
                let (next, fx) = self.land(s, world, &[(r, mv)], *movers == 0);
                out.push(Transition {
                    step: Step::Land { robot: r },
                    next: Next::Moved(next, fx),
                });
            }
            None if self.codec.pending_light => {
                let separate = self.opts.events == model::CycleEvents::Separate;
                self.for_distinct(outcomes, i, s.positions[i], |frame, o| {
                    let mut next = s.clone();
                    next.phases[i] = Some(o.mv);
                    if separate {
                        next.looked |= 1 << i;
                    }
                    // Shown at the Compute, or with Compute and Move one event at
                    // the landing (a light it already shows changes nothing).
                    next.pending_lights[i] = o
                        .light
                        .filter(|&c| self.lights && (separate || c != s.lights[i]));
                    out.push(Transition {
                        step: Step::Look { robot: r, frame },
                        next: Next::Moved(next, Effects::default()),
                    })
                })
            }
            None => self.for_distinct(outcomes, i, s.positions[i], |frame, o| {
                out.push(Transition {
                    step: Step::Look { robot: r, frame },
                    next: Next::Change {
                        robot: i,
                        phase: Some(o.mv),
                        light: o.light.filter(|_| self.lights),
                    },
                })
            }),
        }
    }

    /// Separate events: robot `i`, which Looked, Computes: the colour it decided shows from
    /// now on; its move stays held for its Move event.
    fn compute(s: &State, i: usize) -> Transition {
        Transition {
            step: Step::Compute { robot: i as Slot },
            next: Next::Moved(Self::computed(s, i), Effects::default()),
        }
    }

    fn computed(s: &State, i: usize) -> State {
        let mut next = s.clone();
        next.looked &= !(1 << i);
        if let Some(c) = next.pending_lights.get_mut(i).and_then(Option::take) {
            next.lights[i] = c;
        }
        next
    }

    /// The adversary's crashes from `s`: one transition per correct robot while fewer than
    /// `Options::crash` robots have crashed (its held move, if any, never lands).
    fn crashes_into(&self, s: &State, out: &mut Vec<Transition>) {
        for i in 0..s.positions.len() {
            if let Some(next) = self.crash(s, i) {
                out.push(Transition {
                    step: Step::Crash { robot: i as Slot },
                    next: Next::Moved(next, Effects::default()),
                });
            }
        }
    }

    /// The state after the adversary crashes robot `i` in `s`, if it may: `i` is correct and
    /// fewer than `Options::crash` robots have crashed.
    fn crash(&self, s: &State, i: usize) -> Option<State> {
        if (s.crashed.count_ones() as usize) >= self.opts.crash
            || i >= s.positions.len()
            || s.crashed >> i & 1 == 1
        {
            return None;
        }
        let mut next = s.clone();
        next.crashed |= 1 << i;
        next.phases[i] = None;
        next.looked &= !(1 << i);
        if let Some(p) = next.pending_lights.get_mut(i) {
            *p = None;
        }
        next.sched = self.schedule_after(&next, 0);
        Some(next)
    }

    /// The robots (a bit each) that may make up a round from `s` under the round semantics.
    fn may_round(&self, s: &State, mask: u64) -> bool {
        let n = s.positions.len();
        let correct = ((1u64 << n) - 1) & !u64::from(s.crashed);
        let due = |i: usize| {
            s.sched
                .get(i)
                .is_some_and(|&d| u32::from(d) + 1 >= self.opts.k)
        };
        mask != 0
            && mask & !correct == 0
            && match self.opts.semantics {
                Semantics::Fsync => mask == correct,
                Semantics::Sequential => mask.count_ones() == 1,
                Semantics::Permutation => {
                    mask.count_ones() == 1 && s.sched[mask.trailing_zeros() as usize] == 0
                }
                Semantics::Bounded => (0..n)
                    .filter(|&i| correct >> i & 1 == 1 && due(i))
                    .all(|i| mask >> i & 1 == 1),
                Semantics::Ssync | Semantics::Async | Semantics::KAsync => true,
            }
    }

    /// What the scheduler remembers of each robot after a round of `mask` from `s` (mask 0:
    /// after a crash): the pass's robots that have acted (a new pass once every correct one
    /// has), or the rounds since each robot last acted. Crashed robots keep 0.
    fn schedule_after(&self, s: &State, mask: u64) -> Vec<u8> {
        let n = s.positions.len();
        let live = |i: usize| s.crashed >> i & 1 == 0;
        match self.opts.semantics {
            Semantics::Permutation => {
                let mut acted: Vec<u8> = (0..n)
                    .map(|i| u8::from(live(i) && (s.sched[i] == 1 || mask >> i & 1 == 1)))
                    .collect();
                if (0..n).filter(|&i| live(i)).all(|i| acted[i] == 1) {
                    acted.fill(0);
                }
                acted
            }
            Semantics::Bounded if mask == 0 => (0..n)
                .map(|i| if live(i) { s.sched[i] } else { 0 })
                .collect(),
            Semantics::Bounded => (0..n)
                .map(|i| match (live(i), mask >> i & 1 == 1) {
                    (true, false) => s.sched[i].saturating_add(1),
                    _ => 0,
                })
                .collect(),
            // A crashed robot's cycle is over and it never Looks again.
            Semantics::KAsync => {
                let mut sched = s.sched.clone();
                for i in (0..n).filter(|&i| !live(i)) {
                    for q in 0..n {
                        sched[q * n + i] = 0;
                        sched[i * n + q] = 0;
                    }
                }
                sched
            }
            _ => s.sched.clone(),
        }
    }

    /// SSYNC, FSYNC and sequential: a full cycle of each subset of robots (every robot under
    /// FSYNC, each one alone under sequential), in every combination of the members' distinct
    /// outcomes.
    fn rounds(&mut self, s: &State, outcomes: &[Outcome], out: &mut Vec<Transition>) {
        let n = s.positions.len();
        // Crashed robots take part in no round.
        let correct = ((1u64 << n) - 1) & !u64::from(s.crashed);
        let subsets: Vec<u64> = match self.opts.semantics {
            Semantics::Fsync => vec![correct],
            Semantics::Sequential | Semantics::Permutation => (0..n)
                .map(|i| 1u64 << i)
                .filter(|&m| self.may_round(s, m))
                .collect(),
            _ => (1..(1u64 << n)).filter(|&m| self.may_round(s, m)).collect(),
        };
        if correct == 0 {
            return;
        }
        let choices: Vec<Vec<(Iso, Outcome)>> = (0..n)
            .map(|i| {
                let mut v = Vec::new();
                self.for_distinct(outcomes, i, s.positions[i], |f, o| v.push((f, o)));
                v
            })
            .collect();
        for mask in subsets {
            let members: Vec<usize> = (0..n).filter(|i| mask >> i & 1 == 1).collect();
            let mut pick = vec![0usize; members.len()];
            let sched = self.schedule_after(s, mask);
            loop {
                let mut batch = Vec::with_capacity(members.len());
                let mut robots = Vec::with_capacity(members.len());
                let mut lit = s.clone();
                lit.sched.clone_from(&sched);
                for (k, &i) in members.iter().enumerate() {
                    let (frame, o) = choices[i][pick[k]];
                    batch.push((i as Slot, o.mv));
                    robots.push((i as Slot, frame));
                    if let (true, Some(c)) = (self.lights, o.light) {
                        lit.lights[i] = c;
                    }
                }
                let (next, fx) = self.land(&lit, &mut None, &batch, true);
                out.push(Transition {
                    step: Step::Round { robots },
                    next: Next::Moved(next, fx),
                });
                // The next combination (odometer).
                let mut k = 0;
                while k < pick.len() {
                    pick[k] += 1;
                    if pick[k] < choices[members[k]].len() {
                        break;
                    }
                    pick[k] = 0;
                    k += 1;
                }
                if k == pick.len() {
                    break;
                }
            }
        }
    }

    /// The state a runtime's `step` leads to from `s` (the frame given, not a representative
    /// one), or `None` if the step is not possible there.
    pub(crate) fn apply_step(&mut self, s: &State, step: &Step) -> Option<State> {
        if self.opts.semantics != Semantics::KAsync {
            return self.apply_plain_step(s, step);
        }
        if let Step::Look { robot, .. } = step {
            if !self.may_look(s, *robot as usize) {
                return None;
            }
        }
        let mut next = self.apply_plain_step(s, step)?;
        if matches!(step, Step::Look { .. } | Step::Land { .. }) {
            next.sched = self.k_async_after(s, step);
        }
        Some(next)
    }

    /// `apply_step` without the k-async bookkeeping.
    fn apply_plain_step(&mut self, s: &State, step: &Step) -> Option<State> {
        let outcomes = self.outcomes(s);
        let f = self.frames.len();
        let frame_index = |g: Iso| self.frames.iter().position(|x| *x == g);
        match step {
            Step::Crash { robot } => self.crash(s, *robot as usize),
            Step::Compute { robot } => {
                let i = *robot as usize;
                (i < s.positions.len() && s.looked >> i & 1 == 1).then(|| Self::computed(s, i))
            }
            Step::Look { robot, frame } => {
                let i = *robot as usize;
                if !self.opts.semantics.is_async()
                    || s.phases.get(i)?.is_some()
                    || s.crashed >> i & 1 == 1
                {
                    return None;
                }
                let o = outcomes[i * f + frame_index(*frame)?];
                let mut next = s.clone();
                next.phases[i] = Some(o.mv);
                let light = o.light.filter(|_| self.lights);
                match self.opts.events {
                    model::CycleEvents::Separate => {
                        next.looked |= 1 << i;
                        next.pending_lights[i] = light;
                    }
                    model::CycleEvents::LookThenComputeMove => {
                        next.pending_lights[i] = light.filter(|&c| c != s.lights[i]);
                    }
                    model::CycleEvents::LookComputeThenMove => {
                        if let Some(c) = light {
                            next.lights[i] = c;
                        }
                    }
                }
                Some(next)
            }
            Step::Land { robot } => {
                if s.looked >> *robot & 1 == 1 {
                    return None; // its Compute comes first
                }
                let mv = (*s.phases.get(*robot as usize)?)?;
                let lit = Self::computed(s, *robot as usize);
                Some(self.land(&lit, &mut None, &[(*robot, mv)], true).0)
            }
            Step::Round { robots } => {
                let mask = robots.iter().fold(0u64, |m, (r, _)| m | 1 << r);
                if self.opts.semantics.is_async() || !self.may_round(s, mask) {
                    return None;
                }
                let mut lit = s.clone();
                lit.sched = self.schedule_after(s, mask);
                let mut batch = Vec::new();
                for &(r, frame) in robots {
                    let o = outcomes[r as usize * f + frame_index(frame)?];
                    batch.push((r, o.mv));
                    if let (true, Some(c)) = (self.lights, o.light) {
                        lit.lights[r as usize] = c;
                    }
                }
                Some(self.land(&lit, &mut None, &batch, true).0)
            }
            Step::Idle => None,
        }
    }

    /// Whether every state `steps` lead through from the start was explored: a runtime's
    /// schedule must be a path of the graph. The index of the first step that leaves it.
    pub fn follows(&mut self, steps: &[Step]) -> Result<(), String> {
        let mut at = self.start_state();
        let group = self.group.clone();
        let mut key = Vec::new();
        for (k, step) in steps.iter().enumerate() {
            let Some(next) = self.apply_step(&at, step) else {
                return Err(format!(
                    "step {k} ({}) is not possible here",
                    step_text(step)
                ));
            };
            if self.codec.canonical(&next, &group, &mut key).is_none()
                || self.lookup(&key).is_none()
            {
                return Err(format!(
                    "step {k} ({}) leads to an unexplored state",
                    step_text(step)
                ));
            }
            at = next;
        }
        Ok(())
    }

    fn violate(&mut self, property: &'static str, state: u32, detail: String) {
        if !self.violations.iter().any(|v| v.property == property) {
            self.violations.push(Violation {
                property,
                state,
                detail,
            });
        }
    }

    /// The safety checks on a configuration: enabled robots, irregular decisions, quiescence.
    fn check_state(&mut self, id: u32, s: &State, outcomes: &[Outcome]) {
        let f = self.frames.len();
        let n = s.positions.len();
        let problem = self.configured.problem.clone();
        // Crashed robots decide nothing, Byzantine robots the adversary's moves.
        let byzantine = self.byzantine;
        let correct = |i: &usize| (s.crashed | byzantine) >> i & 1 == 0;
        let enabled = (0..n)
            .filter(correct)
            .filter(|&i| outcomes[i * f..(i + 1) * f].iter().any(|o| !o.mv.is_stay()))
            .count();
        if problem.claims_unique_mover() && enabled > 1 {
            self.violate(
                "at most one robot enabled",
                id,
                format!("{enabled} robots would move"),
            );
        }
        let irregular = (0..n)
            .filter(correct)
            .flat_map(|i| &outcomes[i * f..(i + 1) * f])
            .find(|o| {
                !self
                    .labels
                    .get(o.label.0 as usize)
                    .is_some_and(|l| l.regular)
            });
        if let Some(o) = irregular {
            let name = self
                .labels
                .get(o.label.0 as usize)
                .map_or("no label", |l| l.name);
            self.violate(
                "no irregular decision",
                id,
                format!("a robot decides `{name}`"),
            );
        }
        let space = self.scn.model.space;
        let off_edge = (0..n).filter(correct).find(|&i| {
            outcomes[i * f..(i + 1) * f]
                .iter()
                .any(|o| space.step(s.positions[i], o.mv).is_none())
        });
        if let Some(i) = off_edge {
            self.violate(
                "no irregular decision",
                id,
                format!(
                    "robot {i} decides a move along no edge of the {}",
                    space.describe()
                ),
            );
        }
        let quiet = s.looked == 0
            && s.phases.iter().all(|p| p.is_none_or(|m| m.is_stay()))
            && (0..n).filter(correct).all(|i| {
                outcomes[i * f..(i + 1) * f].iter().all(|o| {
                    o.mv.is_stay() && o.light.is_none_or(|c| !self.lights || c == s.lights[i])
                })
            });
        if quiet {
            self.terminal[id as usize] = true;
            if !self.goal[id as usize] {
                self.violate(
                    "no terminal state outside the goal",
                    id,
                    "every robot stays, but the goal is not reached".into(),
                );
            }
        }
    }

    /// Explores everything reachable from the start (or until a limit): with the narrow codec
    /// first, and again from the start with the wide one if a state's coordinates did not fit.
    pub fn run(&mut self, progress: &mut dyn FnMut(usize, u32)) {
        self.search(progress);
        if self.unencodable {
            self.forget_search();
            self.codec.narrow = false;
            self.search(progress);
        }
    }

    /// Everything `search` found, forgotten (the decisions' memo is kept: it does not depend
    /// on the codec).
    fn forget_search(&mut self) {
        self.keys = Vec::new();
        self.table = HashTable::new();
        self.parent = Vec::new();
        self.edges = Vec::new();
        self.edge_labels = EdgeLabels::new(self.opts.semantics.is_async());
        self.edge_start = Vec::new();
        self.goal = Vec::new();
        self.terminal = Vec::new();
        self.violations.clear();
        self.transitions = 0;
        self.depth = 0;
        self.boxed_out = 0;
        self.truncated = None;
        self.unencodable = false;
    }

    /// A state the codec cannot encode: a narrow codec's search stops (`run` starts again
    /// wide); a wide one counts the state as out of the box. Whether the search goes on.
    fn cannot_encode(&mut self) -> bool {
        if self.codec.narrow {
            self.unencodable = true;
            false
        } else {
            self.boxed_out += 1;
            true
        }
    }

    /// The breadth-first search of `run` with the codec as it is.
    fn search(&mut self, progress: &mut dyn FnMut(usize, u32)) {
        let start = self.start_state();
        let mut key = Vec::new();
        if self
            .codec
            .canonical(&start, &self.group.clone(), &mut key)
            .is_none()
        {
            if self.codec.narrow {
                self.unencodable = true;
            } else {
                self.truncated = Some("the start does not fit the state encoding".into());
            }
            return;
        }
        self.insert(&key.clone(), &start, u32::MAX);
        let mut level_end = 1usize;
        let mut next = 0usize;
        let bound = self.configured.problem.multiplicity_bound();
        let group = self.group.clone();
        let mut images = Vec::new();
        let mut pending = Vec::new();
        let mut ties = Vec::new();
        let mut s = start.clone();
        let mut changed = start.clone();
        while next < self.states() {
            if next == level_end {
                self.depth += 1;
                level_end = self.states();
                progress(self.states(), self.depth);
                if let Some(e) = self.service.as_ref().and_then(|s| s.failure()) {
                    self.truncated = Some(e.to_string());
                    self.edge_start.push(self.edges.len() as u32);
                    return;
                }
            }
            let id = next as u32;
            next += 1;
            self.edge_start.push(self.edges.len() as u32);
            self.codec.decode_into(self.key_of(id), &mut s);
            let (w, h) = s.extent();
            if w.max(h) > self.opts.box_limit {
                self.boxed_out += 1;
                continue;
            }
            let outcomes = self.outcomes(&s);
            self.check_state(id, &s, &outcomes);
            changed.clone_from(&s);
            let images_fit = self.codec.images(&s, &group, &mut images, &mut ties);
            self.transitions_into(&s, &outcomes, &mut pending);
            for t in pending.drain(..) {
                self.transitions += 1;
                let (succ, fx) = match &t.next {
                    Next::Change {
                        robot,
                        phase,
                        light,
                    } => {
                        changed.phases[*robot] = *phase;
                        changed.lights[*robot] = light.unwrap_or(s.lights[*robot]);
                        (&changed, Effects::default())
                    }
                    Next::Moved(next, fx) => (next, *fx),
                };
                let fits = match &t.next {
                    Next::Change { robot, .. } if images_fit => {
                        let r = *robot;
                        let (phase, light) = (succ.phases[r], succ.lights[r]);
                        self.codec.canonical_after_change(
                            &mut images,
                            &ties,
                            &group,
                            (r, phase, light),
                            &mut key,
                        );
                        true
                    }
                    _ => self.codec.canonical(succ, &group, &mut key).is_some(),
                };
                let to = match fits.then(|| self.find(&key)) {
                    None => None,
                    Some((_, Some(to))) => Some(to),
                    Some((hash, None)) if self.states() < self.opts.max_states => {
                        Some(self.insert_new(hash, &key, succ, id))
                    }
                    Some((_, None)) => {
                        self.truncated = Some(format!(
                            "the state limit of {} was reached",
                            self.opts.max_states
                        ));
                        self.edge_start.push(self.edges.len() as u32);
                        return;
                    }
                };
                if let Next::Change { robot, .. } = t.next {
                    changed.phases[robot] = s.phases[robot];
                    changed.lights[robot] = s.lights[robot];
                }
                let step = t.step;
                let Some(to) = to else {
                    if self.cannot_encode() {
                        continue;
                    }
                    self.edge_start.push(self.edges.len() as u32);
                    return;
                };
                self.edges.push(to);
                self.edge_labels.push(edge_label(&step));
                if fx.collision {
                    self.violate("no collision", to, format!("after {}", step_text(&step)));
                }
                if let Some(b) = bound {
                    if fx.multiplicities > b {
                        self.violate(
                            "multiplicity bound",
                            to,
                            format!(
                                "{} vertices hold several robots (at most {b})",
                                fx.multiplicities
                            ),
                        );
                    }
                }
            }
        }
        self.edge_start.push(self.edges.len() as u32);
    }
}

/// The occupied vertices of a state, as a snapshot.
fn occupied(s: &State, lights: bool) -> Vec<Occupied> {
    let mut v: Vec<(Point, u8)> = s
        .positions
        .iter()
        .copied()
        .zip(s.lights.iter().copied())
        .collect();
    v.sort_unstable();
    let mut out: Vec<Occupied> = Vec::with_capacity(v.len());
    for (p, l) in v {
        let bit = if lights { 1u32 << (l % 32) } else { 0 };
        match out.last_mut() {
            Some(o) if o.at == p => {
                o.count += 1;
                o.lights |= bit;
            }
            _ => out.push(Occupied {
                at: p,
                count: 1,
                lights: bit,
            }),
        }
    }
    out
}

pub(crate) fn edge_label(step: &Step) -> u32 {
    match step {
        Step::Look { robot, .. } => robot << 1,
        Step::Land { robot } => robot << 1 | 1,
        Step::Round { robots } => robots.iter().fold(0, |m, (r, _)| m | 1 << r),
        Step::Crash { .. } => CRASH_LABEL,
        Step::Compute { robot } => compute_label(*robot as usize),
        Step::Idle => 0,
    }
}

pub(crate) fn step_text(step: &Step) -> String {
    match step {
        Step::Look { robot, frame } => format!("robot {robot} Looks in frame {}", frame.index()),
        Step::Land { robot } => format!("robot {robot}'s move lands"),
        Step::Round { robots } => format!(
            "a round of robots {:?}",
            robots.iter().map(|r| r.0).collect::<Vec<_>>()
        ),
        Step::Crash { robot } => format!("the adversary crashes robot {robot}"),
        Step::Compute { robot } => format!("robot {robot} Computes"),
        Step::Idle => "no step".into(),
    }
}
