//! Payload types. Fixed layout, plain integers; a direction is a `grid::Move` code (0 stay,
//! 1 up, 2 down, 3 left, 4 right) and a frame an isometry index (0..8).

use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;

/// Header of the world snapshot. The payload is a `[Cell]`: first the `occupied` vertices with
/// their counts (the anonymous view), then one entry per robot slot giving where that robot
/// stands, so each agent can find the origin of its own Look (counts are 0 there).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, ZeroCopySend, Pod, Zeroable)]
#[type_name("robots::SnapshotHeader")]
pub struct SnapshotHeader {
    pub version: u64,
    pub published_ns: u64,
    /// 1 once the run is over: agents stop.
    pub finished: u32,
    pub occupied: u32,
    pub robots: u32,
    /// 1 once every agent has said hello (the world then schedules).
    pub connected: u32,
}

/// One occupied vertex, how many robots stand on it and the colours their lights show (bit c
/// for colour c); or, in the per-slot part of a snapshot, where one robot stands (`count` 0)
/// and the colour its light shows (`lights` is then the colour itself, not a bit set).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, ZeroCopySend, Pod, Zeroable)]
#[type_name("robots::Cell")]
pub struct Cell {
    pub x: i64,
    pub y: i64,
    pub count: u32,
    pub lights: u32,
}

/// Cells per entry of the snapshot blackboard (6 KiB): a snapshot of C cells is the head entry
/// and the first ⌈C / SNAPSHOT_CHUNK_CELLS⌉ chunk entries.
pub const SNAPSHOT_CHUNK_CELLS: usize = 256;

/// The snapshot blackboard's head entry (key 0), written after the chunks it covers: the
/// header, how many cells follow, and the stamp every chunk of this snapshot carries.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, ZeroCopySend, Pod, Zeroable)]
#[type_name("robots::SnapshotHead")]
pub struct SnapshotHead {
    pub header: SnapshotHeader,
    /// A value unique to this publication (0: nothing published yet).
    pub stamp: u64,
    pub cells: u32,
    pub _pad: u32,
}

/// One chunk entry of the snapshot blackboard (keys 1, 2, …): up to `SNAPSHOT_CHUNK_CELLS`
/// cells of the snapshot whose head carries `stamp`.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("robots::SnapshotChunk")]
pub struct SnapshotChunk {
    pub stamp: u64,
    pub cells: [Cell; SNAPSHOT_CHUNK_CELLS],
}

impl Default for SnapshotChunk {
    fn default() -> Self {
        SnapshotChunk {
            stamp: 0,
            cells: [Cell::default(); SNAPSHOT_CHUNK_CELLS],
        }
    }
}

/// Scheduler → one agent: Look now, in this frame, as cycle `seq`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Pod, Zeroable)]
#[type_name("robots::Activation")]
pub struct Activation {
    pub seq: u64,
    pub sent_ns: u64,
    /// When the scheduler chose this Look; `sent_ns - decided_ns` is the injected look delay
    /// (plus timer slack), kept apart from transport time in traces.
    pub decided_ns: u64,
    /// The look delay the scheduler drew for this cycle.
    pub look_delay_us: u32,
    pub frame: u8,
    pub _pad: [u8; 3],
}

pub const MOVE_KIND_MOVE: u8 = 0;
pub const MOVE_KIND_HELLO: u8 = 1;
/// `MoveMsg::light`: the decision leaves the light as it is.
pub const NO_LIGHT: u8 = 0xff;

/// Agent → world: the move computed in cycle (`slot`, `seq`) from snapshot `seen_version`, with
/// the cycle's timestamps; or a hello when the agent has connected.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, ZeroCopySend, Pod, Zeroable)]
#[type_name("robots::MoveMsg")]
pub struct MoveMsg {
    pub slot: u32,
    pub pid: u32,
    pub kind: u8,
    pub dir: u8,
    pub frame: u8,
    /// The label of the robot's decision (an index into its algorithm's labels).
    pub label: u8,
    /// The colour the robot's light shows from now on, or `NO_LIGHT` for no change.
    pub light: u8,
    pub _pad: [u8; 3],
    pub seq: u64,
    pub seen_version: u64,
    /// Copied from the activation: when the scheduler chose the Look, and the delay it drew.
    pub activation_decided_ns: u64,
    pub look_delay_us: u64,
    pub activation_sent_ns: u64,
    pub activation_received_ns: u64,
    pub snapshot_published_ns: u64,
    pub compute_start_ns: u64,
    pub compute_end_ns: u64,
    pub sent_ns: u64,
    /// Proof that the agent holds its slot's key: `auth::binding_tag` (HMAC-SHA256 truncated),
    /// checked when the world binds the slot to the sending port.
    pub tag: [u8; 16],
}

/// Header of a landing order; the payload is a `[LandEntry]` applied as one batch.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, ZeroCopySend, Pod, Zeroable)]
#[type_name("robots::LandHeader")]
pub struct LandHeader {
    pub sent_ns: u64,
    /// Microseconds of delay the scheduler injected before this landing.
    pub injected_delay_us: u64,
    /// When the landing was due (the adversary's choice plus the drawn delay); from here to
    /// `sent_ns` is the scheduler's own lag.
    pub due_ns: u64,
    /// The scheduler process that ordered it (its track in a trace).
    pub scheduler_pid: u32,
    pub _pad: u32,
    /// Strictly increasing per scheduler process (a restarted one starts higher).
    pub counter: u64,
    /// `auth::land_tag` over this header (tag zeroed) and the entries.
    pub tag: [u8; 16],
}

#[repr(C)]
#[derive(Debug, Clone, Copy, Default, ZeroCopySend, Pod, Zeroable)]
#[type_name("robots::LandEntry")]
pub struct LandEntry {
    pub slot: u32,
    /// `LAND_DROP`, `LAND_CRASH`, `LAND_COMPUTE` or 0.
    pub flags: u32,
    pub seq: u64,
    /// When the scheduler took in the world's "received" note for this cycle: from here to
    /// `LandHeader::sent_ns` the scheduler held the move (its choice, not transport time).
    pub note_seen_ns: u64,
}

pub const NOTE_RECEIVED: u8 = 1;
pub const NOTE_APPLIED: u8 = 2;
pub const NOTE_REFUSED: u8 = 3;
pub const NOTE_ALL_CONNECTED: u8 = 4;
pub const NOTE_FINISHED: u8 = 5;
/// A transient fault moved robots (`slot`, and for a swap `seen_version` holds the other slot).
pub const NOTE_TELEPORTED: u8 = 6;
/// A landing was dropped on purpose: the cycle ended as a null move.
pub const NOTE_DROPPED: u8 = 7;
/// The agent of `slot` connected (its first hello): for the start-up progress line.
pub const NOTE_CONNECTED: u8 = 8;

/// World → scheduler: what happened to a cycle, or to the run.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, ZeroCopySend, Pod, Zeroable)]
#[type_name("robots::WorldNote")]
pub struct WorldNote {
    pub kind: u8,
    pub dir: u8,
    pub frame: u8,
    /// For APPLIED: 1 if this entry is the last of its batch.
    pub last_of_batch: u8,
    pub slot: u32,
    pub seq: u64,
    pub seen_version: u64,
    pub version: u64,
    pub fingerprint: u64,
    pub at_ns: u64,
    /// TELEPORTED: where the robot now stands.
    pub x: i64,
    pub y: i64,
}

pub const CONTROL_CRASHED: u8 = 1;
pub const CONTROL_RESTARTED: u8 = 2;
pub const CONTROL_TELEPORT: u8 = 3;
pub const CONTROL_SWAP: u8 = 4;
pub const CONTROL_DROP_NEXT: u8 = 5;
pub const CONTROL_DUPLICATE_NEXT: u8 = 6;

/// Launcher (fault injector) → world and scheduler: a fault that was injected.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, ZeroCopySend, Pod, Zeroable)]
#[type_name("robots::ControlMsg")]
pub struct ControlMsg {
    pub kind: u8,
    pub _pad: [u8; 3],
    pub slot: u32,
    /// SWAP: the other robot. RESTARTED: the slot's new incarnation.
    pub other: u32,
    pub _pad2: u32,
    /// TELEPORT: the destination.
    pub x: i64,
    pub y: i64,
    /// Strictly increasing over the run (the launcher counts).
    pub counter: u64,
    /// `auth::control_tag` over this message with the tag zeroed.
    pub tag: [u8; 16],
}

/// `LandEntry::flags`: the move is lost (the robot did a null move).
pub const LAND_DROP: u32 = 1;
/// `LandEntry::flags`: the adversary crashes the robot (`[scheduler] crash`): a move the world
/// holds for it never lands, and it never acts again (`seq` is not read).
pub const LAND_CRASH: u32 = 2;
/// `LandEntry::flags`: the robot of cycle `seq`, which Looked, Computes (Look, Compute and Move
/// as separate events): the world shows the light it decided; its move still waits to land.
pub const LAND_COMPUTE: u32 = 4;

#[cfg(test)]
mod abi_tests {
    //! The wire ABI (`docs/wire-abi.md`) is a contract with robots in other languages: its
    //! layout table must match these types field by field (iceoryx2 checks names, sizes and
    //! alignment, not a reordering of fields of one size). `python/tests/test_abi.py` checks
    //! the same table against the Python types.
    use super::*;
    use std::mem::{align_of, offset_of, size_of, size_of_val};

    const DOC: &str = include_str!("../../../docs/wire-abi.md");

    macro_rules! rows {
        ($t:ident { $($f:ident),* }) => {{
            let v = $t::default();
            let mut rows = vec![$(format!(
                "{} {} {} {}",
                stringify!($t),
                stringify!($f),
                offset_of!($t, $f),
                size_of_val(&v.$f)
            )),*];
            rows.push(format!("{} <size> {} {}", stringify!($t), size_of::<$t>(), align_of::<$t>()));
            rows
        }};
    }

    fn table_of_the_doc() -> Vec<String> {
        let start = DOC
            .find("```layout\n")
            .expect("docs/wire-abi.md has a layout block")
            + 10;
        let len = DOC[start..].find("```").expect("the layout block ends");
        DOC[start..start + len]
            .lines()
            .map(str::to_string)
            .collect()
    }

    #[test]
    fn the_wire_types_match_the_abi_document_field_by_field() {
        let mut rust = Vec::new();
        rust.extend(rows!(SnapshotHeader {
            version,
            published_ns,
            finished,
            occupied,
            robots,
            connected
        }));
        rust.extend(rows!(Cell {
            x,
            y,
            count,
            lights
        }));
        rust.extend(rows!(SnapshotHead {
            header,
            stamp,
            cells,
            _pad
        }));
        rust.extend(rows!(SnapshotChunk { stamp, cells }));
        rust.extend(rows!(Activation {
            seq,
            sent_ns,
            decided_ns,
            look_delay_us,
            frame,
            _pad
        }));
        rust.extend(rows!(MoveMsg {
            slot,
            pid,
            kind,
            dir,
            frame,
            label,
            light,
            _pad,
            seq,
            seen_version,
            activation_decided_ns,
            look_delay_us,
            activation_sent_ns,
            activation_received_ns,
            snapshot_published_ns,
            compute_start_ns,
            compute_end_ns,
            sent_ns,
            tag
        }));
        assert_eq!(
            rust,
            table_of_the_doc(),
            "a wire type changed: update docs/wire-abi.md (a new ABI version) and python/robots_agent/abi.py"
        );
    }

    #[test]
    fn the_abi_document_names_the_iceoryx2_release_and_the_type_names_in_use() {
        assert!(DOC.contains("iceoryx2 0.10.0"));
        for name in [
            "robots::SnapshotHead",
            "robots::SnapshotChunk",
            "robots::MoveMsg",
        ] {
            assert!(DOC.contains(name), "{name}");
        }
    }
}
