//! Stages 1–4 in the λ frame (spec 4.2): the tail climbs (1), the head goes to the origin (2),
//! the tail clears the line's width (3), the line forms on the x-axis one robot at a time (4).

use super::robogram::{Defect, Stage};
use super::pattern::PatternPlan;
use grid::{Move, Point, SortedCells};

/// The stage of a pre-line configuration and the one robot that moves in it.
pub(crate) fn preline_action(
    cfg: &SortedCells,
    me: Point,
    plan: &PatternPlan,
    robots: usize,
    defect: Option<Defect>,
) -> (Stage, Option<Move>) {
    let (n, m) = (cfg.w, cfg.h);
    let (big_n, big_m) = (plan.width, plan.height);
    let Some(head) = cfg.row(0).next() else {
        return (Stage::Undefined, None);
    };
    let Some(tail) = cfg.row(m - 1).next_back() else {
        return (Stage::Undefined, None);
    };
    // C' = everything but the tail: its width H and height V (D2).
    let mut cx_min = i64::MAX;
    let mut cx_max = i64::MIN;
    let mut v = 0;
    for p in cfg.points().filter(|&p| p != tail) {
        cx_min = cx_min.min(p.x);
        cx_max = cx_max.max(p.x);
        v = v.max(p.y + 1);
    }
    if cx_min > cx_max {
        return (Stage::Undefined, None);
    }
    let h_width = cx_max - cx_min + 1;
    let ready_m = m % 2 == 0 && m >= (n + 2).max(big_n + 2).max(2 * v).max(2 * (big_m + 2));
    let only = |who: Point, mv: Move| if me == who { mv } else { Move::Stay };
    if !ready_m {
        return (Stage::TailUp, Some(only(tail, Move::UP)));
    }
    if head != Point::ORIGIN {
        return (Stage::HeadLeft, Some(only(head, Move::LEFT)));
    }
    if n < (big_n + 2).max(h_width + 1).max(robots as i64) {
        if me != tail {
            return (Stage::TailSide, Some(Move::Stay));
        }
        if tail.x > cx_max {
            return (Stage::TailSide, Some(Move::RIGHT));
        }
        // P10: C' mirror-symmetric about its vertical centre. Moving right would reach the axis
        // and make the configuration symmetric (D4): go left instead, past the left edge.
        let mirrored = defect != Some(Defect::SkipMirrorCheck)
            && cfg.points().filter(|&p| p != tail).all(|p| {
            let q = Point::new(cx_min + cx_max - p.x, p.y);
            q != tail && cfg.contains(q)
        });
        return (
            Stage::TailSide,
            Some(if mirrored { Move::LEFT } else { Move::RIGHT }),
        );
    }
    (
        Stage::Line,
        Some(line_formation(
            cfg,
            me,
            tail,
            defect == Some(Defect::SeveralLineMovers),
        )),
    )
}

/// Stage 4 with exactly one mover (D5): close gaps on row 0 from the left, then bring down the
/// lowest row's robot nearest to the first gap, landing exactly on it.
fn line_formation(cfg: &SortedCells, me: Point, tail: Point, several: bool) -> Move {
    let mut c = 0;
    while cfg.contains(Point::new(c, 0)) {
        c += 1;
    }
    if several && me.y == 0 && me.x > c {
        // The planted defect: every robot beyond the gap closes in at once.
        return Move::LEFT;
    }
    if let Some(beyond) = cfg.row(0).find(|p| p.x > c) {
        return if me == beyond { Move::LEFT } else { Move::Stay };
    }
    let Some(lowest) = cfg.points().find(|p| p.y >= 1 && *p != tail) else {
        return Move::Stay;
    };
    let i = lowest.y;
    let Some(mover) = cfg
        .row(i)
        .filter(|&p| p != tail)
        .min_by_key(|p| ((p.x - c).abs(), -p.x))
    else {
        return Move::Stay;
    };
    if me != mover {
        return Move::Stay;
    }
    if i >= 2 || mover.x == c {
        Move::DOWN
    } else if mover.x > c {
        Move::LEFT
    } else {
        Move::RIGHT
    }
}
