//! What a robot sees in one Look: anonymous occupied vertices relative to itself, in its
//! private frame, with as much multiplicity, visibility and light as the model allows, its own
//! light and what the space shows (a ring's size, a finite grid's walls). `observe` is the one
//! place where the model's options shape a Look; the space's geometry is `grid::Space`'s.

use crate::model::{ModelOptions, Multiplicity};
use grid::graph::Ball;
use grid::{Dir, Iso, Point, Space, SpaceKind};
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use thiserror::Error;

/// What one occupied vertex of the world holds: how many robots, and the colours their lights
/// show (bit c set when a robot there shows colour c). A world snapshot is a list of these.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Occupied {
    pub at: Point,
    pub count: u32,
    pub lights: u32,
}

/// One occupied vertex as a robot sees it.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct LookCell {
    /// Where, relative to the observer, in its private frame.
    pub at: Point,
    /// How many robots stand there as far as the model tells: the exact count under strong
    /// multiplicity detection, 2 for "more than one" under weak detection, always 1 without.
    pub count: u32,
    /// The colours shown there (bit c for colour c); 0 without lights.
    pub lights: u32,
}

impl LookCell {
    /// More than one robot stands here (as far as the model tells).
    pub fn is_multiple(&self) -> bool {
        self.count >= 2
    }
}

#[derive(Debug, Error, PartialEq, Eq)]
pub enum LookError {
    #[error("a Look must contain the observer's own vertex (0, 0)")]
    MissingSelf,
    #[error("vertex {0} appears twice in a Look")]
    Duplicate(Point),
}

/// What a Look tells of the space itself, in the observer's private frame.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SpaceView {
    pub kind: SpaceKind,
    /// On a ring: its number of nodes, when the robot sees all of them.
    pub ring_nodes: Option<u32>,
    /// On a finite grid: how many steps the robot can take in each private direction (up,
    /// down, left, right) before a wall, for the walls within its visibility.
    pub room: [Option<u64>; 4],
    /// On a graph: the rooted neighbourhood within the robot's visibility, without names. A
    /// cell's `at` is then `(i, 0)`, i the node's index in this ball (the robot's own is 0).
    pub ball: Option<Arc<Ball>>,
}

impl SpaceView {
    /// The infinite grid's view: nothing but robots.
    pub const GRID: SpaceView = SpaceView {
        kind: SpaceKind::Grid,
        ring_nodes: None,
        room: [None; 4],
        ball: None,
    };
}

/// The index of a direction in `SpaceView::room`.
fn room_index(d: Dir) -> usize {
    match d {
        Dir::Up => 0,
        Dir::Down => 1,
        Dir::Left => 2,
        Dir::Right => 3,
    }
}

const DIRS: [Dir; 4] = [Dir::Up, Dir::Down, Dir::Left, Dir::Right];

/// A snapshot in the observer's private frame: the observer is at the origin. Immutable. On a
/// ring or line every cell is on the x axis: +x is the observer's own "right".
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Look {
    cells: Vec<LookCell>,
    light: u8,
    space: SpaceView,
}

impl Look {
    /// A Look of these cells (any order) by a robot whose own light shows `light`.
    pub fn new(mut cells: Vec<LookCell>, light: u8) -> Result<Look, LookError> {
        cells.sort_unstable_by_key(|c| c.at);
        if let Some(w) = cells.windows(2).find(|w| w[0].at == w[1].at) {
            return Err(LookError::Duplicate(w[0].at));
        }
        if cells
            .binary_search_by_key(&Point::ORIGIN, |c| c.at)
            .is_err()
        {
            return Err(LookError::MissingSelf);
        }
        Ok(Look {
            cells,
            light,
            space: SpaceView::GRID,
        })
    }

    /// The same Look, taken in a space that shows `space`.
    pub fn in_space(self, space: SpaceView) -> Look {
        Look { space, ..self }
    }

    /// What the robot sees of the space.
    pub fn space(&self) -> &SpaceView {
        &self.space
    }

    /// The kind of space the robot stands in.
    pub fn space_kind(&self) -> SpaceKind {
        self.space.kind
    }

    /// On a ring whose every node the robot sees: the number of nodes.
    pub fn ring_nodes(&self) -> Option<u32> {
        self.space.ring_nodes
    }

    /// On a finite grid: how many steps the robot can take in private direction `d` before a
    /// wall, if that wall is within its visibility.
    pub fn room(&self, d: Dir) -> Option<u64> {
        self.space.room[room_index(d)]
    }

    /// On a graph: what the robot sees of it (a cell's `at` is `(i, 0)` for ball node i).
    pub fn ball(&self) -> Option<&Ball> {
        self.space.ball.as_deref()
    }

    /// Occupied vertices, sorted.
    pub fn cells(&self) -> &[LookCell] {
        &self.cells
    }

    pub fn points(&self) -> impl ExactSizeIterator<Item = Point> + '_ {
        self.cells.iter().map(|c| c.at)
    }

    /// The vertices that hold more than one robot (as far as the model tells).
    pub fn multiplicities(&self) -> impl Iterator<Item = Point> + '_ {
        self.cells.iter().filter(|c| c.is_multiple()).map(|c| c.at)
    }

    /// The observer's own vertex.
    pub fn me(&self) -> &LookCell {
        let i = self
            .cells
            .binary_search_by_key(&Point::ORIGIN, |c| c.at)
            .unwrap_or(0);
        &self.cells[i]
    }

    /// The colour the observer's own light shows (0 without lights).
    pub fn light(&self) -> u8 {
        self.light
    }
}

/// What the robot at `me` in private frame `frame` sees of the space itself.
fn space_view(space: Space, me: Point, frame: Iso, model: &ModelOptions) -> SpaceView {
    let ring_nodes = match space {
        Space::Ring { n } if model.sees(u64::from(n / 2)) => Some(n),
        _ => None,
    };
    let back = frame.inverse();
    let room = DIRS.map(|d| {
        let grid::Move::Step(world) = back.apply_move(grid::Move::Step(d)) else {
            return None;
        };
        space
            .room(me, world)
            .filter(|&k| model.sees(k.saturating_add(1)))
    });
    SpaceView {
        kind: space.kind(),
        ring_nodes,
        room,
        ball: None,
    }
}

/// The Look on a graph: the ball within the visibility, each occupied node of it as the cell
/// `(its ball index, 0)`. No frame applies: the ports are the robots' one orientation.
fn observe_graph(
    snapshot: &[Occupied],
    graph: &grid::graph::Graph,
    me: Point,
    my_light: u8,
    model: &ModelOptions,
) -> Option<Look> {
    let root = u32::try_from(me.x)
        .ok()
        .filter(|&v| (v as usize) < graph.nodes())?;
    let radius = match model.visibility {
        crate::model::Visibility::Unlimited => None,
        crate::model::Visibility::Radius(r) => Some(u32::try_from(r).unwrap_or(u32::MAX)),
    };
    let ball = graph.ball(root, radius);
    let lights = model.colors > 0;
    let cells = snapshot
        .iter()
        .filter_map(|o| {
            let v = u32::try_from(o.at.x).ok()?;
            let i = ball.index_of(v)?;
            Some(LookCell {
                at: Point::new(i64::from(i), 0),
                count: shown_count(model, o.count),
                lights: if lights { o.lights } else { 0 },
            })
        })
        .collect();
    let look = Look::new(cells, if lights { my_light } else { 0 }).ok()?;
    Some(look.in_space(SpaceView {
        kind: SpaceKind::Graph,
        ring_nodes: None,
        room: [None; 4],
        ball: Some(Arc::new(ball)),
    }))
}

/// How many robots a vertex holding `count` shows under the model's multiplicity detection.
fn shown_count(model: &ModelOptions, count: u32) -> u32 {
    match model.multiplicity {
        Multiplicity::None => 1,
        Multiplicity::Weak => count.clamp(1, 2),
        Multiplicity::Strong => count.max(1),
    }
}

/// The Look of the robot standing at `me` whose light shows `my_light`, in private frame
/// `frame`, under `model`: every occupied vertex of `snapshot` it can see, relative to itself
/// in the space and mapped by `frame`, with the counts and lights the model lets it tell, and
/// what it sees of the space. `None` when the snapshot does not hold the robot's own vertex (a
/// stale or foreign snapshot).
pub fn observe(
    snapshot: &[Occupied],
    me: Point,
    my_light: u8,
    frame: Iso,
    model: &ModelOptions,
) -> Option<Look> {
    let lights = model.colors > 0;
    let space = model.space;
    if let Some(graph) = space.graph() {
        return observe_graph(snapshot, &graph, me, my_light, model);
    }
    let cells = snapshot
        .iter()
        .filter(|o| model.sees(space.distance(me, o.at)))
        .map(|o| LookCell {
            at: space.local(frame.apply(space.offset(me, o.at))),
            count: shown_count(model, o.count),
            lights: if lights { o.lights } else { 0 },
        })
        .collect();
    let look = Look::new(cells, if lights { my_light } else { 0 }).ok()?;
    Some(if space == Space::Grid {
        look
    } else {
        look.in_space(space_view(space, me, frame, model))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Axes, Visibility};
    use proptest::prelude::*;

    fn snapshot() -> impl Strategy<Value = (Vec<Occupied>, usize)> {
        proptest::collection::btree_map((-20i64..20, -20i64..20), (1u32..5, 0u32..8), 1..25)
            .prop_flat_map(|m| {
                let cells: Vec<Occupied> = m
                    .into_iter()
                    .map(|((x, y), (count, lights))| Occupied {
                        at: Point::new(x, y),
                        count,
                        lights,
                    })
                    .collect();
                let n = cells.len();
                (Just(cells), 0..n)
            })
    }

    fn any_model() -> impl Strategy<Value = ModelOptions> {
        (0u8..3, proptest::option::of(1u64..15), 0u8..3, 0u8..4).prop_map(|(m, r, a, c)| {
            ModelOptions {
                space: Space::Grid,
                multiplicity: [Multiplicity::None, Multiplicity::Weak, Multiplicity::Strong]
                    [m as usize],
                visibility: r.map_or(Visibility::Unlimited, Visibility::Radius),
                axes: [Axes::None, Axes::Chirality, Axes::Compass][a as usize],
                colors: c,
            }
        })
    }

    fn occupied(xs: &[(i64, i64)]) -> Vec<Occupied> {
        xs.iter()
            .map(|&(x, y)| Occupied {
                at: Point::new(x, y),
                count: 1,
                lights: 0,
            })
            .collect()
    }

    #[test]
    fn a_ring_look_is_offsets_in_the_robots_orientation() {
        let model = ModelOptions {
            space: Space::Ring { n: 6 },
            ..ModelOptions::default()
        };
        let snap = occupied(&[(0, 0), (1, 0), (3, 0), (5, 0)]);
        let [right, mirror] = [model.frames()[0], model.frames()[1]];
        let look = observe(&snap, Point::new(0, 0), 0, right, &model).unwrap();
        let xs: Vec<i64> = look.points().map(|p| p.x).collect();
        assert_eq!(xs, [-1, 0, 1, 3]);
        assert_eq!(look.ring_nodes(), Some(6));
        let look = observe(&snap, Point::new(0, 0), 0, mirror, &model).unwrap();
        let xs: Vec<i64> = look.points().map(|p| p.x).collect();
        // The antipode keeps its one offset, +3, in both orientations.
        assert_eq!(xs, [-1, 0, 1, 3]);
        let look = observe(&snap, Point::new(1, 0), 0, mirror, &model).unwrap();
        let xs: Vec<i64> = look.points().map(|p| p.x).collect();
        assert_eq!(xs, [-2, 0, 1, 2]);
        let myopic = ModelOptions {
            visibility: Visibility::Radius(1),
            ..model
        };
        let look = observe(&snap, Point::new(0, 0), 0, right, &myopic).unwrap();
        assert_eq!(look.points().map(|p| p.x).collect::<Vec<_>>(), [-1, 0, 1]);
        assert_eq!(look.ring_nodes(), None);
    }

    #[test]
    fn a_finite_grid_look_shows_the_walls_within_visibility() {
        let model = ModelOptions {
            space: Space::FiniteGrid { w: 4, h: 3 },
            visibility: Visibility::Radius(2),
            ..ModelOptions::default()
        };
        let snap = occupied(&[(0, 1)]);
        let look = observe(&snap, Point::new(0, 1), 0, Iso::IDENTITY, &model).unwrap();
        assert_eq!(look.room(Dir::Left), Some(0));
        assert_eq!(look.room(Dir::Up), Some(1));
        assert_eq!(look.room(Dir::Down), Some(1));
        assert_eq!(
            look.room(Dir::Right),
            None,
            "the right wall is 4 edges away"
        );
        // A quarter turn: the wall on the world's left is on the robot's own side.
        let turned = Iso::ROTATIONS[1];
        let look = observe(&snap, Point::new(0, 1), 0, turned, &model).unwrap();
        let left_in_frame = match turned.apply_move(grid::Move::LEFT) {
            grid::Move::Step(d) => d,
            grid::Move::Stay | grid::Move::Port(_) => unreachable!(),
        };
        assert_eq!(look.room(left_in_frame), Some(0));
    }

    fn space_and_nodes() -> impl Strategy<Value = (Space, Vec<Point>)> {
        let space = prop_oneof![
            Just(Space::Line),
            (3u32..16).prop_map(|n| Space::Ring { n }),
            (1u32..7, 1u32..7).prop_map(|(w, h)| Space::FiniteGrid { w, h }),
        ];
        (space, proptest::collection::vec((0i64..40, 0i64..40), 1..8)).prop_map(|(space, v)| {
            let node = |(a, b): (i64, i64)| match space {
                Space::Ring { n } => Point::new(a % n as i64, 0),
                Space::FiniteGrid { w, h } => Point::new(a % w as i64, b % h as i64),
                _ => Point::new(a - 20, 0),
            };
            let mut nodes: Vec<Point> = v.into_iter().map(node).collect();
            nodes.sort_unstable();
            nodes.dedup();
            (space, nodes)
        })
    }

    proptest! {
        /// A Look holds exactly what the model allows: every robot within the radius and no
        /// other, counts as the detection mode tells them, lights only with lights.
        #[test]
        fn a_look_holds_exactly_what_the_model_allows(
            (snap, me) in snapshot(), model in any_model(), f in 0usize..8, light in 0u8..3
        ) {
            let frames = model.frames();
            let frame = frames[f % frames.len()];
            let here = snap[me].at;
            let look = observe(&snap, here, light, frame, &model).unwrap();
            let visible: Vec<&Occupied> = snap
                .iter()
                .filter(|o| match model.visibility {
                    Visibility::Unlimited => true,
                    Visibility::Radius(r) => (o.at.l1(here) as u64) <= r,
                })
                .collect();
            prop_assert_eq!(look.cells().len(), visible.len());
            for o in visible {
                let at = frame.apply(o.at.minus(here));
                let c = look.cells().iter().find(|c| c.at == at).unwrap();
                match model.multiplicity {
                    Multiplicity::None => prop_assert_eq!(c.count, 1),
                    Multiplicity::Weak => prop_assert_eq!(c.count, if o.count >= 2 { 2 } else { 1 }),
                    Multiplicity::Strong => prop_assert_eq!(c.count, o.count),
                }
                prop_assert_eq!(c.lights, if model.colors > 0 { o.lights } else { 0 });
            }
            prop_assert_eq!(look.light(), if model.colors > 0 { light } else { 0 });
            if model.axes == Axes::Compass {
                // A compass frame is a translation: relative positions keep their axes.
                for c in look.cells() {
                    prop_assert!(snap.iter().any(|o| o.at.minus(here) == c.at));
                }
            }
        }

        /// In every space a Look holds exactly the robots within the radius, each at its
        /// distance (frames keep distances), a ring's offsets in (-n/2, n/2], and the ring's
        /// size only when the whole ring is in sight.
        #[test]
        fn a_look_in_any_space_holds_the_visible_robots_at_their_distances(
            (space, nodes) in space_and_nodes(), r in proptest::option::of(1u64..6),
            f in 0usize..8, me in 0usize..8
        ) {
            let model = ModelOptions {
                space,
                visibility: r.map_or(Visibility::Unlimited, Visibility::Radius),
                ..ModelOptions::default()
            };
            let frames = model.frames();
            let frame = frames[f % frames.len()];
            let here = nodes[me % nodes.len()];
            let snap: Vec<Occupied> = nodes
                .iter()
                .map(|&at| Occupied { at, count: 1, lights: 0 })
                .collect();
            let look = observe(&snap, here, 0, frame, &model).unwrap();
            let visible = nodes.iter().filter(|p| model.sees(space.distance(here, **p))).count();
            prop_assert_eq!(look.cells().len(), visible);
            let mut distances: Vec<u64> = nodes
                .iter()
                .map(|p| space.distance(here, *p))
                .filter(|d| model.sees(*d))
                .collect();
            let mut seen: Vec<u64> = look
                .points()
                .map(|p| p.x.unsigned_abs() + p.y.unsigned_abs())
                .collect();
            distances.sort_unstable();
            seen.sort_unstable();
            prop_assert_eq!(seen, distances);
            if let Space::Ring { n } = space {
                let n = n as i64;
                prop_assert!(look.points().all(|p| p.y == 0 && 2 * p.x > -n && 2 * p.x <= n));
                prop_assert_eq!(look.ring_nodes().is_some(), model.sees((n / 2) as u64));
            }
        }
    }
}
