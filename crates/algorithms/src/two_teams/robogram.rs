//! The top-level decision procedure (spec 4.1): pick the frame, recognise the stage, and let the
//! one enabled robot step. `TwoTeams` is the algorithm's `Robogram`; stages are its labels.

use super::dispatch::{analyze_dispatch, dispatch_action, final_action, final_phase, FinalPhase};
use super::frames::{lambda_frame, lp1_frame, multiplicity_frame, Lp1};
use super::pattern::PatternPlan;
use super::preline::preline_action;
use super::team::Team;
use algorithm::{Input, Label, LabelInfo, Look, Robogram};
use grid::{Frame, Move, Point, SortedCells};
use serde::{Deserialize, Serialize};

/// The stage a robot recognises in its Look (the paper's Stages 1–8, as repaired).
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// Stage 1: the tail climbs until m is even and above the thresholds (ReadyM).
    TailUp,
    /// Stage 2: the head walks left to the SER's corner (P7).
    HeadLeft,
    /// Stage 3: the tail walks sideways until n is wide enough (P8), avoiding P10's axis.
    TailSide,
    /// Stage 4: the line forms on the x-axis, one robot at a time.
    Line,
    /// Stage 5: line + 1; the tail moves right, then makes the parity marker (P13).
    Marker,
    /// Stage 6: line robots are dispatched right to left to the gathering vertex or a target.
    Dispatch,
    /// Stage 7 begins: the line is gone and the parked tail leaves for its destination.
    TailLeaves,
    /// Stages 7–8: one robot (the tail, later the head) travels to its destination.
    Travelling,
    /// Stage 8 begins: the APF head leaves the gathering vertex.
    HeadLeaves,
    /// P0: the final configuration; everybody stays.
    Done,
    /// The Look is symmetric: no frame can be agreed on, so everyone stays.
    Symmetric,
    /// No rule applies (never in a valid run): the robot stays.
    Undefined,
}

impl Stage {
    pub const ALL: [Stage; 12] = [
        Stage::TailUp,
        Stage::HeadLeft,
        Stage::TailSide,
        Stage::Line,
        Stage::Marker,
        Stage::Dispatch,
        Stage::TailLeaves,
        Stage::Travelling,
        Stage::HeadLeaves,
        Stage::Done,
        Stage::Symmetric,
        Stage::Undefined,
    ];

    /// A one-byte code for wire messages (its index in `ALL`).
    pub fn code(self) -> u8 {
        Stage::ALL.iter().position(|s| *s == self).unwrap_or(11) as u8
    }

    pub fn from_code(c: u8) -> Option<Stage> {
        Stage::ALL.get(c as usize).copied()
    }

    /// The label a decision of this stage carries.
    pub fn label(self) -> Label {
        Label(self.code())
    }

    /// The snake_case name used in reports (`moves_by_label`).
    pub fn name(self) -> &'static str {
        match self {
            Stage::TailUp => "tail_up",
            Stage::HeadLeft => "head_left",
            Stage::TailSide => "tail_side",
            Stage::Line => "line",
            Stage::Marker => "marker",
            Stage::Dispatch => "dispatch",
            Stage::TailLeaves => "tail_leaves",
            Stage::Travelling => "travelling",
            Stage::HeadLeaves => "head_leaves",
            Stage::Done => "done",
            Stage::Symmetric => "symmetric",
            Stage::Undefined => "undefined",
        }
    }

    /// Whether this stage can occur in a valid run; the others signal a broken precondition.
    pub fn is_regular(self) -> bool {
        !matches!(self, Stage::Symmetric | Stage::Undefined)
    }
}

/// The labels, in `Stage::ALL` order: the targets are shown from the first dispatch on.
pub const LABELS: [LabelInfo; 12] = [
    LabelInfo::regular("tail_up"),
    LabelInfo::regular("head_left"),
    LabelInfo::regular("tail_side"),
    LabelInfo::regular("line"),
    LabelInfo::regular("marker"),
    shows_targets("dispatch"),
    shows_targets("tail_leaves"),
    shows_targets("travelling"),
    shows_targets("head_leaves"),
    LabelInfo::regular("done"),
    irregular("symmetric"),
    irregular("undefined"),
];

const fn shows_targets(name: &'static str) -> LabelInfo {
    LabelInfo {
        name,
        regular: true,
        shows_targets: true,
    }
}

const fn irregular(name: &'static str) -> LabelInfo {
    LabelInfo {
        name,
        regular: false,
        shows_targets: false,
    }
}

/// The result of one Compute: a move in the robot's own frame and the stage it recognised.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct Decision {
    pub mv: Move,
    pub stage: Stage,
}

/// The repaired two-team algorithm bound to one pattern.
#[derive(Clone, Debug)]
pub struct TwoTeams {
    plan: PatternPlan,
    defect: Option<Defect>,
}

/// Defects planted on purpose, to check that the tools which check algorithms (the explorer,
/// the campaign) find them: each puts back one error of the paper that `docs/algorithm.md`
/// repairs. Chosen by `[algorithm] planted_defect`; never in a normal run.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Defect {
    /// Stage 4 as the paper words it (D5): every row-0 robot beyond the first gap moves left
    /// at once, so several robots are enabled.
    SeveralLineMovers,
    /// Stage 5 as the paper words it (D6): a gather robot off the line descends to merge into
    /// it instead of walking to the marker.
    PaperStage5,
    /// Stage 3 without the P10 check (D4): the tail walks right even when the rest is mirror
    /// symmetric, so it can reach the axis and make the configuration symmetric.
    SkipMirrorCheck,
}

impl Defect {
    pub const ALL: [Defect; 3] = [
        Defect::SeveralLineMovers,
        Defect::PaperStage5,
        Defect::SkipMirrorCheck,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Defect::SeveralLineMovers => "several-line-movers",
            Defect::PaperStage5 => "paper-stage5",
            Defect::SkipMirrorCheck => "skip-mirror-check",
        }
    }
}

impl TwoTeams {
    pub fn new(plan: PatternPlan) -> TwoTeams {
        TwoTeams { plan, defect: None }
    }

    /// The algorithm with a planted defect (see `Defect`).
    pub fn with_defect(plan: PatternPlan, defect: Option<Defect>) -> TwoTeams {
        TwoTeams { plan, defect }
    }

    pub fn plan(&self) -> &PatternPlan {
        &self.plan
    }
}

impl Robogram for TwoTeams {
    fn decide(&self, look: &Look, input: Input) -> algorithm::Decision {
        let d = decide_with(look, Team::of(input), &self.plan, self.defect);
        algorithm::Decision::step(d.mv, d.stage.label())
    }
}

fn stay(stage: Stage) -> Decision {
    Decision {
        mv: Move::Stay,
        stage,
    }
}

fn back(frame: &Frame, stage: Stage, mv: Option<Move>) -> Decision {
    match mv {
        Some(mv) => Decision {
            mv: frame.move_back(mv),
            stage,
        },
        None => stay(Stage::Undefined),
    }
}

/// Compute: what the robot at the origin of `look` does. O(R log R).
pub fn decide(look: &Look, team: Team, plan: &PatternPlan) -> Decision {
    decide_with(look, team, plan, None)
}

/// `decide`, with a planted defect if one is given.
pub fn decide_with(look: &Look, team: Team, plan: &PatternPlan, defect: Option<Defect>) -> Decision {
    let points: Vec<Point> = look.points().collect();
    let mut multiples = look.multiplicities();
    if let Some(g) = multiples.next() {
        if multiples.next().is_some() {
            return stay(Stage::Undefined);
        }
        let Ok(c) = multiplicity_frame(&points, g) else {
            return stay(Stage::Undefined);
        };
        return in_frame(&c.frame, &c.cells, team, plan, points.len(), true, defect);
    }
    let robots = points.len();
    match lp1_frame(&points) {
        Lp1::Symmetric => return stay(Stage::Symmetric),
        Lp1::Holds { r, frame } => {
            let rc = frame.to_canonical(r);
            let line_end = robots as i64 - 2;
            let n = rc.x.max(line_end) + 1;
            let m = rc.y + 1;
            let wide = (plan.width + 2).max(robots as i64);
            let is_marked = m % 2 == 1
                && m > (n + 2).max(2 * (plan.height + 2)) // the spec's m − 1 ≥ …
                && n >= wide
                && rc.x > line_end;
            if !is_marked {
                if r != Point::ORIGIN {
                    return stay(Stage::Marker);
                }
                let mv = if defect == Some(Defect::PaperStage5) && team == Team::Gather {
                    Move::DOWN
                } else if n < wide || rc.x <= line_end {
                    Move::RIGHT
                } else {
                    Move::UP
                };
                return back(&frame, Stage::Marker, Some(mv));
            }
        }
        Lp1::NotLp1 => {}
    }
    let Ok(c) = lambda_frame(&points) else {
        return stay(Stage::Symmetric);
    };
    in_frame(&c.frame, &c.cells, team, plan, robots, false, defect)
}

fn in_frame(
    frame: &Frame,
    cfg: &SortedCells,
    team: Team,
    plan: &PatternPlan,
    robots: usize,
    with_multiplicity: bool,
    defect: Option<Defect>,
) -> Decision {
    let me = frame.to_canonical(Point::ORIGIN);
    if let Some(d) = analyze_dispatch(cfg, plan) {
        let stage = if d.transit.is_some() || d.block >= 1 {
            Stage::Dispatch
        } else {
            Stage::TailLeaves
        };
        return back(frame, stage, dispatch_action(&d, cfg, me, team, plan));
    }
    if with_multiplicity {
        let Some(phase) = final_phase(cfg, plan) else {
            return stay(Stage::Undefined);
        };
        let stage = match phase {
            FinalPhase::Travelling(_) => Stage::Travelling,
            FinalPhase::HeadLeaves => Stage::HeadLeaves,
            FinalPhase::Done => Stage::Done,
        };
        return back(frame, stage, final_action(&phase, cfg, me, team, plan));
    }
    let (stage, mv) = preline_action(cfg, me, plan, robots, defect);
    back(frame, stage, mv)
}

#[cfg(test)]
mod tests {
    use super::{Stage, LABELS};

    #[test]
    fn stage_codes_round_trip_and_name_the_labels() {
        for s in Stage::ALL {
            assert_eq!(Stage::from_code(s.code()), Some(s));
            assert_eq!(LABELS[s.code() as usize].name, s.name());
            assert_eq!(LABELS[s.code() as usize].regular, s.is_regular());
        }
        assert_eq!(Stage::from_code(12), None);
    }
}
