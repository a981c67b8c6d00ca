//! Scenario files (TOML): parsing with line numbers, and validation of everything before
//! anything runs: the generic checks here (keys, ranges, distinct starts, scheduler, faults),
//! the algorithm's own through its plug-in (parameters, robot inputs, model, preconditions).
//! Owns the file format; it must not run anything.

use crate::faults::{FaultEntry, FaultSpec};
use algorithm::params::{in_range, Table, MAX_COORD};
use algorithm::{Configured, Input, ModelOptions, Plugin, Start};
use grid::Point;
use model::SequentialOrder;
use model::{Delay, Demon, Policy, World, DEFAULT_LAND, DEFAULT_LOOK};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use thiserror::Error;

/// Scenario files larger than this are not read.
pub const MAX_SCENARIO_BYTES: u64 = 64 << 20;
/// The most robots a scenario may have.
pub const MAX_ROBOTS: usize = algorithm::gen::MAX_ROBOTS;

#[derive(Debug, Error)]
pub enum ScenarioError {
    #[error("cannot read scenario {path}: {cause}")]
    Io { path: PathBuf, cause: String },
    #[error("scenario {path} is not valid TOML or has an unexpected key: {message}")]
    Syntax { path: PathBuf, message: String },
    #[error("scenario {path}: {field}: {message}")]
    Invalid {
        path: PathBuf,
        field: String,
        message: String,
    },
    /// The agent program could not be started as a decision service.
    #[error("{message}")]
    Service { message: String },
}

/// The file as written. Unknown keys are errors, so a typo never silently means a default.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    #[serde(default)]
    pub seed: u64,
    /// Stop a run after this many activations (Looks) and report it as timed out.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_activations: Option<u64>,
    #[serde(default)]
    pub scheduler: SchedulerSection,
    /// `name = "..."` and the algorithm's own keys; absent: the two-team algorithm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub algorithm: Option<Table>,
    /// The LCM model's options (multiplicity, visibility, axes, colors).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model: Option<Table>,
    /// The first format's `[pattern] points = ...`: the algorithm's `pattern` parameter.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pattern: Option<PatternSection>,
    /// The agent command of every robot without one of its own (absent: the Rust agent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub agents: Option<AgentsSection>,
    #[serde(default)]
    pub robots: Vec<RobotEntry>,
    /// Faults to inject in multi-process runs.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub faults: Vec<FaultEntry>,
}

/// `[agents] command = ["python3", "-m", "robots_agent.examples.compass_gathering"]`: the
/// program (and its first arguments) that runs a robot, for robots written in another language.
/// The launcher appends `--setup FILE --slot I --input K`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AgentsSection {
    pub command: Vec<String>,
}

/// The key of a `[[robots]]` table that gives that robot its own agent command.
pub const ROBOT_AGENT_KEY: &str = "agent";

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SchedulerSection {
    /// "fsync" | "ssync" | "async" | "async-adversarial" | "sequential" | "permutation" |
    /// "bounded" | "k-async".
    pub kind: Policy,
    /// `bounded`: every robot acts at least once every k rounds; `k-async`: no robot Looks
    /// more than k times during another's cycle.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k: Option<u32>,
    /// `sequential`: "round-robin" (the default), "random", or a list of slots.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub order: Option<SequentialOrder>,
    /// ASYNC: how a cycle's Look, Compute and Move make up events: "look-compute+move" (the
    /// default), "look+compute+move" (three events) or "look+compute-move".
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub events: Option<model::CycleEvents>,
    /// Byzantine robots: a count (the slots drawn from the seed) or a list of slots. They move
    /// as the adversary likes; the problem's goal and collisions count the correct robots.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub byzantine: Option<ByzantineEntry>,
    /// How Byzantine robots move in runs: "random" (the default) or "nearest" (toward the
    /// nearest robot). The explorer tries every move.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub byzantine_strategy: Option<model::ByzantineStrategy>,
    /// The adversary crashes this many robots (crash faults): each keeps its vertex, is still
    /// seen, and never acts again. When and whom are drawn from the seed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crash: Option<u32>,
    /// `script`: a file (a CSV of steps, or a run log whose schedule to follow), its path
    /// relative to the scenario; or the steps inline (`{ steps = "look,0,0\n..." }`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub script: Option<ScriptEntry>,
    /// SSYNC: each robot's chance to be in a round.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ssync_probability: Option<f64>,
    /// Multi-process runs: delay injected before each Look, e.g.
    /// `{ dist = "uniform", min_us = 0, max_us = 200 }` or `{ dist = "exponential", mean_us = 100 }`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub look_delay: Option<DelayEntry>,
    /// Multi-process runs: delay injected before each computed move lands.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub land_delay: Option<DelayEntry>,
}

/// `[scheduler] byzantine`: how many, or which.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ByzantineEntry {
    Count(u32),
    Slots(Vec<u32>),
}

/// Where a `script` scheduler's steps are.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ScriptEntry {
    File(String),
    Inline { steps: String },
}

/// A delay distribution as written in a scenario file.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "dist", rename_all = "lowercase", deny_unknown_fields)]
pub enum DelayEntry {
    Zero,
    Uniform { min_us: u64, max_us: u64 },
    Exponential { mean_us: u64 },
}

impl From<DelayEntry> for Delay {
    fn from(d: DelayEntry) -> Delay {
        match d {
            DelayEntry::Zero => Delay::Zero,
            DelayEntry::Uniform { min_us, max_us } => Delay::Uniform { min_us, max_us },
            DelayEntry::Exponential { mean_us } => Delay::Exponential { mean_us },
        }
    }
}

impl From<Delay> for DelayEntry {
    fn from(d: Delay) -> DelayEntry {
        match d {
            Delay::Zero => DelayEntry::Zero,
            Delay::Uniform { min_us, max_us } => DelayEntry::Uniform { min_us, max_us },
            Delay::Exponential { mean_us } => DelayEntry::Exponential { mean_us },
        }
    }
}

impl Default for SchedulerSection {
    fn default() -> Self {
        SchedulerSection {
            kind: Policy::Async,
            k: None,
            order: None,
            events: None,
            byzantine: None,
            byzantine_strategy: None,
            crash: None,
            script: None,
            ssync_probability: None,
            look_delay: None,
            land_delay: None,
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PatternSection {
    pub points: toml::Value,
}

/// Where a robot starts as a scenario writes it: a node number on a ring or line, `[x, y]` on
/// a grid, the node's name in a graph.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum At {
    Node(i64),
    Point([i64; 2]),
    Name(String),
}

impl At {
    /// How a scenario in `space` writes the node `p`.
    pub fn of(p: Point, space: grid::Space) -> At {
        if let Some(graph) = space.graph() {
            if let Some(v) = u32::try_from(p.x)
                .ok()
                .filter(|&v| (v as usize) < graph.nodes())
            {
                return At::Name(graph.name(v).to_string());
            }
        }
        if space.is_one_dimensional() {
            At::Node(p.x)
        } else {
            At::Point([p.x, p.y])
        }
    }
}

/// One robot: where it starts, and the algorithm's keys (its private input, e.g. `team`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RobotEntry {
    pub at: At,
    #[serde(flatten)]
    pub keys: Table,
}

/// A validated scenario: every generic check and every precondition of its algorithm holds.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    pub seed: u64,
    pub policy: Policy,
    pub ssync_probability: f64,
    /// The k of `bounded` and `k-async` (1 for the other policies).
    pub k: u32,
    /// The order of `sequential`.
    pub order: SequentialOrder,
    /// How many robots the adversary crashes (`[scheduler] crash`; 0: none).
    pub crash: u32,
    /// How an ASYNC cycle's Look, Compute and Move make up events.
    pub events: model::CycleEvents,
    /// The Byzantine robots' slots (sorted) and how they move in runs.
    pub byzantine: Vec<model::Slot>,
    pub byzantine_strategy: model::ByzantineStrategy,
    /// The steps of `script` (checked: each can be taken when it comes).
    pub script: Vec<model::Step>,
    pub max_activations: Option<u64>,
    /// The registered algorithm's name and its `[algorithm]` parameters (without `name`).
    pub algorithm: String,
    pub params: Table,
    pub model: ModelOptions,
    pub positions: Vec<Point>,
    /// Each robot's private input, as its algorithm parsed it.
    pub inputs: Vec<Input>,
    pub look_delay: Delay,
    pub land_delay: Delay,
    pub faults: Vec<FaultSpec>,
    /// Each robot's agent command (`[agents]` or its own `agent`); empty, or `None` for a
    /// robot: the Rust `robot-agent`.
    pub agent_commands: Vec<Option<Vec<String>>>,
}

/// A scenario's algorithm, looked up and configured.
#[derive(Clone)]
pub struct Prepared {
    pub plugin: &'static dyn Plugin,
    pub configured: Configured,
    /// The program that decides, where the robogram is one (`external` with an agent
    /// command): a tool reports its failure and exits 1 (`Prepared::service_failure`).
    pub service: Option<Arc<decide::ServiceRobogram>>,
}

impl Prepared {
    /// The decision service's first failure (a crash, a hang, garbage, two answers to one
    /// Look), as the message a tool ends with.
    pub fn service_failure(&self) -> Option<String> {
        self.service
            .as_ref()
            .and_then(|s| s.failure())
            .map(|e| e.to_string())
    }
}

impl Scenario {
    pub fn from_path(path: &Path) -> Result<Scenario, ScenarioError> {
        let text = model::input_file::read_regular_text(path, MAX_SCENARIO_BYTES).map_err(|e| {
            ScenarioError::Io {
                path: path.to_path_buf(),
                cause: match e {
                    model::input_file::InputFileError::Io(io) => io.to_string(),
                    other => other.to_string(),
                },
            }
        })?;
        Scenario::from_toml(&text, path)
    }

    /// Parses and validates; `origin` names the source in errors.
    pub fn from_toml(text: &str, origin: &Path) -> Result<Scenario, ScenarioError> {
        let file: ScenarioFile = toml::from_str(text).map_err(|e| ScenarioError::Syntax {
            path: origin.to_path_buf(),
            message: e.to_string().trim_end().to_string(),
        })?;
        Scenario::validate(file, origin)
    }

    pub fn validate(file: ScenarioFile, origin: &Path) -> Result<Scenario, ScenarioError> {
        crate::validate::validate(file, origin)
    }

    /// The registered plug-in and the algorithm configured for this scenario.
    pub fn prepare(&self) -> Result<Prepared, ScenarioError> {
        let invalid = |field: String, message: String| ScenarioError::Invalid {
            path: PathBuf::from("<scenario>"),
            field,
            message,
        };
        let plugin = algorithms::find(&self.algorithm).ok_or_else(|| {
            invalid(
                "algorithm.name".into(),
                format!("`{}` is not a registered algorithm", self.algorithm),
            )
        })?;
        let configured = plugin
            .configure(&self.params, &self.model)
            .map_err(|e| invalid(format!("algorithm.{}", e.field), e.reason))?;
        Ok(Prepared {
            plugin,
            configured,
            service: None,
        })
    }

    /// `prepare`, for the tools that decide in this process (the in-process runtime, the
    /// explorer): an algorithm whose robots are other programs decides through its agent
    /// program run as a decision service (`decide`), one program for every robot; without one,
    /// it is refused, naming the field.
    pub fn prepare_in_process(&self) -> Result<Prepared, ScenarioError> {
        let mut p = self.prepare()?;
        if p.plugin.decides_in_process() {
            return Ok(p);
        }
        let invalid = |field: String, message: String| ScenarioError::Invalid {
            path: PathBuf::from("<scenario>"),
            field,
            message,
        };
        let command = self.agent_command(0).map(<[String]>::to_vec);
        let Some(command) = command else {
            return Err(invalid(
                "agents.command".into(),
                format!(
                    "`{}` robots are other programs: give the program (`[agents] command`) so \
                     that this tool can ask it for decisions",
                    p.plugin.name()
                ),
            ));
        };
        if let Some(k) = (1..self.robots()).find(|&k| self.agent_command(k) != Some(&command[..])) {
            return Err(invalid(
                format!("robots[{k}].agent"),
                "the in-process tools ask one program for every robot's decisions: robots \
                 with programs of their own run only under `launch run`"
                    .into(),
            ));
        }
        let service =
            decide::shared(&command, &self.decide_setup()).map_err(|e| ScenarioError::Service {
                message: e.to_string(),
            })?;
        p.configured.robogram = service.clone();
        p.service = Some(service);
        Ok(p)
    }

    /// The setup a decision service is started with: the agents' setup of a run
    /// (`docs/wire-abi.md`) without a run.
    pub fn decide_setup(&self) -> String {
        let selection = algorithms::Selection::new(&self.algorithm, &self.params, self.model);
        serde_json::json!({
            "run_id": "decide",
            "robots": self.robots(),
            "algorithm": selection,
            "transport": "none",
        })
        .to_string()
    }

    /// The start as the problem is asked about it.
    pub fn start(&self) -> Start<'_> {
        Start {
            positions: &self.positions,
            inputs: &self.inputs,
            model: &self.model,
        }
    }

    /// Every robot's colour at the start, as its algorithm gives it.
    pub fn starting_lights(&self, prepared: &Prepared) -> Vec<u8> {
        self.inputs
            .iter()
            .map(|&i| prepared.plugin.starting_light(i))
            .collect()
    }

    /// A fresh world at the start in the model's space, judged by the problem's referee.
    /// Refused when a robot stands on no node of the space (a scenario built as a value).
    /// The run's referee: the problem's, asked about the correct robots only where some are
    /// Byzantine.
    pub fn referee(&self, prepared: &Prepared) -> Box<dyn algorithm::Referee> {
        self.referee_of(&*prepared.configured.problem)
    }

    /// `referee` for the problem of a configured algorithm.
    pub fn referee_of(&self, problem: &dyn algorithm::Problem) -> Box<dyn algorithm::Referee> {
        algorithm::referee_for(problem, &self.inputs, &self.byzantine)
    }

    /// Whether robot `slot` is Byzantine.
    pub fn is_byzantine(&self, slot: model::Slot) -> bool {
        self.byzantine.binary_search(&slot).is_ok()
    }

    pub fn world(&self, prepared: &Prepared) -> Result<World, ScenarioError> {
        World::new(
            self.positions.clone(),
            self.inputs.clone(),
            self.referee(prepared),
            self.model.colors > 0,
        )
        .lit(&self.starting_lights(prepared))
        .within(self.model.space)
        .map_err(|e| ScenarioError::Invalid {
            path: PathBuf::from("<scenario>"),
            field: "robots".into(),
            message: e.to_string(),
        })
    }

    /// Whether a cycle's Look and landing are separate steps (others act in between): the
    /// ASYNC policies, and a script of Looks and landings.
    pub fn is_async(&self) -> bool {
        self.policy.is_async()
            || (self.policy == Policy::Script
                && self
                    .script
                    .iter()
                    .any(|s| matches!(s, model::Step::Look { .. })))
    }

    /// When a light a robot decides shows (both runtimes follow it).
    pub fn light_shows(&self) -> model::LightShows {
        self.events.light_shows(!self.is_async())
    }

    /// The seeded demon of this scenario's scheduler (the in-process runtime's; the scheduler
    /// process builds the same from its setup).
    pub fn demon(&self) -> Demon {
        Demon::new(
            self.policy,
            self.seed,
            self.ssync_probability,
            self.model.frames(),
        )
        .with_schedule(self.k, self.order.clone())
        .with_crashes(self.crash)
    }

    /// The file form, for writing generated scenarios and run logs.
    pub fn to_file(&self) -> ScenarioFile {
        let plugin = algorithms::find(&self.algorithm);
        let mut algorithm = Table::new();
        algorithm.insert("name".into(), self.algorithm.clone().into());
        algorithm.extend(self.params.clone());
        ScenarioFile {
            seed: self.seed,
            max_activations: self.max_activations,
            scheduler: SchedulerSection {
                kind: self.policy,
                k: self.policy.takes_k().then_some(self.k),
                order: (self.policy == Policy::Sequential
                    && self.order != SequentialOrder::RoundRobin)
                    .then(|| self.order.clone()),
                crash: (self.crash > 0).then_some(self.crash),
                events: (self.events != model::CycleEvents::default()).then_some(self.events),
                byzantine: (!self.byzantine.is_empty())
                    .then(|| ByzantineEntry::Slots(self.byzantine.clone())),
                byzantine_strategy: (!self.byzantine.is_empty()
                    && self.byzantine_strategy != model::ByzantineStrategy::default())
                .then_some(self.byzantine_strategy),
                script: (self.policy == Policy::Script).then(|| ScriptEntry::Inline {
                    steps: crate::script::to_csv(&self.script),
                }),
                ssync_probability: matches!(self.policy, Policy::Ssync | Policy::Bounded)
                    .then_some(self.ssync_probability),
                look_delay: (self.look_delay != DEFAULT_LOOK).then_some(self.look_delay.into()),
                land_delay: (self.land_delay != DEFAULT_LAND).then_some(self.land_delay.into()),
            },
            algorithm: Some(algorithm),
            model: self.model.to_table(),
            pattern: None,
            agents: None,
            robots: self
                .positions
                .iter()
                .zip(&self.inputs)
                .enumerate()
                .map(|(k, (p, i))| {
                    let mut keys = plugin.map(|pl| pl.input_table(*i)).unwrap_or_default();
                    if let Some(cmd) = self.agent_command(k) {
                        let cmd = cmd.iter().map(|s| toml::Value::from(s.as_str())).collect();
                        keys.insert(ROBOT_AGENT_KEY.into(), toml::Value::Array(cmd));
                    }
                    RobotEntry {
                        at: At::of(*p, self.model.space),
                        keys,
                    }
                })
                .collect(),
            faults: self.faults.iter().map(FaultSpec::to_entry).collect(),
        }
    }

    /// The scenario file's text (what run logs carry).
    pub fn to_toml(&self) -> String {
        toml::to_string(&self.to_file()).unwrap_or_default()
    }

    pub fn robots(&self) -> usize {
        self.positions.len()
    }

    /// Robot `k`'s agent command, `None` for the Rust agent.
    pub fn agent_command(&self, k: usize) -> Option<&[String]> {
        self.agent_commands.get(k).and_then(|c| c.as_deref())
    }

    /// The default activation budget: generous for algorithms with O(R·(D+R)) moves.
    pub fn activation_budget(&self) -> u64 {
        let n = self.robots() as u64;
        self.max_activations
            .unwrap_or(200_000u64.saturating_add(5_000u64.saturating_mul(n).saturating_mul(n)))
    }
}

/// Whether a start coordinate is in range (without an `abs` that could wrap).
pub fn coordinate_problem(c: [i64; 2]) -> Option<String> {
    (!in_range(c[0], c[1])).then(|| {
        format!("{c:?} is out of range: coordinates must lie in [-{MAX_COORD}, {MAX_COORD}]")
    })
}
