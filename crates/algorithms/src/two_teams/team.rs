//! A robot's team, the two-team algorithm's private input: each robot knows its own team and
//! nobody else's. It travels as `algorithm::Input` (0 gather, 1 APF).

use algorithm::Input;
use serde::{Deserialize, Serialize};

/// The robot's team.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Team {
    /// T_g: meets the other gather robots at one vertex.
    Gather,
    /// T_apf: forms the pattern with the other APF robots.
    Apf,
}

impl Team {
    pub fn name(self) -> &'static str {
        match self {
            Team::Gather => "gather",
            Team::Apf => "apf",
        }
    }

    pub fn input(self) -> Input {
        Input(match self {
            Team::Gather => 0,
            Team::Apf => 1,
        })
    }

    /// The team an input code stands for (any code but 1 is gather).
    pub fn of(input: Input) -> Team {
        if input.0 == 1 {
            Team::Apf
        } else {
            Team::Gather
        }
    }
}

impl std::fmt::Display for Team {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}
