//! What a robot sees in one Look: anonymous positions relative to itself, in its private frame,
//! with weak multiplicity flags, plus its own team bit. Construction validates; nothing is kept.

use grid::Point;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The robot's team. A robot knows its own team and nobody else's.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Team {
    /// T_g: meets the other gather robots at one vertex.
    Gather,
    /// T_apf: forms the pattern with the other APF robots.
    Apf,
}

impl std::fmt::Display for Team {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Team::Gather => "gather",
            Team::Apf => "apf",
        })
    }
}

/// One occupied vertex as seen: where (relative to the observer) and whether it holds ≥ 2 robots.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct LookCell {
    pub at: Point,
    pub multiple: bool,
}

#[derive(Debug, Error, PartialEq, Eq)]
pub enum LookError {
    #[error("a Look must contain the observer's own vertex (0, 0)")]
    MissingSelf,
    #[error("vertex {0} appears twice in a Look")]
    Duplicate(Point),
}

/// A snapshot in the observer's private frame: the observer is at the origin. Immutable.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Look {
    cells: Vec<LookCell>,
}

impl Look {
    pub fn new(mut cells: Vec<LookCell>) -> Result<Look, LookError> {
        cells.sort_unstable_by_key(|c| c.at);
        if let Some(w) = cells.windows(2).find(|w| w[0].at == w[1].at) {
            return Err(LookError::Duplicate(w[0].at));
        }
        if cells
            .binary_search_by_key(&Point::ORIGIN, |c| c.at)
            .is_err()
        {
            return Err(LookError::MissingSelf);
        }
        Ok(Look { cells })
    }

    /// Occupied vertices, sorted.
    pub fn cells(&self) -> &[LookCell] {
        &self.cells
    }

    pub fn points(&self) -> impl ExactSizeIterator<Item = Point> + '_ {
        self.cells.iter().map(|c| c.at)
    }

    pub fn multiplicities(&self) -> impl Iterator<Item = Point> + '_ {
        self.cells.iter().filter(|c| c.multiple).map(|c| c.at)
    }
}
