//! The configurations of a recorded run, one per applied change: a replay of the run log with
//! the shared world rules and the algorithm (which gives the stage of every move). Pictures,
//! animations and the live view read these; nothing here decides or times anything.

use crate::inprocess::{replay_observed, ReplayError, RunLog};
use algorithm::{Stage, Team};
use grid::Point;
use serde::Serialize;
use world_server::{Goal, Slot};

/// One change of configuration.
#[derive(Clone, Debug, Serialize)]
pub struct FrameStep {
    /// The world version after the change.
    pub version: u64,
    /// Robots and where they stand after the change.
    pub moved: Vec<(Slot, Point)>,
    /// The stage the mover's Look recognised (none for a transient fault).
    pub stage: Option<Stage>,
    /// The change made a collision (robots meeting away from the gathering vertex).
    pub collision: bool,
    /// The change was a transient fault (teleport or swap), not a move.
    pub fault: bool,
}

/// A whole run as frames: frame 0 is the start, frame k the configuration after step k-1.
#[derive(Clone, Debug, Serialize)]
pub struct RunFrames {
    pub teams: Vec<Team>,
    pub initial: Vec<Point>,
    pub steps: Vec<FrameStep>,
    /// Where the pattern's targets lie in the world, once the frame is fixed: the APF team's
    /// final vertices of a run that reached its goal; `None` otherwise.
    pub targets: Option<Vec<Point>>,
    /// The first frame from which the targets are shown: the first dispatch move (from then on
    /// the line and its marker fix the coordinate system until the end).
    pub targets_from: usize,
    pub gathering: Option<Point>,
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

    /// The stage of the last move at or before frame `k`.
    pub fn stage_at(&self, k: usize) -> Option<Stage> {
        self.steps.iter().take(k).rev().find_map(|s| s.stage)
    }
}

/// Replays `log` (checking it, as `launch replay` does) and records every change.
pub fn run_frames(log: &RunLog) -> Result<RunFrames, ReplayError> {
    let scn = &log.scenario;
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
            stage: step.moved.first().map(|m| m.2),
            collision,
            fault: !step.teleported.is_empty(),
        });
        last_world = Some(w.clone());
    })?;
    let world = last_world
        .unwrap_or_else(|| world_server::World::new(scn.positions.clone(), scn.teams.clone()));
    let goal_reached = matches!(world.goal(&scn.pattern), Goal::Reached { .. });
    let targets = goal_reached.then(|| {
        world
            .positions()
            .iter()
            .zip(world.teams())
            .filter(|(_, t)| **t == Team::Apf)
            .map(|(p, _)| *p)
            .collect()
    });
    let targets_from = steps
        .iter()
        .position(|s| {
            matches!(
                s.stage,
                Some(Stage::Dispatch | Stage::TailLeaves | Stage::Travelling | Stage::HeadLeaves)
            )
        })
        .map_or(steps.len() + 1, |i| i + 1);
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
    if scn.positions.is_empty() {
        (min, max) = (Point::ORIGIN, Point::ORIGIN);
    }
    Ok(RunFrames {
        teams: scn.teams.clone(),
        initial: scn.positions.clone(),
        steps,
        targets,
        targets_from,
        gathering: world.gathering(),
        goal_reached,
        min,
        max,
        scheduler: scn.policy.name().to_string(),
        runtime: log.runtime.clone(),
        seed: scn.seed,
    })
}
