//! Gathering on a ring by myopic asynchronous luminous robots (Kamei, Lamani, Ooshita,
//! Tixeuil, Wada, OPODIS 2019, Algorithm 1 with visibility 1): three colours W (0), R (1) and
//! B (2), every robot starts W; a robot sees the set of colours at its node and at each
//! neighbour, and its own light. The rules are those `docs/algorithms/ring.md` states.
//!
//! The paper's adversary separates Look, Compute and Move; this runtime's Look and Compute are
//! one event (a light changes at the end of its robot's Look), a stronger model the algorithm
//! also solves. The exhaustive check with the three events apart waits for that adversary.

use crate::ring_gathering_3::{ring_nodes, GEN_AXES};
use crate::ring_view::at;
use algorithm::params::{self, ParamError, ParamInfo, Table};
use algorithm::{
    Axes, Configured, Decision, GatherAnywhere, GenRequest, Generated, Input, Label, LabelInfo,
    Look, ModelOptions, Multiplicity, Plugin, Problem, Referee, Refusal, Requirements, Robogram,
    RobotCount, Start, Synchrony, Visibility,
};
use grid::{Move, Point, Space, SpaceKind};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

pub struct RingGatheringLuminousAsync;

pub static PLUGIN: RingGatheringLuminousAsync = RingGatheringLuminousAsync;

const W: u32 = 1 << 0;
const R: u32 = 1 << 1;
const B: u32 = 1 << 2;
const RED: u8 = 1;
const BLUE: u8 = 2;

const LABELS: [LabelInfo; 8] = [
    LabelInfo::regular("r0_alone"),
    LabelInfo::regular("r1_end_turns_red"),
    LabelInfo::regular("r2_red_steps_in"),
    LabelInfo::regular("r3_blue_steps_in"),
    LabelInfo::regular("r4a_joins_red"),
    LabelInfo::regular("r4b_joins_blue"),
    LabelInfo::regular("r5_red_onto_blue"),
    LabelInfo::regular("idle"),
];
const IDLE: Label = Label(7);

/// The colour set at offset `x` (0: empty).
fn colours(look: &Look, x: i64) -> u32 {
    at(look, x).map_or(0, |c| c.lights)
}

/// The rules for one orientation (`left`, `right` the neighbours' colour sets): the step
/// (+1 right), the new colour and the rule's label, or `None`.
fn rule(own: u8, here: u32, left: u32, right: u32) -> Option<(i64, Option<u8>, u8)> {
    let one_empty = left == 0 || right == 0;
    if left == 0 && right == 0 {
        return Some((0, None, 0));
    }
    if here == W && one_empty {
        return Some((0, Some(RED), 1));
    }
    if here == R && left == 0 && right & W != 0 {
        return Some((1, Some(BLUE), 2));
    }
    if here == B && left == 0 && right & W != 0 {
        return Some((1, Some(RED), 3));
    }
    if own == 0 && here & R != 0 && one_empty {
        return Some((0, Some(RED), 4));
    }
    if own == 0 && here & B != 0 && one_empty {
        return Some((0, Some(BLUE), 5));
    }
    if here == R && left == 0 && right == B {
        return Some((1, Some(BLUE), 6));
    }
    None
}

struct Rules;

impl Robogram for Rules {
    fn decide(&self, look: &Look, _input: Input) -> Decision {
        let own = look.light();
        let (here, l, r) = (colours(look, 0), colours(look, -1), colours(look, 1));
        // First match, each rule as written or mirrored: the written form of a rule comes first.
        let mut best: Option<(i64, Option<u8>, u8)> = None;
        for (m, sign) in [(rule(own, here, l, r), 1), (rule(own, here, r, l), -1)] {
            if let Some((mv, c, k)) = m {
                if best.is_none_or(|b| k < b.2) {
                    best = Some((mv * sign, c, k));
                }
            }
        }
        let Some((mv, colour, k)) = best else {
            return Decision::stay(IDLE);
        };
        let step = match mv {
            1 => Move::RIGHT,
            -1 => Move::LEFT,
            _ => Move::Stay,
        };
        let d = Decision::step(step, Label(k));
        match colour {
            Some(c) => d.with_light(c),
            None => d,
        }
    }
}

/// The paper's starts: the occupied nodes form one block of at least 3 and an odd number of
/// nodes, with at least 2 empty nodes outside it.
fn block_problem(positions: &[Point], n: u32) -> Option<String> {
    let mut occupied: Vec<i64> = positions.iter().map(|p| p.x).collect();
    occupied.sort_unstable();
    occupied.dedup();
    let k = occupied.len() as u32;
    if k < 3 || k.is_multiple_of(2) {
        return Some(format!(
            "the robots occupy {k} nodes: the algorithm starts from an odd number of at least 3"
        ));
    }
    if n < k + 2 {
        return Some(format!(
            "{k} occupied nodes leave fewer than 2 empty nodes on a ring of {n}"
        ));
    }
    // One block: exactly one occupied node whose left neighbour is empty.
    let set: std::collections::HashSet<i64> = occupied.iter().copied().collect();
    let starts = occupied
        .iter()
        .filter(|&&x| !set.contains(&(x - 1).rem_euclid(n as i64)))
        .count();
    (starts != 1).then(|| "the occupied nodes do not form one block of consecutive nodes".into())
}

struct Gathering;

impl Problem for Gathering {
    fn check_start(&self, start: &Start) -> Result<(), Refusal> {
        let Space::Ring { n } = start.model.space else {
            return Ok(());
        };
        match block_problem(start.positions, n) {
            Some(reason) => Err(Refusal {
                field: "robots".into(),
                reason,
            }),
            None => Ok(()),
        }
    }

    fn referee(&self, _inputs: &[Input]) -> Box<dyn Referee> {
        Box::new(GatherAnywhere)
    }

    /// Byzantine gathering: the correct robots gather.
    fn has_byzantine_rule(&self) -> bool {
        true
    }
}

impl Plugin for RingGatheringLuminousAsync {
    fn name(&self) -> &'static str {
        "ring-gathering-luminous-async"
    }

    fn summary(&self) -> &'static str {
        "gathering on a ring by myopic luminous robots with 3 colours (Kamei et al., OPODIS \
         2019): ASYNC, visibility 1, colour sets only, no chirality"
    }

    fn params(&self) -> &'static [ParamInfo] {
        &[]
    }

    fn labels(&self) -> &'static [LabelInfo] {
        &LABELS
    }

    fn synchrony(&self) -> Synchrony {
        Synchrony::Async
    }

    fn robot_count(&self) -> RobotCount {
        RobotCount::AtLeast(3)
    }

    fn requires(&self) -> Requirements {
        Requirements {
            colors: 3,
            spaces: &[SpaceKind::Ring],
            ..Requirements::default()
        }
    }

    fn input(&self, robot: &Table) -> Result<Input, ParamError> {
        params::refuse_unknown(robot, &[])?;
        Ok(Input(0))
    }

    fn configure(&self, params: &Table, _model: &ModelOptions) -> Result<Configured, ParamError> {
        params::refuse_unknown(params, &[])?;
        Ok(Configured {
            robogram: Arc::new(Rules),
            problem: Arc::new(Gathering),
        })
    }

    fn gen_axes(&self) -> &'static [ParamInfo] {
        &GEN_AXES
    }

    fn generate(&self, req: &GenRequest) -> Result<Generated, String> {
        let n = ring_nodes(req)?;
        if req.robots < 3 {
            return Err(format!(
                "{} robots: the algorithm's starts need at least 3",
                req.robots
            ));
        }
        // The largest odd block (at least 3 nodes) that leaves 2 nodes empty and that the
        // robots can fill, then the robots dealt onto it: every block node at least once.
        let most = (n.saturating_sub(2) as usize).min(req.robots);
        let k = if most % 2 == 1 { most } else { most - 1 };
        if k < 3 {
            return Err(format!(
                "a ring of {n} nodes is too small for the algorithm's starts"
            ));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(req.seed);
        let mut positions: Vec<Point> = (0..k as i64).map(|x| Point::new(x, 0)).collect();
        positions.extend((k..req.robots).map(|_| Point::new(rng.gen_range(0..k as i64), 0)));
        positions.sort_unstable();
        Ok(Generated {
            inputs: vec![Input(0); req.robots],
            positions,
            params: Table::new(),
            model: ModelOptions {
                space: Space::Ring { n },
                multiplicity: Multiplicity::None,
                visibility: Visibility::Radius(1),
                axes: Axes::None,
                colors: 3,
            },
        })
    }

    fn allows_towers_at_start(&self) -> bool {
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(n: u32) -> ModelOptions {
        ModelOptions {
            space: Space::Ring { n },
            multiplicity: Multiplicity::None,
            visibility: Visibility::Radius(1),
            axes: Axes::None,
            colors: 3,
        }
    }

    /// Robot `me`'s (physical step, new colour) in each orientation.
    fn decisions(robots: &[(i64, u8)], me: usize) -> Vec<(i64, Option<u8>)> {
        crate::ring_view::decisions_of(&Rules, &model(9), robots, me)
    }

    #[test]
    fn each_rule_in_both_orientations() {
        // R0: nobody next to it.
        assert_eq!(decisions(&[(4, 0)], 0), [(0, None)]);
        // R1: a W end of the block turns red.
        assert_eq!(decisions(&[(3, 0), (4, 0)], 0), [(0, Some(RED))]);
        assert_eq!(decisions(&[(5, 0), (4, 0)], 0), [(0, Some(RED))]);
        // R2: a red end steps in towards W, turning blue (both orientations).
        assert_eq!(decisions(&[(3, 1), (4, 0), (5, 0)], 0), [(1, Some(BLUE))]);
        assert_eq!(decisions(&[(5, 1), (4, 0), (3, 0)], 0), [(-1, Some(BLUE))]);
        // R3: a blue end steps in, turning red.
        assert_eq!(decisions(&[(3, 2), (4, 0), (5, 0)], 0), [(1, Some(RED))]);
        // R4a / R4b: a W robot on a node with red (blue) at a block end takes the colour.
        assert_eq!(decisions(&[(3, 0), (3, 1), (4, 0)], 0), [(0, Some(RED))]);
        assert_eq!(decisions(&[(3, 0), (3, 2), (4, 0)], 0), [(0, Some(BLUE))]);
        // R5: red next to a blue node only: onto it, turning blue.
        assert_eq!(decisions(&[(3, 1), (4, 2)], 0), [(1, Some(BLUE))]);
        // A W robot inside the block: no rule.
        assert_eq!(decisions(&[(3, 0), (4, 0), (5, 0)], 1), [(0, None)]);
    }

    #[test]
    fn starts_are_one_odd_block_with_two_empty_nodes() {
        let p = |v: &[i64]| v.iter().map(|&x| Point::new(x, 0)).collect::<Vec<_>>();
        assert_eq!(block_problem(&p(&[0, 1, 2]), 5), None);
        assert_eq!(block_problem(&p(&[0, 0, 1, 2]), 5), None);
        assert!(block_problem(&p(&[0, 1]), 5).is_some());
        assert!(block_problem(&p(&[0, 1, 2, 3]), 7).is_some());
        assert!(block_problem(&p(&[0, 1, 3]), 7).is_some());
        assert!(block_problem(&p(&[0, 1, 2]), 4).is_some());
    }
}
