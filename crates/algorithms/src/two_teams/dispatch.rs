//! Stages 6–8 (spec 4.3): recognising a dispatch state (tail parked, marker made, line robots
//! leaving right to left) and the final phase around the gathering vertex, and who moves there.

use super::team::Team;
use super::pattern::PatternPlan;
use super::routes::route;
use grid::{Move, Point, SortedCells};

/// A recognised dispatch state, in canonical coordinates.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DispatchState {
    /// SER width n and height m of the configuration.
    pub n: i64,
    pub m: i64,
    pub tail: Point,
    /// The block: robots at (1,0)..(block,0).
    pub block: i64,
    /// How many targets of O are filled, in order.
    pub filled: usize,
    /// The robot in transit towards O[filled], if any.
    pub transit: Option<Point>,
    /// O[filled], the next target to fill.
    pub next: Option<Point>,
}

/// P13 as repaired ("Marked", D6): m odd and at least the thresholds, n ≥ N + 2.
pub(crate) fn marked(n: i64, m: i64, plan: &PatternPlan) -> bool {
    // The spec writes m − 1 ≥ max(n + 2, 2(M + 2)).
    m % 2 == 1 && m > (n + 2).max(2 * (plan.height + 2)) && n >= plan.width + 2
}

/// Whether `x` is a lane cell on the way to `next` (spec 4.3, "require X on a lane cell").
fn valid_transit(x: Point, next: Option<Point>, plan: &PatternPlan, n: i64) -> bool {
    if x.y == 1 && x.x >= 0 && x.x <= n - 2 {
        return true;
    }
    let Some(next) = next else {
        return false;
    };
    if next == plan.tk() && next != plan.t1() {
        let (big_n, big_m) = (plan.width, plan.height);
        return (x.x == big_n && x.y >= 1 && x.y <= big_m + 1)
            || (x.y == big_m + 1 && next.x < x.x && x.x <= big_n);
    }
    x.x == next.x && x.y >= 2 && x.y < next.y
}

/// Recognise a dispatch state in a canonical configuration; `None` if it is not one.
pub fn analyze_dispatch(cfg: &SortedCells, plan: &PatternPlan) -> Option<DispatchState> {
    let mut min_x = i64::MAX;
    let mut max_x = i64::MIN;
    let mut max_y = i64::MIN;
    for p in cfg.points() {
        min_x = min_x.min(p.x);
        max_x = max_x.max(p.x);
        max_y = max_y.max(p.y);
    }
    // Row 0 holds the minimum y; the first key is the lowest row's leftmost point.
    let first = cfg.points().next()?;
    if min_x != 0 || first.y != 0 || !cfg.contains(Point::ORIGIN) {
        return None;
    }
    let (n, m) = (max_x + 1, max_y + 1);
    let tail = Point::new(n - 1, m - 1);
    if !cfg.contains(tail) {
        return None;
    }
    if !marked(n, m, plan) {
        return None;
    }
    let mut block = Vec::new();
    let mut rest = Vec::new();
    for p in cfg.points() {
        if p == tail || p == Point::ORIGIN {
            continue;
        }
        if p.y == m - 1 || p.x == n - 1 || p.y > plan.height + 1 {
            return None;
        }
        if p.y == 0 {
            block.push(p.x);
        } else {
            rest.push(p);
        }
    }
    if block.iter().enumerate().any(|(i, &x)| x != i as i64 + 1) {
        return None;
    }
    let order = plan.order();
    let mut filled = 0;
    while filled < order.len() && cfg.contains(order[filled]) {
        filled += 1;
    }
    let mut transit = None;
    for p in rest {
        let settled = plan.order_position(p).is_some_and(|i| i < filled);
        if !settled {
            if transit.is_some() {
                return None;
            }
            transit = Some(p);
        }
    }
    let next = order.get(filled).copied();
    if let Some(x) = transit {
        if !valid_transit(x, next, plan, n) {
            return None;
        }
    }
    Some(DispatchState {
        n,
        m,
        tail,
        block: block.len() as i64,
        filled,
        transit,
        next,
    })
}

/// Stage 6 (transit robot, else the block's rightmost robot) or the start of Stage 7 (the tail).
pub(crate) fn dispatch_action(
    d: &DispatchState,
    cfg: &SortedCells,
    me: Point,
    team: Team,
    plan: &PatternPlan,
) -> Option<Move> {
    if let Some(x) = d.transit {
        return if me == x {
            route(me, team, d.next, cfg, plan)
        } else {
            Some(Move::Stay)
        };
    }
    if d.block >= 1 {
        return if me == Point::new(d.block, 0) {
            route(me, team, d.next, cfg, plan)
        } else {
            Some(Move::Stay)
        };
    }
    if me != d.tail {
        return Some(Move::Stay);
    }
    let dest = if !cfg.contains(plan.tk()) {
        Some(plan.tk())
    } else if !cfg.contains(plan.t1()) {
        Some(plan.t1())
    } else {
        None
    };
    route(me, team, dest, cfg, plan)
}

/// What the final phase looks like (F1, gathering vertex at the origin).
pub(crate) enum FinalPhase {
    /// One robot off G and off the targets: the tail (Stage 7) or the head (Stage 8) travelling.
    Travelling(Point),
    /// Nobody travelling and targets left: the APF head must leave G (Stage 8).
    HeadLeaves,
    /// Every target filled: the final configuration (P0).
    Done,
}

pub(crate) fn final_phase(cfg: &SortedCells, plan: &PatternPlan) -> Option<FinalPhase> {
    if !cfg.contains(Point::ORIGIN) {
        return None;
    }
    let mut traveller = None;
    for p in cfg.points() {
        if p != Point::ORIGIN && !plan.is_target(p) {
            if traveller.is_some() {
                return None;
            }
            traveller = Some(p);
        }
    }
    if let Some(x) = traveller {
        return Some(FinalPhase::Travelling(x));
    }
    let all_filled = plan.targets().iter().all(|&t| cfg.contains(t));
    Some(if all_filled {
        FinalPhase::Done
    } else {
        FinalPhase::HeadLeaves
    })
}

pub(crate) fn final_action(
    phase: &FinalPhase,
    cfg: &SortedCells,
    me: Point,
    team: Team,
    plan: &PatternPlan,
) -> Option<Move> {
    match *phase {
        FinalPhase::Travelling(x) => {
            if me != x {
                return Some(Move::Stay);
            }
            let dest = if !cfg.contains(plan.tk()) {
                Some(plan.tk())
            } else if !cfg.contains(plan.t1()) {
                Some(plan.t1())
            } else {
                None
            };
            route(me, team, dest, cfg, plan)
        }
        FinalPhase::HeadLeaves => Some(if me == Point::ORIGIN && team == Team::Apf {
            Move::UP
        } else {
            Move::Stay
        }),
        FinalPhase::Done => Some(Move::Stay),
    }
}
