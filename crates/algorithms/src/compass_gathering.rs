//! Compass gathering: robots that agree on the world's axes gather at the lexicographically
//! smallest robot (smallest x, then smallest y), each walking first vertically to that robot's
//! row, then horizontally. The worked example of `docs/writing-an-algorithm.md`.
//!
//! Why it works under ASYNC. Let m be the smallest robot. A robot r = (x, y) ≠ m has x > m.x, or
//! x = m.x and y > m.y. Walking vertically keeps x, and if x = m.x it stops at m; walking
//! horizontally (on m's row) stops at x = m.x, that is at m. So no robot ever becomes smaller
//! than m, m stays the smallest and never moves, and a stale Look (taken before other robots
//! moved) still names m and still gives r a step that shortens its distance to m by one, since
//! only r moves r. Every step shortens one robot's distance to m; the run ends with every robot
//! at m after exactly Σ |r − m|₁ moves. It needs the compass (a rotated frame would change which
//! robot is smallest) and full visibility; it needs no multiplicity detection.
//!
//! With `status_lights = true` (and `[model] colors` of at least 4) each robot's light shows
//! the leg it is on (1 vertical, 2 horizontal, 3 arrived): the walk ignores the lights, which
//! only show the luminous model at work in pictures, journals and replays.

use algorithm::gen::any_distinct_start;
use algorithm::params::{self, ParamError, ParamInfo, Table};
use algorithm::{
    Axes, Configured, Decision, GatherAnywhere, GenRequest, Generated, Input, Label, LabelInfo,
    Look, ModelOptions, Multiplicity, Plugin, Problem, Referee, Refusal, Requirements, Robogram,
    Start, StartShape,
};
use grid::{Move, Point, Space, SpaceKind};
use std::sync::Arc;

pub struct CompassGathering;

pub static PLUGIN: CompassGathering = CompassGathering;

/// The labels: which leg of its walk a robot is on, or that it has arrived.
const LABELS: [LabelInfo; 3] = [
    LabelInfo::regular("vertical"),
    LabelInfo::regular("horizontal"),
    LabelInfo::regular("arrived"),
];
const VERTICAL: Label = Label(0);
const HORIZONTAL: Label = Label(1);
const ARRIVED: Label = Label(2);

/// The colours of the status lights, by label (index = label code).
const STATUS_COLORS: [u8; 3] = [1, 2, 3];

const PARAMS: [ParamInfo; 1] = [ParamInfo {
    key: "status_lights",
    help: "true: each robot's light shows its leg (needs [model] colors >= 4)",
    required: false,
}];

/// The robot's brain: a pure function of its Look (a translation of the world, thanks to the
/// compass).
struct Walk {
    status_lights: bool,
}

impl Robogram for Walk {
    fn decide(&self, look: &Look, _input: Input) -> Decision {
        // The Look is sorted by (x, y): its first cell is the smallest robot, relative to me.
        let m = look.cells()[0].at;
        let d = if m == Point::ORIGIN {
            Decision::stay(ARRIVED)
        } else if m.y < 0 {
            Decision::step(Move::DOWN, VERTICAL)
        } else if m.y > 0 {
            Decision::step(Move::UP, VERTICAL)
        } else {
            // Same row: m is to the left (it is smaller and not me).
            Decision::step(Move::LEFT, HORIZONTAL)
        };
        if self.status_lights {
            d.with_light(STATUS_COLORS[d.label.0 as usize])
        } else {
            d
        }
    }
}

/// `req.robots` distinct random nodes of a `w × h` finite grid.
fn distinct_nodes(req: &GenRequest, w: u32, h: u32) -> Result<Vec<Point>, String> {
    use rand::seq::SliceRandom;
    use rand::SeedableRng;
    let cells = w as usize * h as usize;
    if req.robots == 0 || req.robots > cells {
        return Err(format!(
            "{} robots do not fit the {cells} nodes of a {w} x {h} grid",
            req.robots
        ));
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(req.seed);
    let all: Vec<Point> = (0..h as i64)
        .flat_map(|y| (0..w as i64).map(move |x| Point::new(x, y)))
        .collect();
    let mut v: Vec<Point> = all.choose_multiple(&mut rng, req.robots).copied().collect();
    v.sort_unstable();
    Ok(v)
}

/// The problem: every robot on one vertex; meeting on the way is allowed.
struct Gathering;

impl Problem for Gathering {
    fn check_start(&self, _start: &Start) -> Result<(), Refusal> {
        Ok(())
    }

    fn referee(&self, _inputs: &[Input]) -> Box<dyn Referee> {
        Box::new(GatherAnywhere)
    }

    /// Byzantine gathering: the correct robots gather.
    fn has_byzantine_rule(&self) -> bool {
        true
    }

    fn move_lower_bound(&self, start: &Start) -> Option<u64> {
        Some(algorithm::bounds::gather_bound(start.positions))
    }
}

impl Plugin for CompassGathering {
    fn name(&self) -> &'static str {
        "compass-gathering"
    }

    fn summary(&self) -> &'static str {
        "gathering with a compass: every robot walks to the lexicographically smallest robot, \
         vertically first (ASYNC, no multiplicity detection; the tutorial's example)"
    }

    fn params(&self) -> &'static [ParamInfo] {
        &PARAMS
    }

    fn labels(&self) -> &'static [LabelInfo] {
        &LABELS
    }

    fn requires(&self) -> Requirements {
        Requirements {
            multiplicity: Multiplicity::None,
            axes: Axes::Compass,
            unlimited_visibility: true,
            colors: 0,
            // Every step stays inside the robots' bounding box: walls are never reached.
            spaces: &[SpaceKind::Grid, SpaceKind::FiniteGrid, SpaceKind::Line],
        }
    }

    fn input(&self, robot: &Table) -> Result<Input, ParamError> {
        params::refuse_unknown(robot, &[])?;
        Ok(Input(0))
    }

    fn configure(&self, params: &Table, model: &ModelOptions) -> Result<Configured, ParamError> {
        params::refuse_unknown(params, &PARAMS)?;
        let status_lights = match params.get("status_lights") {
            None => false,
            Some(v) => v.as_bool().ok_or_else(|| {
                ParamError::new("status_lights", format!("{v} is not true or false"))
            })?,
        };
        if status_lights && model.colors < 4 {
            return Err(ParamError::new(
                "status_lights",
                format!(
                    "status lights need 4 colours, the model has {}: set [model] colors = 4",
                    model.colors
                ),
            ));
        }
        Ok(Configured {
            robogram: Arc::new(Walk { status_lights }),
            problem: Arc::new(Gathering),
        })
    }

    /// Any distinct start will do (symmetric ones too: the compass breaks every symmetry).
    fn generate(&self, req: &GenRequest) -> Result<Generated, String> {
        let space = req.space.unwrap_or(Space::Grid);
        let positions = match space {
            Space::Grid => any_distinct_start(req)?,
            Space::Line => {
                let line = GenRequest {
                    shape: StartShape::Line,
                    ..req.clone()
                };
                any_distinct_start(&line)?
            }
            Space::FiniteGrid { w, h } => distinct_nodes(req, w, h)?,
            Space::Ring { .. } => {
                return Err("compass gathering has no smallest robot on a ring".into())
            }
            Space::Graph(_) => return Err("compass gathering has no compass in a graph".into()),
        };
        Ok(Generated {
            inputs: vec![Input(0); positions.len()],
            positions,
            params: Table::new(),
            model: ModelOptions {
                space,
                multiplicity: Multiplicity::None,
                axes: Axes::Compass,
                ..ModelOptions::default()
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use algorithm::{observe, Occupied};
    use grid::Iso;
    use proptest::prelude::*;

    fn compass() -> ModelOptions {
        ModelOptions {
            multiplicity: Multiplicity::None,
            axes: Axes::Compass,
            ..ModelOptions::default()
        }
    }

    fn snapshot(points: &[Point]) -> Vec<Occupied> {
        let mut v: Vec<Point> = points.to_vec();
        v.sort_unstable();
        v.dedup();
        v.into_iter()
            .map(|at| Occupied {
                at,
                count: points.iter().filter(|p| **p == at).count() as u32,
                lights: 0,
            })
            .collect()
    }

    fn step_of(points: &[Point], me: Point) -> Move {
        let look = observe(&snapshot(points), me, 0, Iso::IDENTITY, &compass()).unwrap();
        Walk {
            status_lights: false,
        }
        .decide(&look, Input(0))
        .mv
    }

    fn robots() -> impl Strategy<Value = Vec<Point>> {
        proptest::collection::vec((-12i64..12, -12i64..12), 1..14)
            .prop_map(|v| v.into_iter().map(Point::from).collect())
    }

    proptest! {
        /// The argument of the module's comment, checked on random configurations: the smallest
        /// robot stays, every other robot steps one closer to it, and nobody becomes smaller.
        #[test]
        fn the_smallest_robot_stays_and_everyone_else_closes_in_without_passing_it(
            points in robots()
        ) {
            let m = *points.iter().min().unwrap();
            for &r in &points {
                let mv = step_of(&points, r);
                let to = r.step(mv);
                if r == m {
                    prop_assert!(mv.is_stay());
                } else {
                    prop_assert_eq!(to.l1(m), r.l1(m) - 1, "{} moves {}", r, mv);
                    prop_assert!(to >= m, "{} would become smaller than {}", to, m);
                }
            }
        }

        /// A stale Look: the robot computes on an older configuration in which other robots
        /// were elsewhere; its move is still one step closer to the smallest robot, which is
        /// the same in both.
        #[test]
        fn a_stale_look_still_names_the_smallest_robot(
            points in robots(), k in 0usize..14
        ) {
            let m = *points.iter().min().unwrap();
            // Let every robot but the smallest take one step of its own first.
            let later: Vec<Point> = points
                .iter()
                .map(|&r| r.step(step_of(&points, r)))
                .collect();
            prop_assert_eq!(*later.iter().min().unwrap(), m);
            let r = points[k % points.len()];
            let to = r.step(step_of(&points, r));
            prop_assert!(to.l1(m) <= r.l1(m));
        }
    }

    #[test]
    fn walks_vertically_first_then_horizontally() {
        let pts = [Point::new(0, 0), Point::new(3, 2), Point::new(3, 0)];
        assert_eq!(step_of(&pts, Point::new(3, 2)), Move::DOWN);
        assert_eq!(step_of(&pts, Point::new(3, 0)), Move::LEFT);
        assert!(step_of(&pts, Point::ORIGIN).is_stay());
        let below = [Point::new(0, 5), Point::new(0, 0)];
        assert_eq!(step_of(&below, Point::new(0, 5)), Move::DOWN);
    }

    #[test]
    fn status_lights_need_four_colours_and_show_the_leg() {
        let mut t = Table::new();
        t.insert("status_lights".into(), true.into());
        let e = PLUGIN.configure(&t, &compass()).err().unwrap();
        assert_eq!(e.field, "status_lights");
        let lit = ModelOptions {
            colors: 4,
            ..compass()
        };
        let c = PLUGIN.configure(&t, &lit).unwrap();
        let pts = [Point::new(0, 0), Point::new(3, 2)];
        let look = observe(&snapshot(&pts), Point::new(3, 2), 0, Iso::IDENTITY, &lit).unwrap();
        assert_eq!(c.robogram.decide(&look, Input(0)).light, Some(1));
        t.insert("status_lights".into(), 1.into());
        assert!(PLUGIN.configure(&t, &lit).is_err());
    }

    #[test]
    fn it_needs_the_compass_and_names_what_to_set() {
        let why = ModelOptions::default()
            .falls_short_of(&PLUGIN.requires(), PLUGIN.name())
            .unwrap();
        assert!(why.contains("axes = \"compass\""), "{why}");
    }
}
