//! What one Compute returns: a move in the robot's private frame, a label the algorithm
//! defines (its stage or phase, for statistics and pictures) and, where the model has lights,
//! the colour to show from now on. Plain values; nothing here knows an algorithm.

use grid::Move;
use serde::{Deserialize, Serialize};

/// An algorithm's label for a decision: an index into its `Plugin::labels`. One byte on the
/// wire.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Label(pub u8);

/// What a label means, as the algorithm declares it.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct LabelInfo {
    /// A short snake_case name (reports count moves by it).
    pub name: &'static str,
    /// False for labels that only a broken precondition can produce (a symmetric or undefined
    /// configuration): runs count such decisions as irregular.
    pub regular: bool,
    /// Pictures show the problem's targets from the first move with this label on (the moment
    /// the robots' common frame is fixed).
    pub shows_targets: bool,
}

impl LabelInfo {
    pub const fn regular(name: &'static str) -> LabelInfo {
        LabelInfo {
            name,
            regular: true,
            shows_targets: false,
        }
    }
}

/// The result of one Compute.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct Decision {
    /// Stay, or one unit step, in the robot's private frame.
    pub mv: Move,
    pub label: Label,
    /// The colour the robot's light shows from the end of this Compute on (lights only).
    pub light: Option<u8>,
}

impl Decision {
    pub fn stay(label: Label) -> Decision {
        Decision {
            mv: Move::Stay,
            label,
            light: None,
        }
    }

    pub fn step(mv: Move, label: Label) -> Decision {
        Decision {
            mv,
            label,
            light: None,
        }
    }

    pub fn with_light(self, light: u8) -> Decision {
        Decision {
            light: Some(light),
            ..self
        }
    }
}
