//! Byzantine robots (`[scheduler] byzantine`): what the adversary makes them do at each of
//! their activations in the runtimes (a seeded random step, or a step toward the nearest robot),
//! and which slots a count picks. Pure functions of the seed and the configuration, so that a
//! replay recomputes every move; the explorer instead branches over every move.

use crate::Slot;
use grid::{Move, Point, Space};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The stream the Byzantine robots' choices are drawn from, apart from the schedule's.
const BYZANTINE_STREAM: u64 = 0xb12a_471e;

/// How a Byzantine robot moves in a run (`[scheduler] byzantine_strategy`).
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ByzantineStrategy {
    /// Each activation: stay or a step along one of its node's edges, uniformly (seeded by the
    /// run's seed, the robot and the activation).
    #[default]
    Random,
    /// Each activation: a step that brings it closest to the nearest other robot (stay when it
    /// is there), toward the robot and along the edge that come first in node order.
    Nearest,
}

impl ByzantineStrategy {
    pub fn name(self) -> &'static str {
        match self {
            ByzantineStrategy::Random => "random",
            ByzantineStrategy::Nearest => "nearest",
        }
    }
}

/// The world move Byzantine robot `slot` makes at its activation `seq`, standing in `positions`
/// (every robot's node, `positions[slot]` its own) of `space`.
pub fn byzantine_move(
    strategy: ByzantineStrategy,
    space: Space,
    seed: u64,
    slot: Slot,
    seq: u64,
    positions: &[Point],
) -> Move {
    let Some(&at) = positions.get(slot as usize) else {
        return Move::Stay;
    };
    let moves: Vec<Move> = space.moves_from(at).collect();
    match strategy {
        ByzantineStrategy::Random => {
            let key = seed ^ BYZANTINE_STREAM ^ (u64::from(slot) << 40) ^ seq.rotate_left(17);
            let mut rng = ChaCha8Rng::seed_from_u64(key);
            moves[rng.gen_range(0..moves.len())]
        }
        ByzantineStrategy::Nearest => {
            let target = positions
                .iter()
                .enumerate()
                .filter(|(i, _)| *i != slot as usize)
                .map(|(_, p)| (space.distance(at, *p), *p))
                .min();
            let Some((_, target)) = target else {
                return Move::Stay;
            };
            moves
                .iter()
                .copied()
                .min_by_key(|m| {
                    space
                        .step(at, *m)
                        .map_or(u64::MAX, |q| space.distance(q, target))
                })
                .unwrap_or(Move::Stay)
        }
    }
}

/// The `count` slots of `robots` a Byzantine count names: drawn from the seed, sorted.
pub fn byzantine_slots(seed: u64, robots: usize, count: usize) -> Vec<Slot> {
    let mut slots: Vec<Slot> = (0..robots as Slot).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ BYZANTINE_STREAM);
    slots.shuffle(&mut rng);
    slots.truncate(count);
    slots.sort_unstable();
    slots
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn random_moves_follow_edges_and_the_seed_and_nearest_closes_in() {
        let ring = Space::Ring { n: 6 };
        let at = [Point::new(0, 0), Point::new(3, 0)];
        let mut seen = std::collections::HashSet::new();
        for seq in 0..60 {
            let m = byzantine_move(ByzantineStrategy::Random, ring, 7, 0, seq, &at);
            assert!(ring.step(at[0], m).is_some(), "{m:?} leaves the ring");
            assert_eq!(
                m,
                byzantine_move(ByzantineStrategy::Random, ring, 7, 0, seq, &at)
            );
            seen.insert(m);
        }
        assert_eq!(seen.len(), 3, "stay, left and right all come: {seen:?}");
        // Nearest on the grid: from (0, 0) toward (3, 1) and not toward (-5, 0).
        let grid = [Point::new(0, 0), Point::new(3, 1), Point::new(-5, 0)];
        let m = byzantine_move(ByzantineStrategy::Nearest, Space::Grid, 1, 0, 1, &grid);
        let to = Space::Grid.step(grid[0], m).unwrap();
        assert_eq!(Space::Grid.distance(to, grid[1]), 3);
        let met = [Point::new(2, 2), Point::new(2, 2)];
        let m = byzantine_move(ByzantineStrategy::Nearest, Space::Grid, 1, 0, 1, &met);
        assert_eq!(m, Move::Stay);
        assert_eq!(byzantine_slots(3, 5, 2).len(), 2);
        assert_eq!(byzantine_slots(3, 5, 2), byzantine_slots(3, 5, 2));
    }
}
