//! One robot's Look-Compute step, shared by both runtimes: turn a world snapshot into the
//! anonymous Look in a private frame, ask the robogram, and map its answer back to the world.
//! Holds no state between activations: every input arrives as an argument.

use algorithm::{Decision, Look, LookCell, Robogram, Team};
use grid::{Iso, Move, Point};
use world_server::Occupied;

pub mod process;

/// What one activation produced: the move in world coordinates and what the robot decided.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct Activation {
    pub world_move: Move,
    pub decision: Decision,
}

/// The Look of the robot at `me`, in the private frame `frame`: positions relative to itself,
/// rotated/reflected by `frame`, each with a weak multiplicity flag. No identities, no teams.
pub fn look_from_snapshot(snapshot: &[Occupied], me: Point, frame: Iso) -> Option<Look> {
    let cells = snapshot
        .iter()
        .map(|o| LookCell {
            at: frame.apply(o.at.minus(me)),
            multiple: o.count >= 2,
        })
        .collect();
    Look::new(cells).ok()
}

/// Look, Compute, and express the move in world coordinates. `None` when the snapshot does not
/// contain the robot's own vertex (a stale or foreign snapshot).
pub fn activate(
    robogram: &dyn Robogram,
    snapshot: &[Occupied],
    me: Point,
    frame: Iso,
    team: Team,
) -> Option<Activation> {
    let look = look_from_snapshot(snapshot, me, frame)?;
    let decision = robogram.decide(&look, team);
    Some(Activation {
        world_move: frame.inverse().apply_move(decision.mv),
        decision,
    })
}
