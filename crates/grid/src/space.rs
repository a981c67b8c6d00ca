//! The spaces robots live in, and everything the tools ask of one: its nodes (embedded as grid
//! points), edges and moves, distances, walls, the private frames it offers and the symmetries
//! configurations are identified up to. The one place that knows the spaces; no robots or I/O.
//!
//! Embedding: the infinite grid's node is its point; a ring's or line's node v is `(v, 0)` (a
//! ring's nodes are 0..n, their offsets signed in (-n/2, n/2]); a finite grid's node is `(x, y)`
//! with 0 <= x < w, 0 <= y < h. A ring's or line's edges are the horizontal unit steps, so a
//! robot's "right" is +x in its private frame and the mirror frame swaps left and right. A
//! graph's node v (its index in the graph file) is `(v, 0)` too; its edges are its ports
//! (`Move::Port`), and its symmetries its port-preserving automorphisms (`crate::graph`).

use crate::graph::{GraphId, MAX_PORTS};
use crate::iso::Iso;
use crate::point::{Dir, Move, Point};
use serde::{Deserialize, Serialize};

/// The smallest ring (a cycle needs three nodes).
pub const MIN_RING_NODES: u32 = 3;
/// The largest ring or finite-grid side a scenario may ask for.
pub const MAX_SPACE_SIDE: u32 = 1 << 20;

/// A space of the model (`[model] space`). Deserialized only within the sizes a scenario may
/// ask for (a ring of at least 3 nodes, sides of at least 1), so no arithmetic on a space can
/// divide by zero.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", try_from = "SpaceFields")]
pub enum Space {
    /// The infinite square grid Z² (the default).
    #[default]
    Grid,
    /// The cycle C_n: nodes 0..n, node v next to v ± 1 (mod n).
    Ring { n: u32 },
    /// The infinite path: nodes are the integers.
    Line,
    /// The w × h grid, whose walls robots see within their visibility.
    FiniteGrid { w: u32, h: u32 },
    /// A small connected graph with ports (`crate::graph`), written out whole when saved.
    Graph(GraphId),
}

/// `Space` as its fields are written, checked into a `Space` by `TryFrom`.
#[derive(Deserialize)]
#[serde(rename_all = "kebab-case")]
enum SpaceFields {
    Grid,
    Ring { n: u32 },
    Line,
    FiniteGrid { w: u32, h: u32 },
    Graph(GraphId),
}

impl TryFrom<SpaceFields> for Space {
    type Error = String;

    fn try_from(f: SpaceFields) -> Result<Space, String> {
        let side = |v: u32, least: u32, what: &str| {
            if (least..=MAX_SPACE_SIDE).contains(&v) {
                Ok(v)
            } else {
                Err(format!(
                    "{what} {v} is not from {least} to {MAX_SPACE_SIDE}"
                ))
            }
        };
        Ok(match f {
            SpaceFields::Grid => Space::Grid,
            SpaceFields::Line => Space::Line,
            SpaceFields::Ring { n } => Space::Ring {
                n: side(n, MIN_RING_NODES, "a ring of")?,
            },
            SpaceFields::FiniteGrid { w, h } => Space::FiniteGrid {
                w: side(w, 1, "a width of")?,
                h: side(h, 1, "a height of")?,
            },
            SpaceFields::Graph(g) => Space::Graph(g),
        })
    }
}

/// What the robots' frames have in common, as a space reads it.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Agreement {
    Nothing,
    Chirality,
    Compass,
}

/// Which kind of space, without its size: what an algorithm says it runs in.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SpaceKind {
    Grid,
    Ring,
    Line,
    FiniteGrid,
    Graph,
}

impl SpaceKind {
    pub const ALL: [SpaceKind; 5] = [
        SpaceKind::Grid,
        SpaceKind::Ring,
        SpaceKind::Line,
        SpaceKind::FiniteGrid,
        SpaceKind::Graph,
    ];

    /// The name in scenarios and listings.
    pub fn name(self) -> &'static str {
        match self {
            SpaceKind::Grid => "grid",
            SpaceKind::Ring => "ring",
            SpaceKind::Line => "line",
            SpaceKind::FiniteGrid => "finite grid",
            SpaceKind::Graph => "graph",
        }
    }
}

/// A symmetry of a space: `p ↦ wrap(iso·p + shift)`, or on a graph its automorphism number
/// `automorphism` (the identity is 0). On the infinite grid and the line, states are further
/// identified up to translation (the shift is then zero and the caller normalizes).
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub struct Symmetry {
    pub iso: Iso,
    pub shift: Point,
    pub automorphism: u32,
}

impl Symmetry {
    pub const IDENTITY: Symmetry = Symmetry {
        iso: Iso::IDENTITY,
        shift: Point::ORIGIN,
        automorphism: 0,
    };

    /// The lattice symmetry `iso` then `shift`.
    pub fn lattice(iso: Iso, shift: Point) -> Symmetry {
        Symmetry {
            iso,
            shift,
            automorphism: 0,
        }
    }
}

/// Stay, then every port a graph node may have.
const PORT_MOVES: [Move; MAX_PORTS + 1] = {
    let mut moves = [Move::Stay; MAX_PORTS + 1];
    let mut k = 0;
    while k < MAX_PORTS {
        moves[k + 1] = Move::Port(k as u8);
        k += 1;
    }
    moves
};

/// The frame that swaps a ring's or line's two directions.
const MIRROR: Iso = Iso::ALL[4];
const RING_FRAMES: [Iso; 2] = [Iso::IDENTITY, MIRROR];

impl Space {
    pub fn kind(self) -> SpaceKind {
        match self {
            Space::Grid => SpaceKind::Grid,
            Space::Ring { .. } => SpaceKind::Ring,
            Space::Line => SpaceKind::Line,
            Space::FiniteGrid { .. } => SpaceKind::FiniteGrid,
            Space::Graph(_) => SpaceKind::Graph,
        }
    }

    /// A human name, for messages: "grid", "ring of 7 nodes", "line", "finite grid 4 x 3".
    pub fn describe(self) -> String {
        match self {
            Space::Grid => "grid".into(),
            Space::Ring { n } => format!("ring of {n} nodes"),
            Space::Line => "line".into(),
            Space::FiniteGrid { w, h } => format!("finite grid {w} x {h}"),
            Space::Graph(g) => format!("graph of {} nodes", g.graph().nodes()),
        }
    }

    /// Whether the space has only the horizontal axis (a ring or the line).
    pub fn is_one_dimensional(self) -> bool {
        matches!(self, Space::Ring { .. } | Space::Line)
    }

    /// Whether configurations that differ by a translation are the same (the infinite spaces).
    pub fn is_translation_invariant(self) -> bool {
        matches!(self, Space::Grid | Space::Line)
    }

    /// The number of nodes, for the finite spaces.
    pub fn nodes(self) -> Option<u64> {
        match self {
            Space::Ring { n } => Some(n as u64),
            Space::FiniteGrid { w, h } => Some(w as u64 * h as u64),
            Space::Graph(g) => Some(g.graph().nodes() as u64),
            Space::Grid | Space::Line => None,
        }
    }

    /// Whether `p` is a node of this space.
    pub fn contains(self, p: Point) -> bool {
        match self {
            Space::Grid => true,
            Space::Line => p.y == 0,
            Space::Ring { n } => p.y == 0 && (0..n as i64).contains(&p.x),
            Space::FiniteGrid { w, h } => {
                (0..w as i64).contains(&p.x) && (0..h as i64).contains(&p.y)
            }
            Space::Graph(g) => p.y == 0 && (0..g.graph().nodes() as i64).contains(&p.x),
        }
    }

    /// The graph of a graph space.
    pub fn graph(self) -> Option<std::sync::Arc<crate::graph::Graph>> {
        match self {
            Space::Graph(g) => Some(g.graph()),
            _ => None,
        }
    }

    /// Where a world move from node `p` leads; `None` when it leaves along no edge (a vertical
    /// step on a ring or line, a step into a finite grid's wall, a port a graph node lacks, a
    /// port move off a graph or a lattice step on one).
    pub fn step(self, p: Point, mv: Move) -> Option<Point> {
        match (self, mv) {
            (_, Move::Stay) => return Some(p),
            (Space::Graph(g), Move::Port(k)) => {
                let v = u32::try_from(p.x).ok()?;
                return g.graph().neighbour(v, k).map(|w| Point::new(w as i64, 0));
            }
            (Space::Graph(_), _) | (_, Move::Port(_)) => return None,
            _ => {}
        }
        let to = p.step(mv);
        match self {
            Space::Graph(_) => None,
            Space::Grid => Some(to),
            Space::Line => (to.y == 0).then_some(to),
            Space::Ring { n } => (to.y == 0).then(|| Point::new(to.x.rem_euclid(n as i64), 0)),
            Space::FiniteGrid { .. } => self.contains(to).then_some(to),
        }
    }

    /// Node `to` as seen from node `from`, in world orientation: the difference, with a ring's
    /// offset taken in (-n/2, n/2].
    pub fn offset(self, from: Point, to: Point) -> Point {
        self.local(to.minus(from))
    }

    /// A relative position in its canonical form (a ring's offset in (-n/2, n/2]; elsewhere
    /// unchanged): frames map offsets, and an image must be put back in range.
    pub fn local(self, d: Point) -> Point {
        match self {
            Space::Ring { n } => {
                let n = n as i64;
                let mut x = d.x.rem_euclid(n);
                if 2 * x > n {
                    x -= n;
                }
                Point::new(x, d.y)
            }
            _ => d,
        }
    }

    /// The number of edges on a shortest path between two nodes.
    pub fn distance(self, a: Point, b: Point) -> u64 {
        if let Space::Graph(g) = self {
            let (Ok(a), Ok(b)) = (u32::try_from(a.x), u32::try_from(b.x)) else {
                return u64::MAX;
            };
            let g = g.graph();
            return if (a as usize) < g.nodes() && (b as usize) < g.nodes() {
                u64::from(g.distance(a, b))
            } else {
                u64::MAX
            };
        }
        let d = self.offset(a, b);
        d.x.unsigned_abs() + d.y.unsigned_abs()
    }

    /// How many steps a robot at `p` can take in world direction `dir` before a wall; `None`
    /// where there is no wall that way (the infinite spaces, a ring).
    pub fn room(self, p: Point, dir: Dir) -> Option<u64> {
        let Space::FiniteGrid { w, h } = self else {
            return None;
        };
        let (w, h) = (w as i64, h as i64);
        let steps = match dir {
            Dir::Left => p.x,
            Dir::Right => w - 1 - p.x,
            Dir::Down => p.y,
            Dir::Up => h - 1 - p.y,
        };
        Some(steps.max(0) as u64)
    }

    /// The private frames a scheduler may give an activation: the 8 lattice isometries, the 4
    /// rotations, or the identity on a grid; the two orientations, or one, on a ring or line.
    /// On a graph, the identity only: the ports are the robots' one orientation.
    pub fn frames(self, agreement: Agreement) -> &'static [Iso] {
        if let Space::Graph(_) = self {
            return &Iso::ROTATIONS[..1];
        }
        match (self.is_one_dimensional(), agreement) {
            (_, Agreement::Compass) => &Iso::ROTATIONS[..1],
            (false, Agreement::Nothing) => &Iso::ALL,
            (false, Agreement::Chirality) => &Iso::ROTATIONS,
            (true, Agreement::Nothing) => &RING_FRAMES,
            (true, Agreement::Chirality) => &RING_FRAMES[..1],
        }
    }

    /// The symmetries configurations may be identified up to, given the model's private frames
    /// (a robot cannot tell a configuration from its image under one of them): the frames on
    /// the infinite spaces (translation is the caller's normalization), the frames times the n
    /// rotations on a ring (the dihedral group D_n without chirality), the frames that map the
    /// rectangle onto itself on a finite grid, the port-preserving automorphisms on a graph.
    pub fn symmetries(self, frames: &[Iso]) -> Vec<Symmetry> {
        match self {
            Space::Grid | Space::Line => frames
                .iter()
                .map(|&iso| Symmetry::lattice(iso, Point::ORIGIN))
                .collect(),
            Space::Ring { n } => frames
                .iter()
                .flat_map(|&iso| {
                    (0..n as i64).map(move |k| Symmetry::lattice(iso, Point::new(k, 0)))
                })
                .collect(),
            Space::Graph(g) => (0..g.graph().automorphisms().len() as u32)
                .map(|automorphism| Symmetry {
                    automorphism,
                    ..Symmetry::IDENTITY
                })
                .collect(),
            Space::FiniteGrid { w, h } => {
                let (w, h) = (w as i64, h as i64);
                let corner = Point::new(w - 1, h - 1);
                frames
                    .iter()
                    .filter_map(|&iso| {
                        let (a, b) = (iso.apply(Point::ORIGIN), iso.apply(corner));
                        let lo = Point::new(a.x.min(b.x), a.y.min(b.y));
                        let hi = Point::new(a.x.max(b.x), a.y.max(b.y));
                        (hi.minus(lo) == corner)
                            .then_some(Symmetry::lattice(iso, Point::new(-lo.x, -lo.y)))
                    })
                    .collect()
            }
        }
    }

    /// The image of node `p` under symmetry `g`.
    pub fn image(self, g: Symmetry, p: Point) -> Point {
        if let Space::Graph(graph) = self {
            let graph = graph.graph();
            let image = usize::try_from(p.x)
                .ok()
                .and_then(|v| graph.automorphisms().get(g.automorphism as usize)?.get(v));
            return image.map_or(p, |&w| Point::new(w as i64, 0));
        }
        let q = g.iso.apply(p).plus(g.shift);
        match self {
            Space::Ring { n } => Point::new(q.x.rem_euclid(n as i64), q.y),
            _ => q,
        }
    }

    /// The world moves that lead somewhere from node `p`: staying, and a step along each edge
    /// at `p` (what an adversary may make a Byzantine robot do there).
    pub fn moves_from(self, p: Point) -> impl Iterator<Item = Move> {
        self.moves()
            .iter()
            .copied()
            .filter(move |&m| self.step(p, m).is_some())
    }

    /// The world moves a robot of this space may make (stay first).
    pub fn moves(self) -> &'static [Move] {
        if let Space::Graph(g) = self {
            let graph = g.graph();
            let most = (0..graph.nodes() as u32)
                .map(|v| graph.degree(v))
                .max()
                .unwrap_or(0);
            return &PORT_MOVES[..=most];
        }
        if self.is_one_dimensional() {
            &[Move::Stay, Move::LEFT, Move::RIGHT]
        } else {
            &Move::ALL
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn any_space() -> impl Strategy<Value = Space> {
        prop_oneof![
            Just(Space::Grid),
            Just(Space::Line),
            (3u32..20).prop_map(|n| Space::Ring { n }),
            (1u32..7, 1u32..7).prop_map(|(w, h)| Space::FiniteGrid { w, h }),
            (0usize..3).prop_map(|i| Space::Graph(sample_graph(i))),
        ]
    }

    /// A triangle with a tail, an oriented 5-cycle (5 automorphisms), a 4-star.
    fn sample_graph(i: usize) -> GraphId {
        let lists: [&[(&str, &[&str])]; 3] = [
            &[
                ("a", &["b", "c"]),
                ("b", &["c", "a"]),
                ("c", &["a", "b", "d"]),
                ("d", &["c"]),
            ],
            &[
                ("0", &["1", "4"]),
                ("1", &["2", "0"]),
                ("2", &["3", "1"]),
                ("3", &["4", "2"]),
                ("4", &["0", "3"]),
            ],
            &[
                ("c", &["x", "y", "z", "w"]),
                ("x", &["c"]),
                ("y", &["c"]),
                ("z", &["c"]),
                ("w", &["c"]),
            ],
        ];
        let file = crate::graph::GraphFile {
            node: lists[i]
                .iter()
                .map(|(name, ns)| crate::graph::GraphNode {
                    name: name.to_string(),
                    neighbours: ns.iter().map(|s| s.to_string()).collect(),
                })
                .collect(),
        };
        GraphId::intern(file).unwrap()
    }

    fn node_of(space: Space, a: i64, b: i64) -> Point {
        match space {
            Space::Grid => Point::new(a, b),
            Space::Line => Point::new(a, 0),
            Space::Ring { n } => Point::new(a.rem_euclid(n as i64), 0),
            Space::FiniteGrid { w, h } => {
                Point::new(a.rem_euclid(w as i64), b.rem_euclid(h as i64))
            }
            Space::Graph(g) => Point::new(a.rem_euclid(g.graph().nodes() as i64), 0),
        }
    }

    #[test]
    fn a_graph_steps_by_ports_and_its_symmetries_are_its_automorphisms() {
        let cycle = Space::Graph(sample_graph(1));
        assert_eq!(
            cycle.step(Point::new(4, 0), Move::Port(0)),
            Some(Point::new(0, 0))
        );
        assert_eq!(cycle.step(Point::new(4, 0), Move::Port(2)), None);
        assert_eq!(cycle.step(Point::new(4, 0), Move::RIGHT), None);
        assert_eq!(Space::Grid.step(Point::ORIGIN, Move::Port(0)), None);
        assert_eq!(cycle.distance(Point::new(0, 0), Point::new(3, 0)), 2);
        assert_eq!(cycle.symmetries(cycle.frames(Agreement::Nothing)).len(), 5);
        assert_eq!(cycle.frames(Agreement::Nothing), &[Iso::IDENTITY]);
        assert_eq!(cycle.moves().len(), 3);
        let star = Space::Graph(sample_graph(2));
        assert_eq!(star.symmetries(&[Iso::IDENTITY]).len(), 1);
        assert_eq!(star.describe(), "graph of 5 nodes");
        let text = serde_json::to_string(&star).unwrap();
        assert_eq!(serde_json::from_str::<Space>(&text).unwrap(), star);
    }

    #[test]
    fn a_space_read_from_a_file_is_checked() {
        let ok: Space = serde_json::from_str(r#"{"ring":{"n":5}}"#).unwrap();
        assert_eq!(ok, Space::Ring { n: 5 });
        assert!(serde_json::from_str::<Space>(r#"{"ring":{"n":0}}"#).is_err());
        assert!(serde_json::from_str::<Space>(r#"{"finite-grid":{"w":0,"h":3}}"#).is_err());
        assert_eq!(
            serde_json::from_str::<Space>(r#""line""#).unwrap(),
            Space::Line
        );
        let back = serde_json::to_string(&Space::FiniteGrid { w: 4, h: 3 }).unwrap();
        assert_eq!(back, r#"{"finite-grid":{"w":4,"h":3}}"#);
    }

    #[test]
    fn a_ring_wraps_and_refuses_vertical_steps() {
        let ring = Space::Ring { n: 5 };
        assert_eq!(
            ring.step(Point::new(4, 0), Move::RIGHT),
            Some(Point::new(0, 0))
        );
        assert_eq!(
            ring.step(Point::new(0, 0), Move::LEFT),
            Some(Point::new(4, 0))
        );
        assert_eq!(ring.step(Point::new(0, 0), Move::UP), None);
        assert_eq!(
            ring.offset(Point::new(0, 0), Point::new(4, 0)),
            Point::new(-1, 0)
        );
        assert_eq!(ring.distance(Point::new(1, 0), Point::new(4, 0)), 2);
        let even = Space::Ring { n: 4 };
        // The antipode has one offset, +n/2.
        assert_eq!(even.local(Point::new(-2, 0)), Point::new(2, 0));
        assert_eq!(ring.symmetries(ring.frames(Agreement::Nothing)).len(), 10);
        assert_eq!(ring.symmetries(ring.frames(Agreement::Chirality)).len(), 5);
    }

    #[test]
    fn a_finite_grid_has_walls_and_the_rectangle_s_isometries() {
        let g = Space::FiniteGrid { w: 3, h: 2 };
        assert_eq!(g.step(Point::new(2, 0), Move::RIGHT), None);
        assert_eq!(g.step(Point::new(1, 0), Move::UP), Some(Point::new(1, 1)));
        assert_eq!(g.room(Point::new(1, 0), Dir::Right), Some(1));
        assert_eq!(g.room(Point::new(1, 0), Dir::Down), Some(0));
        assert_eq!(g.symmetries(&Iso::ALL).len(), 4);
        let square = Space::FiniteGrid { w: 3, h: 3 };
        assert_eq!(square.symmetries(&Iso::ALL).len(), 8);
        assert_eq!(square.symmetries(&Iso::ROTATIONS).len(), 4);
    }

    proptest! {
        /// Every symmetry maps nodes to nodes and keeps distances and edges.
        #[test]
        fn symmetries_are_automorphisms(space in any_space(), a in -30i64..30, b in -30i64..30,
                                        c in -30i64..30, d in -30i64..30, m in 0usize..5) {
            let (p, q) = (node_of(space, a, b), node_of(space, c, d));
            for g in space.symmetries(space.frames(Agreement::Nothing)) {
                let (gp, gq) = (space.image(g, p), space.image(g, q));
                prop_assert!(space.contains(gp));
                prop_assert_eq!(space.distance(gp, gq), space.distance(p, q));
                let mv = space.moves()[m % space.moves().len()];
                let there = space.step(p, mv).map(|t| space.image(g, t));
                prop_assert_eq!(there, space.step(gp, g.iso.apply_move(mv)));
            }
        }

        /// A step leaves only along an edge: to a node at distance one (or none).
        #[test]
        fn steps_follow_edges(space in any_space(), a in -30i64..30, b in -30i64..30, m in 0usize..5) {
            let p = node_of(space, a, b);
            let mv = space.moves()[m % space.moves().len()];
            if let Some(t) = space.step(p, mv) {
                prop_assert!(space.contains(t));
                prop_assert_eq!(space.distance(p, t), u64::from(!mv.is_stay()));
            }
        }
    }
}
