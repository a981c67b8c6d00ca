//! Run-log files: a run's scenario (as its TOML text, so that a log is validated exactly like a
//! scenario file) and journal, bincode 2 after an 8-byte magic, decoded with size limits and
//! written to a temporary name and renamed so that a crash never leaves half a log. Logs of the
//! first format (`ROBOLOG1`, two-team only) are still read.

use crate::input_file::{read_regular_file, InputFileError};
use crate::journal::ScheduleEvent;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use thiserror::Error;

const RUN_LOG_MAGIC: &[u8; 8] = b"ROBOLOG2";
const LEGACY_MAGIC: &[u8; 8] = b"ROBOLOG1";
/// Run logs larger than this are not read (hundreds of millions of events).
pub const MAX_RUN_LOG_BYTES: u64 = 1 << 30;

/// A run's schedule log with the scenario it ran.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunLog {
    /// The scenario file's text (`[algorithm]`, `[model]`, robots, faults...).
    pub scenario: String,
    /// "in-process", "multi-process" or "explore".
    pub runtime: String,
    pub events: Vec<ScheduleEvent>,
}

#[derive(Debug, Error)]
pub enum RunLogError {
    #[error("cannot write run log {path}: {cause}")]
    Write {
        path: PathBuf,
        cause: std::io::Error,
    },
    #[error("cannot read run log {path}: {cause}")]
    Read { path: PathBuf, cause: String },
    #[error("{0} is not a run log (bad magic)")]
    NotARunLog(PathBuf),
    #[error("{path} is a damaged run log: {message}")]
    Damaged { path: PathBuf, message: String },
    #[error("cannot encode the run log: {0}")]
    Encode(String),
}

pub fn write_run_log(path: &Path, log: &RunLog) -> Result<(), RunLogError> {
    crate::input_file::write_atomically(path, &encode_run_log(log)?).map_err(|cause| {
        RunLogError::Write {
            path: path.to_path_buf(),
            cause,
        }
    })
}

/// `write_run_log` to a name that must not exist yet (it is never replaced).
pub fn write_new_run_log(path: &Path, log: &RunLog) -> Result<(), RunLogError> {
    crate::input_file::write_new_atomically(path, &encode_run_log(log)?).map_err(|cause| {
        RunLogError::Write {
            path: path.to_path_buf(),
            cause,
        }
    })
}

/// The file's bytes: the magic, then the log in bincode.
pub fn encode_run_log(log: &RunLog) -> Result<Vec<u8>, RunLogError> {
    let body = bincode::serde::encode_to_vec(log, bincode::config::standard())
        .map_err(|e| RunLogError::Encode(e.to_string()))?;
    let mut bytes = RUN_LOG_MAGIC.to_vec();
    bytes.extend_from_slice(&body);
    Ok(bytes)
}

/// Decodes with a limit on what the decoder may allocate: a few dozen times the input's size
/// (a real log's events take more room in memory than on disk), so that a forged length prefix
/// is an error and never an allocation of exabytes.
pub fn decode_bounded<T: serde::de::DeserializeOwned>(body: &[u8]) -> Result<T, String> {
    fn go<T: serde::de::DeserializeOwned, const L: usize>(body: &[u8]) -> Result<T, String> {
        let config = bincode::config::standard().with_limit::<L>();
        match bincode::serde::decode_from_slice::<T, _>(body, config) {
            Ok((v, used)) if used == body.len() => Ok(v),
            Ok((_, used)) => Err(format!("{} bytes after the end", body.len() - used)),
            Err(e) => Err(e.to_string()),
        }
    }
    match body.len() {
        n if n <= 1 << 20 => go::<T, { 64 << 20 }>(body),
        n if n <= 32 << 20 => go::<T, { 2 << 30 }>(body),
        _ => go::<T, { 64 << 30 }>(body),
    }
}

pub fn read_run_log(path: &Path) -> Result<RunLog, RunLogError> {
    let bytes = read_regular_file(path, MAX_RUN_LOG_BYTES).map_err(|e| RunLogError::Read {
        path: path.to_path_buf(),
        cause: match e {
            InputFileError::Io(io) => io.to_string(),
            other => other.to_string(),
        },
    })?;
    let damaged = |message: String| RunLogError::Damaged {
        path: path.to_path_buf(),
        message,
    };
    if let Some(body) = bytes.strip_prefix(RUN_LOG_MAGIC.as_slice()) {
        return decode_bounded(body).map_err(damaged);
    }
    if let Some(body) = bytes.strip_prefix(LEGACY_MAGIC.as_slice()) {
        let old: crate::legacy::RunLogV1 = decode_bounded(body).map_err(damaged)?;
        return old.upgrade().map_err(damaged);
    }
    Err(RunLogError::NotARunLog(path.to_path_buf()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_and_refuses_a_forged_length() {
        let path = std::env::temp_dir().join(format!("runlog-test-{}", std::process::id()));
        let log = RunLog {
            scenario: "seed = 1\n".into(),
            runtime: "in-process".into(),
            events: vec![ScheduleEvent::Drop {
                cycle: crate::Cycle { robot: 0, seq: 1 },
            }],
        };
        write_run_log(&path, &log).unwrap();
        assert_eq!(read_run_log(&path).unwrap(), log);
        // A length prefix of 2^63 events: an error, not an allocation.
        let mut bytes = RUN_LOG_MAGIC.to_vec();
        bytes.extend_from_slice(&[0x09, b's', b'e', b'e', b'd', b' ', b'=', b' ', b'1', b'\n']);
        bytes.extend_from_slice(&[0x01, b'x']);
        bytes.push(0xfd);
        bytes.extend_from_slice(&(1u64 << 63).to_le_bytes());
        std::fs::write(&path, &bytes).unwrap();
        assert!(matches!(
            read_run_log(&path),
            Err(RunLogError::Damaged { .. })
        ));
        std::fs::write(&path, b"ROBOLOG9").unwrap();
        assert!(matches!(
            read_run_log(&path),
            Err(RunLogError::NotARunLog(_))
        ));
        let _ = std::fs::remove_file(&path);
    }
}
