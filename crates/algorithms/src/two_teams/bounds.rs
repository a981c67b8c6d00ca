//! The two-team lower bound on total moves (spec section 8): the gathering bound of the gather
//! team plus the pattern-formation bound of the APF team. Pure arithmetic.

use super::team::Team;
use algorithm::bounds::{apf_bound, gather_bound};
use grid::Point;

/// LB = LB_g + LB_apf for a start configuration.
pub fn move_lower_bound(positions: &[Point], teams: &[Team], pattern: &[Point]) -> u64 {
    let pick = |team: Team| -> Vec<Point> {
        positions
            .iter()
            .zip(teams)
            .filter(|(_, t)| **t == team)
            .map(|(p, _)| *p)
            .collect()
    };
    gather_bound(&pick(Team::Gather)) + apf_bound(&pick(Team::Apf), pattern)
}

#[cfg(test)]
mod tests {
    use super::*;
    use grid::Iso;

    #[test]
    fn already_formed_costs_nothing() {
        let pat = [Point::new(0, 0), Point::new(0, 1), Point::new(1, 3)];
        let placed: Vec<Point> = pat
            .iter()
            .map(|p| Iso::from_index(3).unwrap().apply(*p).plus(Point::new(7, 7)))
            .collect();
        assert_eq!(apf_bound(&placed, &pat), 0);
        assert_eq!(gather_bound(&[Point::new(2, 2); 3]), 0);
        assert_eq!(
            gather_bound(&[Point::new(0, 0), Point::new(2, 0), Point::new(1, 3)]),
            5
        );
    }
}
