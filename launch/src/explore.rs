//! `launch explore --all-starts`: every start of a small family explored on its own, on every
//! core, one flushed CSV row per start (resumable like `launch batch`), with the counterexample
//! of each violating start kept as a run log. The exploration itself is the `explore` crate's.

use crate::resumable::{open_resumable, ResumeError};
use explore::starts::Start;
use explore::{explore, ExploreReport, Options};
use scenario::results::{header_of, stable_identity};
use scenario::Scenario;
use serde::{Deserialize, Serialize};
use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::time::Instant;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum SweepError {
    #[error(transparent)]
    Resume(#[from] ResumeError),
    #[error("{path}: {message}")]
    Refused { path: PathBuf, message: String },
}

/// One start's row in the results file.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StartRow {
    /// The family's identity (`family_identity`): rows of another family are refused.
    pub family: String,
    /// The start's canonical placement, `x,y,input` per robot, `;`-separated.
    pub start: String,
    pub robots: usize,
    pub semantics: String,
    pub states: usize,
    pub transitions: u64,
    pub depth: u32,
    pub seconds: f64,
    pub complete: bool,
    pub violated: bool,
    /// The properties that fail, `;`-separated.
    pub failed: String,
    /// The counterexample's run log, if one was written.
    pub counterexample: String,
}

impl StartRow {
    fn new(family: &str, start: &Start, r: &ExploreReport, counterexample: String) -> StartRow {
        StartRow {
            family: family.into(),
            start: start.key.clone(),
            robots: r.robots,
            semantics: r.semantics.name().into(),
            states: r.states,
            transitions: r.transitions,
            depth: r.depth,
            seconds: r.seconds,
            complete: r.complete,
            violated: r.violated,
            failed: r
                .verdicts
                .iter()
                .filter(|v| !v.holds)
                .map(|v| v.property)
                .collect::<Vec<_>>()
                .join(";"),
            counterexample,
        }
    }
}

/// The header of an all-starts results file.
pub fn start_rows_header() -> String {
    header_of(&StartRow {
        family: String::new(),
        start: String::new(),
        robots: 0,
        semantics: String::new(),
        states: 0,
        transitions: 0,
        depth: 0,
        seconds: 0.0,
        complete: false,
        violated: false,
        failed: String::new(),
        counterexample: String::new(),
    })
}

/// What a family is: the template's algorithm, parameters, model and inputs, the box, and the
/// exploration's options. Two sweeps with one identity explore the same starts the same way.
pub fn family_identity(template: &Scenario, side: i64, opts: &Options) -> String {
    let mut inputs: Vec<u32> = template.inputs.iter().map(|i| i.0).collect();
    inputs.sort_unstable();
    let text = format!(
        "{}|{:?}|{:?}|{inputs:?}|{side}|{:?}|{}|{}|{}",
        template.algorithm,
        template.params,
        template.model,
        opts.semantics,
        opts.reduction,
        opts.box_limit,
        opts.max_states
    );
    stable_identity(&[text.as_bytes()])
}

pub struct SweepOptions {
    pub out: PathBuf,
    pub threads: usize,
    pub explore: Options,
    /// Where each violating start's counterexample is written (a folder, created if missing).
    pub counterexamples: Option<PathBuf>,
    pub stop: Arc<AtomicBool>,
    pub progress: bool,
}

/// Where a sweep stands, and its totals over the rows written now.
#[derive(Debug, Default, Serialize)]
pub struct SweepOutcome {
    pub starts: usize,
    pub explored_now: usize,
    pub from_before: usize,
    pub violated: usize,
    pub incomplete: usize,
    pub states: u64,
    pub transitions: u64,
    pub largest_states: usize,
    pub deepest: u32,
    pub wall_s: f64,
    pub states_per_s: f64,
    pub stopped: bool,
    pub errors: Vec<String>,
}

/// Explores every start not in `opts.out` yet, appending a row as each finishes.
pub fn run_all_starts(
    starts: &[Start],
    family: &str,
    opts: &SweepOptions,
) -> Result<SweepOutcome, SweepError> {
    let (done, mut appender) = open_resumable::<StartRow>(
        &opts.out,
        &start_rows_header(),
        "launch explore --all-starts",
    )?;
    if let Some((i, r)) = done.iter().enumerate().find(|(_, r)| r.family != family) {
        return Err(SweepError::Refused {
            path: opts.out.clone(),
            message: format!(
                "line {}: a row of another family ({}, this one is {family}); the file is left \
                 untouched: give another --out",
                i + 2,
                r.family
            ),
        });
    }
    if let Some(dir) = &opts.counterexamples {
        prepare_folder(dir)?;
    }
    let done: HashSet<String> = done.into_iter().map(|r| r.start).collect();
    let todo: Vec<&Start> = starts.iter().filter(|s| !done.contains(&s.key)).collect();
    let mut outcome = SweepOutcome {
        starts: starts.len(),
        from_before: starts.len() - todo.len(),
        ..SweepOutcome::default()
    };
    let bar = crate::batch::progress_bar(opts.progress, todo.len(), "starts");
    let began = Instant::now();
    let queue = Mutex::new(todo.into_iter());
    let (tx, rx) = mpsc::channel::<(&Start, Result<StartRow, String>)>();
    let mut result = Ok(());
    std::thread::scope(|scope| {
        for _ in 0..opts.threads.max(1) {
            let tx = tx.clone();
            let queue = &queue;
            scope.spawn(move || loop {
                if opts.stop.load(Ordering::Relaxed) {
                    return;
                }
                let next = queue.lock().ok().and_then(|mut q| q.next());
                let Some(start) = next else { return };
                if tx
                    .send((start, explore_start(start, family, opts)))
                    .is_err()
                {
                    return;
                }
            });
        }
        drop(tx);
        for (start, row) in rx {
            bar.inc(1);
            match row {
                Ok(row) if result.is_ok() => {
                    outcome.count(&row);
                    bar.set_message(format!(
                        "{} violated, last {} states",
                        outcome.violated, row.states
                    ));
                    result = appender.append(&row);
                }
                Ok(_) => {}
                Err(e) => outcome.errors.push(format!("start {}: {e}", start.key)),
            }
        }
    });
    result?;
    bar.finish_and_clear();
    outcome.wall_s = began.elapsed().as_secs_f64();
    outcome.states_per_s = outcome.states as f64 / outcome.wall_s.max(1e-9);
    outcome.stopped =
        outcome.from_before + outcome.explored_now + outcome.errors.len() < outcome.starts;
    Ok(outcome)
}

impl SweepOutcome {
    fn count(&mut self, row: &StartRow) {
        self.explored_now += 1;
        self.violated += row.violated as usize;
        self.incomplete += !row.complete as usize;
        self.states += row.states as u64;
        self.transitions += row.transitions;
        self.largest_states = self.largest_states.max(row.states);
        self.deepest = self.deepest.max(row.depth);
    }
}

fn explore_start(start: &Start, family: &str, opts: &SweepOptions) -> Result<StartRow, String> {
    let e = explore(&start.scenario, opts.explore.clone(), &mut |_, _| {})
        .map_err(|e| e.to_string())?;
    let mut written = String::new();
    if let (Some(dir), Some(log)) = (&opts.counterexamples, &e.counterexample) {
        let name = stable_identity(&[start.key.as_bytes()]);
        let path = dir.join(format!("{family}-{name}.robolog"));
        match model::runlog::write_new_run_log(&path, log) {
            Ok(()) => {}
            // The same start of the same family: the same counterexample, from an earlier run.
            Err(model::runlog::RunLogError::Write { cause, .. })
                if cause.kind() == std::io::ErrorKind::AlreadyExists => {}
            Err(e) => return Err(e.to_string()),
        }
        written = path.display().to_string();
    }
    Ok(StartRow::new(family, start, &e.report, written))
}

/// A folder for counterexamples: created if missing; an existing one must be a real folder.
fn prepare_folder(dir: &Path) -> Result<(), SweepError> {
    let refused = |message: String| SweepError::Refused {
        path: dir.to_path_buf(),
        message,
    };
    match std::fs::symlink_metadata(dir) {
        Ok(m) if m.is_dir() => Ok(()),
        Ok(_) => Err(refused(
            "exists and is not a folder (links are not followed)".into(),
        )),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            std::fs::create_dir(dir).map_err(|e| refused(format!("cannot create it: {e}")))
        }
        Err(e) => Err(refused(e.to_string())),
    }
}
