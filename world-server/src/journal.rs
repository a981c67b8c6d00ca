//! The run's journal: every Look the world received and every landing it applied, in order,
//! as append-only records (length, CRC-32, bincode 2), written before a change is published.
//! It is the schedule log a replay follows; it must not decide anything.

use crate::Slot;
use grid::{Move, Point};
use serde::{Deserialize, Serialize};
use std::fs::File;
use std::io::{BufWriter, Read, Write};
use std::path::Path;

/// Identifies one Look-Compute-Move cycle across processes: (robot slot, its n-th activation).
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Cycle {
    pub robot: Slot,
    pub seq: u64,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum ScheduleEvent {
    /// The robot Looked at world version `version` in private frame `frame` (an `Iso` index) and
    /// computed `world_move` (recorded so that a replay can check it computes the same).
    Look {
        cycle: Cycle,
        frame: u8,
        version: u64,
        world_move: Move,
    },
    /// These cycles' moves landed together (one cycle under ASYNC, a round under F/SSYNC),
    /// producing world version `version_after` whose positions have fingerprint `fingerprint`.
    Land {
        cycles: Vec<Cycle>,
        version_after: u64,
        fingerprint: u64,
    },
    /// A cycle's move was lost (fault injection): it ended as a null move.
    Drop { cycle: Cycle },
    /// A transient fault put these robots on these vertices, producing `version_after`.
    Teleport {
        robots: Vec<(Slot, Point)>,
        version_after: u64,
        fingerprint: u64,
    },
}

/// Appends records to a journal file. Each record: u32 length (LE), u32 CRC-32 of the body,
/// then the bincode body. A crash can tear only the last record, which readers drop.
pub struct JournalWriter {
    out: BufWriter<File>,
}

impl JournalWriter {
    /// Opens `path` for appending (creating it), after cutting off a torn tail if there is one.
    pub fn open(path: &Path) -> std::io::Result<JournalWriter> {
        let valid = match read_journal(path) {
            Ok(j) => j.valid_bytes,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => 0,
            Err(e) => return Err(e),
        };
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(path)?;
        file.set_len(valid)?;
        let mut out = BufWriter::new(file);
        std::io::Seek::seek(out.get_mut(), std::io::SeekFrom::Start(valid))?;
        Ok(JournalWriter { out })
    }

    pub fn append(&mut self, event: &ScheduleEvent) -> std::io::Result<()> {
        let body = bincode::serde::encode_to_vec(event, bincode::config::standard())
            .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidData, e.to_string()))?;
        self.out.write_all(&(body.len() as u32).to_le_bytes())?;
        self.out.write_all(&crc32fast::hash(&body).to_le_bytes())?;
        self.out.write_all(&body)
    }

    /// Hands buffered records to the kernel: after this a crash of the process loses nothing.
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }
}

/// A journal as read back.
#[derive(Debug, Default)]
pub struct Journal {
    pub events: Vec<ScheduleEvent>,
    /// Bytes of whole, checksummed records.
    pub valid_bytes: u64,
    /// A torn or corrupt record ended the file (and was dropped).
    pub torn_tail: bool,
}

pub fn read_journal(path: &Path) -> std::io::Result<Journal> {
    let mut bytes = Vec::new();
    File::open(path)?.read_to_end(&mut bytes)?;
    let mut j = Journal::default();
    let mut at = 0usize;
    while at < bytes.len() {
        let Some(head) = bytes.get(at..at + 8) else {
            j.torn_tail = true;
            break;
        };
        let len = u32::from_le_bytes([head[0], head[1], head[2], head[3]]) as usize;
        let crc = u32::from_le_bytes([head[4], head[5], head[6], head[7]]);
        let Some(body) = bytes.get(at + 8..at + 8 + len) else {
            j.torn_tail = true;
            break;
        };
        if crc32fast::hash(body) != crc {
            j.torn_tail = true;
            break;
        }
        match bincode::serde::decode_from_slice::<ScheduleEvent, _>(
            body,
            bincode::config::standard(),
        ) {
            Ok((e, _)) => j.events.push(e),
            Err(_) => {
                j.torn_tail = true;
                break;
            }
        }
        at += 8 + len;
        j.valid_bytes = at as u64;
    }
    Ok(j)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn look(seq: u64) -> ScheduleEvent {
        ScheduleEvent::Look {
            cycle: Cycle { robot: 1, seq },
            frame: 3,
            version: seq,
            world_move: Move::UP,
        }
    }

    #[test]
    fn records_round_trip_and_a_torn_tail_is_dropped() {
        let path = std::env::temp_dir().join(format!("journal-test-{}", std::process::id()));
        let _ = std::fs::remove_file(&path);
        let mut w = JournalWriter::open(&path).unwrap();
        for s in 0..5 {
            w.append(&look(s)).unwrap();
        }
        w.flush().unwrap();
        drop(w);
        let whole = std::fs::metadata(&path).unwrap().len();
        // Tear the last record in half.
        let f = std::fs::OpenOptions::new().write(true).open(&path).unwrap();
        f.set_len(whole - 3).unwrap();
        let j = read_journal(&path).unwrap();
        assert_eq!(j.events.len(), 4);
        assert!(j.torn_tail);
        // Reopening for append cuts the torn tail and continues cleanly.
        let mut w = JournalWriter::open(&path).unwrap();
        w.append(&look(9)).unwrap();
        w.flush().unwrap();
        let j = read_journal(&path).unwrap();
        assert_eq!(j.events.len(), 5);
        assert!(!j.torn_tail);
        assert_eq!(j.events[4], look(9));
        // A flipped bit is caught by the checksum.
        let mut bytes = std::fs::read(&path).unwrap();
        let last = bytes.len() - 1;
        bytes[last] ^= 0x40;
        std::fs::write(&path, &bytes).unwrap();
        let j = read_journal(&path).unwrap();
        assert_eq!(j.events.len(), 4);
        assert!(j.torn_tail);
        let _ = std::fs::remove_file(&path);
    }
}
