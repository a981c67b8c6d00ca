//! Terminating exploration of a ring by three myopic luminous robots (Ooshita and Tixeuil,
//! Information and Computation 2022, Algorithm 2): FSYNC, visibility 1, two persistent colours
//! W (0) and G (1), no chirality. The rules are those `docs/algorithms/ring.md` states.
//!
//! A rule is written for one orientation and holds in its mirror too: each rule is tried as
//! written, then mirrored, before the next. The problem remembers the visited nodes; the goal
//! is every node visited, and the problem is terminating: the run must also end.

use crate::ring_gathering_3::{ring_nodes, GEN_AXES};
use crate::ring_view::at;
use algorithm::params::{self, ParamError, ParamInfo, Table};
use algorithm::{
    Axes, Configured, Decision, GenRequest, Generated, Goal, Input, Label, LabelInfo, Look,
    ModelOptions, Moved, Multiplicity, Plugin, Problem, Referee, Refusal, Requirements, Robogram,
    RobotCount, Start, Synchrony, Visibility,
};
use grid::{Move, Point, Space, SpaceKind};
use std::collections::BTreeSet;
use std::sync::Arc;

pub struct RingExplorationLuminous;

pub static PLUGIN: RingExplorationLuminous = RingExplorationLuminous;

const W: u8 = 0;
const G: u8 = 1;

const LABELS: [LabelInfo; 6] = [
    LabelInfo::regular("g_leaves"),
    LabelInfo::regular("w_joins_g"),
    LabelInfo::regular("become_g"),
    LabelInfo::regular("w_between"),
    LabelInfo::regular("w_between_gs"),
    LabelInfo::regular("idle"),
];
const IDLE: Label = Label(5);

const ROBOT_KEYS: [ParamInfo; 1] = [ParamInfo {
    key: "light",
    help: "the robot's starting colour: 0 (W) or 1 (G)",
    required: false,
}];

/// What one node shows, for the rules: empty, or exactly one robot of one colour; anything
/// else (a tower, a node beyond sight) matches no "single" guard.
#[derive(Copy, Clone, PartialEq, Eq, Debug)]
enum Node {
    Empty,
    Single(u8),
    Other,
}

fn node(look: &Look, x: i64) -> Node {
    match at(look, x) {
        None => Node::Empty,
        Some(c) if c.count == 1 && c.lights.count_ones() == 1 => {
            Node::Single(c.lights.trailing_zeros() as u8)
        }
        Some(_) => Node::Other,
    }
}

struct Rules;

/// The rules for one orientation: what the robot at `h` with neighbours `left` and `right`
/// does (a move towards "right" is +1), or `None` when no rule matches.
fn rule(h: Node, left: Node, right: Node) -> Option<(i64, Option<u8>, usize)> {
    use Node::{Empty, Single};
    match (h, left, right) {
        (Single(G), Empty, Single(W)) => Some((-1, None, 0)),
        (Single(W), Empty, Single(G)) => Some((1, None, 1)),
        (Single(W), Empty, Single(W)) => Some((0, Some(G), 2)),
        (Single(W), Single(G), Single(W)) => Some((-1, None, 3)),
        (Single(W), Single(G), Single(G)) => Some((-1, None, 4)),
        _ => None,
    }
}

impl Robogram for Rules {
    fn decide(&self, look: &Look, _input: Input) -> Decision {
        let (h, l, r) = (node(look, 0), node(look, -1), node(look, 1));
        // Each rule as written, then mirrored, in the paper's order.
        let found = (0..5).find_map(|k| {
            [(rule(h, l, r), 1), (rule(h, r, l), -1)]
                .into_iter()
                .find_map(|(m, sign)| m.filter(|m| m.2 == k).map(|(mv, c, k)| (mv * sign, c, k)))
        });
        let Some((mv, color, k)) = found else {
            return Decision::stay(IDLE);
        };
        let step = match mv {
            1 => Move::RIGHT,
            -1 => Move::LEFT,
            _ => Move::Stay,
        };
        let d = Decision::step(step, Label(k as u8));
        match color {
            Some(c) => d.with_light(c),
            None => d,
        }
    }
}

/// The referee: remembers the visited nodes (every robot's node at the start and after every
/// move); the goal is every node visited.
#[derive(Clone)]
struct Visits {
    nodes: Option<u32>,
    visited: BTreeSet<Point>,
}

impl Referee for Visits {
    fn start(&mut self, positions: &[Point], _: &dyn Fn(Point) -> u32) -> u64 {
        self.visited.extend(positions.iter().copied());
        0
    }

    fn judge(&mut self, moved: &[Moved], _: &dyn Fn(Point) -> u32) -> u64 {
        self.visited.extend(moved.iter().map(|m| m.to));
        0
    }

    fn goal(&self, positions: &[Point]) -> Goal {
        let seen = self.visited.len()
            + positions
                .iter()
                .filter(|p| !self.visited.contains(p))
                .count();
        match self.nodes {
            Some(n) if seen as u64 >= u64::from(n) => Goal::Reached,
            _ => Goal::NotYet {
                reason: format!("{seen} nodes visited"),
            },
        }
    }

    fn memory(&self) -> Vec<Point> {
        self.visited.iter().copied().collect()
    }

    fn restore(&mut self, memory: &[Point]) {
        self.visited = memory.iter().copied().collect();
    }

    fn box_clone(&self) -> Box<dyn Referee> {
        Box::new(self.clone())
    }
}

struct Exploration {
    nodes: Option<u32>,
}

impl Problem for Exploration {
    fn check_start(&self, start: &Start) -> Result<(), Refusal> {
        if start.positions.len() != 3 {
            return Err(Refusal {
                field: "robots".into(),
                reason: format!(
                    "the algorithm explores with exactly 3 robots; the scenario has {}",
                    start.positions.len()
                ),
            });
        }
        Ok(())
    }

    fn referee(&self, _inputs: &[Input]) -> Box<dyn Referee> {
        Box::new(Visits {
            nodes: self.nodes,
            visited: BTreeSet::new(),
        })
    }

    fn terminating(&self) -> bool {
        true
    }
}

impl Plugin for RingExplorationLuminous {
    fn name(&self) -> &'static str {
        "ring-exploration-luminous"
    }

    fn summary(&self) -> &'static str {
        "terminating ring exploration by 3 myopic robots with 2 colours (Ooshita and Tixeuil, \
         2022): FSYNC, visibility 1, no chirality"
    }

    fn params(&self) -> &'static [ParamInfo] {
        &[]
    }

    fn robot_keys(&self) -> &'static [ParamInfo] {
        &ROBOT_KEYS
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
            multiplicity: Multiplicity::Strong,
            colors: 2,
            spaces: &[SpaceKind::Ring],
            ..Requirements::default()
        }
    }

    fn input(&self, robot: &Table) -> Result<Input, ParamError> {
        params::refuse_unknown(robot, &ROBOT_KEYS)?;
        match robot.get("light") {
            None => Ok(Input(0)),
            Some(v) => match v.as_integer() {
                Some(c @ 0..=1) => Ok(Input(c as u32)),
                _ => Err(ParamError::new(
                    "light",
                    format!("{v} is not 0 (W) or 1 (G)"),
                )),
            },
        }
    }

    fn input_table(&self, input: Input) -> Table {
        let mut t = Table::new();
        if input.0 != 0 {
            t.insert("light".into(), i64::from(input.0).into());
        }
        t
    }

    fn starting_light(&self, input: Input) -> u8 {
        input.0 as u8
    }

    fn input_is_only_a_starting_light(&self) -> bool {
        true
    }

    fn configure(&self, params: &Table, model: &ModelOptions) -> Result<Configured, ParamError> {
        params::refuse_unknown(params, &[])?;
        Ok(Configured {
            robogram: Arc::new(Rules),
            problem: Arc::new(Exploration {
                nodes: match model.space {
                    Space::Ring { n } => Some(n),
                    _ => None,
                },
            }),
        })
    }

    fn gen_axes(&self) -> &'static [ParamInfo] {
        &GEN_AXES
    }

    fn generate(&self, req: &GenRequest) -> Result<Generated, String> {
        if req.robots != 3 {
            return Err(format!(
                "ring-exploration-luminous explores with 3 robots, not {}",
                req.robots
            ));
        }
        let n = ring_nodes(req)?;
        // The paper's starts: nodes 0, 1, 2 with colours WWW, GWW, WWG or GWG.
        let colours = [[W, W, W], [G, W, W], [W, W, G], [G, W, G]][(req.seed % 4) as usize];
        Ok(Generated {
            positions: (0..3).map(|x| Point::new(x, 0)).collect(),
            inputs: colours.iter().map(|&c| Input(c as u32)).collect(),
            params: Table::new(),
            model: ModelOptions {
                space: Space::Ring { n },
                multiplicity: Multiplicity::Strong,
                visibility: Visibility::Radius(1),
                axes: Axes::None,
                colors: 2,
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(n: u32) -> ModelOptions {
        ModelOptions {
            space: Space::Ring { n },
            multiplicity: Multiplicity::Strong,
            visibility: Visibility::Radius(1),
            axes: Axes::None,
            colors: 2,
        }
    }

    /// The physical step (+1, -1, 0) and new colour of robot `me` in each orientation.
    fn decisions(n: u32, robots: &[(i64, u8)], me: usize) -> Vec<(i64, Option<u8>)> {
        crate::ring_view::decisions_of(&Rules, &model(n), robots, me)
    }

    #[test]
    fn each_rule_in_both_orientations() {
        // single(h, G), left empty, single(right, W): move left; mirrored: move right.
        assert_eq!(decisions(8, &[(3, G), (4, W)], 0), [(-1, None)]);
        assert_eq!(decisions(8, &[(3, G), (2, W)], 0), [(1, None)]);
        // single(h, W), left empty, single(right, G): onto the G robot.
        assert_eq!(decisions(8, &[(3, W), (4, G)], 0), [(1, None)]);
        assert_eq!(decisions(8, &[(3, W), (2, G)], 0), [(-1, None)]);
        // single(h, W), one side empty, single(other side, W): become G.
        assert_eq!(decisions(8, &[(3, W), (4, W)], 0), [(0, Some(G))]);
        // single(h, W) between G (left) and W (right): move left, towards G.
        assert_eq!(decisions(8, &[(2, G), (3, W), (4, W)], 1), [(-1, None)]);
        assert_eq!(decisions(8, &[(4, G), (3, W), (2, W)], 1), [(1, None)]);
        // Between two Gs: either way.
        assert_eq!(
            decisions(8, &[(2, G), (3, W), (4, G)], 1),
            [(-1, None), (1, None)]
        );
        // Nothing matches: a tower, or no neighbour.
        assert_eq!(decisions(8, &[(3, W)], 0), [(0, None)]);
        assert_eq!(decisions(8, &[(3, W), (3, G), (4, W)], 2), [(0, None)]);
    }

    #[test]
    fn the_referee_remembers_visits_and_wants_every_node() {
        let mut r = Exploration { nodes: Some(4) }.referee(&[]);
        let p = |x| Point::new(x, 0);
        r.start(&[p(0), p(1), p(2)], &|_| 1);
        assert!(matches!(r.goal(&[p(0), p(1), p(2)]), Goal::NotYet { .. }));
        r.judge(
            &[Moved {
                slot: 0,
                from: p(0),
                to: p(3),
            }],
            &|_| 1,
        );
        assert_eq!(r.goal(&[p(3), p(1), p(2)]), Goal::Reached);
        assert_eq!(r.memory().len(), 4);
    }
}
