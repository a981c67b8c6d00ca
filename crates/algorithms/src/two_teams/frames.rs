//! The three canonical frames a robot can agree on from a Look alone (spec 2.5): F1 anchored at
//! the unique multiplicity, F2 for "line + 1" (LP1), F3 the maximal λ-string frame.

use grid::{
    anchored_candidates, lambda_candidates, maximal_frame, Candidate, Frame, FrameChoice, Iso,
    Point,
};

/// F3: the λ frame, x along the shorter SER side. `Err(())` when the configuration is symmetric.
pub(crate) fn lambda_frame(points: &[Point]) -> Result<Candidate, ()> {
    match maximal_frame(points, lambda_candidates(points, true)) {
        FrameChoice::Unique(c) => Ok(c),
        FrameChoice::Symmetric { .. } | FrameChoice::None => Err(()),
    }
}

/// F1: origin at the multiplicity point `g`, every robot in the first quadrant, x along the
/// shorter side; the largest λ reading wins. `Err(())` when undefined or ambiguous.
pub(crate) fn multiplicity_frame(points: &[Point], g: Point) -> Result<Candidate, ()> {
    match maximal_frame(points, anchored_candidates(points, g, true)) {
        FrameChoice::Unique(c) => Ok(c),
        FrameChoice::Symmetric { .. } | FrameChoice::None => Err(()),
    }
}

/// The "line + 1" state: all robots but one (`r`) form a compact segment of ≥ 3 vertices and `r`
/// is off its line. The frame puts the far endpoint at the origin, the near one at (R−2, 0) and
/// `r` above the x-axis.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Lp1 {
    NotLp1,
    /// `r` is equally far from both endpoints: the state is symmetric.
    Symmetric,
    Holds {
        r: Point,
        frame: Frame,
    },
}

/// LP1 in O(R): a line of R−1 ≥ 3 points is the only row (or column) holding R−1 robots.
/// No hashing: the line's row is the one shared by two of the first three robots.
pub fn lp1_frame(points: &[Point]) -> Lp1 {
    let r_count = points.len();
    if r_count < 4 {
        return Lp1::NotLp1;
    }
    for horizontal in [true, false] {
        let key = |p: &Point| if horizontal { p.y } else { p.x };
        let along = |p: &Point| if horizontal { p.x } else { p.y };
        // All but one robot share the line's key, so two of any three robots do.
        let (a, b, c) = (key(&points[0]), key(&points[1]), key(&points[2]));
        let line = if a == b || a == c { a } else { b };
        if points.iter().filter(|p| key(p) == line).count() != r_count - 1 {
            continue;
        }
        let Some(&r) = points.iter().find(|p| key(p) != line) else {
            continue;
        };
        let on_line = points.iter().filter(|p| key(p) == line);
        let lo = on_line.clone().map(along).min().unwrap_or(0);
        let hi = on_line.map(along).max().unwrap_or(0);
        if hi - lo + 1 != (r_count - 1) as i64 {
            continue;
        }
        let end = |a: i64| {
            if horizontal {
                Point::new(a, line)
            } else {
                Point::new(line, a)
            }
        };
        let (e0, e1) = (end(lo), end(hi));
        let (d0, d1) = (r.l1(e0), r.l1(e1));
        if d0 == d1 {
            return Lp1::Symmetric;
        }
        let (near, far) = if d0 < d1 { (e0, e1) } else { (e1, e0) };
        let target = Point::new((r_count - 2) as i64, 0);
        for iso in Iso::all() {
            let ve = iso.apply(near.minus(far));
            let vr = iso.apply(r.minus(far));
            if ve == target && vr.y > 0 {
                return Lp1::Holds {
                    r,
                    frame: Frame {
                        iso,
                        offset: iso.apply(far),
                    },
                };
            }
        }
    }
    Lp1::NotLp1
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pts(v: &[(i64, i64)]) -> Vec<Point> {
        v.iter().map(|&p| Point::from(p)).collect()
    }

    #[test]
    fn lp1_detects_line_plus_one() {
        let s = pts(&[(0, 0), (1, 0), (2, 0), (3, 0), (5, 4)]);
        let Lp1::Holds { r, frame } = lp1_frame(&s) else {
            panic!("LP1 expected")
        };
        assert_eq!(r, Point::new(5, 4));
        assert_eq!(frame.to_canonical(Point::new(0, 0)), Point::new(0, 0));
        assert_eq!(frame.to_canonical(Point::new(3, 0)), Point::new(3, 0));
        assert!(frame.to_canonical(r).y > 0);
    }

    #[test]
    fn lp1_vertical_and_reversed() {
        let s = pts(&[(0, 0), (0, 1), (0, 2), (-3, -1)]);
        let Lp1::Holds { r, frame } = lp1_frame(&s) else {
            panic!("LP1 expected")
        };
        assert_eq!(r, Point::new(-3, -1));
        assert_eq!(frame.to_canonical(Point::new(0, 2)), Point::new(0, 0));
        assert_eq!(frame.to_canonical(Point::new(0, 0)), Point::new(2, 0));
    }

    #[test]
    fn lp1_symmetric_and_absent() {
        assert_eq!(
            lp1_frame(&pts(&[(0, 0), (1, 0), (2, 0), (1, 3)])),
            Lp1::Symmetric
        );
        assert_eq!(
            lp1_frame(&pts(&[(0, 0), (1, 0), (3, 0), (1, 3)])),
            Lp1::NotLp1
        );
        assert_eq!(
            lp1_frame(&pts(&[(0, 0), (1, 0), (2, 0), (3, 0)])),
            Lp1::NotLp1
        );
    }
}
