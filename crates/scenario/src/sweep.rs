//! Sweep files for `launch batch`: every list is an axis (algorithm, robots, the algorithms' own
//! generator axes such as `apf`, spread, policy, runtime) and the sweep is their product times
//! seeded replicates. Expansion into jobs, each with a stable key and seed. Runs nothing.

use crate::generate::{generate, GenSpec};
use model::Policy;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Sweep files larger than this are not read.
pub const MAX_SWEEP_BYTES: u64 = 1 << 20;
/// The most runs one sweep may expand to.
pub const MAX_JOBS: usize = 1_000_000;

#[derive(Debug, Error)]
pub enum SweepError {
    #[error("cannot read {path}: {cause}")]
    Read { path: PathBuf, cause: String },
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("{path}: `{field}`: {message}")]
    Invalid {
        path: PathBuf,
        field: String,
        message: String,
    },
}

#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Runtime {
    InProcess,
    MultiProcess,
}

impl Runtime {
    pub fn name(self) -> &'static str {
        match self {
            Runtime::InProcess => "in-process",
            Runtime::MultiProcess => "multi-process",
        }
    }
}

/// The sweep's fixed keys; every other key is a list of values of a generator axis.
#[derive(Clone, Debug, Deserialize)]
pub struct SweepFile {
    #[serde(default)]
    pub base_seed: u64,
    pub replicates: usize,
    #[serde(default = "default_algorithm")]
    pub algorithm: Vec<String>,
    pub robots: Vec<usize>,
    /// Sides of the start box; 0 picks one from the robot count.
    #[serde(default = "default_spread")]
    pub spread: Vec<i64>,
    #[serde(default = "default_policy")]
    pub policy: Vec<Policy>,
    #[serde(default = "default_runtime")]
    pub runtime: Vec<Runtime>,
    /// Stop a run after this many activations (reported as a timeout).
    #[serde(default)]
    pub max_activations: Option<u64>,
    /// Multi-process runs: give up after this many seconds.
    #[serde(default = "default_wall_limit")]
    pub wall_limit_s: u64,
    /// The algorithms' generator axes (`apf = [2, 4]`).
    #[serde(flatten)]
    pub axes: BTreeMap<String, toml::Value>,
}

/// One entry of a sweep's `algorithm` list: a registered name, optionally with `[algorithm]`
/// parameters after a colon, `key=value` pairs joined by commas (`"bose-apf:rules=peer"`);
/// for robots that are programs (`external`), also the program, a path without `=`
/// (`"external:robots/my_rule.py,problem=compass-gathering"`; a `.py` file runs with
/// `python3`).
#[derive(Clone, Debug, PartialEq)]
pub struct AlgorithmEntry {
    pub name: String,
    pub params: algorithm::params::Table,
    /// The agent program of every robot.
    pub agent: Option<Vec<String>>,
}

/// The command that runs program `path`: a Python file with `python3`, anything else itself.
fn program_command(path: &str) -> Vec<String> {
    if path.ends_with(".py") {
        vec!["python3".into(), path.into()]
    } else {
        vec![path.into()]
    }
}

impl AlgorithmEntry {
    pub fn parse(text: &str) -> Result<AlgorithmEntry, String> {
        let (name, rest) = match text.split_once(':') {
            Some((n, r)) => (n.trim(), Some(r)),
            None => (text.trim(), None),
        };
        let Some(plugin) = algorithms::find(name) else {
            return Err(format!(
                "`{name}` is not a registered algorithm; registered: {}",
                algorithms::names().join(", ")
            ));
        };
        let mut params = algorithm::params::Table::new();
        let mut agent = None;
        for pair in rest.into_iter().flat_map(|r| r.split(',')) {
            let Some((k, v)) = pair.split_once('=') else {
                if plugin.decides_in_process() || agent.is_some() || pair.trim().is_empty() {
                    return Err(format!("`{text}`: `{pair}` is not key=value"));
                }
                agent = Some(program_command(pair.trim()));
                continue;
            };
            let k = k.trim();
            if k == "name" || !plugin.params().iter().any(|p| p.key == k) {
                let known: Vec<&str> = plugin.params().iter().map(|p| p.key).collect();
                return Err(format!(
                    "`{text}`: {name} has no parameter `{k}`; it has {}",
                    known.join(", ")
                ));
            }
            // A TOML value where the text is one (1, true, [[0, 0]]), else a plain string.
            let value = toml::from_str::<algorithm::params::Table>(&format!("v = {}", v.trim()))
                .ok()
                .and_then(|mut t| t.remove("v"))
                .unwrap_or_else(|| toml::Value::String(v.trim().to_string()));
            params.insert(k.to_string(), value);
        }
        Ok(AlgorithmEntry {
            name: plugin.name().to_string(),
            params,
            agent,
        })
    }
}

/// The algorithm whose generator draws the starts of `entry` in a sweep listing `all`: the
/// first listed algorithm of its start family, so that algorithms of one family (and variants
/// of one algorithm) run on the same starts; otherwise its own.
fn drawer_of(entry: &AlgorithmEntry, all: &[String]) -> String {
    // A program that solves a registered problem draws as that problem's algorithm does.
    let name = entry
        .params
        .get("problem")
        .and_then(|p| p.as_str())
        .unwrap_or(&entry.name);
    let family = algorithms::find(name).and_then(|p| p.start_family());
    all.iter()
        .filter_map(|t| AlgorithmEntry::parse(t).ok())
        .find(|e| {
            e.name == name
                || (family.is_some()
                    && algorithms::find(&e.name).and_then(|p| p.start_family()) == family)
        })
        .map(|e| e.name)
        .unwrap_or_else(|| name.to_string())
}

fn default_algorithm() -> Vec<String> {
    vec![algorithms::DEFAULT.to_string()]
}
fn default_spread() -> Vec<i64> {
    vec![0]
}
fn default_policy() -> Vec<Policy> {
    vec![Policy::Async]
}
fn default_runtime() -> Vec<Runtime> {
    vec![Runtime::InProcess]
}
fn default_wall_limit() -> u64 {
    300
}

/// One parameter point.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Point {
    pub algorithm: String,
    pub robots: usize,
    /// The generator axes this point's algorithm understands, with their values.
    pub axes: BTreeMap<String, i64>,
    pub spread: i64,
    pub policy: String,
    pub runtime: String,
}

impl Point {
    /// The axes as `apf=2;pattern_box=3` (empty without any).
    pub fn axes_text(&self) -> String {
        self.axes
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect::<Vec<_>>()
            .join(";")
    }
}

/// One run to do.
#[derive(Clone, Debug)]
pub struct Job {
    pub point: Point,
    pub policy: Policy,
    pub runtime: Runtime,
    pub replicate: usize,
    pub seed: u64,
    pub key: String,
}

/// The seed of a replicate: a SplitMix64 mix of the base seed with the start's parameters and
/// the replicate number. Algorithm, policy and runtime are left out on purpose, so that every
/// one of them meets the same seeds (paired comparisons).
pub fn replicate_seed(
    base: u64,
    robots: usize,
    axes: &[i64],
    spread: i64,
    replicate: usize,
) -> u64 {
    let mut x = base;
    let values = std::iter::once(robots as u64)
        .chain(axes.iter().map(|&a| a as u64))
        .chain([spread as u64, replicate as u64]);
    for v in values {
        x = splitmix(x ^ splitmix(v));
    }
    x
}

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

pub struct Sweep {
    pub file: SweepFile,
    pub jobs: Vec<Job>,
}

impl Sweep {
    pub fn from_path(path: &Path) -> Result<Sweep, SweepError> {
        let text = model::input_file::read_regular_text(path, MAX_SWEEP_BYTES).map_err(|e| {
            SweepError::Read {
                path: path.to_path_buf(),
                cause: e.to_string(),
            }
        })?;
        Sweep::from_toml(&text, path)
    }

    pub fn from_toml(text: &str, path: &Path) -> Result<Sweep, SweepError> {
        let file: SweepFile = toml::from_str(text).map_err(|e| SweepError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Sweep::new(file, path)
    }

    /// The generator axes of the file, as integer lists; each must belong to some algorithm.
    fn axes(file: &SweepFile, path: &Path) -> Result<BTreeMap<String, Vec<i64>>, SweepError> {
        let invalid = |field: &str, message: String| SweepError::Invalid {
            path: path.to_path_buf(),
            field: field.into(),
            message,
        };
        let mut axes = BTreeMap::new();
        for (key, v) in &file.axes {
            let known = file.algorithm.iter().any(|a| {
                AlgorithmEntry::parse(a)
                    .ok()
                    .and_then(|e| algorithms::find(&e.name))
                    .is_some_and(|p| p.gen_axes().iter().any(|x| x.key == key))
            });
            if !known {
                return Err(invalid(
                    key,
                    format!(
                        "unknown key: not a sweep key nor a generator axis of {}",
                        file.algorithm.join(", ")
                    ),
                ));
            }
            let values: Option<Vec<i64>> = v
                .as_array()
                .and_then(|a| a.iter().map(|x| x.as_integer()).collect());
            match values {
                Some(vs) if !vs.is_empty() => {
                    axes.insert(key.clone(), vs);
                }
                _ => return Err(invalid(key, "expected a non-empty list of integers".into())),
            }
        }
        Ok(axes)
    }

    pub fn new(file: SweepFile, path: &Path) -> Result<Sweep, SweepError> {
        let invalid = |field: &str, message: String| SweepError::Invalid {
            path: path.to_path_buf(),
            field: field.into(),
            message,
        };
        if file.replicates == 0 {
            return Err(invalid("replicates", "expected at least 1".into()));
        }
        for (field, empty) in [
            ("algorithm", file.algorithm.is_empty()),
            ("robots", file.robots.is_empty()),
            ("spread", file.spread.is_empty()),
            ("policy", file.policy.is_empty()),
            ("runtime", file.runtime.is_empty()),
        ] {
            if empty {
                return Err(invalid(field, "expected a non-empty list".into()));
            }
        }
        for a in &file.algorithm {
            AlgorithmEntry::parse(a).map_err(|e| invalid("algorithm", e))?;
        }
        if let Some(s) = file.spread.iter().find(|s| **s < 0) {
            return Err(invalid(
                "spread",
                format!("{s}: expected 0 (automatic) or a side > 0"),
            ));
        }
        if file.max_activations == Some(0) {
            return Err(invalid("max_activations", "must be at least 1".into()));
        }
        let axes = Sweep::axes(&file, path)?;
        let per_point = file.policy.len() * file.runtime.len();
        let mut jobs = Vec::new();
        for name in &file.algorithm {
            let Ok(entry) = AlgorithmEntry::parse(name) else {
                continue;
            };
            let drawer = drawer_of(&entry, &file.algorithm);
            let Some(plugin) = algorithms::find(&drawer) else {
                continue;
            };
            // This algorithm's axes, and every combination of their values.
            let own: Vec<(&String, &Vec<i64>)> = axes
                .iter()
                .filter(|(k, _)| plugin.gen_axes().iter().any(|a| a.key == k.as_str()))
                .collect();
            let mut combos: Vec<Vec<i64>> = vec![Vec::new()];
            for (_, values) in &own {
                combos = combos
                    .into_iter()
                    .flat_map(|c| {
                        values.iter().map(move |v| {
                            let mut c = c.clone();
                            c.push(*v);
                            c
                        })
                    })
                    .collect();
            }
            for &robots in &file.robots {
                for combo in &combos {
                    let point_axes: BTreeMap<String, i64> = own
                        .iter()
                        .map(|(k, _)| (*k).clone())
                        .zip(combo.clone())
                        .collect();
                    for &spread in &file.spread {
                        let projected = jobs.len() + per_point.saturating_mul(file.replicates);
                        if projected > MAX_JOBS {
                            return Err(invalid(
                                "replicates",
                                format!("the sweep expands to more than {MAX_JOBS} runs"),
                            ));
                        }
                        // Every start must be one the generator can make: say which point fails.
                        let mut probe = GenSpec::new(&entry.name, robots, 0)
                            .spread(spread)
                            .start_from(&drawer);
                        probe.params = entry.params.clone();
                        probe.request.axes = point_axes.clone();
                        if let Err(e) = generate(&probe) {
                            let shown = Point {
                                algorithm: name.clone(),
                                robots,
                                axes: point_axes.clone(),
                                spread,
                                policy: String::new(),
                                runtime: String::new(),
                            };
                            return Err(invalid(
                                "robots/axes/spread",
                                format!(
                                    "{name} robots = {robots}{}{}, spread = {spread}: {e}",
                                    if shown.axes.is_empty() { "" } else { ", " },
                                    shown.axes_text().replace(';', ", ").replace('=', " = ")
                                ),
                            ));
                        }
                        for &policy in &file.policy {
                            for &runtime in &file.runtime {
                                let point = Point {
                                    algorithm: name.clone(),
                                    robots,
                                    axes: point_axes.clone(),
                                    spread,
                                    policy: policy.name().to_string(),
                                    runtime: runtime.name().into(),
                                };
                                for replicate in 0..file.replicates {
                                    let seed = replicate_seed(
                                        file.base_seed,
                                        robots,
                                        combo,
                                        spread,
                                        replicate,
                                    );
                                    let axes_key: String = point
                                        .axes
                                        .iter()
                                        .map(|(k, v)| format!("-{k}{v}"))
                                        .collect();
                                    let key = format!(
                                        "{name}-n{robots}{axes_key}-s{spread}-{}-{}-r{replicate}",
                                        point.policy, point.runtime
                                    );
                                    jobs.push(Job {
                                        point: point.clone(),
                                        policy,
                                        runtime,
                                        replicate,
                                        seed,
                                        key,
                                    });
                                }
                            }
                        }
                    }
                }
            }
        }
        Ok(Sweep { file, jobs })
    }

    /// The scenario of one job: its algorithm's generator at the job's seed.
    pub fn scenario(&self, job: &Job) -> Result<crate::Scenario, crate::GenerateError> {
        let entry = AlgorithmEntry::parse(&job.point.algorithm).map_err(|e| {
            crate::GenerateError::Refused {
                algorithm: job.point.algorithm.clone(),
                message: e,
            }
        })?;
        let drawer = drawer_of(&entry, &self.file.algorithm);
        let mut spec = GenSpec::new(&entry.name, job.point.robots, job.seed)
            .spread(job.point.spread)
            .policy(job.policy)
            .start_from(&drawer);
        spec.params = entry.params;
        spec.agent = entry.agent;
        spec.request.axes = job.point.axes.clone();
        let mut scn = generate(&spec)?;
        scn.max_activations = self.file.max_activations;
        Ok(scn)
    }

    /// The jobs of shard `i` of `k` (1-based): every k-th job from the i-th, so that each shard
    /// gets a share of every parameter point. The assignment depends only on the sweep file, so
    /// K cluster jobs given `--shard 1/K` … `K/K` run every job exactly once, with the seeds
    /// the whole sweep gives them; the rows keep the whole sweep's identity.
    pub fn shard(&self, i: usize, k: usize) -> Vec<&Job> {
        assert!(k >= 1 && (1..=k).contains(&i), "shard {i}/{k}");
        self.jobs
            .iter()
            .enumerate()
            .filter(|(n, _)| n % k == i - 1)
            .map(|(_, j)| j)
            .collect()
    }

    /// The jobs a batch runs: shard `i` of `k`, or every job.
    pub fn jobs_of(&self, shard: Option<(usize, usize)>) -> Vec<&Job> {
        match shard {
            Some((i, k)) => self.shard(i, k),
            None => self.jobs.iter().collect(),
        }
    }

    /// What makes two sweeps the same: every run's key and seed and the limits every run gets,
    /// as 16 hex digits (FNV-1a). Each results row carries it, so rows of another sweep are
    /// never mixed in and a file of another sweep is never resumed.
    pub fn identity(&self) -> String {
        let mut bytes = Vec::new();
        for j in &self.jobs {
            bytes.extend_from_slice(j.key.as_bytes());
            bytes.extend_from_slice(&j.seed.to_le_bytes());
        }
        bytes.extend_from_slice(&self.file.max_activations.unwrap_or(0).to_le_bytes());
        bytes.extend_from_slice(&self.file.wall_limit_s.to_le_bytes());
        crate::results::stable_identity(&[&bytes])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    fn sweep(text: &str) -> Result<Sweep, SweepError> {
        Sweep::from_toml(text, Path::new("t.toml"))
    }

    #[test]
    fn shards_partition_the_jobs_and_keep_their_seeds() {
        let s = sweep("replicates = 5\nrobots = [8, 10, 12]\napf = [2, 3]\n").unwrap();
        for k in [1, 2, 3, 7, 40] {
            let mut seen: Vec<&str> = Vec::new();
            for i in 1..=k {
                let part = s.shard(i, k);
                assert!(part.len().abs_diff(s.jobs.len() / k) <= 1);
                seen.extend(part.iter().map(|j| j.key.as_str()));
            }
            seen.sort_unstable();
            let mut all: Vec<&str> = s.jobs.iter().map(|j| j.key.as_str()).collect();
            all.sort_unstable();
            assert_eq!(seen, all, "k = {k}");
        }
        let again = sweep("replicates = 5\nrobots = [8, 10, 12]\napf = [2, 3]\n").unwrap();
        let a: Vec<(String, u64)> = s
            .shard(2, 3)
            .iter()
            .map(|j| (j.key.clone(), j.seed))
            .collect();
        let b: Vec<(String, u64)> = again
            .shard(2, 3)
            .iter()
            .map(|j| (j.key.clone(), j.seed))
            .collect();
        assert_eq!(a, b);
    }

    #[test]
    fn variants_and_algorithms_of_one_start_family_share_their_starts() {
        let s = sweep(
            "replicates = 2\nrobots = [9]\nalgorithm = [\"bose-apf\", \"bose-apf:rules=peer\"]\n",
        )
        .unwrap();
        assert_eq!(s.jobs.len(), 4);
        for r in 0..2 {
            let pair: Vec<&Job> = s.jobs.iter().filter(|j| j.replicate == r).collect();
            let a = s.scenario(pair[0]).unwrap();
            let b = s.scenario(pair[1]).unwrap();
            assert_eq!(a.positions, b.positions);
            assert_eq!(a.params.get("pattern"), b.params.get("pattern"));
            assert_eq!(b.params.get("rules").and_then(|v| v.as_str()), Some("peer"));
            assert_ne!(pair[0].key, pair[1].key);
        }
        for bad in [
            "bose-apf:colour=1",
            "bose-apf:rules",
            "nope:rules=peer",
            "bose-apf:rules=java",
        ] {
            let e = sweep(&format!(
                "replicates = 1\nrobots = [9]\nalgorithm = [\"{bad}\"]\n"
            ));
            let e = e
                .err()
                .unwrap_or_else(|| panic!("{bad} accepted"))
                .to_string();
            assert!(e.contains("algorithm") || e.contains("rules"), "{bad}: {e}");
        }
    }

    #[test]
    fn a_sweep_is_the_product_of_its_axes_with_distinct_replicate_seeds() {
        let s =
            sweep("replicates = 3\nrobots = [8, 10]\napf = [2]\npolicy = [\"async\", \"ssync\"]\n")
                .unwrap();
        assert_eq!(s.jobs.len(), 2 * 2 * 3);
        let keys: HashSet<&str> = s.jobs.iter().map(|j| j.key.as_str()).collect();
        assert_eq!(keys.len(), s.jobs.len());
        // Replicates of a start differ; policies share the starts.
        let seeds = |policy: &str| -> Vec<u64> {
            s.jobs
                .iter()
                .filter(|j| j.point.robots == 8 && j.point.policy == policy)
                .map(|j| j.seed)
                .collect()
        };
        let a = seeds("async");
        assert_eq!(a.len(), 3);
        assert!(a[0] != a[1] && a[1] != a[2] && a[0] != a[2]);
        assert_eq!(a, seeds("ssync"));
        // The seeds of the first format's sweeps are kept (robots, apf, spread, replicate).
        assert_eq!(
            s.jobs[0].seed,
            replicate_seed(0, 8, &[2], 0, 0),
            "same seed as before algorithms were plug-ins"
        );
    }

    #[test]
    fn bad_sweeps_name_the_field() {
        let e = sweep("replicates = 0\nrobots = [8]\napf = [2]\n")
            .err()
            .unwrap();
        assert!(e.to_string().contains("`replicates`"), "{e}");
        let e = sweep("replicates = 1\nrobots = [4]\napf = [2]\n")
            .err()
            .unwrap();
        assert!(e.to_string().contains("robots = 4, apf = 2"), "{e}");
        let e = sweep("replicates = 1\nrobots = [8]\napf = [2]\ncolour = [1]\n")
            .err()
            .unwrap();
        assert!(e.to_string().contains("colour"), "{e}");
        let e = sweep("replicates = 1\nrobots = [8]\napf = [2]\npolicy = [\"fair\"]\n")
            .err()
            .unwrap();
        assert!(e.to_string().contains("fair"), "{e}");
        let e = sweep("replicates = 1000000000\nrobots = [8]\napf = [2]\n")
            .err()
            .unwrap();
        assert!(e.to_string().contains("more than"), "{e}");
        let e = sweep("replicates = 1\nrobots = [8]\napf = [2]\nmax_activations = 0\n")
            .err()
            .unwrap();
        assert!(e.to_string().contains("max_activations"), "{e}");
        let e = sweep("replicates = 1\nrobots = [8]\nalgorithm = [\"nope\"]\n")
            .err()
            .unwrap();
        assert!(e.to_string().contains("nope"), "{e}");
    }
}
