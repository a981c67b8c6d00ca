//! Scenario files (TOML): parsing with line numbers, and validation of every precondition the
//! algorithm needs, before anything runs. Owns the file format; it must not run anything.

use crate::faults::{FaultEntry, FaultSpec};
use algorithm::{mid_run_reason, PatternPlan, Team};
use grid::{symmetry_of, Point};
use scheduler::delay::{DEFAULT_LAND, DEFAULT_LOOK};
use scheduler::{Delay, Policy};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Coordinates beyond this are refused: keys `y·w + x` stay far from overflow.
pub const MAX_COORD: i64 = 1_000_000;

#[derive(Debug, Error)]
pub enum ScenarioError {
    #[error("cannot read scenario {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("scenario {path} is not valid TOML or has an unexpected key: {message}")]
    Syntax { path: PathBuf, message: String },
    #[error("scenario {path}: {field}: {message}")]
    Invalid {
        path: PathBuf,
        field: String,
        message: String,
    },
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
    pub pattern: PatternSection,
    pub robots: Vec<RobotEntry>,
    /// Faults to inject in multi-process runs.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub faults: Vec<FaultEntry>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SchedulerSection {
    /// "fsync" | "ssync" | "async" | "async-adversarial".
    pub kind: Policy,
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
            ssync_probability: None,
            look_delay: None,
            land_delay: None,
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PatternSection {
    pub points: Vec<[i64; 2]>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotEntry {
    pub at: [i64; 2],
    pub team: Team,
}

/// A validated scenario: every precondition of the algorithm holds.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Scenario {
    pub seed: u64,
    pub policy: Policy,
    pub ssync_probability: f64,
    pub max_activations: Option<u64>,
    pub pattern: Vec<Point>,
    pub positions: Vec<Point>,
    pub teams: Vec<Team>,
    pub look_delay: Delay,
    pub land_delay: Delay,
    pub faults: Vec<FaultSpec>,
}

impl Scenario {
    pub fn from_path(path: &Path) -> Result<Scenario, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            path: path.to_path_buf(),
            source,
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
        let bad = |field: String, message: String| ScenarioError::Invalid {
            path: origin.to_path_buf(),
            field,
            message,
        };
        let in_range = |c: [i64; 2]| c[0].abs() <= MAX_COORD && c[1].abs() <= MAX_COORD;
        for (i, r) in file.robots.iter().enumerate() {
            if !in_range(r.at) {
                return Err(bad(
                    format!("robots[{i}].at"),
                    format!(
                        "{:?} is out of range: coordinates must lie in [-{MAX_COORD}, {MAX_COORD}]",
                        r.at
                    ),
                ));
            }
        }
        for (i, p) in file.pattern.points.iter().enumerate() {
            if !in_range(*p) {
                return Err(bad(
                    format!("pattern.points[{i}]"),
                    format!("{p:?} is out of range: coordinates must lie in [-{MAX_COORD}, {MAX_COORD}]"),
                ));
            }
        }
        let positions: Vec<Point> = file
            .robots
            .iter()
            .map(|r| Point::new(r.at[0], r.at[1]))
            .collect();
        let teams: Vec<Team> = file.robots.iter().map(|r| r.team).collect();
        let pattern: Vec<Point> = file
            .pattern
            .points
            .iter()
            .map(|p| Point::new(p[0], p[1]))
            .collect();

        let mut seen = std::collections::HashMap::new();
        for (i, p) in positions.iter().enumerate() {
            if let Some(j) = seen.insert(*p, i) {
                return Err(bad(
                    format!("robots[{i}].at"),
                    format!(
                        "{p} is also the start of robots[{j}]: start positions must be distinct"
                    ),
                ));
            }
        }
        let mut seen = std::collections::HashMap::new();
        for (i, p) in pattern.iter().enumerate() {
            if let Some(j) = seen.insert(*p, i) {
                return Err(bad(
                    format!("pattern.points[{i}]"),
                    format!("{p} repeats pattern.points[{j}]: pattern points must be distinct"),
                ));
            }
        }
        if pattern.is_empty() {
            return Err(bad(
                "pattern.points".into(),
                "the pattern needs at least one point".into(),
            ));
        }
        let apf = teams.iter().filter(|t| **t == Team::Apf).count();
        let gather = teams.len() - apf;
        if apf != pattern.len() {
            return Err(bad(
                "robots".into(),
                format!(
                    "the APF team has {apf} robot(s) but the pattern has {} point(s): they must be equal",
                    pattern.len()
                ),
            ));
        }
        if gather < 3 {
            return Err(bad(
                "robots".into(),
                format!(
                    "the gather team has {gather} robot(s); the algorithm needs at least 3 (the paper \
                     requires |T_g| > 2: with 2, no multiplicity exists when the tail leaves and the \
                     swarm livelocks)"
                ),
            ));
        }
        if let Some(g) = symmetry_of(&positions, &[]) {
            return Err(bad(
                "robots".into(),
                format!(
                    "the start configuration is symmetric: it is fixed by a {} (with a translation), \
                     so no robot can tell its mirror image apart; asymmetric starts only",
                    g.name()
                ),
            ));
        }
        let plan =
            PatternPlan::new(&pattern).map_err(|e| bad("pattern.points".into(), e.to_string()))?;
        if let Some(why) = mid_run_reason(&positions, &plan) {
            return Err(bad(
                "robots".into(),
                format!("the start looks like a run in progress (precondition 5): {why}"),
            ));
        }
        let ssync_probability = file.scheduler.ssync_probability.unwrap_or(0.5);
        if !(ssync_probability > 0.0 && ssync_probability <= 1.0) {
            return Err(bad(
                "scheduler.ssync_probability".into(),
                format!("{ssync_probability} is not in (0, 1]"),
            ));
        }
        for (field, d) in [
            ("scheduler.look_delay", &file.scheduler.look_delay),
            ("scheduler.land_delay", &file.scheduler.land_delay),
        ] {
            if let Some(p) = d.map(Delay::from).and_then(|d| d.problem()) {
                return Err(bad(field.into(), p));
            }
        }
        let mut faults = Vec::with_capacity(file.faults.len());
        for (i, f) in file.faults.iter().enumerate() {
            let spec = crate::faults::validate(f, positions.len())
                .map_err(|(field, msg)| bad(format!("faults[{i}].{field}"), msg))?;
            faults.push(spec);
        }
        if file.max_activations == Some(0) {
            return Err(bad("max_activations".into(), "must be at least 1".into()));
        }
        Ok(Scenario {
            seed: file.seed,
            policy: file.scheduler.kind,
            ssync_probability,
            max_activations: file.max_activations,
            pattern,
            positions,
            teams,
            look_delay: file.scheduler.look_delay.map_or(DEFAULT_LOOK, Delay::from),
            land_delay: file.scheduler.land_delay.map_or(DEFAULT_LAND, Delay::from),
            faults,
        })
    }

    /// The file form, for writing generated scenarios and run logs.
    pub fn to_file(&self) -> ScenarioFile {
        ScenarioFile {
            seed: self.seed,
            max_activations: self.max_activations,
            scheduler: SchedulerSection {
                kind: self.policy,
                ssync_probability: (self.policy == Policy::Ssync).then_some(self.ssync_probability),
                look_delay: (self.look_delay != DEFAULT_LOOK).then_some(self.look_delay.into()),
                land_delay: (self.land_delay != DEFAULT_LAND).then_some(self.land_delay.into()),
            },
            pattern: PatternSection {
                points: self.pattern.iter().map(|p| [p.x, p.y]).collect(),
            },
            robots: self
                .positions
                .iter()
                .zip(&self.teams)
                .map(|(p, t)| RobotEntry {
                    at: [p.x, p.y],
                    team: *t,
                })
                .collect(),
            faults: self.faults.iter().map(FaultSpec::to_entry).collect(),
        }
    }

    pub fn robots(&self) -> usize {
        self.positions.len()
    }

    /// The default activation budget: generous for the algorithm's O(R·(D+R)) moves.
    pub fn activation_budget(&self) -> u64 {
        let n = self.robots() as u64;
        self.max_activations.unwrap_or(200_000 + 5_000 * n * n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<Scenario, ScenarioError> {
        Scenario::from_toml(s, Path::new("t.toml"))
    }

    const GOOD: &str = r#"
seed = 42
[scheduler]
kind = "async"
[pattern]
points = [[0, 0], [2, 0]]
[[robots]]
at = [0, 0]
team = "gather"
[[robots]]
at = [1, 0]
team = "gather"
[[robots]]
at = [3, 1]
team = "gather"
[[robots]]
at = [0, 5]
team = "apf"
[[robots]]
at = [4, 4]
team = "apf"
"#;

    #[test]
    fn accepts_a_valid_scenario() {
        let s = parse(GOOD).unwrap();
        assert_eq!(s.robots(), 5);
        assert_eq!(s.policy, Policy::Async);
    }

    fn err(s: &str) -> String {
        parse(s).unwrap_err().to_string()
    }

    #[test]
    fn malformed_toml_names_the_line() {
        let e = err("seed = 42\n[pattern\npoints = []\n");
        assert!(e.contains("line 2"), "{e}");
    }

    #[test]
    fn unknown_key_is_refused() {
        let e = err(&GOOD.replace("seed = 42", "seed = 42\nsed = 1"));
        assert!(e.contains("unknown field") && e.contains("sed"), "{e}");
    }

    #[test]
    fn duplicate_starts_and_pattern_points() {
        let e = err(&GOOD.replace("at = [1, 0]", "at = [0, 0]"));
        assert!(e.contains("robots[1].at") && e.contains("distinct"), "{e}");
        let e = err(&GOOD.replace("[[0, 0], [2, 0]]", "[[0, 0], [0, 0]]"));
        assert!(e.contains("pattern.points[1]"), "{e}");
    }

    #[test]
    fn team_sizes() {
        let e = err(&GOOD.replace("[[0, 0], [2, 0]]", "[[0, 0]]"));
        assert!(e.contains("APF team has 2") && e.contains("1 point"), "{e}");
        let two_gather = GOOD
            .replacen("team = \"gather\"", "team = \"apf\"", 1)
            .replace("[[0, 0], [2, 0]]", "[[0, 0], [2, 0], [5, 5]]");
        let e = err(&two_gather);
        assert!(e.contains("at least 3") && e.contains("|T_g| > 2"), "{e}");
    }

    #[test]
    fn symmetric_start_names_the_isometry() {
        let sym = GOOD
            .replace("at = [1, 0]", "at = [2, 0]")
            .replace("at = [3, 1]", "at = [0, 2]")
            .replace("at = [0, 5]", "at = [2, 2]")
            .replace("at = [4, 4]", "at = [1, 1]");
        let e = err(&sym);
        assert!(
            e.contains("symmetric") && (e.contains("rotation") || e.contains("reflection")),
            "{e}"
        );
    }

    #[test]
    fn mid_run_start_is_refused() {
        // Spec 7.3: a T_g robot already on O[0]; the start is a dispatch state with f > 0.
        let s = r#"
[pattern]
points = [[0, 0], [1, 1]]
[[robots]]
at = [0, 0]
team = "gather"
[[robots]]
at = [1, 0]
team = "gather"
[[robots]]
at = [2, 0]
team = "apf"
[[robots]]
at = [1, 3]
team = "gather"
[[robots]]
at = [5, 12]
team = "apf"
"#;
        let e = err(s);
        assert!(e.contains("precondition 5") && e.contains("filled"), "{e}");
    }

    #[test]
    fn out_of_range_and_bad_probability() {
        let e = err(&GOOD.replace("at = [4, 4]", "at = [4, 4000000]"));
        assert!(
            e.contains("robots[4].at") && e.contains("out of range"),
            "{e}"
        );
        let e = err(&GOOD.replace(
            "kind = \"async\"",
            "kind = \"ssync\"\nssync_probability = 1.5",
        ));
        assert!(e.contains("ssync_probability"), "{e}");
        let e = err(&GOOD.replace("kind = \"async\"", "kind = \"bogus\""));
        assert!(e.contains("bogus"), "{e}");
    }
}
