//! Cycle traces: for each Look-Compute-Move cycle that reached the world-server, the
//! CLOCK_MONOTONIC timestamps every process took, split into stages that add up to the total.
//! The world-server writes them (the agents' and scheduler's stamps travel in the messages);
//! it never decides anything from them.

use serde::{Deserialize, Serialize};
use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Write};
use std::path::Path;

/// How a traced cycle ended.
pub const OUTCOME_STEP: u8 = 0;
pub const OUTCOME_NULL: u8 = 1;
pub const OUTCOME_DROPPED: u8 = 2;

/// One cycle, from the scheduler's choice to the snapshot that shows its move.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CycleRecord {
    pub slot: u32,
    pub seq: u64,
    pub agent_pid: u32,
    pub scheduler_pid: u32,
    pub world_pid: u32,
    /// The label (an index into the algorithm's labels) of the robot's decision.
    pub label: u8,
    /// `grid::Move` code of the move in world coordinates.
    pub dir: u8,
    /// `OUTCOME_*`.
    pub outcome: u8,
    /// The snapshot version the Look saw and the version after the landing.
    pub seen_version: u64,
    pub version_after: u64,
    /// The delays the scheduler drew for this cycle (what the experiment asked for).
    pub look_delay_us: u64,
    pub land_delay_us: u64,
    pub decided_ns: u64,
    /// When the activation was due: the choice plus the drawn look delay.
    pub activation_due_ns: u64,
    pub activation_sent_ns: u64,
    pub activation_received_ns: u64,
    pub snapshot_published_ns: u64,
    pub compute_start_ns: u64,
    pub compute_end_ns: u64,
    pub move_sent_ns: u64,
    pub world_received_ns: u64,
    pub note_seen_ns: u64,
    /// When the landing was due: the adversary's choice plus the drawn land delay.
    pub land_due_ns: u64,
    pub land_sent_ns: u64,
    pub land_received_ns: u64,
    pub applied_ns: u64,
    /// When the snapshot with the move's effect was published (= `applied_ns` for a null move,
    /// which changes nothing and publishes nothing).
    pub published_ns: u64,
    /// With Look, Compute and Move as separate events: when the world-server applied the
    /// cycle's Compute event (its light shows from then on), between the move's arrival and
    /// its landing; 0 where Compute is no event of its own.
    pub compute_event_ns: u64,
}

/// Which process a stage runs in (its track in a trace).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Track {
    Scheduler,
    Agent,
    World,
}

/// One stage of a cycle: its name, whether it is delay the scheduler chose (the experiment's,
/// not the system's), and the process it ends in.
#[derive(Copy, Clone, Debug)]
pub struct StageDef {
    pub name: &'static str,
    pub injected: bool,
    pub track: Track,
}

const fn stage(name: &'static str, injected: bool, track: Track) -> StageDef {
    StageDef {
        name,
        injected,
        track,
    }
}

/// The stages of a cycle in order; consecutive, so their durations add up to the total.
/// `look_delay` and `land_hold` are the scheduler's choices (the drawn delays and the
/// adversary's hold: what the experiment asked for); `activation_queue` and `land_queue` are
/// its own lag past the due time (the system's).
pub const STAGES: [StageDef; 13] = [
    stage("look_delay", true, Track::Scheduler),
    stage("activation_queue", false, Track::Scheduler),
    stage("activation_transport", false, Track::Agent),
    stage("look", false, Track::Agent),
    stage("compute", false, Track::Agent),
    stage("move_send", false, Track::Agent),
    stage("move_transport", false, Track::World),
    stage("note_transport", false, Track::Scheduler),
    stage("land_hold", true, Track::Scheduler),
    stage("land_queue", false, Track::Scheduler),
    stage("land_transport", false, Track::World),
    stage("apply", false, Track::World),
    stage("publish", false, Track::World),
];

impl CycleRecord {
    /// The 14 stamps that bound the 13 stages, in order.
    pub fn stamps(&self) -> [u64; 14] {
        [
            self.decided_ns,
            self.activation_due_ns,
            self.activation_sent_ns,
            self.activation_received_ns,
            self.compute_start_ns,
            self.compute_end_ns,
            self.move_sent_ns,
            self.world_received_ns,
            self.note_seen_ns,
            self.land_due_ns,
            self.land_sent_ns,
            self.land_received_ns,
            self.applied_ns,
            self.published_ns,
        ]
    }

    /// Whether every stamp is present and none goes back in time.
    pub fn is_complete(&self) -> bool {
        let s = self.stamps();
        s.iter().all(|&t| t != 0) && s.windows(2).all(|w| w[0] <= w[1])
    }

    /// (start, end) of each stage of `STAGES`; only meaningful for a complete record.
    pub fn spans(&self) -> [(u64, u64); 13] {
        let s = self.stamps();
        std::array::from_fn(|i| (s[i], s[i + 1].max(s[i])))
    }

    pub fn total_ns(&self) -> u64 {
        self.published_ns.saturating_sub(self.decided_ns)
    }

    /// The total without the stages the scheduler chose: the system's own latency.
    pub fn latency_ns(&self) -> u64 {
        self.spans()
            .iter()
            .zip(STAGES.iter())
            .filter(|(_, d)| !d.injected)
            .map(|((a, b), _)| b - a)
            .sum()
    }

    /// How old the snapshot was when the agent was activated.
    pub fn look_age_ns(&self) -> u64 {
        self.activation_received_ns
            .saturating_sub(self.snapshot_published_ns)
    }
}

/// Appends records: u32 length (LE), then the bincode body.
pub struct TraceWriter {
    out: BufWriter<File>,
}

impl TraceWriter {
    pub fn create(path: &Path) -> std::io::Result<TraceWriter> {
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)?;
        Ok(TraceWriter {
            out: BufWriter::with_capacity(1 << 16, file),
        })
    }

    pub fn append(&mut self, r: &CycleRecord) -> std::io::Result<()> {
        let body = bincode::serde::encode_to_vec(r, bincode::config::standard())
            .map_err(std::io::Error::other)?;
        self.out.write_all(&(body.len() as u32).to_le_bytes())?;
        self.out.write_all(&body)
    }

    pub fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }
}

/// Reads a trace file; a torn last record (a world-server killed mid-write) is dropped.
pub fn read_trace(path: &Path) -> std::io::Result<Vec<CycleRecord>> {
    let mut bytes = Vec::new();
    BufReader::new(File::open(path)?).read_to_end(&mut bytes)?;
    let mut out = Vec::new();
    let mut at = 0;
    while bytes.len() - at >= 4 {
        let len =
            u32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]]) as usize;
        let Some(body) = bytes.get(at + 4..at + 4 + len) else {
            break;
        };
        match bincode::serde::decode_from_slice(body, bincode::config::standard()) {
            Ok((r, _)) => out.push(r),
            Err(e) => {
                return Err(std::io::Error::new(
                    std::io::ErrorKind::InvalidData,
                    format!("trace record at byte {at}: {e}"),
                ))
            }
        }
        at += 4 + len;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record() -> CycleRecord {
        CycleRecord {
            slot: 1,
            seq: 2,
            decided_ns: 100,
            activation_due_ns: 140,
            activation_sent_ns: 150,
            activation_received_ns: 200,
            compute_start_ns: 210,
            compute_end_ns: 260,
            move_sent_ns: 261,
            world_received_ns: 300,
            note_seen_ns: 340,
            land_due_ns: 390,
            land_sent_ns: 400,
            land_received_ns: 430,
            applied_ns: 440,
            published_ns: 450,
            ..Default::default()
        }
    }

    #[test]
    fn stages_add_up_and_injected_delay_is_kept_apart() {
        let r = record();
        assert!(r.is_complete());
        let sum: u64 = r.spans().iter().map(|(a, b)| b - a).sum();
        assert_eq!(sum, r.total_ns());
        assert_eq!(r.total_ns(), 350);
        // look_delay 40 and land_hold 50 are the scheduler's choices; its lag past the due
        // times (10 + 10) is the system's.
        assert_eq!(r.latency_ns(), 350 - 40 - 50);
    }

    #[test]
    fn a_missing_or_backward_stamp_is_incomplete() {
        let mut r = record();
        r.note_seen_ns = 0;
        assert!(!r.is_complete());
        let mut r = record();
        r.land_sent_ns = 330;
        assert!(!r.is_complete());
    }

    #[test]
    fn records_round_trip_and_a_torn_tail_is_dropped() {
        let path = std::env::temp_dir().join(format!("trace-test-{}.bin", std::process::id()));
        let _ = std::fs::remove_file(&path);
        let mut w = TraceWriter::create(&path).unwrap();
        w.append(&record()).unwrap();
        w.append(&CycleRecord { seq: 3, ..record() }).unwrap();
        w.flush().unwrap();
        drop(w);
        let mut bytes = std::fs::read(&path).unwrap();
        bytes.extend_from_slice(&[40, 0, 0, 0, 1, 2]);
        std::fs::write(&path, &bytes).unwrap();
        let back = read_trace(&path).unwrap();
        assert_eq!(back.len(), 2);
        assert_eq!(back[1].seq, 3);
        let _ = std::fs::remove_file(&path);
    }
}
