//! The input pattern, normalised once: its normal form P*, the targets embedded w.r.t. (0,2),
//! the labels t_1..t_k and the dispatch order O (spec 2.7). Derived from input, never from state.

use grid::{normal_form, Point, Rect};
use std::collections::HashMap;
use thiserror::Error;

#[derive(Debug, Error, PartialEq, Eq)]
pub enum PatternError {
    #[error("the pattern has no points")]
    Empty,
    #[error("pattern point {0} is listed twice")]
    Duplicate(Point),
}

/// Everything the robots derive from the pattern. Every robot, of either team, holds the same one.
#[derive(Clone, Debug)]
pub struct PatternPlan {
    normal: Vec<Point>,
    /// N: width of P* (its shorter side, in vertices).
    pub width: i64,
    /// M: height of P*.
    pub height: i64,
    targets: Vec<Point>,
    /// t_1..t_k, stored from index 0.
    labels: Vec<Point>,
    order: Vec<Point>,
    order_index: HashMap<Point, usize>,
}

impl PatternPlan {
    pub fn new(points: &[Point]) -> Result<PatternPlan, PatternError> {
        if points.is_empty() {
            return Err(PatternError::Empty);
        }
        let mut sorted = points.to_vec();
        sorted.sort_unstable();
        if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
            return Err(PatternError::Duplicate(w[0]));
        }
        let normal = normal_form(points);
        let r = Rect::enclosing(&normal).ok_or(PatternError::Empty)?;
        let (width, height) = (r.width(), r.height());
        let mut targets: Vec<Point> = normal.iter().map(|p| Point::new(p.x, p.y + 2)).collect();
        targets.sort_unstable();

        // Labels (D9): row 0 left to right, higher rows right to left, then the tail target
        // (rightmost point of the top row) moved to the end. Empty rows contribute nothing.
        let mut labels = Vec::with_capacity(normal.len());
        for row in 0..height {
            let mut xs: Vec<i64> = normal.iter().filter(|p| p.y == row).map(|p| p.x).collect();
            xs.sort_unstable();
            if row > 0 {
                xs.reverse();
            }
            labels.extend(xs.into_iter().map(|x| Point::new(x, row + 2)));
        }
        let top = height + 1;
        let tk_x = normal
            .iter()
            .filter(|p| p.y + 2 == top)
            .map(|p| p.x)
            .max()
            .ok_or(PatternError::Empty)?;
        let tk = Point::new(tk_x, top);
        labels.retain(|&p| p != tk);
        labels.push(tk);

        // Dispatch order O = [t_{k-1}, ..., t_2, t_k, t_1]; [t_1] when k = 1.
        let k = labels.len();
        let order: Vec<Point> = if k == 1 {
            labels.clone()
        } else {
            let mut o: Vec<Point> = labels[1..k - 1].iter().rev().copied().collect();
            o.push(labels[k - 1]);
            o.push(labels[0]);
            o
        };
        let order_index = order.iter().enumerate().map(|(i, &p)| (p, i)).collect();
        Ok(PatternPlan {
            normal,
            width,
            height,
            targets,
            labels,
            order,
            order_index,
        })
    }

    /// k, the number of pattern points (and of APF robots).
    pub fn len(&self) -> usize {
        self.normal.len()
    }

    pub fn is_empty(&self) -> bool {
        self.normal.is_empty()
    }

    /// P*, the normal form, in λ order.
    pub fn normal(&self) -> &[Point] {
        &self.normal
    }

    /// T = P* shifted up by 2, sorted.
    pub fn targets(&self) -> &[Point] {
        &self.targets
    }

    pub fn is_target(&self, p: Point) -> bool {
        self.targets.binary_search(&p).is_ok()
    }

    /// t_i for i in 1..=k.
    pub fn label(&self, i: usize) -> Point {
        self.labels[i - 1]
    }

    pub fn t1(&self) -> Point {
        self.labels[0]
    }

    pub fn tk(&self) -> Point {
        self.labels[self.labels.len() - 1]
    }

    /// The dispatch order O.
    pub fn order(&self) -> &[Point] {
        &self.order
    }

    /// Position of `p` in O, if it is a target.
    pub fn order_position(&self, p: Point) -> Option<usize> {
        self.order_index.get(&p).copied()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pts(v: &[(i64, i64)]) -> Vec<Point> {
        v.iter().map(|&p| Point::from(p)).collect()
    }

    #[test]
    fn labels_and_order_follow_the_fixed_scheme() {
        // An L of 4: normal form puts the column on the left.
        let plan = PatternPlan::new(&pts(&[(0, 0), (1, 0), (0, 1), (0, 2)])).unwrap();
        assert_eq!((plan.width, plan.height), (2, 3));
        assert_eq!(plan.t1(), Point::new(0, 2));
        assert_eq!(plan.tk(), Point::new(0, 4));
        // O = [t_{k-1}, .., t_2, t_k, t_1].
        let o = plan.order();
        assert_eq!(o.len(), 4);
        assert_eq!(o[o.len() - 1], plan.t1());
        assert_eq!(o[o.len() - 2], plan.tk());
        assert_eq!(o[0], plan.label(3));
    }

    #[test]
    fn empty_rows_are_skipped_t16() {
        let plan = PatternPlan::new(&pts(&[(0, 0), (0, 3), (1, 3)])).unwrap();
        assert_eq!(plan.height, 4);
        assert_eq!(plan.t1(), Point::new(0, 2));
        assert_eq!(plan.tk().y, 5);
        let mut all: Vec<Point> = (1..=3).map(|i| plan.label(i)).collect();
        all.sort();
        assert_eq!(all, plan.targets());
    }

    #[test]
    fn horizontal_line_is_normalised_vertical_t14() {
        let plan = PatternPlan::new(&pts(&[(0, 0), (1, 0), (2, 0), (5, 0)])).unwrap();
        assert_eq!(plan.width, 1);
        assert_eq!(plan.height, 6);
    }

    #[test]
    fn single_point_pattern() {
        let plan = PatternPlan::new(&pts(&[(7, 7)])).unwrap();
        assert_eq!(plan.order(), &[Point::new(0, 2)]);
        assert_eq!(plan.t1(), plan.tk());
    }

    #[test]
    fn rejects_bad_patterns() {
        assert_eq!(PatternPlan::new(&[]).unwrap_err(), PatternError::Empty);
        assert!(matches!(
            PatternPlan::new(&pts(&[(1, 1), (1, 1)])),
            Err(PatternError::Duplicate(_))
        ));
    }
}
