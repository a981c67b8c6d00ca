//! Gathering three robots on a ring (Millet, Potop-Butucaru, Sznajder, Tixeuil, SSS 2014,
//! Theorem 9): FSYNC, full visibility, multiplicity detection, no chirality. The rules are the
//! ones `docs/algorithms/ring.md` states; `reading` picks how the antipodal case is read.
//!
//! A robot's Look is the ring as offsets along its own orientation, which the adversary picks
//! at each Look: a rule names "right", and a view that is its own mirror image gives both
//! physical moves (the adversary's frame chooses), as the paper's strategy does.

use crate::ring_view::{others_going_right, random_nodes};
use algorithm::params::{self, ParamError, ParamInfo, Table};
use algorithm::{
    Axes, Configured, Decision, GatherAnywhere, GenRequest, Generated, Input, Label, LabelInfo,
    Look, ModelOptions, Multiplicity, Plugin, Problem, Referee, Refusal, Requirements, Robogram,
    RobotCount, Start, Synchrony, Visibility,
};
use grid::{Move, Point, Space, SpaceKind};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

pub struct RingGathering3;

pub static PLUGIN: RingGathering3 = RingGathering3;

const LABELS: [LabelInfo; 6] = [
    LabelInfo::regular("in_tower"),
    LabelInfo::regular("to_tower"),
    LabelInfo::regular("antipodal"),
    LabelInfo::regular("to_neighbour"),
    LabelInfo::regular("wait"),
    LabelInfo {
        name: "undefined",
        regular: false,
        shows_targets: false,
    },
];
const IN_TOWER: Label = Label(0);
const TO_TOWER: Label = Label(1);
const ANTIPODAL: Label = Label(2);
const TO_NEIGHBOUR: Label = Label(3);
const WAIT: Label = Label(4);
const UNDEFINED: Label = Label(5);

const PARAMS: [ParamInfo; 1] = [ParamInfo {
    key: "reading",
    help: "the antipodal rule: \"strategy\" (default: step either way, the adversary picks) or \
           \"literal\" (stay)",
    required: false,
}];

/// How rule 2 reads a tower at the antipode (N even).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Reading {
    Strategy,
    Literal,
}

struct Rules {
    reading: Reading,
}

impl Robogram for Rules {
    fn decide(&self, look: &Look, _input: Input) -> Decision {
        let Some(n) = look.ring_nodes() else {
            return Decision::stay(UNDEFINED);
        };
        if look.me().is_multiple() {
            return Decision::stay(IN_TOWER);
        }
        let others = others_going_right(look, n);
        match others.as_slice() {
            // The other two on one node t: step to the neighbour strictly closer to t.
            [(d, t)] if t.is_multiple() => {
                if 2 * d == n {
                    match self.reading {
                        Reading::Strategy => Decision::step(Move::RIGHT, ANTIPODAL),
                        Reading::Literal => Decision::stay(ANTIPODAL),
                    }
                } else if 2 * d < n {
                    Decision::step(Move::RIGHT, TO_TOWER)
                } else {
                    Decision::step(Move::LEFT, TO_TOWER)
                }
            }
            // Three distinct nodes: g1, g2 the empty nodes to each neighbouring robot, m those
            // between the two others on the far side.
            [(r1, _), (r2, _)] => {
                let (g1, g2, m) = (r1 - 1, n - r2 - 1, r2 - r1 - 1);
                if m >= g1.max(g2) {
                    Decision::stay(WAIT)
                } else if g2 < g1 {
                    Decision::step(Move::LEFT, TO_NEIGHBOUR)
                } else {
                    // g1 < g2, or equal (a mirror-symmetric view: the frame picks the side).
                    Decision::step(Move::RIGHT, TO_NEIGHBOUR)
                }
            }
            _ => Decision::stay(UNDEFINED),
        }
    }
}

/// The goal: all three on one node. Towers are allowed: no collisions.
struct Gathering;

/// Whether three robots stand on three equally spaced nodes (the start no algorithm gathers).
fn periodic(positions: &[Point], n: u32) -> bool {
    let mut v: Vec<i64> = positions.iter().map(|p| p.x).collect();
    v.sort_unstable();
    v.dedup();
    let n = n as i64;
    v.len() == 3 && n % 3 == 0 && v[1] - v[0] == n / 3 && v[2] - v[1] == n / 3
}

impl Problem for Gathering {
    fn check_start(&self, start: &Start) -> Result<(), Refusal> {
        if start.positions.len() != 3 {
            return Err(Refusal {
                field: "robots".into(),
                reason: format!(
                    "the algorithm gathers exactly 3 robots; the scenario has {}",
                    start.positions.len()
                ),
            });
        }
        if let Space::Ring { n } = start.model.space {
            if periodic(start.positions, n) {
                return Err(Refusal {
                    field: "robots".into(),
                    reason: format!(
                        "three equally spaced robots on a ring of {n} nodes: a periodic start \
                         that no deterministic algorithm gathers"
                    ),
                });
            }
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

impl Plugin for RingGathering3 {
    fn name(&self) -> &'static str {
        "ring-gathering-3"
    }

    fn summary(&self) -> &'static str {
        "three robots gather on a ring (Millet et al., SSS 2014): FSYNC, full visibility, \
         multiplicity detection, no chirality"
    }

    fn params(&self) -> &'static [ParamInfo] {
        &PARAMS
    }

    fn labels(&self) -> &'static [LabelInfo] {
        &LABELS
    }

    fn synchrony(&self) -> Synchrony {
        Synchrony::Fsync
    }

    fn robot_count(&self) -> RobotCount {
        RobotCount::Exactly(3)
    }

    fn requires(&self) -> Requirements {
        Requirements {
            multiplicity: Multiplicity::Weak,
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
        params::refuse_unknown(params, &PARAMS)?;
        let reading = match params::choice(params, "reading", &["strategy", "literal"])? {
            None | Some("strategy") => Reading::Strategy,
            Some(_) => Reading::Literal,
        };
        Ok(Configured {
            robogram: Arc::new(Rules { reading }),
            problem: Arc::new(Gathering),
        })
    }

    fn gen_axes(&self) -> &'static [ParamInfo] {
        &GEN_AXES
    }

    fn generate(&self, req: &GenRequest) -> Result<Generated, String> {
        if req.robots != 3 {
            return Err(format!(
                "ring-gathering-3 gathers 3 robots, not {}",
                req.robots
            ));
        }
        let n = ring_nodes(req)?;
        let mut rng = ChaCha8Rng::seed_from_u64(req.seed);
        let positions = loop {
            let v = random_nodes(&mut rng, 3, n);
            if !periodic(&v, n) {
                break v;
            }
        };
        Ok(Generated {
            inputs: vec![Input(0); 3],
            positions,
            params: Table::new(),
            model: ModelOptions {
                space: Space::Ring { n },
                multiplicity: Multiplicity::Strong,
                visibility: Visibility::Unlimited,
                axes: Axes::None,
                colors: 0,
            },
        })
    }

    fn allows_towers_at_start(&self) -> bool {
        true
    }
}

/// The generator's axis: the ring's size.
pub(crate) const GEN_AXES: [ParamInfo; 1] = [ParamInfo {
    key: "nodes",
    help: "the ring's number of nodes (default 8)",
    required: false,
}];

/// The ring size a generator request asks for.
pub(crate) fn ring_nodes(req: &GenRequest) -> Result<u32, String> {
    match req.space {
        Some(Space::Ring { n }) => return Ok(n),
        Some(other) => {
            return Err(format!(
                "it runs on rings only, not on a {}",
                other.describe()
            ))
        }
        None => {}
    }
    let n = req.axis("nodes").unwrap_or(8);
    u32::try_from(n)
        .ok()
        .filter(|n| (grid::MIN_RING_NODES..=grid::MAX_SPACE_SIDE).contains(n))
        .ok_or_else(|| {
            format!(
                "nodes = {n}: a ring has 3 to {} nodes",
                grid::MAX_SPACE_SIDE
            )
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use algorithm::{activate, Occupied};
    use grid::Iso;
    use proptest::prelude::*;

    fn model(n: u32) -> ModelOptions {
        ModelOptions {
            space: Space::Ring { n },
            multiplicity: Multiplicity::Strong,
            ..ModelOptions::default()
        }
    }

    fn snapshot(nodes: &[i64]) -> Vec<Occupied> {
        let mut v: Vec<i64> = nodes.to_vec();
        v.sort_unstable();
        let mut out: Vec<Occupied> = Vec::new();
        for x in v {
            match out.last_mut() {
                Some(o) if o.at.x == x => o.count += 1,
                _ => out.push(Occupied {
                    at: Point::new(x, 0),
                    count: 1,
                    lights: 0,
                }),
            }
        }
        out
    }

    /// The physical moves (as node steps +1 / -1 / 0) the robot at `me` may make, over both
    /// orientations.
    fn moves(reading: Reading, n: u32, nodes: &[i64], me: i64) -> Vec<i64> {
        let m = model(n);
        let mut v: Vec<i64> = m
            .frames()
            .iter()
            .map(|&f| {
                let a = activate(
                    &Rules { reading },
                    &snapshot(nodes),
                    Point::new(me, 0),
                    0,
                    f,
                    &m,
                    Input(0),
                )
                .unwrap();
                a.world_move.vector().x
            })
            .collect();
        v.sort_unstable();
        v.dedup();
        v
    }

    #[test]
    fn each_rule_in_both_orientations() {
        // Rule 1: a robot in a tower stays.
        assert_eq!(moves(Reading::Strategy, 7, &[0, 0, 3], 0), [0]);
        // Rule 2: the single robot steps towards the tower, the shorter way round.
        assert_eq!(moves(Reading::Strategy, 7, &[0, 0, 3], 3), [-1]);
        assert_eq!(moves(Reading::Strategy, 7, &[0, 0, 4], 4), [1]);
        // The antipodal tower: either way (strategy), or stay (literal).
        assert_eq!(moves(Reading::Strategy, 4, &[0, 0, 2], 2), [-1, 1]);
        assert_eq!(moves(Reading::Literal, 4, &[0, 0, 2], 2), [0]);
        // Rule 3: {0, 1, 4} on 8 nodes: the robot at 4 has gaps 2 and 3 to its neighbours, m = 0
        // < 3: it steps towards the smaller gap (node 1's side, down).
        assert_eq!(moves(Reading::Strategy, 8, &[0, 1, 4], 4), [-1]);
        // Robot 0: gaps 0 and 3, m = 2 < 3: it steps towards node 1.
        assert_eq!(moves(Reading::Strategy, 8, &[0, 1, 4], 0), [1]);
        // Robot 1: gaps 0 and 2 and m = 3: it waits.
        assert_eq!(moves(Reading::Strategy, 8, &[0, 1, 4], 1), [0]);
        // Equal gaps: a symmetric view, either side.
        assert_eq!(moves(Reading::Strategy, 8, &[0, 3, 5], 0), [-1, 1]);
    }

    #[test]
    fn the_periodic_start_is_refused_and_towers_are_allowed() {
        let m = model(6);
        let start = |p: &[Point]| {
            Gathering.check_start(&Start {
                positions: p,
                inputs: &[Input(0); 3],
                model: &m,
            })
        };
        let pts = |v: [i64; 3]| v.map(|x| Point::new(x, 0));
        assert!(start(&pts([0, 2, 4])).is_err());
        assert!(start(&pts([0, 0, 3])).is_ok());
        assert!(start(&pts([0, 1, 3])).is_ok());
    }

    proptest! {
        /// Under random FSYNC schedules (random frames each round) the robots gather from every
        /// non-periodic start, within a bound of rounds.
        #[test]
        fn random_fsync_schedules_gather(n in 4u32..13, a in 0i64..13, b in 0i64..13,
                                          seed in any::<u64>()) {
            let mut nodes = vec![0, a % n as i64, b % n as i64];
            let points: Vec<Point> = nodes.iter().map(|&x| Point::new(x, 0)).collect();
            prop_assume!(!periodic(&points, n));
            let m = model(n);
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            for _ in 0..4 * n {
                let snap = snapshot(&nodes);
                nodes = nodes.iter().map(|&me| {
                    use rand::Rng;
                    let f: Iso = m.frames()[rng.gen_range(0..m.frames().len())];
                    let a = activate(&Rules { reading: Reading::Strategy }, &snap,
                                     Point::new(me, 0), 0, f, &m, Input(0)).unwrap();
                    prop_assert!(LABELS[a.decision.label.0 as usize].regular);
                    Ok((me + a.world_move.vector().x).rem_euclid(n as i64))
                }).collect::<Result<_, _>>()?;
            }
            prop_assert!(nodes.windows(2).all(|w| w[0] == w[1]), "{:?} on {}", nodes, n);
        }
    }
}
