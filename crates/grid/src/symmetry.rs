//! Symmetry of a configuration (is it fixed by a non-trivial lattice isometry?) and the normal
//! form of a pattern up to translation and the 8 isometries. Pure set geometry, nothing else.

use crate::iso::Iso;
use crate::lambda::{lambda_candidates, Rect};
use crate::point::Point;
use std::collections::HashSet;

/// A non-trivial isometry (with the translation that re-centres it) that maps `points` onto
/// itself and `multiple` onto itself while moving at least one point; `None` if asymmetric.
/// A line's reflection across its own axis fixes every point, so it does not count (spec 2.4).
pub fn symmetry_of(points: &[Point], multiple: &[Point]) -> Option<Iso> {
    let r = Rect::enclosing(points)?;
    let set: HashSet<Point> = points.iter().copied().collect();
    let mu: HashSet<Point> = multiple.iter().copied().collect();
    for g in Iso::all().skip(1) {
        let img: Vec<Point> = points.iter().map(|&p| g.apply(p)).collect();
        let Some(ir) = Rect::enclosing(&img) else {
            continue;
        };
        let shift = r.min.minus(ir.min);
        let maps = |p: Point| g.apply(p).plus(shift);
        let fixes_set = points.iter().all(|&p| set.contains(&maps(p)));
        let fixes_mu = multiple.iter().all(|&p| mu.contains(&maps(p)));
        let moves_one = points.iter().any(|&p| maps(p) != p);
        if fixes_set && fixes_mu && moves_one {
            return Some(g);
        }
    }
    None
}

/// The pattern's normal form: of its 8 images translated to the minimum corner (0,0) and
/// with width ≤ height, the one with the largest λ string. Symmetric patterns tie only on the
/// same point set, so the result is unique. Returned sorted in λ order (row by row).
pub fn normal_form(points: &[Point]) -> Vec<Point> {
    let mut dedup: Vec<Point> = points.to_vec();
    dedup.sort_unstable();
    dedup.dedup();
    lambda_candidates(&dedup, true)
        .into_iter()
        .max_by(|a, b| a.cmp_lambda(b))
        .map(|c| c.cells.points().collect())
        .unwrap_or_default()
}

/// Whether two point sets are equal up to translation and a lattice isometry.
pub fn same_pattern(a: &[Point], b: &[Point]) -> bool {
    normal_form(a) == normal_form(b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn pts(v: &[(i64, i64)]) -> Vec<Point> {
        v.iter().map(|&p| Point::from(p)).collect()
    }

    #[test]
    fn spec_symmetric_example() {
        assert!(symmetry_of(&pts(&[(0, 0), (2, 0), (1, 1)]), &[]).is_some());
    }

    #[test]
    fn compact_line_is_symmetric_but_asymmetric_line_is_not() {
        assert!(symmetry_of(&pts(&[(0, 0), (1, 0), (2, 0)]), &[]).is_some());
        assert!(symmetry_of(&pts(&[(0, 0), (1, 0), (3, 0)]), &[]).is_none());
    }

    #[test]
    fn multiplicity_breaks_symmetry() {
        let v = pts(&[(0, 0), (2, 0), (1, 1)]);
        assert!(symmetry_of(&v, &pts(&[(0, 0)])).is_none());
    }

    #[test]
    fn rotation_about_half_integer_centre() {
        // A square of four points is fixed by a 90° rotation about (0.5, 0.5).
        assert!(symmetry_of(&pts(&[(0, 0), (1, 0), (0, 1), (1, 1)]), &[]).is_some());
        // An L-tromino is fixed only by a diagonal reflection.
        let l = pts(&[(0, 0), (1, 0), (0, 1)]);
        let g = symmetry_of(&l, &[]).expect("diagonal mirror");
        assert!(g.index() >= 4);
    }

    #[test]
    fn horizontal_line_pattern_normalises_vertical() {
        let nf = normal_form(&pts(&[(0, 0), (1, 0), (3, 0)]));
        assert!(nf.iter().all(|p| p.x == 0));
    }

    fn any_set() -> impl Strategy<Value = Vec<Point>> {
        proptest::collection::hash_set((-6i64..6, -6i64..6), 1..12)
            .prop_map(|s| s.into_iter().map(Point::from).collect())
    }

    proptest! {
        #[test]
        fn pattern_equality_is_invariant(p in any_set(), g in 0u8..8, dx in -50i64..50, dy in -50i64..50) {
            let g = Iso::from_index(g).unwrap();
            let moved: Vec<Point> = p.iter().map(|&q| g.apply(q).plus(Point::new(dx, dy))).collect();
            prop_assert!(same_pattern(&p, &moved));
            prop_assert_eq!(normal_form(&p).len(), p.len());
        }

        #[test]
        fn symmetry_is_invariant(p in any_set(), g in 0u8..8, dx in -50i64..50) {
            let g = Iso::from_index(g).unwrap();
            let moved: Vec<Point> = p.iter().map(|&q| g.apply(q).plus(Point::new(dx, 3))).collect();
            prop_assert_eq!(symmetry_of(&p, &[]).is_some(), symmetry_of(&moved, &[]).is_some());
        }

        #[test]
        fn symmetry_agrees_with_lambda_ties(p in any_set()) {
            // A configuration is symmetric iff two maximal tall λ readings disagree on a point
            // (spec 2.4). With all 8 readings a line would tie with its own transpose.
            let sym = symmetry_of(&p, &[]).is_some();
            let choice = crate::lambda::maximal_frame(&p, lambda_candidates(&p, true));
            let tie = matches!(choice, crate::lambda::FrameChoice::Symmetric { .. });
            prop_assert_eq!(sym, tie);
        }

        #[test]
        fn adding_a_far_point_changes_the_pattern(p in any_set()) {
            let mut q = p.clone();
            q.push(Point::new(100, 100));
            prop_assert!(!same_pattern(&p, &q));
        }
    }
}
