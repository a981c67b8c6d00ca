//! Batch experiments: a sweep file expands into parameter points × seeded replicates; each run
//! (in-process on every core, or multi-process one at a time) becomes one CSV row, appended as
//! it finishes, so that a stopped sweep resumes without redoing rows. Summaries per point.

use crate::bench::percentile;
use crate::generate::{generate, GenSpec};
use crate::inprocess::{run_in_process, SimOptions};
use crate::multiprocess::{run_multiprocess, RunOptions};
use crate::report::Report;
use crate::Scenario;
use scheduler::Policy;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::time::Duration;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum BatchError {
    #[error("cannot read {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("{path}: `{field}`: {message}")]
    Invalid {
        path: PathBuf,
        field: String,
        message: String,
    },
    #[error("{path}: {message}")]
    Results { path: PathBuf, message: String },
    #[error("writing {path}: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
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

/// A sweep file: every list is one axis; the sweep is their product times `replicates`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepFile {
    #[serde(default)]
    pub base_seed: u64,
    pub replicates: usize,
    pub robots: Vec<usize>,
    /// APF team sizes.
    pub apf: Vec<usize>,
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
    pub robots: usize,
    pub apf: usize,
    pub spread: i64,
    pub policy: String,
    pub runtime: String,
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
/// the replicate number. Policy and runtime are left out on purpose, so that every policy and
/// runtime of a sweep meets the same starts (paired comparisons).
pub fn replicate_seed(base: u64, robots: usize, apf: usize, spread: i64, replicate: usize) -> u64 {
    let mut x = base;
    for v in [robots as u64, apf as u64, spread as u64, replicate as u64] {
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

/// Results files larger than this are not read back (a million rows is far less).
pub const MAX_RESULTS_BYTES: u64 = 2 << 30;

impl Sweep {
    /// What makes two sweeps the same: every run's key and seed and the limits every run gets,
    /// as 16 hex digits (FNV-1a). Each row carries it, so rows of another sweep are never mixed
    /// in and a file of another sweep is never resumed.
    pub fn identity(&self) -> String {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        let mut eat = |bytes: &[u8]| {
            for &b in bytes {
                h ^= b as u64;
                h = h.wrapping_mul(0x0100_0000_01b3);
            }
        };
        for j in &self.jobs {
            eat(j.key.as_bytes());
            eat(&j.seed.to_le_bytes());
        }
        eat(&self.file.max_activations.unwrap_or(0).to_le_bytes());
        eat(&self.file.wall_limit_s.to_le_bytes());
        format!("{h:016x}")
    }
}

impl Sweep {
    pub fn from_path(path: &Path) -> Result<Sweep, BatchError> {
        let text = std::fs::read_to_string(path).map_err(|source| BatchError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let file: SweepFile = toml::from_str(&text).map_err(|e| BatchError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Sweep::new(file, path)
    }

    pub fn new(file: SweepFile, path: &Path) -> Result<Sweep, BatchError> {
        let invalid = |field: &str, message: String| BatchError::Invalid {
            path: path.to_path_buf(),
            field: field.into(),
            message,
        };
        if file.replicates == 0 {
            return Err(invalid("replicates", "expected at least 1".into()));
        }
        for (field, empty) in [
            ("robots", file.robots.is_empty()),
            ("apf", file.apf.is_empty()),
            ("spread", file.spread.is_empty()),
            ("policy", file.policy.is_empty()),
            ("runtime", file.runtime.is_empty()),
        ] {
            if empty {
                return Err(invalid(field, "expected a non-empty list".into()));
            }
        }
        if let Some(s) = file.spread.iter().find(|s| **s < 0) {
            return Err(invalid(
                "spread",
                format!("{s}: expected 0 (automatic) or a side > 0"),
            ));
        }
        let mut jobs = Vec::new();
        for &robots in &file.robots {
            for &apf in &file.apf {
                for &spread in &file.spread {
                    // Every start must be one the generator can make: say which point fails.
                    let probe = GenSpec {
                        spread,
                        ..GenSpec::new(robots, apf, 0)
                    };
                    if let Err(e) = generate(&probe) {
                        return Err(invalid(
                            "robots/apf/spread",
                            format!("robots = {robots}, apf = {apf}, spread = {spread}: {e}"),
                        ));
                    }
                    for &policy in &file.policy {
                        for &runtime in &file.runtime {
                            let point = Point {
                                robots,
                                apf,
                                spread,
                                policy: policy.name().to_string(),
                                runtime: runtime.name().into(),
                            };
                            for replicate in 0..file.replicates {
                                let seed =
                                    replicate_seed(file.base_seed, robots, apf, spread, replicate);
                                let key = format!(
                                    "n{robots}-apf{apf}-s{spread}-{}-{}-r{replicate}",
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
        Ok(Sweep { file, jobs })
    }
}

/// One CSV row: the run's parameters and every field of its report.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BatchRow {
    pub key: String,
    /// The sweep's identity (`Sweep::identity`).
    pub sweep: String,
    pub robots: usize,
    pub apf: usize,
    pub spread: i64,
    pub policy: String,
    pub runtime: String,
    pub replicate: usize,
    pub seed: u64,
    pub success: bool,
    pub outcome: String,
    pub reason: String,
    pub collisions: u64,
    pub max_multiplicity_points: usize,
    pub moves: u64,
    pub activations: u64,
    pub epochs: u64,
    pub move_lower_bound: u64,
    pub moves_over_bound: f64,
    pub irregular_decisions: u64,
    pub stale_landings: u64,
    /// `stage:moves` pairs, `;`-separated.
    pub moves_by_stage: String,
    pub gathering_x: Option<i64>,
    pub gathering_y: Option<i64>,
    /// `x,y,team` per robot by slot, `;`-separated.
    pub final_positions: String,
    pub wall_ms: f64,
}

impl BatchRow {
    pub fn new(sweep: &str, job: &Job, r: &Report) -> BatchRow {
        BatchRow {
            key: job.key.clone(),
            sweep: sweep.to_string(),
            robots: job.point.robots,
            apf: job.point.apf,
            spread: job.point.spread,
            policy: job.point.policy.clone(),
            runtime: job.point.runtime.clone(),
            replicate: job.replicate,
            seed: job.seed,
            success: r.success,
            outcome: r.outcome.to_string(),
            reason: r.reason.clone(),
            collisions: r.collisions,
            max_multiplicity_points: r.max_multiplicity_points,
            moves: r.moves,
            activations: r.activations,
            epochs: r.epochs,
            move_lower_bound: r.move_lower_bound,
            moves_over_bound: r.moves as f64 / r.move_lower_bound.max(1) as f64,
            irregular_decisions: r.irregular_decisions,
            stale_landings: r.stale_landings,
            moves_by_stage: r
                .moves_by_stage
                .iter()
                .map(|(s, n)| format!("{s}:{n}"))
                .collect::<Vec<_>>()
                .join(";"),
            gathering_x: r.gathering_vertex.map(|g| g[0]),
            gathering_y: r.gathering_vertex.map(|g| g[1]),
            final_positions: r
                .final_positions
                .iter()
                .map(|f| format!("{},{},{}", f.at[0], f.at[1], f.team))
                .collect::<Vec<_>>()
                .join(";"),
            wall_ms: r.wall_ms,
        }
    }

    pub fn point(&self) -> Point {
        Point {
            robots: self.robots,
            apf: self.apf,
            spread: self.spread,
            policy: self.policy.clone(),
            runtime: self.runtime.clone(),
        }
    }
}

/// The header line every results file starts with.
pub fn results_header() -> String {
    let mut w = csv::WriterBuilder::new().from_writer(Vec::new());
    // Serializing one row writes the header first; keep only that line.
    let probe = BatchRow {
        key: String::new(),
        sweep: String::new(),
        robots: 0,
        apf: 0,
        spread: 0,
        policy: String::new(),
        runtime: String::new(),
        replicate: 0,
        seed: 0,
        success: false,
        outcome: String::new(),
        reason: String::new(),
        collisions: 0,
        max_multiplicity_points: 0,
        moves: 0,
        activations: 0,
        epochs: 0,
        move_lower_bound: 0,
        moves_over_bound: 0.0,
        irregular_decisions: 0,
        stale_landings: 0,
        moves_by_stage: String::new(),
        gathering_x: None,
        gathering_y: None,
        final_positions: String::new(),
        wall_ms: 0.0,
    };
    let _ = w.serialize(&probe);
    let bytes = w.into_inner().unwrap_or_default();
    let text = String::from_utf8_lossy(&bytes);
    text.lines().next().unwrap_or_default().to_string()
}

/// Reads a results file: it must be a regular file that starts with the results header. A last
/// line cut short by a crash is reported as `torn_at` (the byte offset where the complete rows
/// end) rather than as an error.
pub fn read_rows(path: &Path) -> Result<(Vec<BatchRow>, Option<u64>), BatchError> {
    let results = |message: String| BatchError::Results {
        path: path.to_path_buf(),
        message,
    };
    let bytes = crate::input::read_regular_file(path, MAX_RESULTS_BYTES).map_err(|e| match e {
        crate::input::InputFileError::Io(source) => BatchError::Read {
            path: path.to_path_buf(),
            source,
        },
        other => results(other.to_string()),
    })?;
    let header = results_header();
    let first = bytes.split(|&b| b == b'\n').next().unwrap_or_default();
    let first = first.strip_suffix(b"\r").unwrap_or(first);
    if first != header.as_bytes() || bytes.len() <= header.len() {
        return Err(results(
            "this is not a results file of `launch batch` (its first line is not the results \
             header); it is left untouched: give another --out"
                .into(),
        ));
    }
    let complete = match bytes.iter().rposition(|&b| b == b'\n') {
        Some(i) => i + 1,
        None => 0,
    };
    let torn = (complete < bytes.len()).then_some(complete as u64);
    let mut reader = csv::Reader::from_reader(&bytes[..complete]);
    let mut rows = Vec::new();
    for (i, row) in reader.deserialize::<BatchRow>().enumerate() {
        let row = row.map_err(|e| {
            // Line 1 is the header.
            results(format!("line {}: not a batch result row: {e}", i + 2))
        })?;
        rows.push(row);
    }
    Ok((rows, torn))
}

/// Checks that an existing results file belongs to `sweep` before anything is appended to it.
fn check_resumable(path: &Path, sweep: &Sweep) -> Result<(Vec<BatchRow>, Option<u64>), BatchError> {
    let results = |message: String| BatchError::Results {
        path: path.to_path_buf(),
        message,
    };
    let (rows, torn) = read_rows(path)?;
    let id = sweep.identity();
    if let Some((i, r)) = rows.iter().enumerate().find(|(_, r)| r.sweep != id) {
        return Err(results(format!(
            "line {}: a row of another sweep ({}, this sweep is {id}); the file is left \
             untouched: give another --out",
            i + 2,
            r.sweep
        )));
    }
    Ok((rows, torn))
}

/// Where a batch stands: rows written this time, rows found from before, and whether it was
/// stopped before the end.
pub struct BatchOutcome {
    pub written: usize,
    pub resumed: usize,
    pub total: usize,
    pub stopped: bool,
    pub failures: Vec<String>,
}

pub struct BatchOptions {
    pub out: PathBuf,
    pub jobs: usize,
    pub bin_dir: PathBuf,
    /// Set to stop: no new run starts; finished ones are kept.
    pub stop: Arc<AtomicBool>,
    pub progress: bool,
}

fn scenario_of(job: &Job, file: &SweepFile) -> anyhow::Result<Scenario> {
    let spec = GenSpec {
        spread: job.point.spread,
        policy: job.policy,
        ..GenSpec::new(job.point.robots, job.point.apf, job.seed)
    };
    let mut scn = generate(&spec)?;
    scn.max_activations = file.max_activations;
    Ok(scn)
}

fn run_job(
    job: &Job,
    sweep: &str,
    file: &SweepFile,
    opts: &BatchOptions,
) -> anyhow::Result<BatchRow> {
    let scn = scenario_of(job, file)?;
    let report = match job.runtime {
        Runtime::InProcess => run_in_process(&scn, &SimOptions::default())?.report,
        Runtime::MultiProcess => {
            let run = RunOptions {
                bin_dir: opts.bin_dir.clone(),
                look_delay: scn.look_delay,
                land_delay: scn.land_delay,
                wall_limit: Duration::from_secs(file.wall_limit_s),
                stall: Duration::from_secs(3),
                transport: messages::Transport::Iceoryx2,
                trace_cycles: false,
                watch: false,
                progress: false,
                agent_nice: crate::multiprocess::DEFAULT_AGENT_NICE,
            };
            let rt = tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()?;
            rt.block_on(run_multiprocess(&scn, &run))?.report
        }
    };
    Ok(BatchRow::new(sweep, job, &report))
}

/// Runs every job of `sweep` whose row is not in `opts.out` yet, appending rows as they finish.
pub fn run_batch(sweep: &Sweep, opts: &BatchOptions) -> Result<BatchOutcome, BatchError> {
    let out = &opts.out;
    let identity = sweep.identity();
    let identity = identity.as_str();
    let write_err = |source| BatchError::Write {
        path: out.clone(),
        source,
    };
    let existing = match std::fs::symlink_metadata(out) {
        Ok(m) if m.is_file() && m.len() == 0 => false,
        Ok(_) => true,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => false,
        Err(source) => {
            return Err(BatchError::Read {
                path: out.clone(),
                source,
            })
        }
    };
    let (done, torn) = if existing {
        check_resumable(out, sweep)?
    } else {
        (Vec::new(), None)
    };
    if let Some(at) = torn {
        // A row cut short by a crash: drop it (it will be run again).
        let f = std::fs::OpenOptions::new()
            .write(true)
            .open(out)
            .map_err(write_err)?;
        f.set_len(at).map_err(write_err)?;
    }
    let done_keys: HashSet<String> = done.iter().map(|r| r.key.clone()).collect();
    let fresh = !existing;
    let file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(out)
        .map_err(write_err)?;
    let mut writer = csv::WriterBuilder::new()
        .has_headers(fresh)
        .from_writer(file);
    let todo: Vec<&Job> = sweep
        .jobs
        .iter()
        .filter(|j| !done_keys.contains(&j.key))
        .collect();
    let bar = if opts.progress {
        indicatif::ProgressBar::new(todo.len() as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:30}] {pos}/{len} runs, eta {eta} {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    let mut outcome = BatchOutcome {
        written: 0,
        resumed: done_keys.len(),
        total: sweep.jobs.len(),
        stopped: false,
        failures: Vec::new(),
    };
    let mut record = |result: (String, anyhow::Result<BatchRow>),
                      outcome: &mut BatchOutcome|
     -> Result<(), BatchError> {
        match result {
            (_, Ok(row)) => {
                // One row at a time, flushed: a crash loses at most the row being written.
                writer
                    .serialize(&row)
                    .map_err(|e| write_err(std::io::Error::other(e)))?;
                writer.flush().map_err(write_err)?;
                bar.set_message(format!("last: {} {}", row.key, row.outcome));
                outcome.written += 1;
            }
            (key, Err(e)) => {
                tracing::warn!(key, "run failed: {e:#}");
                outcome.failures.push(format!("{key}: {e:#}"));
            }
        }
        bar.inc(1);
        Ok(())
    };
    // In-process runs on every core: workers take jobs from a shared queue.
    let in_process: Vec<&Job> = todo
        .iter()
        .copied()
        .filter(|j| j.runtime == Runtime::InProcess)
        .collect();
    let queue = Mutex::new(in_process.into_iter());
    let (tx, rx) = mpsc::channel::<(String, anyhow::Result<BatchRow>)>();
    let mut result = Ok(());
    std::thread::scope(|scope| {
        for _ in 0..opts.jobs.max(1) {
            let tx = tx.clone();
            let queue = &queue;
            scope.spawn(move || loop {
                if opts.stop.load(Ordering::Relaxed) {
                    return;
                }
                let next = queue.lock().ok().and_then(|mut q| q.next());
                let Some(job) = next else { return };
                let r = run_job(job, identity, &sweep.file, opts);
                if tx.send((job.key.clone(), r)).is_err() {
                    return;
                }
            });
        }
        drop(tx);
        for r in rx {
            if result.is_ok() {
                result = record(r, &mut outcome);
            }
        }
    });
    result?;
    // Multi-process runs one at a time: each already uses every core.
    for job in todo.iter().filter(|j| j.runtime == Runtime::MultiProcess) {
        if opts.stop.load(Ordering::Relaxed) {
            break;
        }
        let r = run_job(job, identity, &sweep.file, opts);
        // An interrupted run is not a result: leave it for the resumed sweep. (The run's own
        // supervisor takes SIGINT while it runs, and says so.)
        let interrupted = r
            .as_ref()
            .is_err_and(|e| format!("{e:#}").contains("interrupted (SIGINT or SIGTERM)"));
        if interrupted || opts.stop.load(Ordering::Relaxed) {
            opts.stop.store(true, Ordering::Relaxed);
            break;
        }
        record((job.key.clone(), r), &mut outcome)?;
    }
    bar.finish_and_clear();
    outcome.stopped = outcome.resumed + outcome.written + outcome.failures.len() < outcome.total;
    Ok(outcome)
}

/// Summary of one parameter point over its replicates.
#[derive(Clone, Debug, Serialize)]
pub struct PointSummary {
    pub point: Point,
    pub runs: usize,
    pub success_rate: f64,
    pub runs_with_collisions: usize,
    pub collisions: u64,
    pub moves_median: f64,
    pub moves_p90: f64,
    pub moves_over_bound_median: f64,
    pub epochs_median: f64,
    pub wall_ms_median: f64,
}

pub fn summarize(rows: &[BatchRow]) -> Vec<PointSummary> {
    let mut by_point: BTreeMap<Point, Vec<&BatchRow>> = BTreeMap::new();
    for r in rows {
        by_point.entry(r.point()).or_default().push(r);
    }
    by_point
        .into_iter()
        .map(|(point, rs)| {
            let col = |f: &dyn Fn(&BatchRow) -> f64| rs.iter().map(|r| f(r)).collect::<Vec<f64>>();
            PointSummary {
                runs: rs.len(),
                success_rate: rs.iter().filter(|r| r.success).count() as f64 / rs.len() as f64,
                runs_with_collisions: rs.iter().filter(|r| r.collisions > 0).count(),
                collisions: rs.iter().map(|r| r.collisions).sum(),
                moves_median: percentile(&mut col(&|r| r.moves as f64), 0.5),
                moves_p90: percentile(&mut col(&|r| r.moves as f64), 0.9),
                moves_over_bound_median: percentile(&mut col(&|r| r.moves_over_bound), 0.5),
                epochs_median: percentile(&mut col(&|r| r.epochs as f64), 0.5),
                wall_ms_median: percentile(&mut col(&|r| r.wall_ms), 0.5),
                point,
            }
        })
        .collect()
}

pub fn summary_table(s: &[PointSummary]) -> String {
    let mut out = format!(
        "{:>6} {:>4} {:>6} {:<18} {:<13} {:>5} {:>8} {:>10} {:>9} {:>9} {:>10} {:>8} {:>9}\n",
        "robots",
        "apf",
        "spread",
        "policy",
        "runtime",
        "runs",
        "success",
        "collided",
        "moves p50",
        "moves p90",
        "moves/LB",
        "epochs",
        "wall ms"
    );
    for p in s {
        out.push_str(&format!(
            "{:>6} {:>4} {:>6} {:<18} {:<13} {:>5} {:>7.0}% {:>10} {:>9.0} {:>9.0} {:>10.2} {:>8.0} {:>9.1}\n",
            p.point.robots,
            p.point.apf,
            p.point.spread,
            p.point.policy,
            p.point.runtime,
            p.runs,
            p.success_rate * 100.0,
            p.runs_with_collisions,
            p.moves_median,
            p.moves_p90,
            p.moves_over_bound_median,
            p.epochs_median,
            p.wall_ms_median
        ));
    }
    out
}

/// Rows of `path` as written so far, for `summarize` after a run.
pub fn rows_of(path: &Path) -> Result<Vec<BatchRow>, BatchError> {
    Ok(read_rows(path)?.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sweep(text: &str) -> Result<Sweep, BatchError> {
        let file: SweepFile = toml::from_str(text).map_err(|e| BatchError::Parse {
            path: "t.toml".into(),
            message: e.to_string(),
        })?;
        Sweep::new(file, Path::new("t.toml"))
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
        let e = sweep("replicates = 1\nrobots = [8]\napf = [2]\ncolour = 1\n")
            .err()
            .unwrap();
        assert!(e.to_string().contains("colour"), "{e}");
        let e = sweep("replicates = 1\nrobots = [8]\napf = [2]\npolicy = [\"fair\"]\n")
            .err()
            .unwrap();
        assert!(e.to_string().contains("fair"), "{e}");
    }
}
