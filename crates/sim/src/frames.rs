//! The configurations of a recorded run, one per applied change: a replay of the run log with
//! the shared world rules and the algorithm (which gives the label of every move). Pictures,
//! animations and the live view (`viz`) draw these; nothing here decides, times or draws.

use crate::{log_scenario, replay_observed, ReplayError};
use grid::Point;
use model::{RunLog, Slot};
use serde::Serialize;
use std::path::Path;

/// How one robot is drawn (from the problem's style for its input).
#[derive(Clone, Debug, Serialize)]
pub struct RobotStyle {
    pub role: String,
    pub fill: String,
    /// 0 circle, 1 square, 2 diamond: one shape per role, in the order roles first appear.
    pub shape: u8,
}

/// One change of configuration.
#[derive(Clone, Debug, Serialize)]
pub struct FrameStep {
    /// The world version after the change.
    pub version: u64,
    /// Robots and where they stand after the change.
    pub moved: Vec<(Slot, Point)>,
    /// A robot whose light changed, and its new colour.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lit: Option<(Slot, u8)>,
    /// The label of the mover's decision (none for a transient fault or a light change).
    pub label: Option<&'static str>,
    /// The change made a collision (as the problem judges meetings).
    pub collision: bool,
    /// The change was a transient fault (teleport or swap), not a move.
    pub fault: bool,
}

/// A vertex the problem names, for pictures.
#[derive(Clone, Debug, Serialize)]
pub struct Mark {
    pub name: String,
    pub at: Point,
}

/// A whole run as frames: frame 0 is the start, frame k the configuration after step k-1.
#[derive(Clone, Debug, Serialize)]
pub struct RunFrames {
    pub algorithm: String,
    pub robots: Vec<RobotStyle>,
    pub initial: Vec<Point>,
    /// Each robot's colour at the start (its algorithm's starting light; 0 without lights).
    pub initial_lights: Vec<u8>,
    /// Colours of the lights (0: no lights).
    pub colors: u8,
    /// The space the robots live in: pictures draw a ring as a circle, a finite grid with its
    /// walls.
    pub space: grid::Space,
    pub steps: Vec<FrameStep>,
    /// Where the problem's targets lie in the world, for a run whose frame was fixed (the
    /// formed pattern); `None` otherwise.
    pub targets: Option<Vec<Point>>,
    /// The first frame from which the targets are shown: the first move whose label says the
    /// robots' common frame is fixed.
    pub targets_from: usize,
    pub landmarks: Vec<Mark>,
    pub goal_reached: bool,
    /// The smallest box holding every robot in every frame.
    pub min: Point,
    pub max: Point,
    pub scheduler: String,
    pub runtime: String,
    pub seed: u64,
}

impl RunFrames {
    pub fn len(&self) -> usize {
        self.steps.len() + 1
    }

    pub fn is_empty(&self) -> bool {
        false
    }

    /// Every robot's position at frame `k` (clamped to the last frame).
    pub fn positions_at(&self, k: usize) -> Vec<Point> {
        let mut pos = self.initial.clone();
        for s in self.steps.iter().take(k) {
            for &(slot, at) in &s.moved {
                if let Some(p) = pos.get_mut(slot as usize) {
                    *p = at;
                }
            }
        }
        pos
    }

    /// Every robot's light at frame `k`.
    pub fn lights_at(&self, k: usize) -> Vec<u8> {
        let mut lights = self.initial_lights.clone();
        lights.resize(self.initial.len(), 0);
        for s in self.steps.iter().take(k) {
            if let Some((slot, c)) = s.lit {
                if let Some(l) = lights.get_mut(slot as usize) {
                    *l = c;
                }
            }
        }
        lights
    }

    /// The label of the last move at or before frame `k`.
    pub fn label_at(&self, k: usize) -> Option<&'static str> {
        self.steps.iter().take(k).rev().find_map(|s| s.label)
    }
}

/// The smallest box holding every robot in every frame; a finite space whole.
fn drawn_box(scn: &scenario::Scenario, steps: &[FrameStep]) -> (Point, Point) {
    match scn.model.space {
        grid::Space::Ring { n } => return (Point::ORIGIN, Point::new(n as i64 - 1, 0)),
        grid::Space::Graph(g) => {
            return (Point::ORIGIN, Point::new(g.graph().nodes() as i64 - 1, 0))
        }
        grid::Space::FiniteGrid { w, h } => {
            return (Point::ORIGIN, Point::new(w as i64 - 1, h as i64 - 1))
        }
        grid::Space::Grid | grid::Space::Line => {}
    }
    if scn.positions.is_empty() {
        return (Point::ORIGIN, Point::ORIGIN);
    }
    let mut min = Point::new(i64::MAX, i64::MAX);
    let mut max = Point::new(i64::MIN, i64::MIN);
    let all = scn
        .positions
        .iter()
        .chain(steps.iter().flat_map(|s| s.moved.iter().map(|m| &m.1)));
    for p in all {
        min = Point::new(min.x.min(p.x), min.y.min(p.y));
        max = Point::new(max.x.max(p.x), max.y.max(p.y));
    }
    (min, max)
}

/// Replays `log` (checking it, as `launch replay` does) and records every change.
pub fn run_frames(log: &RunLog) -> Result<RunFrames, ReplayError> {
    let scn = log_scenario(log, Path::new("<run log>"))?;
    let prepared = scn.prepare()?;
    let labels = prepared.plugin.labels();
    let problem = &*prepared.configured.problem;
    let mut steps = Vec::new();
    let mut collisions = 0;
    let mut last_world = None;
    replay_observed(log, &mut |step| {
        let w = step.world;
        let collision = w.collisions() > collisions;
        collisions = w.collisions();
        let mut moved: Vec<(Slot, Point)> = step
            .moved
            .iter()
            .filter_map(|&(s, _, _)| w.position(s).map(|p| (s, p)))
            .collect();
        moved.extend(step.teleported.iter().copied());
        steps.push(FrameStep {
            version: w.version(),
            moved,
            lit: step.lit,
            label: step
                .moved
                .first()
                .and_then(|m| labels.get(m.2 .0 as usize))
                .map(|l| l.name),
            collision,
            fault: !step.teleported.is_empty(),
        });
        last_world = Some(w.clone());
    })?;
    let world = match last_world {
        Some(w) => w,
        None => scn.world(&prepared)?,
    };
    let goal = world.goal();
    let goal_reached = goal == algorithm::Goal::Reached;
    let targets = problem.targets(world.positions(), &scn.inputs, &goal);
    let targets_from = steps
        .iter()
        .position(|s| {
            s.label
                .is_some_and(|name| labels.iter().any(|l| l.name == name && l.shows_targets))
        })
        .map_or(steps.len() + 1, |i| i + 1);
    let (min, max) = drawn_box(&scn, &steps);
    let initial_lights = if scn.model.colors > 0 {
        scn.starting_lights(&prepared)
    } else {
        vec![0; scn.robots()]
    };
    let mut roles: Vec<&'static str> = Vec::new();
    let robots = scn
        .inputs
        .iter()
        .map(|i| {
            let style = problem.style(*i);
            let shape = match roles.iter().position(|r| *r == style.role) {
                Some(k) => k,
                None => {
                    roles.push(style.role);
                    roles.len() - 1
                }
            };
            RobotStyle {
                role: style.role.to_string(),
                fill: style.fill.to_string(),
                shape: (shape % 3) as u8,
            }
        })
        .collect();
    Ok(RunFrames {
        algorithm: scn.algorithm.clone(),
        robots,
        initial: scn.positions.clone(),
        initial_lights,
        colors: scn.model.colors,
        space: scn.model.space,
        steps,
        targets,
        targets_from,
        landmarks: world
            .landmarks()
            .into_iter()
            .map(|l| Mark {
                name: l.name,
                at: l.at,
            })
            .collect(),
        goal_reached,
        min,
        max,
        scheduler: scn.policy.name().to_string(),
        runtime: log.runtime.clone(),
        seed: scn.seed,
    })
}
