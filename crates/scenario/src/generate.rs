//! Random valid scenarios for `launch gen`, `launch batch` and the property tests: the chosen
//! algorithm's generator draws a start (seeded), and the result goes through the same
//! validation as a scenario file, so a generated scenario is always one the tools accept.

use crate::file::{RobotEntry, Scenario, ScenarioFile, SchedulerSection};
use algorithm::{GenRequest, StartShape};
use model::Policy;
use std::path::Path;
use thiserror::Error;

#[derive(Debug, Error, PartialEq, Eq)]
pub enum GenerateError {
    #[error("`{0}` is not a registered algorithm; registered: {1}")]
    UnknownAlgorithm(String, String),
    #[error("{algorithm}: {axis} is not a generator axis; it understands {known}")]
    UnknownAxis {
        algorithm: String,
        axis: String,
        known: String,
    },
    #[error("{algorithm}: {message}")]
    Refused { algorithm: String, message: String },
}

/// What to generate: an algorithm, its generator request, and the scheduler policy to write;
/// optionally `[algorithm]` parameters to set on top of the generator's, and another algorithm
/// of the same start family (`Plugin::start_family`) whose generator draws the start.
#[derive(Clone, Debug)]
pub struct GenSpec {
    pub algorithm: String,
    pub request: GenRequest,
    pub policy: Policy,
    /// The k of `bounded` and `k-async` (`DEFAULT_K` when not given).
    pub k: Option<u32>,
    /// `[scheduler] crash`: how many robots the adversary crashes (none when 0).
    pub crash: u32,
    pub params: algorithm::params::Table,
    pub start_from: Option<String>,
    /// The agent program of every robot (`[agents] command`), for robots that are programs.
    pub agent: Option<Vec<String>>,
    /// `[scheduler] events` (ASYNC: how a cycle's Look, Compute and Move make up events).
    pub events: Option<model::CycleEvents>,
    /// `[scheduler] byzantine`: how many robots the adversary moves (none when 0), and how.
    pub byzantine: u32,
    pub byzantine_strategy: Option<model::ByzantineStrategy>,
}

/// The k a generated `bounded` or `k-async` scenario gets when none is asked for.
pub const DEFAULT_K: u32 = 2;

impl GenSpec {
    pub fn new(algorithm: &str, robots: usize, seed: u64) -> GenSpec {
        GenSpec {
            algorithm: algorithm.to_string(),
            request: GenRequest::new(robots, seed),
            policy: Policy::Async,
            k: None,
            crash: 0,
            params: algorithm::params::Table::new(),
            start_from: None,
            agent: None,
            events: None,
            byzantine: 0,
            byzantine_strategy: None,
        }
    }

    /// Sets one `[algorithm]` parameter of the scenario (over the generator's own).
    pub fn param(mut self, key: &str, value: toml::Value) -> GenSpec {
        self.params.insert(key.to_string(), value);
        self
    }

    /// Draws the start with this algorithm's generator (it must share the start family).
    pub fn start_from(mut self, algorithm: &str) -> GenSpec {
        self.start_from = Some(algorithm.to_string());
        self
    }

    /// Sets one of the algorithm's generator axes.
    pub fn axis(mut self, key: &str, value: i64) -> GenSpec {
        self.request.axes.insert(key.to_string(), value);
        self
    }

    pub fn shape(mut self, shape: StartShape) -> GenSpec {
        self.request.shape = shape;
        self
    }

    /// Generate in this space (the generator's default otherwise).
    pub fn space(mut self, space: grid::Space) -> GenSpec {
        self.request.space = Some(space);
        self
    }

    pub fn spread(mut self, spread: i64) -> GenSpec {
        self.request.spread = spread;
        self
    }

    pub fn policy(mut self, policy: Policy) -> GenSpec {
        self.policy = policy;
        self
    }

    /// The k of `bounded` and `k-async`.
    pub fn k(mut self, k: u32) -> GenSpec {
        self.k = Some(k);
        self
    }

    /// The adversary crashes `f` robots of the generated scenario.
    pub fn crash(mut self, f: u32) -> GenSpec {
        self.crash = f;
        self
    }
}

/// A random scenario meeting every precondition, or why none was made.
pub fn generate(spec: &GenSpec) -> Result<Scenario, GenerateError> {
    let Some(plugin) = algorithms::find(&spec.algorithm) else {
        return Err(GenerateError::UnknownAlgorithm(
            spec.algorithm.clone(),
            algorithms::names().join(", "),
        ));
    };
    let refused = |message: String| GenerateError::Refused {
        algorithm: plugin.name().to_string(),
        message,
    };
    // A program that solves a registered problem runs on that problem's starts.
    let solved = spec.params.get("problem").and_then(|p| p.as_str());
    let drawer = match spec.start_from.as_deref().or(solved) {
        None => plugin,
        Some(name) if solved == Some(name) && spec.start_from.is_none() => algorithms::find(name)
            .ok_or_else(|| {
            GenerateError::UnknownAlgorithm(name.to_string(), algorithms::names().join(", "))
        })?,
        Some(name) => {
            let Some(other) = algorithms::find(name) else {
                return Err(GenerateError::UnknownAlgorithm(
                    name.to_string(),
                    algorithms::names().join(", "),
                ));
            };
            if other.name() != plugin.name()
                && Some(other.name()) != solved
                && (other.start_family().is_none() || other.start_family() != plugin.start_family())
            {
                return Err(refused(format!(
                    "cannot run on starts drawn by {}: their scenarios differ (no common start \
                     family)",
                    other.name()
                )));
            }
            other
        }
    };
    for axis in spec.request.axes.keys() {
        if !drawer.gen_axes().iter().any(|a| a.key == axis) {
            let known: Vec<&str> = drawer.gen_axes().iter().map(|a| a.key).collect();
            return Err(GenerateError::UnknownAxis {
                algorithm: drawer.name().to_string(),
                axis: axis.clone(),
                known: if known.is_empty() {
                    "none".into()
                } else {
                    known.join(", ")
                },
            });
        }
    }
    let g = drawer.generate(&spec.request).map_err(refused)?;
    if let Some(space) = spec.request.space.filter(|s| *s != g.model.space) {
        return Err(refused(format!(
            "{}'s generator does not place robots in a {} (it generated in a {})",
            drawer.name(),
            space.describe(),
            g.model.space.describe()
        )));
    }
    let mut algorithm = g.params.clone();
    algorithm.extend(spec.params.clone());
    algorithm.insert("name".into(), plugin.name().into());
    let file = ScenarioFile {
        seed: spec.request.seed,
        max_activations: None,
        scheduler: SchedulerSection {
            kind: spec.policy,
            k: spec.policy.takes_k().then(|| spec.k.unwrap_or(DEFAULT_K)),
            crash: (spec.crash > 0).then_some(spec.crash),
            events: spec.events,
            byzantine: (spec.byzantine > 0)
                .then_some(crate::file::ByzantineEntry::Count(spec.byzantine)),
            byzantine_strategy: spec.byzantine_strategy,
            ..SchedulerSection::default()
        },
        algorithm: Some(algorithm),
        model: g.model.to_table(),
        pattern: None,
        agents: spec
            .agent
            .clone()
            .map(|command| crate::file::AgentsSection { command }),
        robots: g
            .positions
            .iter()
            .zip(&g.inputs)
            .map(|(p, i)| RobotEntry {
                at: crate::file::At::of(*p, g.model.space),
                keys: plugin.input_table(*i),
            })
            .collect(),
        faults: Vec::new(),
    };
    Scenario::validate(file, Path::new("<generated>")).map_err(|e| refused(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generated_scenarios_of_every_algorithm_validate_and_round_trip() {
        for plugin in algorithms::all() {
            for seed in 0..20 {
                for shape in [
                    StartShape::Box,
                    StartShape::Tall,
                    StartShape::Line,
                    StartShape::LinePlusOne,
                ] {
                    let mut spec = GenSpec::new(plugin.name(), 9, seed).shape(shape);
                    for a in plugin.gen_axes().iter().filter(|a| a.required) {
                        spec = spec.axis(a.key, 3);
                    }
                    let Ok(s) = generate(&spec) else { continue };
                    let back = Scenario::from_toml(&s.to_toml(), Path::new("gen")).unwrap();
                    assert_eq!(back, s);
                }
            }
        }
    }

    #[test]
    fn a_generated_scenario_carries_the_events_and_byzantine_robots_asked() {
        let mut spec = GenSpec::new("compass-gathering", 4, 1);
        spec.events = Some(model::CycleEvents::Separate);
        spec.byzantine = 1;
        spec.byzantine_strategy = Some(model::ByzantineStrategy::Nearest);
        let s = generate(&spec).unwrap();
        assert_eq!(s.events, model::CycleEvents::Separate);
        assert_eq!(s.byzantine.len(), 1);
        assert_eq!(s.byzantine_strategy, model::ByzantineStrategy::Nearest);
        spec.byzantine = 5;
        let e = generate(&spec).unwrap_err().to_string();
        assert!(e.contains("scheduler.byzantine"), "{e}");
    }

    #[test]
    fn refuses_impossible_requests() {
        let e = generate(&GenSpec::new("two-teams", 4, 0).axis("apf", 2)).unwrap_err();
        assert!(e.to_string().contains("at least 3"), "{e}");
        let e = generate(&GenSpec::new("two-teams", 4, 0).axis("apf", 0)).unwrap_err();
        assert!(e.to_string().contains("at least 1"), "{e}");
        let e = generate(&GenSpec::new("two-teams", 9, 0).axis("colour", 1)).unwrap_err();
        assert!(matches!(e, GenerateError::UnknownAxis { .. }), "{e}");
        let e = generate(&GenSpec::new("nope", 9, 0)).unwrap_err();
        assert!(matches!(e, GenerateError::UnknownAlgorithm(..)), "{e}");
        let e = generate(&GenSpec::new("two-teams", usize::MAX, 0).axis("apf", 2)).unwrap_err();
        assert!(e.to_string().contains("at most"), "{e}");
    }
}
