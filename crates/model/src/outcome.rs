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

    /// Whether robot `r` crash-stopped (a Byzantine robot is not gone: it acts).
    pub fn is_gone(&self, r: Slot) -> bool {
        self.index(r)
            .is_some_and(|i| self.gone[i] && !self.byzantine[i])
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

/// The most world versions `CorrectVersions` remembers; a Look older than these is taken as
/// seeing a configuration of the correct robots that has changed since.
pub const MAX_CORRECT_VERSIONS: usize = 1 << 20;

/// The clock quiescence is judged by. Without Byzantine robots: the world's version. With
/// them: the count of changes of the correct robots' configuration (their nodes and lights),
/// so that a Byzantine robot moving for ever does not keep a run from ending once every
/// correct robot's last Look, after the correct robots' last change, chose to stay. Both
/// runtimes tell it every new world version (`observe`).
#[derive(Clone, Debug, Default)]
pub struct CorrectVersions {
    byzantine: Vec<bool>,
    last_key: Option<u64>,
    changes: u64,
    at: std::collections::BTreeMap<u64, u64>,
}

impl CorrectVersions {
    pub fn new(robots: usize, byzantine: &[Slot]) -> CorrectVersions {
        let mut flags = vec![false; robots];
        for &b in byzantine {
            if let Some(f) = flags.get_mut(b as usize) {
                *f = true;
            }
        }
        CorrectVersions {
            byzantine: flags,
            ..CorrectVersions::default()
        }
    }

    fn active(&self) -> bool {
        self.byzantine.iter().any(|b| *b)
    }

    /// The world as it is now (call after every change, and once at the start).
    pub fn observe(&mut self, world: &World) {
        if !self.active() {
            return;
        }
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        let robots = world.positions().iter().zip(world.lights());
        for ((p, l), _) in robots.zip(&self.byzantine).filter(|(_, b)| !**b) {
            for v in [p.x as u64, p.y as u64, u64::from(*l)] {
                h = (h ^ v).wrapping_mul(0x0100_0000_01b3);
            }
        }
        if self.last_key != Some(h) {
            self.changes += u64::from(self.last_key.is_some());
            self.last_key = Some(h);
        }
        self.at.insert(world.version(), self.changes);
        while self.at.len() > MAX_CORRECT_VERSIONS {
            self.at.pop_first();
        }
    }

    /// The clock at world version `version` (a Look's).
    pub fn at(&self, version: u64) -> u64 {
        if !self.active() {
            return version;
        }
        self.at
            .range(..=version)
            .next_back()
            .map_or(u64::MAX, |(_, c)| *c)
    }

    /// The clock now, for a world at `version`.
    pub fn now(&self, version: u64) -> u64 {
        match self.active() {
            true => self.changes,
            false => version,
        }
    }
}
