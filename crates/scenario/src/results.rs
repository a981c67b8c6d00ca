//! The results file of `launch batch`: one CSV row per run with the run's parameters and every
//! field of its report, under a fixed header; reading it back (to resume, summarise and plot)
//! checks the header and reports a torn last line. Owns the format; it runs nothing.

use crate::sweep::{Job, Point};
use model::Report;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Results files larger than this are not read back (a million rows is far less).
pub const MAX_RESULTS_BYTES: u64 = 2 << 30;
/// A results line longer than this is refused before it is parsed (a row is a few hundred
/// bytes; a start of thousands of robots a few tens of KiB).
pub const MAX_RESULTS_LINE_BYTES: usize = 1 << 20;

#[derive(Debug, Error)]
pub enum ResultsError {
    #[error("cannot read {path}: {cause}")]
    Read { path: PathBuf, cause: String },
    #[error("{path}: {message}")]
    Format { path: PathBuf, message: String },
}

/// One CSV row: the run's parameters and every field of its report.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BatchRow {
    pub key: String,
    /// The sweep's identity (`Sweep::identity`).
    pub sweep: String,
    pub algorithm: String,
    pub robots: usize,
    /// The generator axes, `apf=2;pattern_box=3`.
    pub axes: String,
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
    pub move_lower_bound: Option<u64>,
    pub moves_over_bound: Option<f64>,
    pub irregular_decisions: u64,
    pub stale_landings: u64,
    /// `label:moves` pairs, `;`-separated.
    pub moves_by_label: String,
    /// `name=x,y` pairs, `;`-separated.
    pub landmarks: String,
    /// `x,y,role` per robot by slot, `;`-separated.
    pub final_positions: String,
    pub wall_ms: f64,
}

impl BatchRow {
    pub fn new(sweep: &str, job: &Job, r: &Report) -> BatchRow {
        BatchRow {
            key: job.key.clone(),
            sweep: sweep.to_string(),
            algorithm: job.point.algorithm.clone(),
            robots: job.point.robots,
            axes: job.point.axes_text(),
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
            moves_over_bound: r.move_lower_bound.map(|b| r.moves as f64 / b.max(1) as f64),
            irregular_decisions: r.irregular_decisions,
            stale_landings: r.stale_landings,
            moves_by_label: r
                .moves_by_label
                .iter()
                .map(|(s, n)| format!("{s}:{n}"))
                .collect::<Vec<_>>()
                .join(";"),
            landmarks: r
                .landmarks
                .iter()
                .map(|(s, p)| format!("{s}={},{}", p[0], p[1]))
                .collect::<Vec<_>>()
                .join(";"),
            final_positions: r
                .final_positions
                .iter()
                .map(|f| format!("{},{},{}", f.at[0], f.at[1], f.role))
                .collect::<Vec<_>>()
                .join(";"),
            wall_ms: r.wall_ms,
        }
    }

    pub fn point(&self) -> Point {
        Point {
            algorithm: self.algorithm.clone(),
            robots: self.robots,
            axes: self
                .axes
                .split(';')
                .filter_map(|kv| {
                    let (k, v) = kv.split_once('=')?;
                    Some((k.to_string(), v.parse().ok()?))
                })
                .collect::<BTreeMap<String, i64>>(),
            spread: self.spread,
            policy: self.policy.clone(),
            runtime: self.runtime.clone(),
        }
    }
}

/// The header line every results file starts with.
pub fn results_header() -> String {
    let probe = BatchRow {
        key: String::new(),
        sweep: String::new(),
        algorithm: String::new(),
        robots: 0,
        axes: String::new(),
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
        move_lower_bound: None,
        moves_over_bound: None,
        irregular_decisions: 0,
        stale_landings: 0,
        moves_by_label: String::new(),
        landmarks: String::new(),
        final_positions: String::new(),
        wall_ms: 0.0,
    };
    header_of(&probe)
}

/// The CSV header line of rows of type `T` (serialising one row writes the header first; only
/// that line is kept).
pub fn header_of<T: Serialize>(probe: &T) -> String {
    let mut w = csv::WriterBuilder::new().from_writer(Vec::new());
    let _ = w.serialize(probe);
    let bytes = w.into_inner().unwrap_or_default();
    let text = String::from_utf8_lossy(&bytes);
    text.lines().next().unwrap_or_default().to_string()
}

/// Reads a results file: it must be a regular file that starts with the results header. A last
/// line cut short by a crash is reported as `torn_at` (the byte offset where the complete rows
/// end) rather than as an error.
pub fn read_rows(path: &Path) -> Result<(Vec<BatchRow>, Option<u64>), ResultsError> {
    read_csv(path, &results_header(), "launch batch")
}

/// `read_rows` on bytes already read.
pub fn parse_rows(bytes: &[u8]) -> Result<(Vec<BatchRow>, Option<u64>), String> {
    parse_csv(bytes, &results_header(), "launch batch")
}

/// Reads a CSV file of rows `T` written by the command `what` under `header` (see `parse_csv`).
pub fn read_csv<T: DeserializeOwned>(
    path: &Path,
    header: &str,
    what: &str,
) -> Result<(Vec<T>, Option<u64>), ResultsError> {
    let format = |message: String| ResultsError::Format {
        path: path.to_path_buf(),
        message,
    };
    let bytes =
        model::input_file::read_regular_file(path, MAX_RESULTS_BYTES).map_err(|e| match e {
            model::input_file::InputFileError::Io(io) => ResultsError::Read {
                path: path.to_path_buf(),
                cause: io.to_string(),
            },
            other => format(other.to_string()),
        })?;
    parse_csv(&bytes, header, what).map_err(format)
}

/// Parses CSV rows `T` that must start with `header`; a last line without its newline (a row
/// cut short by a crash) is not parsed and its offset is returned.
pub fn parse_csv<T: DeserializeOwned>(
    bytes: &[u8],
    header: &str,
    what: &str,
) -> Result<(Vec<T>, Option<u64>), String> {
    let first = bytes.split(|&b| b == b'\n').next().unwrap_or_default();
    let first = first.strip_suffix(b"\r").unwrap_or(first);
    if first != header.as_bytes() || bytes.len() <= header.len() {
        return Err(format!(
            "this is not a results file of `{what}` (its first line is not the results \
             header); it is left untouched: give another --out"
        ));
    }
    let complete = match bytes.iter().rposition(|&b| b == b'\n') {
        Some(i) => i + 1,
        None => 0,
    };
    let torn = (complete < bytes.len()).then_some(complete as u64);
    if let Some((i, len)) = bytes
        .split(|&b| b == b'\n')
        .map(<[u8]>::len)
        .enumerate()
        .find(|&(_, len)| len > MAX_RESULTS_LINE_BYTES)
    {
        return Err(format!(
            "line {}: {len} bytes, longer than the {MAX_RESULTS_LINE_BYTES} a results row may have",
            i + 1
        ));
    }
    let mut reader = csv::Reader::from_reader(&bytes[..complete]);
    let mut rows = Vec::new();
    for (i, row) in reader.deserialize::<T>().enumerate() {
        // Line 1 is the header.
        let row = row.map_err(|e| format!("line {}: not a row of `{what}`: {e}", i + 2))?;
        rows.push(row);
    }
    Ok((rows, torn))
}

/// A stable 64-bit identity (FNV-1a) of byte chunks, as 16 hex digits: results files name the
/// sweep or family their rows belong to, so that a resume never mixes two.
pub fn stable_identity(chunks: &[&[u8]]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for chunk in chunks {
        for &b in *chunk {
            h ^= b as u64;
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    format!("{h:016x}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_longer_than_a_row_may_be_is_refused_by_its_number_before_parsing() {
        let mut bytes = format!("{}\n", results_header()).into_bytes();
        bytes.extend(std::iter::repeat_n(b'x', MAX_RESULTS_LINE_BYTES + 1));
        bytes.push(b'\n');
        let e = parse_rows(&bytes).unwrap_err();
        assert!(e.starts_with("line 2:") && e.contains("longer"), "{e}");
    }
}
