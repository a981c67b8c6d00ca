//! Lane routes (spec 2.8): stateless move fields from (own position, destination, occupancy) in
//! canonical coordinates. `None` means "off every route", which a valid run never reaches.

use super::team::Team;
use super::pattern::PatternPlan;
use grid::{Move, Point, SortedCells};

/// GRoute: a gather robot's way to the gathering vertex (0,0).
fn gather_route(p: Point, cfg: &SortedCells, plan: &PatternPlan) -> Option<Move> {
    let (x, y, n) = (p.x, p.y, plan.width);
    if p == Point::ORIGIN {
        return Some(Move::Stay);
    }
    match y {
        0 => {
            let blocked = cfg.row(0).any(|q| q.x >= 1 && q.x < x);
            Some(if x > 0 && !blocked {
                Move::LEFT
            } else {
                Move::UP
            })
        }
        1 => Some(if x > 0 { Move::LEFT } else { Move::DOWN }),
        _ if x > n => Some(Move::LEFT),
        _ if x == n => Some(Move::DOWN),
        _ => None,
    }
}

/// An APF robot's way to `dest`: AboveRoute for the tail high up, RightRoute to t_k, LowRoute
/// otherwise.
fn apf_route(p: Point, dest: Point, plan: &PatternPlan) -> Option<Move> {
    let (x, y) = (p.x, p.y);
    let (tx, ty) = (dest.x, dest.y);
    let (n, m) = (plan.width, plan.height);
    if p == dest {
        return Some(Move::Stay);
    }
    let tk = plan.tk();
    if dest == tk && y > m + 1 {
        return Some(if x > tx {
            Move::LEFT
        } else if x < tx {
            Move::RIGHT
        } else {
            Move::DOWN
        });
    }
    if dest == tk && dest != plan.t1() {
        return match y {
            0 => Some(Move::UP),
            1 if x < n => Some(Move::RIGHT),
            1 if x > n => Some(Move::LEFT),
            1 => Some(Move::UP),
            _ if x == n && y <= m => Some(Move::UP),
            _ if y == m + 1 && x > tx => Some(Move::LEFT),
            _ => None,
        };
    }
    match y {
        0 => Some(Move::UP),
        1 if x < tx => Some(Move::RIGHT),
        1 if x > tx => Some(Move::LEFT),
        1 => Some(Move::UP),
        _ if x == tx && y < ty => Some(Move::UP),
        _ if x > n => Some(Move::LEFT),
        _ if x == n => Some(Move::DOWN),
        _ => None,
    }
}

/// The route step for a robot of `team` at `p` heading for `dest` (ignored by gather robots).
pub(crate) fn route(
    p: Point,
    team: Team,
    dest: Option<Point>,
    cfg: &SortedCells,
    plan: &PatternPlan,
) -> Option<Move> {
    match team {
        Team::Gather => gather_route(p, cfg, plan),
        Team::Apf => apf_route(p, dest?, plan),
    }
}
