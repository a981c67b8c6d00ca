//! When a run is over and how it ended: the one quiescence rule both runtimes and the
//! world-server use (no computed step pending, and every live robot's latest Look saw the
//! current configuration and chose to stay), and the outcome from the problem's goal.

use crate::{Slot, World};
use algorithm::Goal;
use serde::{Deserialize, Serialize};

#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Outcome {
    Success,
    Collision,
    Stuck,
    Timeout,
}

impl Outcome {
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Success => "success",
            Outcome::Collision => "collision",
            Outcome::Stuck => "stuck",
            Outcome::Timeout => "timeout",
        }
    }

    pub fn from_name(s: &str) -> Option<Outcome> {
        [
            Outcome::Success,
            Outcome::Collision,
            Outcome::Stuck,
            Outcome::Timeout,
        ]
        .into_iter()
        .find(|o| o.name() == s)
    }
}

impl std::fmt::Display for Outcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Per robot: the version its latest Look saw if that Look chose to stay, whether a computed
/// step waits to land, and whether it crashed for good.
#[derive(Clone, Debug)]
pub struct Quiescence {
    stayed_at: Vec<Option<u64>>,
    pending_step: Vec<bool>,
    gone: Vec<bool>,
    /// Byzantine robots: gone for quiescence (they may move for ever), named apart.
    byzantine: Vec<bool>,
}

impl Quiescence {
    pub fn new(n: usize) -> Quiescence {
        Quiescence {
            stayed_at: vec![None; n],
            pending_step: vec![false; n],
            gone: vec![false; n],
            byzantine: vec![false; n],
        }
    }

    /// Robot `r` Looked at `version` and computed a step (`step`) or a null move.
    pub fn looked(&mut self, r: Slot, version: u64, step: bool) {
        if let Some(i) = self.index(r).filter(|&i| !self.gone[i]) {
            self.stayed_at[i] = (!step).then_some(version);
            self.pending_step[i] = step;
        }
    }

    /// Robot `r`'s computed move landed.
    pub fn landed(&mut self, r: Slot) {
        if let Some(i) = self.index(r) {
            self.pending_step[i] = false;
        }
    }

    /// Robot `r`'s computed move was lost (fault injection): it must Look again.
    pub fn dropped(&mut self, r: Slot) {
        if let Some(i) = self.index(r) {
            self.pending_step[i] = false;
            self.stayed_at[i] = None;
        }
    }

    /// Robot `r`'s pending move is gone with its process (a restart).
    pub fn forget(&mut self, r: Slot) {
        if let Some(i) = self.index(r) {
            self.pending_step[i] = false;
        }
    }

    /// Robot `r` crash-stopped: it never Looks again; quiescence is judged on the others.
    pub fn crashed(&mut self, r: Slot) {
        if let Some(i) = self.index(r) {
            self.gone[i] = true;
            self.pending_step[i] = false;
        }
    }

    /// Robot `r` is Byzantine: quiescence is judged on the correct robots.
    pub fn byzantine(&mut self, r: Slot) {
        self.crashed(r);
        if let Some(i) = self.index(r) {
            self.byzantine[i] = true;
        }
    }

    pub fn is_gone(&self, r: Slot) -> bool {
        self.index(r).is_some_and(|i| self.gone[i])
    }

    fn index(&self, r: Slot) -> Option<usize> {
        ((r as usize) < self.gone.len()).then_some(r as usize)
    }

    /// Whether the run is over at configuration `version`.
    pub fn is_quiescent(&self, version: u64) -> bool {
        !self.pending_step.iter().any(|p| *p)
            && self
                .stayed_at
                .iter()
                .zip(&self.gone)
                .all(|(v, g)| *g || *v == Some(version))
    }

    /// How a quiescent run ended: success if the problem's goal holds, else stuck.
    pub fn ending(&self, world: &World) -> (Outcome, String) {
        let named = |byzantine: bool| -> Vec<String> {
            (0..self.gone.len())
                .filter(|&i| self.gone[i] && self.byzantine[i] == byzantine)
                .map(|i| format!("robot {i} at {}", world.positions()[i]))
                .collect()
        };
        let (crashed, byzantine) = (named(false), named(true));
        let mut because = String::new();
        if !crashed.is_empty() {
            because.push_str(&format!("; crash-stopped: {}", crashed.join(", ")));
        }
        if !byzantine.is_empty() {
            because.push_str(&format!("; Byzantine: {}", byzantine.join(", ")));
        }
        match world.goal() {
            Goal::Reached => (
                Outcome::Success,
                format!("goal reached and every robot activated since stays put{because}"),
            ),
            Goal::NotYet { reason } => (
                Outcome::Stuck,
                format!("every robot stays but the goal is not reached: {reason}{because}"),
            ),
        }
    }
}

/// A run with collisions is a collision, whatever else ended it.
pub fn with_collisions(outcome: Outcome, reason: String, collisions: u64) -> (Outcome, String) {
    if collisions == 0 {
        return (outcome, reason);
    }
    (
        Outcome::Collision,
        format!("{collisions} collision(s); the run then ended: {reason}"),
    )
}
