//! Lower bounds on the total number of moves any algorithm needs for the classic problems (the
//! two-team spec's section 8): gathering (exact) and pattern formation (a decoupled 1-D bound).
//! Pure arithmetic on points; plug-ins report them through `Problem::move_lower_bound`.

use grid::{Iso, Point};

/// Σ |x − med x| + Σ |y − med y| over the gather robots: exact for gathering alone.
pub fn gather_bound(points: &[Point]) -> u64 {
    if points.is_empty() {
        return 0;
    }
    let mut xs: Vec<i64> = points.iter().map(|p| p.x).collect();
    let mut ys: Vec<i64> = points.iter().map(|p| p.y).collect();
    xs.sort_unstable();
    ys.sort_unstable();
    let (mx, my) = (xs[xs.len() / 2], ys[ys.len() / 2]);
    (xs.iter().map(|x| (x - mx).unsigned_abs()).sum::<u64>())
        + ys.iter().map(|y| (y - my).unsigned_abs()).sum::<u64>()
}

fn sorted_assignment(a: &[i64], b: &[i64]) -> u64 {
    let mut d: Vec<i64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    d.sort_unstable();
    let shift = d[d.len() / 2];
    d.iter().map(|v| (v - shift).unsigned_abs()).sum()
}

/// min over the 8 orientations of the best 1-D assignments in x and in y with optimal shifts.
pub fn apf_bound(robots: &[Point], pattern: &[Point]) -> u64 {
    if robots.is_empty() || robots.len() != pattern.len() {
        return 0;
    }
    let mut rx: Vec<i64> = robots.iter().map(|p| p.x).collect();
    let mut ry: Vec<i64> = robots.iter().map(|p| p.y).collect();
    rx.sort_unstable();
    ry.sort_unstable();
    Iso::all()
        .map(|g| {
            let img: Vec<Point> = pattern.iter().map(|&p| g.apply(p)).collect();
            let mut qx: Vec<i64> = img.iter().map(|p| p.x).collect();
            let mut qy: Vec<i64> = img.iter().map(|p| p.y).collect();
            qx.sort_unstable();
            qy.sort_unstable();
            sorted_assignment(&rx, &qx) + sorted_assignment(&ry, &qy)
        })
        .min()
        .unwrap_or(0)
}
