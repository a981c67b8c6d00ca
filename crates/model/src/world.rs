//! The world's rules, shared by both runtimes, replay and the explorer: where every robot is,
//! its light, applying single-step moves, multiplicities, versions and fingerprints. The only
//! writer of positions. Collisions and the goal are the problem's: the world asks its referee.

use crate::Slot;
use algorithm::{Goal, Input, Landmark, Moved, Occupied, Referee};
use grid::{Move, Point, Space};
use std::collections::HashMap;
use thiserror::Error;

#[derive(Debug, Error, PartialEq, Eq)]
pub enum MoveError {
    #[error("no robot has slot {0}")]
    UnknownSlot(Slot),
    #[error("robot {0} appears twice in one batch of moves")]
    TwiceInBatch(Slot),
    #[error("robot {slot} would leave the grid's range at {at}")]
    OutOfRange { slot: Slot, at: Point },
    #[error("{at} is not a node of the {space}")]
    NotANode { at: Point, space: String },
}

/// Positions beyond this are refused (a teleport fault or a runaway walk); far inside `i64`, so
/// that no rule's arithmetic on positions can overflow.
pub const MAX_WORLD_COORD: i64 = 1 << 40;

/// Positions and lights of every robot, per-vertex counts, and the counters the report needs.
#[derive(Clone)]
pub struct World {
    positions: Vec<Point>,
    inputs: Vec<Input>,
    lights: Vec<u8>,
    /// Robots per occupied vertex.
    occupancy: HashMap<Point, u32>,
    referee: Box<dyn Referee>,
    version: u64,
    moves: u64,
    collisions: u64,
    max_multiplicity_points: usize,
    multiplicity_points: usize,
    /// `fingerprint()` of the current positions and lights, kept up to date on every change
    /// (the world-server reports it for every landing, most of which change nothing).
    fingerprint: u64,
    /// Whether lights are part of the configuration (the model has colours).
    with_lights: bool,
    /// Where the robots live: which moves are edges.
    space: Space,
    /// Moves that left along no edge (into a wall, off a ring): refused, the robot stayed.
    refused_moves: u64,
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World")
            .field("positions", &self.positions)
            .field("lights", &self.lights)
            .field("version", &self.version)
            .finish_non_exhaustive()
    }
}

fn in_world(p: Point) -> bool {
    p.x.unsigned_abs() <= MAX_WORLD_COORD as u64 && p.y.unsigned_abs() <= MAX_WORLD_COORD as u64
}

impl World {
    /// A world with robots at `positions` (index = slot) with these private inputs, judged by
    /// `referee`. `with_lights`: every robot has a light (initially colour 0).
    pub fn new(
        positions: Vec<Point>,
        inputs: Vec<Input>,
        referee: Box<dyn Referee>,
        with_lights: bool,
    ) -> World {
        debug_assert_eq!(positions.len(), inputs.len());
        let n = positions.len();
        let mut w = World {
            occupancy: HashMap::with_capacity(n),
            positions,
            inputs,
            lights: vec![0; n],
            referee,
            version: 0,
            moves: 0,
            collisions: 0,
            max_multiplicity_points: 0,
            multiplicity_points: 0,
            fingerprint: 0,
            with_lights,
            space: Space::Grid,
            refused_moves: 0,
        };
        for s in 0..n {
            w.enter(w.positions[s]);
        }
        w.fingerprint = w.compute_fingerprint();
        let occupancy = &w.occupancy;
        w.collisions = w
            .referee
            .start(&w.positions, &|p| occupancy.get(&p).copied().unwrap_or(0));
        w.max_multiplicity_points = w.multiplicity_points;
        w.check_invariants();
        w
    }

    /// The same world in `space` (the infinite grid unless told), whose every robot must stand
    /// on a node of it (the scenario's validation says so first).
    pub fn within(mut self, space: Space) -> Result<World, MoveError> {
        if let Some(&at) = self.positions.iter().find(|p| !space.contains(**p)) {
            return Err(MoveError::NotANode {
                at,
                space: space.describe(),
            });
        }
        self.space = space;
        Ok(self)
    }

    /// The same world with these starting colours (index = slot; lights only).
    pub fn lit(mut self, lights: &[u8]) -> World {
        if self.with_lights {
            for (l, &c) in self.lights.iter_mut().zip(lights) {
                *l = c;
            }
            self.fingerprint = self.compute_fingerprint();
        }
        self
    }

    pub fn space(&self) -> Space {
        self.space
    }

    /// Moves refused because they left along no edge of the space (the robot stayed).
    pub fn refused_moves(&self) -> u64 {
        self.refused_moves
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

    pub fn inputs(&self) -> &[Input] {
        &self.inputs
    }

    pub fn lights(&self) -> &[u8] {
        &self.lights
    }

    pub fn position(&self, slot: Slot) -> Option<Point> {
        self.positions.get(slot as usize).copied()
    }

    /// Bumped by every change of positions or lights.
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

    /// Robots on vertex `p`.
    pub fn count_at(&self, p: Point) -> u32 {
        self.occupancy.get(&p).copied().unwrap_or(0)
    }

    /// The problem's verdict on the current positions.
    pub fn goal(&self) -> Goal {
        self.referee.goal(&self.positions)
    }

    /// The vertices the problem names (the two-team gathering vertex, say).
    pub fn landmarks(&self) -> Vec<Landmark> {
        self.referee.landmarks()
    }

    /// What the referee remembers beyond the positions (see `Referee::memory`).
    pub fn referee_memory(&self) -> Vec<Point> {
        self.referee.memory()
    }

    /// A world in the middle of a run, as an explorer stored it: these positions, lights and
    /// referee memory, version 0 and no counters. Collisions already in it are not counted.
    pub fn resume(
        positions: Vec<Point>,
        inputs: Vec<Input>,
        lights: &[u8],
        referee: Box<dyn Referee>,
        memory: &[Point],
        space: Space,
    ) -> World {
        let with_lights = !lights.is_empty();
        let mut w = World::new(positions, inputs, referee, with_lights);
        debug_assert!(w.positions.iter().all(|p| space.contains(*p)));
        w.space = space;
        for (slot, &c) in lights.iter().enumerate() {
            if let Some(l) = w.lights.get_mut(slot) {
                *l = c;
            }
        }
        w.referee.restore(memory);
        w.collisions = 0;
        w.max_multiplicity_points = w.multiplicity_points;
        w.fingerprint = w.compute_fingerprint();
        w
    }

    /// Vertices holding several robots now.
    pub fn multiplicity_points(&self) -> usize {
        self.multiplicity_points
    }

    /// Occupied vertices with their robot counts and lights shown, sorted by vertex.
    pub fn occupied(&self) -> Vec<Occupied> {
        let mut v: Vec<Occupied> = self
            .occupancy
            .iter()
            .map(|(&at, &count)| Occupied {
                at,
                count,
                lights: 0,
            })
            .collect();
        v.sort_unstable_by_key(|o| o.at);
        if self.with_lights {
            for (p, &c) in self.positions.iter().zip(&self.lights) {
                if let Ok(i) = v.binary_search_by_key(p, |o| o.at) {
                    v[i].lights |= 1u32 << (c % 32);
                }
            }
        }
        v
    }

    fn enter(&mut self, p: Point) {
        let e = self.occupancy.entry(p).or_insert(0);
        *e += 1;
        if *e == 2 {
            self.multiplicity_points += 1;
        }
    }

    fn leave(&mut self, p: Point) {
        if let Some(e) = self.occupancy.get_mut(&p) {
            *e -= 1;
            if *e == 1 {
                self.multiplicity_points -= 1;
            }
            if *e == 0 {
                self.occupancy.remove(&p);
            }
        }
    }

    /// Moves robots and asks the referee about the change.
    fn relocate(&mut self, moved: &[Moved]) {
        for m in moved {
            self.leave(m.from);
            self.enter(m.to);
            self.positions[m.slot as usize] = m.to;
        }
        let occupancy = &self.occupancy;
        self.collisions += self
            .referee
            .judge(moved, &|p| occupancy.get(&p).copied().unwrap_or(0));
        self.max_multiplicity_points = self.max_multiplicity_points.max(self.multiplicity_points);
        self.version += 1;
        self.fingerprint = self.compute_fingerprint();
        self.check_invariants();
    }

    /// Applies one batch of moves at once (one robot, or an SSYNC round): every move is a single
    /// step by construction; collisions are judged on the configuration after the whole batch.
    /// A move along no edge of the space is refused and counted, and its robot stays. Returns
    /// whether any robot moved.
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
        let mut moved = Vec::new();
        for &(slot, mv) in batch {
            if mv.is_stay() {
                continue;
            }
            let from = self.positions[slot as usize];
            let Some(to) = self.space.step(from, mv) else {
                self.refused_moves += 1;
                continue;
            };
            if !in_world(to) {
                return Err(MoveError::OutOfRange { slot, at: to });
            }
            moved.push(Moved { slot, from, to });
        }
        if moved.is_empty() {
            return Ok(false);
        }
        self.moves += moved.len() as u64;
        self.relocate(&moved);
        Ok(true)
    }

    /// Puts robots elsewhere without a move (a transient fault, not a step), one change per
    /// robot. Nothing moves if any destination is refused.
    pub fn teleport(&mut self, robots: &[(Slot, Point)]) -> Result<(), MoveError> {
        for &(slot, to) in robots {
            self.position(slot).ok_or(MoveError::UnknownSlot(slot))?;
            if !in_world(to) {
                return Err(MoveError::OutOfRange { slot, at: to });
            }
            if !self.space.contains(to) {
                return Err(MoveError::NotANode {
                    at: to,
                    space: self.space.describe(),
                });
            }
        }
        for &(slot, to) in robots {
            let from = self.positions[slot as usize];
            self.relocate(&[Moved { slot, from, to }]);
        }
        Ok(())
    }

    /// Sets a robot's light (the end of its Compute). Returns whether the configuration
    /// changed; a world without lights ignores it.
    pub fn set_light(&mut self, slot: Slot, color: u8) -> Result<bool, MoveError> {
        let l = self
            .lights
            .get_mut(slot as usize)
            .ok_or(MoveError::UnknownSlot(slot))?;
        if !self.with_lights || *l == color {
            return Ok(false);
        }
        *l = color;
        self.version += 1;
        self.fingerprint = self.compute_fingerprint();
        Ok(true)
    }

    /// A fingerprint of every robot's position (and light, with lights), FNV-1a over slots in
    /// order: run logs carry it so a replay can confirm it reaches the same configurations.
    pub fn fingerprint(&self) -> u64 {
        self.fingerprint
    }

    fn compute_fingerprint(&self) -> u64 {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        let mut eat = |b: u8| {
            h ^= b as u64;
            h = h.wrapping_mul(0x0100_0000_01b3);
        };
        for p in &self.positions {
            for b in p.x.to_le_bytes().into_iter().chain(p.y.to_le_bytes()) {
                eat(b);
            }
        }
        if self.with_lights {
            for &l in &self.lights {
                eat(l);
            }
        }
        h
    }

    /// The invariants the docs state, checked in debug builds: occupancy sums to N and agrees
    /// with the positions, and the multiplicity count is the number of shared vertices.
    fn check_invariants(&self) {
        if cfg!(debug_assertions) && self.positions.len() <= 4096 {
            let total: u64 = self.occupancy.values().map(|&c| c as u64).sum();
            debug_assert_eq!(total, self.positions.len() as u64, "occupancy sums to N");
            debug_assert_eq!(
                self.multiplicity_points,
                self.occupancy.values().filter(|&&c| c >= 2).count()
            );
            debug_assert!(self.occupancy.values().all(|&c| c > 0));
            debug_assert!(
                self.positions.iter().all(|p| self.space.contains(*p)),
                "every robot stands on a node of the space"
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use algorithm::Goal;

    /// A referee that calls any meeting a collision, and whose goal is one vertex for all.
    #[derive(Clone)]
    struct Meetings;
    impl Referee for Meetings {
        fn start(&mut self, positions: &[Point], count: &dyn Fn(Point) -> u32) -> u64 {
            let mut v: Vec<Point> = positions.to_vec();
            v.sort_unstable();
            v.dedup();
            v.into_iter().filter(|p| count(*p) >= 2).count() as u64
        }
        fn judge(&mut self, moved: &[Moved], count: &dyn Fn(Point) -> u32) -> u64 {
            moved.iter().filter(|m| count(m.to) >= 2).count() as u64
        }
        fn goal(&self, positions: &[Point]) -> Goal {
            if positions.windows(2).all(|w| w[0] == w[1]) {
                Goal::Reached
            } else {
                Goal::NotYet {
                    reason: "apart".into(),
                }
            }
        }
        fn box_clone(&self) -> Box<dyn Referee> {
            Box::new(self.clone())
        }
    }

    fn world(v: &[(i64, i64)], lights: bool) -> World {
        World::new(
            v.iter().map(|p| Point::from(*p)).collect(),
            vec![Input(0); v.len()],
            Box::new(Meetings),
            lights,
        )
    }

    #[test]
    fn a_ring_wraps_and_a_move_along_no_edge_is_refused() {
        let mut w = world(&[(0, 0), (3, 0)], false)
            .within(Space::Ring { n: 4 })
            .unwrap();
        assert!(w.apply(&[(1, Move::RIGHT)]).unwrap());
        assert_eq!(w.position(1), Some(Point::new(0, 0)));
        assert_eq!(w.collisions(), 1);
        assert!(!w.apply(&[(0, Move::UP)]).unwrap());
        assert_eq!(w.refused_moves(), 1);
        assert_eq!(w.position(0), Some(Point::new(0, 0)));
        let mut g = world(&[(0, 0)], false)
            .within(Space::FiniteGrid { w: 2, h: 2 })
            .unwrap();
        assert!(!g.apply(&[(0, Move::LEFT)]).unwrap());
        assert!(g.apply(&[(0, Move::UP)]).unwrap());
        assert_eq!(g.refused_moves(), 1);
        assert!(g.teleport(&[(0, Point::new(5, 5))]).is_err());
        let outside = world(&[(0, 0), (4, 0)], false).within(Space::Ring { n: 4 });
        assert!(matches!(outside, Err(MoveError::NotANode { .. })));
    }

    #[test]
    fn simultaneous_moves_are_judged_together() {
        let mut w = world(&[(0, 0), (1, 0), (9, 9)], false);
        assert!(w.apply(&[(0, Move::RIGHT), (1, Move::RIGHT)]).unwrap());
        assert_eq!(w.collisions(), 0);
        assert_eq!(w.moves(), 2);
        assert_eq!(
            w.apply(&[(0, Move::UP), (0, Move::UP)]),
            Err(MoveError::TwiceInBatch(0))
        );
        assert_eq!(w.apply(&[(7, Move::UP)]), Err(MoveError::UnknownSlot(7)));
        assert!(!w.apply(&[(0, Move::Stay)]).unwrap());
        w.apply(&[(0, Move::RIGHT)]).unwrap();
        assert_eq!(w.collisions(), 1);
        assert_eq!(w.max_multiplicity_points(), 1);
        assert_eq!(w.count_at(Point::new(2, 0)), 2);
    }

    #[test]
    fn lights_are_part_of_the_configuration_only_with_lights() {
        let mut w = world(&[(0, 0), (1, 0), (5, 5)], true);
        let (v, f) = (w.version(), w.fingerprint());
        assert!(w.set_light(1, 2).unwrap());
        assert!(w.version() > v && w.fingerprint() != f);
        assert!(!w.set_light(1, 2).unwrap(), "the same colour is no change");
        w.apply(&[(0, Move::RIGHT)]).unwrap();
        let at = w.occupied();
        let shared = at.iter().find(|o| o.at == Point::new(1, 0)).unwrap();
        assert_eq!((shared.count, shared.lights), (2, 0b101));
        let mut dark = world(&[(0, 0), (1, 0)], false);
        assert!(!dark.set_light(0, 1).unwrap());
        assert!(dark.occupied().iter().all(|o| o.lights == 0));
    }

    #[test]
    fn a_teleport_out_of_range_is_refused() {
        let mut w = world(&[(0, 0), (1, 0)], false);
        let far = Point::new(i64::MIN, 0);
        assert!(matches!(
            w.teleport(&[(0, far)]),
            Err(MoveError::OutOfRange { .. })
        ));
        assert_eq!(w.positions()[0], Point::ORIGIN);
        w.teleport(&[(0, Point::new(1, 0))]).unwrap();
        assert_eq!(w.collisions(), 1);
        assert_eq!(w.goal(), Goal::Reached);
    }
}
