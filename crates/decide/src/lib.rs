//! A robot program as a decision service: the launcher starts it with `--decide` and asks it,
//! over its standard input and output, for the decisions of batches of Looks (the protocol of
//! `docs/wire-abi.md`, "Decision service"); a `Robogram` that asks it, memoised by the Look's
//! bytes, so that every in-process tool runs a program in any language. Owns the protocol and
//! the child process; knows no algorithm and no tool.

mod robogram;
mod service;
pub mod wire;

pub use robogram::{describe_look, ServiceCounts, ServiceRobogram, VERIFY_EVERY};
pub use service::{DecisionService, ServiceError, BATCH_DEADLINE, DECIDE_FLAG};

use std::sync::{Arc, Mutex, PoisonError};

/// The most programs kept running for reuse at once (`shared`); the oldest goes first.
pub const MAX_SHARED_SERVICES: usize = 8;

type Shared = Vec<((Vec<String>, String), Arc<ServiceRobogram>)>;

/// The programs started by `shared`, kept for the next ask of the same program and setup (a
/// sweep prepares every start anew; a Python program takes a tenth of a second to start).
static SHARED: Mutex<Shared> = Mutex::new(Vec::new());

/// The running decision service of `command` with this setup, started if there is none: one
/// program and one cache of its answers for every start and thread of a tool.
pub fn shared(command: &[String], setup_json: &str) -> Result<Arc<ServiceRobogram>, ServiceError> {
    let key = (command.to_vec(), setup_json.to_string());
    let mut all = SHARED.lock().unwrap_or_else(PoisonError::into_inner);
    if let Some((_, s)) = all.iter().find(|(k, s)| *k == key && s.failure().is_none()) {
        return Ok(s.clone());
    }
    let service = Arc::new(ServiceRobogram::new(DecisionService::start(
        command, setup_json,
    )?));
    if all.len() >= MAX_SHARED_SERVICES {
        all.remove(0);
    }
    all.push((key, service.clone()));
    Ok(service)
}

/// Ends every program `shared` started (a tool calls it before it exits, so that none
/// outlives it; those still in use end when their last user lets go).
pub fn stop_shared() {
    let all = std::mem::take(&mut *SHARED.lock().unwrap_or_else(PoisonError::into_inner));
    for (_, s) in &all {
        s.stop();
    }
}

/// The first failure of any decision service of this process (`first_failure`).
static FIRST_FAILURE: Mutex<Option<String>> = Mutex::new(None);

fn note_failure(e: &ServiceError) {
    let mut first = FIRST_FAILURE.lock().unwrap_or_else(PoisonError::into_inner);
    first.get_or_insert_with(|| e.to_string());
}

/// The first failure of a decision service in this process, if one failed: whatever a tool
/// made of its decisions is void, and it exits 1 with this message.
pub fn first_failure() -> Option<String> {
    FIRST_FAILURE
        .lock()
        .unwrap_or_else(PoisonError::into_inner)
        .clone()
}
