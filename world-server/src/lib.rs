//! The world's rules, shared by both runtimes: where every robot is, applying single-step moves,
//! multiplicities, collisions, and whether the goal is reached. The only writer of positions;
//! it knows nothing of processes, schedules or the algorithm's internals.

use algorithm::Team;
use grid::{same_pattern, Move, Point};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use thiserror::Error;

pub mod cycle_trace;
pub mod journal;
pub mod process;

/// A robot's index in the run, fixed at start. Robots themselves never see it.
pub type Slot = u32;

#[derive(Debug, Error, PartialEq, Eq)]
pub enum MoveError {
    #[error("no robot has slot {0}")]
    UnknownSlot(Slot),
    #[error("robot {0} appears twice in one batch of moves")]
    TwiceInBatch(Slot),
}

/// What one occupied vertex holds, as a Look reports it (weak multiplicity: ≥ 2 is all it says).
#[derive(Copy, Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Occupied {
    pub at: Point,
    pub count: u32,
}

/// The omniscient checker's verdict on a configuration (it may look at teams; robots cannot).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Goal {
    Reached { gathering: Point },
    NotYet { reason: String },
}

/// Positions of every robot, and the counters the report needs. Only `World` writes positions.
#[derive(Clone, Debug)]
pub struct World {
    positions: Vec<Point>,
    teams: Vec<Team>,
    /// Per vertex: (robots, of which APF).
    occupancy: HashMap<Point, (u32, u32)>,
    version: u64,
    moves: u64,
    collisions: u64,
    max_multiplicity_points: usize,
    multiplicity_points: usize,
    gathering: Option<Point>,
    /// `fingerprint()` of the current positions, kept up to date on every change (the
    /// world-server reports it for every landing, most of which change nothing).
    fingerprint: u64,
}

impl World {
    /// A world with robots at `positions` (index = slot) of the given teams.
    pub fn new(positions: Vec<Point>, teams: Vec<Team>) -> World {
        let mut w = World {
            occupancy: HashMap::with_capacity(positions.len()),
            positions,
            teams,
            version: 0,
            moves: 0,
            collisions: 0,
            max_multiplicity_points: 0,
            multiplicity_points: 0,
            gathering: None,
            fingerprint: 0,
        };
        w.fingerprint = w.compute_fingerprint();
        let slots: Vec<usize> = (0..w.positions.len()).collect();
        for s in &slots {
            w.enter(w.positions[*s], w.teams[*s]);
        }
        w.note_collisions(slots.iter().map(|&s| w.positions[s]).collect());
        w
    }

    pub fn len(&self) -> usize {
        self.positions.len()
    }

    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    pub fn positions(&self) -> &[Point] {
        &self.positions
    }

    pub fn teams(&self) -> &[Team] {
        &self.teams
    }

    pub fn position(&self, slot: Slot) -> Option<Point> {
        self.positions.get(slot as usize).copied()
    }

    /// Bumped by every applied batch that changed something.
    pub fn version(&self) -> u64 {
        self.version
    }

    pub fn moves(&self) -> u64 {
        self.moves
    }

    pub fn collisions(&self) -> u64 {
        self.collisions
    }

    pub fn max_multiplicity_points(&self) -> usize {
        self.max_multiplicity_points
    }

    /// The vertex where gather robots first met, once they have.
    pub fn gathering(&self) -> Option<Point> {
        self.gathering
    }

    /// Occupied vertices with their robot counts, sorted by vertex.
    pub fn occupied(&self) -> Vec<Occupied> {
        let mut v: Vec<Occupied> = self
            .occupancy
            .iter()
            .map(|(&at, &(count, _))| Occupied { at, count })
            .collect();
        v.sort_unstable_by_key(|o| o.at);
        v
    }

    fn enter(&mut self, p: Point, team: Team) {
        let e = self.occupancy.entry(p).or_insert((0, 0));
        e.0 += 1;
        if team == Team::Apf {
            e.1 += 1;
        }
        if e.0 == 2 {
            self.multiplicity_points += 1;
        }
    }

    fn leave(&mut self, p: Point, team: Team) {
        if let Some(e) = self.occupancy.get_mut(&p) {
            e.0 -= 1;
            if team == Team::Apf {
                e.1 -= 1;
            }
            if e.0 == 1 {
                self.multiplicity_points -= 1;
            }
            if e.0 == 0 {
                self.occupancy.remove(&p);
            }
        }
    }

    /// A collision: ≥ 2 APF robots on a vertex, or ≥ 2 robots anywhere but the gathering vertex.
    /// The gathering vertex is fixed by the first multiplicity that holds a gather robot.
    fn note_collisions(&mut self, touched: Vec<Point>) {
        for p in touched {
            let Some(&(all, apf)) = self.occupancy.get(&p) else {
                continue;
            };
            if all < 2 {
                continue;
            }
            if self.gathering.is_none() && apf < all {
                self.gathering = Some(p);
            }
            if apf >= 2 || self.gathering != Some(p) {
                self.collisions += 1;
            }
        }
        self.max_multiplicity_points = self.max_multiplicity_points.max(self.multiplicity_points);
    }

    /// Applies one batch of moves at once (one robot, or an SSYNC round): every move is a single
    /// step by construction; collisions are judged on the configuration after the whole batch.
    /// Returns whether any robot moved.
    pub fn apply(&mut self, batch: &[(Slot, Move)]) -> Result<bool, MoveError> {
        let n = self.positions.len();
        if let Some(&(s, _)) = batch.iter().find(|(s, _)| *s as usize >= n) {
            return Err(MoveError::UnknownSlot(s));
        }
        // A batch is one robot under ASYNC: check repeats without an O(N) table then.
        if batch.len() <= 16 {
            for (k, &(s, _)) in batch.iter().enumerate() {
                if batch[..k].iter().any(|&(t, _)| t == s) {
                    return Err(MoveError::TwiceInBatch(s));
                }
            }
        } else {
            let mut seen = vec![false; n];
            for &(s, _) in batch {
                if std::mem::replace(&mut seen[s as usize], true) {
                    return Err(MoveError::TwiceInBatch(s));
                }
            }
        }
        let mut touched = Vec::new();
        for &(s, mv) in batch {
            if mv.is_stay() {
                continue;
            }
            let i = s as usize;
            let (from, team) = (self.positions[i], self.teams[i]);
            let to = from.step(mv);
            self.leave(from, team);
            self.enter(to, team);
            self.positions[i] = to;
            self.moves += 1;
            touched.push(to);
        }
        if touched.is_empty() {
            return Ok(false);
        }
        self.version += 1;
        self.fingerprint = self.compute_fingerprint();
        self.note_collisions(touched);
        Ok(true)
    }

    /// A fingerprint of every robot's position (FNV-1a over slots in order): run logs carry it so
    /// a replay can confirm it reaches the same configurations in the same order.
    pub fn fingerprint(&self) -> u64 {
        self.fingerprint
    }

    fn compute_fingerprint(&self) -> u64 {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for p in &self.positions {
            for b in p.x.to_le_bytes().into_iter().chain(p.y.to_le_bytes()) {
                h ^= b as u64;
                h = h.wrapping_mul(0x0100_0000_01b3);
            }
        }
        h
    }

    /// Puts a robot somewhere else without a move (a transient fault, not a step).
    pub fn teleport(&mut self, slot: Slot, to: Point) -> Result<(), MoveError> {
        let i = slot as usize;
        let from = *self.positions.get(i).ok_or(MoveError::UnknownSlot(slot))?;
        let team = self.teams[i];
        self.leave(from, team);
        self.enter(to, team);
        self.positions[i] = to;
        self.version += 1;
        self.fingerprint = self.compute_fingerprint();
        self.note_collisions(vec![to]);
        Ok(())
    }

    /// Whether the robots stand in the goal: gather robots on one vertex g, APF robots forming
    /// the pattern up to translation and isometry, g not an APF vertex, no two APF robots shared.
    pub fn goal(&self, pattern: &[Point]) -> Goal {
        let mut gather = self
            .positions
            .iter()
            .zip(&self.teams)
            .filter(|(_, t)| **t == Team::Gather)
            .map(|(p, _)| *p);
        let Some(g) = gather.next() else {
            return Goal::NotYet {
                reason: "no gather robot".into(),
            };
        };
        if gather.any(|p| p != g) {
            return Goal::NotYet {
                reason: "gather robots are not on one vertex".into(),
            };
        }
        let apf: Vec<Point> = self
            .positions
            .iter()
            .zip(&self.teams)
            .filter(|(_, t)| **t == Team::Apf)
            .map(|(p, _)| *p)
            .collect();
        if apf.contains(&g) {
            return Goal::NotYet {
                reason: format!("an APF robot stands on the gathering vertex {g}"),
            };
        }
        let mut distinct = apf.clone();
        distinct.sort_unstable();
        distinct.dedup();
        if distinct.len() != apf.len() {
            return Goal::NotYet {
                reason: "two APF robots share a vertex".into(),
            };
        }
        if !same_pattern(&apf, pattern) {
            return Goal::NotYet {
                reason: "APF robots do not form the pattern".into(),
            };
        }
        Goal::Reached { gathering: g }
    }
}

/// Counts completed epochs: an epoch closes when every live robot has completed a cycle in it.
pub struct Epochs {
    done: Vec<bool>,
    left: usize,
    closed: u64,
}

impl Epochs {
    pub fn new(n: usize) -> Epochs {
        Epochs {
            done: vec![false; n],
            left: n,
            closed: 0,
        }
    }

    pub fn completed(&mut self, r: usize) {
        if !self.done[r] {
            self.done[r] = true;
            self.left -= 1;
            if self.left == 0 {
                self.closed += 1;
                self.done.iter_mut().for_each(|d| *d = false);
                self.left = self.done.len();
            }
        }
    }

    /// Completed epochs, plus the one in progress if any robot has acted in it.
    pub fn count(&self) -> u64 {
        self.closed + u64::from(self.left < self.done.len())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn world(v: &[((i64, i64), Team)]) -> World {
        World::new(
            v.iter().map(|(p, _)| Point::from(*p)).collect(),
            v.iter().map(|(_, t)| *t).collect(),
        )
    }

    #[test]
    fn gathering_vertex_is_fixed_by_the_first_gather_multiplicity() {
        use Team::*;
        let mut w = world(&[
            ((0, 0), Apf),
            ((1, 0), Gather),
            ((2, 0), Gather),
            ((5, 5), Apf),
        ]);
        w.apply(&[(1, Move::LEFT)]).unwrap();
        assert_eq!(w.gathering(), Some(Point::new(0, 0)));
        assert_eq!(w.collisions(), 0);
        w.apply(&[(2, Move::LEFT)]).unwrap();
        w.apply(&[(2, Move::LEFT)]).unwrap();
        assert_eq!(w.collisions(), 0);
        assert_eq!(w.max_multiplicity_points(), 1);
        // The APF head may pass through G (Stage 8), but two APF robots may not meet.
        w.apply(&[(0, Move::UP)]).unwrap();
        assert_eq!(w.collisions(), 0);
    }

    #[test]
    fn apf_meeting_and_off_gathering_meeting_are_collisions() {
        use Team::*;
        let mut w = world(&[
            ((0, 0), Apf),
            ((1, 0), Apf),
            ((3, 0), Gather),
            ((4, 0), Gather),
        ]);
        w.apply(&[(1, Move::LEFT)]).unwrap();
        assert_eq!(w.collisions(), 1);
        assert_eq!(w.gathering(), None);
        let mut w = world(&[
            ((0, 0), Gather),
            ((1, 0), Gather),
            ((5, 0), Gather),
            ((6, 0), Apf),
        ]);
        w.apply(&[(1, Move::LEFT)]).unwrap();
        w.apply(&[(2, Move::RIGHT)]).unwrap();
        assert_eq!(w.collisions(), 1);
    }

    #[test]
    fn simultaneous_moves_are_judged_together() {
        use Team::*;
        let mut w = world(&[((0, 0), Apf), ((1, 0), Apf), ((9, 9), Gather)]);
        assert!(w.apply(&[(0, Move::RIGHT), (1, Move::RIGHT)]).unwrap());
        assert_eq!(w.collisions(), 0);
        assert_eq!(w.moves(), 2);
        assert_eq!(
            w.apply(&[(0, Move::UP), (0, Move::UP)]),
            Err(MoveError::TwiceInBatch(0))
        );
        assert_eq!(w.apply(&[(7, Move::UP)]), Err(MoveError::UnknownSlot(7)));
        assert!(!w.apply(&[(0, Move::Stay)]).unwrap());
    }

    #[test]
    fn goal_check() {
        use Team::*;
        let w = world(&[
            ((0, 0), Gather),
            ((0, 0), Gather),
            ((3, 3), Apf),
            ((4, 3), Apf),
        ]);
        let pat = [Point::new(0, 0), Point::new(0, 1)];
        assert_eq!(
            w.goal(&pat),
            Goal::Reached {
                gathering: Point::new(0, 0)
            }
        );
        let w = world(&[
            ((0, 0), Gather),
            ((1, 0), Gather),
            ((3, 3), Apf),
            ((4, 3), Apf),
        ]);
        assert!(matches!(w.goal(&pat), Goal::NotYet { .. }));
    }
}
