//! Stand-up rendezvous of two robots on a ring with one crash (Bramas, Kamei, Lamani, Tixeuil,
//! SIROCCO 2024): FSYNC, full visibility, occupancy only. A robot steps to the neighbour
//! strictly closer to the other robot, and stays when both are equally close or they meet.
//!
//! The adversary may crash one robot before any round (`crash-stop` faults in runs); the
//! crashed robot stays and is still seen. The exhaustive check with a crashing adversary waits
//! for the explorer's crash faults; runs and random schedules check it now.

use crate::ring_gathering_3::{ring_nodes, GEN_AXES};
use crate::ring_view::others_going_right;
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

pub struct RingStandupRendezvous;

pub static PLUGIN: RingStandupRendezvous = RingStandupRendezvous;

const LABELS: [LabelInfo; 4] = [
    LabelInfo::regular("met"),
    LabelInfo::regular("closer"),
    LabelInfo::regular("equidistant"),
    LabelInfo {
        name: "undefined",
        regular: false,
        shows_targets: false,
    },
];

struct Rules;

impl Robogram for Rules {
    fn decide(&self, look: &Look, _input: Input) -> Decision {
        let Some(n) = look.ring_nodes() else {
            return Decision::stay(Label(3));
        };
        match others_going_right(look, n).as_slice() {
            [] => Decision::stay(Label(0)),
            [(d, _)] if 2 * d == n => Decision::stay(Label(2)),
            [(d, _)] if 2 * d < n => Decision::step(Move::RIGHT, Label(1)),
            [_] => Decision::step(Move::LEFT, Label(1)),
            _ => Decision::stay(Label(3)),
        }
    }
}

struct Rendezvous;

impl Problem for Rendezvous {
    fn check_start(&self, start: &Start) -> Result<(), Refusal> {
        if start.positions.len() != 2 {
            return Err(Refusal {
                field: "robots".into(),
                reason: format!(
                    "rendezvous is for 2 robots; the scenario has {}",
                    start.positions.len()
                ),
            });
        }
        Ok(())
    }

    fn referee(&self, _inputs: &[Input]) -> Box<dyn Referee> {
        Box::new(GatherAnywhere)
    }

    /// Byzantine gathering: the correct robots gather.
    fn has_byzantine_rule(&self) -> bool {
        true
    }
}

impl Plugin for RingStandupRendezvous {
    fn name(&self) -> &'static str {
        "ring-standup-rendezvous"
    }

    fn summary(&self) -> &'static str {
        "rendezvous of 2 robots on a ring despite one crash (Bramas et al., SIROCCO 2024): \
         FSYNC, full visibility, occupancy only"
    }

    fn params(&self) -> &'static [ParamInfo] {
        &[]
    }

    fn labels(&self) -> &'static [LabelInfo] {
        &LABELS
    }

    fn synchrony(&self) -> Synchrony {
        Synchrony::Fsync
    }

    fn robot_count(&self) -> RobotCount {
        RobotCount::Exactly(2)
    }

    fn requires(&self) -> Requirements {
        Requirements {
            unlimited_visibility: true,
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
            problem: Arc::new(Rendezvous),
        })
    }

    fn gen_axes(&self) -> &'static [ParamInfo] {
        &GEN_AXES
    }

    fn generate(&self, req: &GenRequest) -> Result<Generated, String> {
        if req.robots != 2 {
            return Err(format!("rendezvous is for 2 robots, not {}", req.robots));
        }
        let n = ring_nodes(req)?;
        if n % 2 == 1 || n < 6 {
            return Err(format!(
                "the paper's starts are on even rings of 6 nodes or more, not {n}"
            ));
        }
        // An even distance d, 2 <= d < n, 2d != n.
        let choices: Vec<i64> = (2..n as i64)
            .step_by(2)
            .filter(|d| 2 * d != n as i64)
            .collect();
        let mut rng = ChaCha8Rng::seed_from_u64(req.seed);
        let d = choices[rng.gen_range(0..choices.len())];
        Ok(Generated {
            positions: vec![Point::new(0, 0), Point::new(d, 0)],
            inputs: vec![Input(0); 2],
            params: Table::new(),
            model: ModelOptions {
                space: Space::Ring { n },
                multiplicity: Multiplicity::None,
                visibility: Visibility::Unlimited,
                axes: Axes::None,
                colors: 0,
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use algorithm::{activate, Occupied};

    fn step(n: u32, me: i64, other: i64) -> Vec<i64> {
        let m = ModelOptions {
            space: Space::Ring { n },
            multiplicity: Multiplicity::None,
            ..ModelOptions::default()
        };
        let mut nodes = vec![me, other];
        nodes.sort_unstable();
        nodes.dedup();
        let snap: Vec<Occupied> = nodes
            .iter()
            .map(|&x| Occupied {
                at: Point::new(x, 0),
                count: 1,
                lights: 0,
            })
            .collect();
        let mut v: Vec<i64> = m
            .frames()
            .iter()
            .map(|&f| {
                activate(&Rules, &snap, Point::new(me, 0), 0, f, &m, Input(0))
                    .unwrap()
                    .world_move
                    .vector()
                    .x
            })
            .collect();
        v.sort_unstable();
        v.dedup();
        v
    }

    #[test]
    fn each_rule_in_both_orientations() {
        assert_eq!(step(8, 0, 2), [1]);
        assert_eq!(step(8, 2, 0), [-1]);
        assert_eq!(step(8, 0, 6), [-1]);
        assert_eq!(step(8, 0, 4), [0], "equidistant: stay");
        assert_eq!(step(8, 3, 3), [0], "met: stay");
    }

    /// Both robots move, or one is crashed and the other walks to it: they meet, from every
    /// start of the paper's family, and stay together.
    #[test]
    fn they_meet_from_every_start_with_and_without_a_crash() {
        for n in (6..=20u32).step_by(2) {
            for d in (2..n as i64).step_by(2).filter(|d| 2 * d != n as i64) {
                for crash in [None, Some(0usize), Some(1)] {
                    for crash_at in 0..n as usize {
                        let mut at = [0i64, d];
                        for round in 0..2 * n as usize {
                            let moves: Vec<i64> = (0..2)
                                .map(|i| {
                                    let dead = crash == Some(i) && round >= crash_at;
                                    if dead {
                                        0
                                    } else {
                                        step(n, at[i], at[1 - i])[0]
                                    }
                                })
                                .collect();
                            for i in 0..2 {
                                at[i] = (at[i] + moves[i]).rem_euclid(n as i64);
                            }
                        }
                        assert_eq!(at[0], at[1], "n {n} d {d} crash {crash:?} at {crash_at}");
                    }
                }
            }
        }
    }
}
