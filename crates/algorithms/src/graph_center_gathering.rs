//! Gathering on a small port-labelled graph by walking to its distinguished centre: the
//! node of least eccentricity whose rooted view (the graph seen from it with its ports) is the
//! smallest. Full visibility, any multiplicity detection, ASYNC.
//!
//! Every robot sees the whole graph from where it stands, so every robot names the same node:
//! the centre's definition uses the port structure only, never where the robots are. A robot
//! steps by the smallest port that brings it one hop closer, and stays once there. Robots walk
//! independent shortest paths to a fixed node, so under any fair scheduler every robot arrives
//! and stays: the robots gather, whatever the timing.
//!
//! Where several centres have the same view (a port-preserving automorphism maps one onto the
//! other), the graph alone cannot name one: each robot then walks to the nearest of them, and
//! stays where two are equally near. The robots gather exactly when all of them have the same
//! nearest centre; the explorer tells, start by start, which do (such graphs are the ones with
//! symmetries, so they also exercise the explorer's reduction by automorphisms).

use algorithm::params::{self, ParamError, ParamInfo, Table};
use algorithm::{
    Configured, Decision, GatherAnywhere, GenRequest, Generated, Input, Label, LabelInfo, Look,
    ModelOptions, Multiplicity, Plugin, Problem, Referee, Refusal, Requirements, Robogram,
    RobotCount, Start, Synchrony, Visibility,
};
use grid::graph::{distances_from, rooted_view};
use grid::{Move, Point, Space, SpaceKind};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

pub struct GraphCenterGathering;

pub static PLUGIN: GraphCenterGathering = GraphCenterGathering;

const ARRIVED: Label = Label(0);
const TOWARD: Label = Label(1);
const TIED: Label = Label(2);
const UNDEFINED: Label = Label(3);

const LABELS: [LabelInfo; 4] = [
    LabelInfo::regular("arrived"),
    LabelInfo::regular("toward-centre"),
    LabelInfo::regular("two-centres-equally-near"),
    LabelInfo {
        name: "undefined",
        regular: false,
        shows_targets: false,
    },
];

/// The distinguished centres of the graph `ports` (node v's neighbours in port order): among
/// the nodes of least eccentricity, those whose rooted view is the smallest. One, unless a
/// port-preserving automorphism maps one centre onto another (the graph alone cannot tell
/// them apart).
pub fn distinguished_centres(ports: &[Vec<u32>]) -> Vec<u32> {
    let n = ports.len() as u32;
    let eccentricity = |v: u32| distances_from(ports, v).into_iter().max().unwrap_or(0);
    let Some(least) = (0..n).map(eccentricity).min() else {
        return Vec::new();
    };
    let mut centres: Vec<(Vec<Vec<Option<u32>>>, u32)> = (0..n)
        .filter(|&v| eccentricity(v) == least)
        .map(|v| {
            let view = rooted_view(ports, v, None);
            (view.nodes.into_iter().map(|b| b.neighbours).collect(), v)
        })
        .collect();
    centres.sort();
    let smallest = centres.first().map(|c| c.0.clone());
    centres
        .into_iter()
        .filter(|c| Some(&c.0) == smallest.as_ref())
        .map(|c| c.1)
        .collect()
}

struct Walk;

impl Robogram for Walk {
    fn decide(&self, look: &Look, _input: Input) -> Decision {
        // The robot's own node is ball node 0.
        let Some(ports) = look.ball().and_then(|b| b.whole_graph()) else {
            return Decision::stay(UNDEFINED);
        };
        // The robot's own node is 0: the nearest centre, if one is nearest.
        let from_me = distances_from(&ports, 0);
        let centres = distinguished_centres(&ports);
        let Some(nearest) = centres.iter().map(|&c| from_me[c as usize]).min() else {
            return Decision::stay(UNDEFINED);
        };
        let mut equally_near = centres.iter().filter(|&&c| from_me[c as usize] == nearest);
        let (Some(&centre), None) = (equally_near.next(), equally_near.next()) else {
            return Decision::stay(TIED);
        };
        if centre == 0 {
            return Decision::stay(ARRIVED);
        }
        let to_centre = distances_from(&ports, centre);
        let closer = ports[0]
            .iter()
            .position(|&w| to_centre[w as usize] < to_centre[0]);
        match closer {
            Some(k) => Decision::step(Move::Port(k as u8), TOWARD),
            None => Decision::stay(UNDEFINED),
        }
    }
}

struct Gathering;

impl Problem for Gathering {
    fn check_start(&self, start: &Start) -> Result<(), Refusal> {
        if start.model.space.graph().is_none() {
            return Err(Refusal {
                field: "model.space".into(),
                reason: "graph-center-gathering runs in a graph".into(),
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

    fn terminating(&self) -> bool {
        true
    }
}

impl Plugin for GraphCenterGathering {
    fn name(&self) -> &'static str {
        "graph-center-gathering"
    }

    fn summary(&self) -> &'static str {
        "gathering on a port-labelled graph at its distinguished centre (the nearest, where \
         automorphic centres tie): full visibility, \
         ASYNC, any multiplicity detection"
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
        RobotCount::AtLeast(1)
    }

    fn input_is_only_a_starting_light(&self) -> bool {
        true // every robot's input is 0, and the rules never read it
    }

    fn requires(&self) -> Requirements {
        Requirements {
            unlimited_visibility: true,
            spaces: &[SpaceKind::Graph],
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
            robogram: Arc::new(Walk),
            problem: Arc::new(Gathering),
        })
    }

    /// Distinct random nodes of the graph `--space graph:FILE` names (by default a spider:
    /// three legs of three nodes round a centre).
    fn generate(&self, req: &GenRequest) -> Result<Generated, String> {
        let space = match req.space {
            None => Space::Graph(default_graph()?),
            Some(space) => space,
        };
        let Some(graph) = space.graph() else {
            return Err(format!(
                "graph-center-gathering runs in a graph, not a {}: give --space graph:FILE",
                space.kind().name()
            ));
        };
        if req.robots > graph.nodes() {
            return Err(format!(
                "{} robots do not fit the {} nodes of the graph",
                req.robots,
                graph.nodes()
            ));
        }
        let mut nodes: Vec<i64> = (0..graph.nodes() as i64).collect();
        nodes.shuffle(&mut ChaCha8Rng::seed_from_u64(req.seed));
        Ok(Generated {
            positions: nodes[..req.robots]
                .iter()
                .map(|&v| Point::new(v, 0))
                .collect(),
            inputs: vec![Input(0); req.robots],
            params: Table::new(),
            model: ModelOptions {
                space,
                multiplicity: Multiplicity::None,
                visibility: Visibility::Unlimited,
                ..ModelOptions::default()
            },
        })
    }
}

/// The generator's graph when none is given: a centre with three legs of three nodes, each
/// leg's nodes listing the node nearer the centre first.
fn default_graph() -> Result<grid::graph::GraphId, String> {
    use grid::graph::{GraphFile, GraphNode};
    let name = |leg: usize, k: usize| format!("{}{k}", ["a", "b", "c"][leg]);
    let mut node = vec![GraphNode {
        name: "centre".into(),
        neighbours: (0..3).map(|leg| name(leg, 1)).collect(),
    }];
    for leg in 0..3 {
        for k in 1..=3 {
            let inner = if k == 1 {
                "centre".into()
            } else {
                name(leg, k - 1)
            };
            let mut neighbours = vec![inner];
            if k < 3 {
                neighbours.push(name(leg, k + 1));
            }
            node.push(GraphNode {
                name: name(leg, k),
                neighbours,
            });
        }
    }
    grid::graph::GraphId::intern(GraphFile { node })
}

#[cfg(test)]
mod tests {
    use super::*;
    use algorithm::{activate, Occupied};
    use grid::graph::{GraphFile, GraphId, GraphNode};
    use grid::Iso;
    use proptest::prelude::*;

    fn graph(lists: &[(&str, &[&str])]) -> Space {
        let file = GraphFile {
            node: lists
                .iter()
                .map(|(name, ns)| GraphNode {
                    name: name.to_string(),
                    neighbours: ns.iter().map(|s| s.to_string()).collect(),
                })
                .collect(),
        };
        Space::Graph(GraphId::intern(file).unwrap())
    }

    /// a - b - c - d - e with a branch f on c: c is the one centre.
    fn spider() -> Space {
        graph(&[
            ("a", &["b"]),
            ("b", &["a", "c"]),
            ("c", &["b", "d", "f"]),
            ("d", &["c", "e"]),
            ("e", &["d"]),
            ("f", &["c"]),
        ])
    }

    /// The graph of a scenario's space, node v's neighbours in port order.
    fn ports_of(space: Space) -> Option<Vec<Vec<u32>>> {
        let graph = space.graph()?;
        Some(
            (0..graph.nodes() as u32)
                .map(|v| {
                    (0..graph.degree(v) as u8)
                        .filter_map(|k| graph.neighbour(v, k))
                        .collect()
                })
                .collect(),
        )
    }

    fn model(space: Space) -> ModelOptions {
        ModelOptions {
            space,
            ..ModelOptions::default()
        }
    }

    fn decide_at(space: Space, robots: &[i64], me: i64) -> Decision {
        let snap: Vec<Occupied> = robots
            .iter()
            .map(|&v| Occupied {
                at: Point::new(v, 0),
                count: 1,
                lights: 0,
            })
            .collect();
        activate(
            &Walk,
            &snap,
            Point::new(me, 0),
            0,
            Iso::IDENTITY,
            &model(space),
            Input(0),
        )
        .unwrap()
        .decision
    }

    #[test]
    fn each_rule() {
        let s = spider();
        // From a the way to c is port 0 (to b); from d it is port 0 (to c); at c it stays.
        assert_eq!(decide_at(s, &[0, 2], 0).mv, Move::Port(0));
        assert_eq!(decide_at(s, &[0, 3], 3).mv, Move::Port(0));
        assert_eq!(decide_at(s, &[2, 5], 2).label, ARRIVED);
        // e is two hops out: port 0 to d.
        assert_eq!(decide_at(s, &[4], 4).mv, Move::Port(0));
    }

    #[test]
    fn a_bicentral_path_is_decided_by_its_ports_and_a_symmetric_one_by_nearness() {
        // a - b - c - d: centres b and c. b's port to c is 1, c's port to b is 0: the views
        // from b and c differ, so one of them is the centre.
        let path = graph(&[
            ("a", &["b"]),
            ("b", &["a", "c"]),
            ("c", &["b", "d"]),
            ("d", &["c"]),
        ]);
        assert_eq!(distinguished_centres(&ports_of(path).unwrap()).len(), 1);
        // Give c the mirrored ports (d then b): the path's reversal keeps every port, and b
        // and c look alike. A robot at a goes to b, one at d to c.
        let mirrored = graph(&[
            ("a", &["b"]),
            ("b", &["a", "c"]),
            ("c", &["d", "b"]),
            ("d", &["c"]),
        ]);
        assert_eq!(distinguished_centres(&ports_of(mirrored).unwrap()), [1, 2]);
        assert_eq!(decide_at(mirrored, &[0, 3], 0).mv, Move::Port(0));
        assert_eq!(decide_at(mirrored, &[0, 3], 3).mv, Move::Port(0));
        assert_eq!(decide_at(mirrored, &[1, 3], 1).label, ARRIVED);
        // On an oriented 4-cycle every node is a centre and alike: everyone is there already.
        let cycle = graph(&[
            ("0", &["1", "3"]),
            ("1", &["2", "0"]),
            ("2", &["3", "1"]),
            ("3", &["0", "2"]),
        ]);
        assert_eq!(decide_at(cycle, &[0, 2], 0).label, ARRIVED);
    }

    #[test]
    fn a_partial_view_is_undefined() {
        let m = ModelOptions {
            visibility: Visibility::Radius(1),
            ..model(spider())
        };
        let snap = [Occupied {
            at: Point::new(0, 0),
            count: 1,
            lights: 0,
        }];
        let d = activate(
            &Walk,
            &snap,
            Point::new(0, 0),
            0,
            Iso::IDENTITY,
            &m,
            Input(0),
        )
        .unwrap();
        assert_eq!(d.decision.label, UNDEFINED);
    }

    proptest! {
        /// From any node of the spider, following the robot's decisions reaches the centre in
        /// as many steps as its distance to it.
        #[test]
        fn a_lone_walk_reaches_the_centre_on_a_shortest_path(start in 0i64..6) {
            let s = spider();
            let mut at = start;
            let mut steps = 0;
            loop {
                let d = decide_at(s, &[at], at);
                match d.mv {
                    Move::Stay => break,
                    mv => {
                        at = s.step(Point::new(at, 0), mv).unwrap().x;
                        steps += 1;
                    }
                }
                prop_assert!(steps <= 6);
            }
            prop_assert_eq!(at, 2);
            prop_assert_eq!(steps as u64, s.distance(Point::new(start, 0), Point::new(2, 0)));
        }
    }
}
