//! The schedule log: every decision the scheduler made, in order, so that a run can be replayed
//! exactly. Plain data (serde), written to run logs; no behaviour lives here.

use grid::{Move, Point};
use serde::{Deserialize, Serialize};
use world_server::Slot;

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
