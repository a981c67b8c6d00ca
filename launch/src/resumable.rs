//! Results files that grow by one flushed CSV row at a time and resume after a stop or a crash:
//! the rows found, the torn last line dropped, then appending. Owns the opening and appending;
//! what a row holds and whether the rows found belong to this sweep is the caller's.

use serde::de::DeserializeOwned;
use serde::Serialize;
use std::fs::File;
use std::path::{Path, PathBuf};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum ResumeError {
    #[error(transparent)]
    Results(#[from] scenario::results::ResultsError),
    #[error("writing {path}: {cause}")]
    Write {
        path: PathBuf,
        cause: std::io::Error,
    },
}

/// Appends rows to a results file, flushing each: a crash loses at most the row being written.
pub struct Appender {
    path: PathBuf,
    writer: csv::Writer<File>,
}

impl Appender {
    pub fn append<T: Serialize>(&mut self, row: &T) -> Result<(), ResumeError> {
        let path = self.path.clone();
        let err = |cause| ResumeError::Write { path, cause };
        match self.writer.serialize(row) {
            Ok(()) => self.writer.flush().map_err(err),
            Err(e) => Err(err(std::io::Error::other(e))),
        }
    }
}

/// Opens `out` for appending rows of `header` (written by the command `what`): the complete rows
/// already there (a file that is not such a results file is refused and left untouched), with a
/// torn last line cut off. A missing or empty file starts with the header.
pub fn open_resumable<T: DeserializeOwned>(
    out: &Path,
    header: &str,
    what: &str,
) -> Result<(Vec<T>, Appender), ResumeError> {
    let write_err = |cause| ResumeError::Write {
        path: out.to_path_buf(),
        cause,
    };
    let existing = match std::fs::symlink_metadata(out) {
        Ok(m) if m.is_file() && m.len() == 0 => false,
        Ok(_) => true,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => false,
        Err(cause) => return Err(write_err(cause)),
    };
    let (rows, torn) = if existing {
        scenario::results::read_csv(out, header, what)?
    } else {
        (Vec::new(), None)
    };
    if let Some(at) = torn {
        // A row cut short by a crash: drop it (its work is done again).
        let f = std::fs::OpenOptions::new()
            .write(true)
            .open(out)
            .map_err(write_err)?;
        f.set_len(at).map_err(write_err)?;
    }
    let file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(out)
        .map_err(write_err)?;
    let writer = csv::WriterBuilder::new()
        .has_headers(!existing)
        .from_writer(file);
    Ok((
        rows,
        Appender {
            path: out.to_path_buf(),
            writer,
        },
    ))
}
