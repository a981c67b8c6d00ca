//! Run-log files: a run's scenario and journal (bincode 2 after an 8-byte magic), written to a
//! temporary name and renamed so that a crash never leaves half a log under the final name.

use crate::inprocess::RunLog;
use std::path::{Path, PathBuf};
use thiserror::Error;

const RUN_LOG_MAGIC: &[u8; 8] = b"ROBOLOG1";

#[derive(Debug, Error)]
pub enum RunLogError {
    #[error("cannot write run log {path}: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot read run log {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{0} is not a run log (bad magic)")]
    NotARunLog(PathBuf),
    #[error("{path} is a damaged run log: {message}")]
    Damaged { path: PathBuf, message: String },
    #[error("cannot encode the run log: {0}")]
    Encode(String),
}

pub fn write_run_log(path: &Path, log: &RunLog) -> Result<(), RunLogError> {
    let body = bincode::serde::encode_to_vec(log, bincode::config::standard())
        .map_err(|e| RunLogError::Encode(e.to_string()))?;
    let tmp = path.with_extension("partial");
    let mut bytes = RUN_LOG_MAGIC.to_vec();
    bytes.extend_from_slice(&body);
    let write = |p: &Path, r: std::io::Result<()>| {
        r.map_err(|source| RunLogError::Write {
            path: p.to_path_buf(),
            source,
        })
    };
    write(&tmp, std::fs::write(&tmp, &bytes))?;
    write(path, std::fs::rename(&tmp, path))
}

pub fn read_run_log(path: &Path) -> Result<RunLog, RunLogError> {
    let bytes = std::fs::read(path).map_err(|source| RunLogError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let body = bytes
        .strip_prefix(RUN_LOG_MAGIC.as_slice())
        .ok_or_else(|| RunLogError::NotARunLog(path.to_path_buf()))?;
    let (log, _) =
        bincode::serde::decode_from_slice(body, bincode::config::standard()).map_err(|e| {
            RunLogError::Damaged {
                path: path.to_path_buf(),
                message: e.to_string(),
            }
        })?;
    Ok(log)
}
