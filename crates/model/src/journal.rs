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
    /// The Look of `cycle` (the record before this) set the robot's light to `color` at the
    /// end of its Compute, producing `version_after` (lights only; written when it changed).
    Light {
        cycle: Cycle,
        color: u8,
        version_after: u64,
        fingerprint: u64,
    },
    /// The adversary crashed `robot` (`[scheduler] crash`) at world version `version`: it
    /// stays where it is, is still seen, and never acts again; a move it held was lost.
    Crash { robot: Slot, version: u64 },
    /// With Look, Compute and Move as separate events: the robot of `cycle` (whose Look is an
    /// earlier record) Computed; a light it set follows as a `Light` record.
    Compute { cycle: Cycle },
}

/// The largest record a run can write (a landing of every robot of a large run, with room to
/// spare); a length field above it is corruption, not a record.
pub const MAX_RECORD_BYTES: usize = 64 << 20;
/// Bytes of header before each record's body: u32 length and u32 CRC-32 (little-endian).
const RECORD_HEADER: usize = 8;

#[derive(Debug, thiserror::Error)]
pub enum JournalError {
    #[error("cannot read the journal {path}: {cause}")]
    Io {
        path: std::path::PathBuf,
        cause: std::io::Error,
    },
    /// A damaged record with whole records after it: not a torn tail. Nothing may be cut.
    #[error(
        "the journal {path} is damaged in the middle: record {record} at byte {offset} fails its \
         check but whole records follow it; recovery stops here and the file is left as it is"
    )]
    Corrupt {
        path: std::path::PathBuf,
        record: usize,
        offset: u64,
    },
}

/// Appends records to a journal file. Each record: u32 length (LE), u32 CRC-32 of the body,
/// then the bincode body. A crash can tear only the last record, which readers drop.
pub struct JournalWriter {
    out: BufWriter<File>,
}

impl JournalWriter {
    /// Opens `path` for appending (creating it), after cutting off a torn final record if there
    /// is one. A journal damaged anywhere else is refused and left untouched.
    pub fn open(path: &Path) -> Result<JournalWriter, JournalError> {
        let io = |cause| JournalError::Io {
            path: path.to_path_buf(),
            cause,
        };
        let valid = match read_journal(path) {
            Ok(j) => j.valid_bytes,
            Err(JournalError::Io { cause, .. }) if cause.kind() == std::io::ErrorKind::NotFound => {
                0
            }
            Err(e) => return Err(e),
        };
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(path)
            .map_err(io)?;
        if file.metadata().map_err(io)?.len() != valid {
            file.set_len(valid).map_err(io)?;
        }
        let mut out = BufWriter::new(file);
        std::io::Seek::seek(out.get_mut(), std::io::SeekFrom::Start(valid)).map_err(io)?;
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
    /// The final record was torn (cut short by a crash, or garbled with nothing after it) and
    /// was dropped.
    pub torn_tail: bool,
}

/// The record starting at `at`, if a whole, checksummed, decodable one starts there.
fn record_at(bytes: &[u8], at: usize) -> Option<(ScheduleEvent, usize)> {
    let head = bytes.get(at..at.checked_add(RECORD_HEADER)?)?;
    let len = u32::from_le_bytes([head[0], head[1], head[2], head[3]]) as usize;
    let crc = u32::from_le_bytes([head[4], head[5], head[6], head[7]]);
    if len > MAX_RECORD_BYTES {
        return None;
    }
    let body = bytes.get(at + RECORD_HEADER..at + RECORD_HEADER + len)?;
    if crc32fast::hash(body) != crc {
        return None;
    }
    let config = bincode::config::standard().with_limit::<MAX_RECORD_BYTES>();
    match bincode::serde::decode_from_slice::<ScheduleEvent, _>(body, config) {
        Ok((e, used)) if used == len => Some((e, RECORD_HEADER + len)),
        _ => None,
    }
}

/// Reads every record. A bad record with nothing valid after it is a torn tail (dropped and
/// reported); a bad record followed by any whole record is corruption in the middle: an error,
/// so that recovery never cuts off records silently.
pub fn read_journal(path: &Path) -> Result<Journal, JournalError> {
    let io = |cause| JournalError::Io {
        path: path.to_path_buf(),
        cause,
    };
    let mut bytes = Vec::new();
    File::open(path)
        .and_then(|mut f| f.read_to_end(&mut bytes))
        .map_err(io)?;
    let mut j = Journal::default();
    let mut at = 0usize;
    while at < bytes.len() {
        match record_at(&bytes, at) {
            Some((e, used)) => {
                j.events.push(e);
                at += used;
                j.valid_bytes = at as u64;
            }
            None => {
                // Torn, or damaged? Damaged if a whole record starts anywhere after this one.
                if (at + 1..bytes.len()).any(|k| record_at(&bytes, k).is_some()) {
                    return Err(JournalError::Corrupt {
                        path: path.to_path_buf(),
                        record: j.events.len(),
                        offset: at as u64,
                    });
                }
                j.torn_tail = true;
                break;
            }
        }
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

    #[test]
    fn a_damaged_record_in_the_middle_stops_recovery_and_leaves_the_file_as_it_was() {
        let path = std::env::temp_dir().join(format!("journal-mid-{}", std::process::id()));
        let _ = std::fs::remove_file(&path);
        let mut w = JournalWriter::open(&path).unwrap();
        let mut offsets = Vec::new();
        for s in 0..600 {
            offsets.push(std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0));
            w.append(&look(s)).unwrap();
            w.flush().unwrap();
        }
        drop(w);
        let mut bytes = std::fs::read(&path).unwrap();
        // Flip one byte of record 300's body.
        let at = offsets[300] as usize + RECORD_HEADER + 2;
        bytes[at] ^= 0x01;
        std::fs::write(&path, &bytes).unwrap();
        match read_journal(&path) {
            Err(JournalError::Corrupt { record, .. }) => assert_eq!(record, 300),
            other => panic!("expected corruption, got {other:?}"),
        }
        let e = JournalWriter::open(&path).err().expect("refused");
        assert!(e.to_string().contains("damaged in the middle"), "{e}");
        assert_eq!(
            std::fs::read(&path).unwrap(),
            bytes,
            "the file is unchanged"
        );
        // A damaged length field in the middle is caught the same way.
        bytes[at] ^= 0x01;
        bytes[offsets[100] as usize + 1] = 0xff;
        std::fs::write(&path, &bytes).unwrap();
        assert!(matches!(
            read_journal(&path),
            Err(JournalError::Corrupt { record: 100, .. })
        ));
        let _ = std::fs::remove_file(&path);
    }
}

/// The robots a schedule's events crash, in order.
pub fn crashed_robots(events: &[ScheduleEvent]) -> Vec<Slot> {
    events
        .iter()
        .filter_map(|e| match e {
            ScheduleEvent::Crash { robot, .. } => Some(*robot),
            _ => None,
        })
        .collect()
}

/// The state a restarted world-server recovers from its journal.
#[derive(Debug)]
pub struct Recovered {
    pub world: crate::World,
    /// Per slot: the last cycle applied (or dropped).
    pub last_applied: Vec<u64>,
    /// Per slot: a received move not yet landed (cycle seq, move, version its Look saw).
    pub pending: Vec<Option<(u64, Move, u64)>>,
    /// Looks recorded (activations).
    pub looks: u64,
    pub landings: u64,
    /// The robots the adversary crashed, in the order it did.
    pub crashed: Vec<Slot>,
}

/// Re-applies a journal to the start configuration `world`. Every change must reproduce the
/// version and fingerprint the journal recorded; a journal that does not is refused.
pub fn rebuild(mut world: crate::World, events: &[ScheduleEvent]) -> Result<Recovered, String> {
    let n = world.len();
    let mut looks_by_cycle: std::collections::HashMap<(Slot, u64), (Move, u64)> =
        std::collections::HashMap::new();
    let mut last_applied = vec![0u64; n];
    let mut crashed = Vec::new();
    let (mut looks, mut landings) = (0u64, 0u64);
    for (i, e) in events.iter().enumerate() {
        match e {
            ScheduleEvent::Look {
                cycle,
                version,
                world_move,
                ..
            } => {
                if cycle.robot as usize >= n {
                    return Err(format!(
                        "record {i}: robot {} is not in the run",
                        cycle.robot
                    ));
                }
                looks_by_cycle.insert((cycle.robot, cycle.seq), (*world_move, *version));
                looks += 1;
            }
            ScheduleEvent::Land {
                cycles,
                version_after,
                fingerprint,
            } => {
                let mut batch = Vec::with_capacity(cycles.len());
                for c in cycles {
                    let (mv, _) = looks_by_cycle.remove(&(c.robot, c.seq)).ok_or_else(|| {
                        format!(
                            "record {i}: landing of cycle {}#{} without its Look",
                            c.robot, c.seq
                        )
                    })?;
                    batch.push((c.robot, mv));
                    last_applied[c.robot as usize] = c.seq;
                }
                world
                    .apply(&batch)
                    .map_err(|e| format!("record {i}: {e}"))?;
                if world.version() != *version_after || world.fingerprint() != *fingerprint {
                    return Err(format!("record {i}: re-applying gives version {} but the journal says {version_after}", world.version()));
                }
                landings += 1;
            }
            ScheduleEvent::Drop { cycle } => {
                looks_by_cycle.remove(&(cycle.robot, cycle.seq));
                if let Some(l) = last_applied.get_mut(cycle.robot as usize) {
                    *l = cycle.seq;
                }
            }
            ScheduleEvent::Teleport {
                robots,
                version_after,
                ..
            } => {
                world
                    .teleport(robots)
                    .map_err(|e| format!("record {i}: {e}"))?;
                if world.version() != *version_after {
                    return Err(format!("record {i}: teleport gives version {} but the journal says {version_after}", world.version()));
                }
            }
            ScheduleEvent::Light {
                cycle,
                color,
                version_after,
                fingerprint,
            } => {
                world
                    .set_light(cycle.robot, *color)
                    .map_err(|e| format!("record {i}: {e}"))?;
                if world.version() != *version_after || world.fingerprint() != *fingerprint {
                    return Err(format!("record {i}: the light gives version {} but the journal says {version_after}", world.version()));
                }
            }
            ScheduleEvent::Compute { .. } => {}
            ScheduleEvent::Crash { robot, .. } => {
                if *robot as usize >= n || crashed.contains(robot) {
                    return Err(format!(
                        "record {i}: robot {robot} cannot crash (not in the run, or crashed already)"
                    ));
                }
                // A move it held never lands.
                looks_by_cycle.retain(|(r, _), _| r != robot);
                crashed.push(*robot);
            }
        }
    }
    // The newest unlanded Look of each robot is the move the world holds for it.
    let mut pending: Vec<Option<(u64, Move, u64)>> = vec![None; n];
    for ((robot, seq), (mv, version)) in looks_by_cycle {
        let r = robot as usize;
        if seq > last_applied[r] && pending[r].is_none_or(|(s, _, _)| seq > s) {
            pending[r] = Some((seq, mv, version));
        }
    }
    Ok(Recovered {
        world,
        last_applied,
        pending,
        looks,
        landings,
        crashed,
    })
}

#[cfg(test)]
mod recovery_tests {
    use super::*;

    #[test]
    fn a_torn_journal_recovers_every_whole_record_and_applies_each_move_once() {
        let start = vec![Point::new(0, 0), Point::new(5, 0), Point::new(9, 9)];
        let fresh = || crate::testing::world(&start);
        let mut w = fresh();
        let path = std::env::temp_dir().join(format!("journal-rec-{}", std::process::id()));
        let _ = std::fs::remove_file(&path);
        let mut j = JournalWriter::open(&path).unwrap();
        for seq in 1..=4u64 {
            let look = ScheduleEvent::Look {
                cycle: Cycle { robot: 1, seq },
                frame: 0,
                version: w.version(),
                world_move: Move::LEFT,
            };
            j.append(&look).unwrap();
            w.apply(&[(1, Move::LEFT)]).unwrap();
            j.append(&ScheduleEvent::Land {
                cycles: vec![Cycle { robot: 1, seq }],
                version_after: w.version(),
                fingerprint: w.fingerprint(),
            })
            .unwrap();
        }
        // A fifth Look whose landing never happened, then a record torn by the crash.
        j.append(&ScheduleEvent::Look {
            cycle: Cycle { robot: 1, seq: 5 },
            frame: 0,
            version: w.version(),
            world_move: Move::LEFT,
        })
        .unwrap();
        j.append(&ScheduleEvent::Land {
            cycles: vec![Cycle { robot: 1, seq: 5 }],
            version_after: 99,
            fingerprint: 0,
        })
        .unwrap();
        j.flush().unwrap();
        drop(j);
        let len = std::fs::metadata(&path).unwrap().len();
        std::fs::OpenOptions::new()
            .write(true)
            .open(&path)
            .unwrap()
            .set_len(len - 2)
            .unwrap();
        let journal = read_journal(&path).unwrap();
        assert!(journal.torn_tail);
        let rec = rebuild(fresh(), &journal.events).unwrap();
        assert_eq!(
            rec.world.positions()[1],
            Point::new(1, 0),
            "four moves, each once"
        );
        assert_eq!(rec.world.moves(), 4);
        assert_eq!(rec.last_applied[1], 4);
        assert_eq!(rec.pending[1], Some((5, Move::LEFT, 4)));
        assert_eq!(rec.landings, 4);
        let _ = std::fs::remove_file(&path);
    }
}
