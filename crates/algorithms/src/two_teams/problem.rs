//! The two-team problem's side: the start-state checks the robots themselves cannot make (spec
//! section 1, preconditions 4–5), the collision rule, the goal, the lower bound and how pictures
//! draw the teams. Asked by the world and the tools, never by `decide`.

use super::bounds::move_lower_bound;
use super::dispatch::analyze_dispatch;
use super::frames::lambda_frame;
use super::pattern::PatternPlan;
use super::team::Team;
use algorithm::{Goal, Input, Landmark, Moved, Problem, Referee, Refusal, Start, Style};
use grid::{same_pattern, symmetry_of, Point};
use std::collections::HashMap;

/// Why a distinct, asymmetric start would be taken for a run already in progress, if it would:
/// a dispatch state with a filled prefix of targets or a robot in transit (precondition 5).
pub fn mid_run_reason(points: &[Point], plan: &PatternPlan) -> Option<String> {
    let c = lambda_frame(points).ok()?;
    let d = analyze_dispatch(&c.cells, plan)?;
    if d.filled > 0 {
        return Some(format!(
            "in its λ frame the start is a Stage-6 dispatch state with {} target(s) already \
             filled; a gather robot standing there would be taken as settled and never move",
            d.filled
        ));
    }
    if let Some(x) = d.transit {
        let real = c.frame.from_canonical(x);
        return Some(format!(
            "in its λ frame the start is a Stage-6 dispatch state with the robot at {real} in \
             transit; the swarm would take it for a dispatched robot"
        ));
    }
    None
}

/// The two-team problem for one pattern: gather robots meet at one vertex, APF robots form the
/// pattern, and the preconditions of spec section 1.
pub struct TwoTeamsProblem {
    pattern: Vec<Point>,
    plan: PatternPlan,
}

impl TwoTeamsProblem {
    pub fn new(pattern: Vec<Point>, plan: PatternPlan) -> TwoTeamsProblem {
        TwoTeamsProblem { pattern, plan }
    }
}

fn refuse(field: &str, reason: String) -> Result<(), Refusal> {
    Err(Refusal {
        field: field.into(),
        reason,
    })
}

impl Problem for TwoTeamsProblem {
    fn check_start(&self, start: &Start) -> Result<(), Refusal> {
        let teams: Vec<Team> = start.inputs.iter().map(|i| Team::of(*i)).collect();
        let apf = teams.iter().filter(|t| **t == Team::Apf).count();
        let gather = teams.len() - apf;
        if apf != self.pattern.len() {
            return refuse(
                "robots",
                format!(
                    "the APF team has {apf} robot(s) but the pattern has {} point(s): they must \
                     be equal",
                    self.pattern.len()
                ),
            );
        }
        if gather < 3 {
            return refuse(
                "robots",
                format!(
                    "the gather team has {gather} robot(s); the algorithm needs at least 3 (the \
                     paper requires |T_g| > 2: with 2, no multiplicity exists when the tail \
                     leaves and the swarm livelocks)"
                ),
            );
        }
        if let Some(g) = symmetry_of(start.positions, &[]) {
            return refuse(
                "robots",
                format!(
                    "the start configuration is symmetric: it is fixed by a {} (with a \
                     translation), so no robot can tell its mirror image apart; asymmetric \
                     starts only",
                    g.name()
                ),
            );
        }
        if let Some(why) = mid_run_reason(start.positions, &self.plan) {
            return refuse(
                "robots",
                format!("the start looks like a run in progress (precondition 5): {why}"),
            );
        }
        Ok(())
    }

    fn referee(&self, inputs: &[Input]) -> Box<dyn Referee> {
        Box::new(TwoTeamsReferee {
            teams: inputs.iter().map(|i| Team::of(*i)).collect(),
            pattern: self.pattern.clone(),
            apf_at: HashMap::new(),
            gathering: None,
        })
    }

    fn move_lower_bound(&self, start: &Start) -> Option<u64> {
        let teams: Vec<Team> = start.inputs.iter().map(|i| Team::of(*i)).collect();
        Some(move_lower_bound(start.positions, &teams, &self.pattern))
    }

    fn style(&self, input: Input) -> Style {
        match Team::of(input) {
            Team::Gather => Style {
                role: "gather",
                fill: "#2a6fdb",
                glyph: 'o',
                ansi: 34,
            },
            Team::Apf => Style {
                role: "apf",
                fill: "#e08a00",
                glyph: '#',
                ansi: 33,
            },
        }
    }

    /// The formed pattern: the APF team's final vertices of a run that reached its goal.
    fn targets(&self, final_positions: &[Point], inputs: &[Input], goal: &Goal) -> Option<Vec<Point>> {
        (*goal == Goal::Reached).then(|| {
            final_positions
                .iter()
                .zip(inputs)
                .filter(|(_, i)| Team::of(**i) == Team::Apf)
                .map(|(p, _)| *p)
                .collect()
        })
    }

    fn claims_unique_mover(&self) -> bool {
        true
    }

    /// Only the gathering vertex ever holds several robots.
    fn multiplicity_bound(&self) -> Option<usize> {
        Some(1)
    }
}

/// The two-team collision rule: two APF robots on one vertex, or two robots anywhere but the
/// gathering vertex, which the first multiplicity holding a gather robot fixes.
#[derive(Clone)]
struct TwoTeamsReferee {
    teams: Vec<Team>,
    pattern: Vec<Point>,
    /// APF robots per vertex (only vertices with some).
    apf_at: HashMap<Point, u32>,
    gathering: Option<Point>,
}

impl TwoTeamsReferee {
    fn judge_vertices(
        &mut self,
        touched: impl Iterator<Item = Point>,
        count: &dyn Fn(Point) -> u32,
    ) -> u64 {
        let mut collisions = 0;
        for p in touched {
            let all = count(p);
            if all < 2 {
                continue;
            }
            let apf = self.apf_at.get(&p).copied().unwrap_or(0);
            if self.gathering.is_none() && apf < all {
                self.gathering = Some(p);
            }
            if apf >= 2 || self.gathering != Some(p) {
                collisions += 1;
            }
        }
        collisions
    }
}

impl Referee for TwoTeamsReferee {
    fn start(&mut self, positions: &[Point], count: &dyn Fn(Point) -> u32) -> u64 {
        self.apf_at.clear();
        for (p, t) in positions.iter().zip(&self.teams) {
            if *t == Team::Apf {
                *self.apf_at.entry(*p).or_default() += 1;
            }
        }
        self.judge_vertices(positions.iter().copied(), count)
    }

    fn judge(&mut self, moved: &[Moved], count: &dyn Fn(Point) -> u32) -> u64 {
        for m in moved {
            if self.teams.get(m.slot as usize) != Some(&Team::Apf) {
                continue;
            }
            if let Some(c) = self.apf_at.get_mut(&m.from) {
                *c -= 1;
                if *c == 0 {
                    self.apf_at.remove(&m.from);
                }
            }
            *self.apf_at.entry(m.to).or_default() += 1;
        }
        self.judge_vertices(moved.iter().map(|m| m.to), count)
    }

    /// Gather robots on one vertex g, APF robots forming the pattern up to translation and
    /// isometry, g not an APF vertex, no two APF robots shared.
    fn goal(&self, positions: &[Point]) -> Goal {
        let not_yet = |reason: String| Goal::NotYet { reason };
        let mut gather = positions
            .iter()
            .zip(&self.teams)
            .filter(|(_, t)| **t == Team::Gather)
            .map(|(p, _)| *p);
        let Some(g) = gather.next() else {
            return not_yet("no gather robot".into());
        };
        if gather.any(|p| p != g) {
            return not_yet("gather robots are not on one vertex".into());
        }
        let apf: Vec<Point> = positions
            .iter()
            .zip(&self.teams)
            .filter(|(_, t)| **t == Team::Apf)
            .map(|(p, _)| *p)
            .collect();
        if apf.contains(&g) {
            return not_yet(format!("an APF robot stands on the gathering vertex {g}"));
        }
        let mut distinct = apf.clone();
        distinct.sort_unstable();
        distinct.dedup();
        if distinct.len() != apf.len() {
            return not_yet("two APF robots share a vertex".into());
        }
        if !same_pattern(&apf, &self.pattern) {
            return not_yet("APF robots do not form the pattern".into());
        }
        Goal::Reached
    }

    fn landmarks(&self) -> Vec<Landmark> {
        self.gathering
            .map(|at| Landmark {
                name: "gathering".into(),
                at,
            })
            .into_iter()
            .collect()
    }

    fn memory(&self) -> Vec<Point> {
        self.gathering.into_iter().collect()
    }

    fn restore(&mut self, memory: &[Point]) {
        self.gathering = memory.first().copied();
    }

    fn box_clone(&self) -> Box<dyn Referee> {
        Box::new(self.clone())
    }
}
