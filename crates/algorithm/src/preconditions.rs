//! Start-state checks the robots themselves cannot make (spec section 1, preconditions 4–5):
//! used by scenario validation and the generator, never by `decide`.

use crate::dispatch::analyze_dispatch;
use crate::frames::lambda_frame;
use crate::pattern::PatternPlan;
use grid::Point;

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
