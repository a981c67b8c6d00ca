//! What the ring algorithms read from a Look on a ring: the robots at each offset along the
//! robot's own orientation, distances going right, the node count. Helpers of the ring
//! plug-ins only; the ring's geometry itself is `grid::Space`'s, the Look `algorithm`'s.

use algorithm::{Look, LookCell};
use grid::Point;

/// The cell at offset `x` along the robot's orientation (+x is its right), if occupied.
pub fn at(look: &Look, x: i64) -> Option<&LookCell> {
    look.cells()
        .binary_search_by_key(&Point::new(x, 0), |c| c.at)
        .ok()
        .map(|i| &look.cells()[i])
}

/// The occupied nodes other than the robot's own, as distances going right (1..n).
pub fn others_going_right(look: &Look, n: u32) -> Vec<(u32, LookCell)> {
    let mut v: Vec<(u32, LookCell)> = look
        .cells()
        .iter()
        .filter(|c| c.at != Point::ORIGIN)
        .map(|c| (c.at.x.rem_euclid(n as i64) as u32, *c))
        .collect();
    v.sort_unstable_by_key(|(d, _)| *d);
    v
}

/// A random multiset of `robots` nodes of a ring of `n` nodes (towers allowed), sorted.
pub fn random_nodes(rng: &mut impl rand::Rng, robots: usize, n: u32) -> Vec<Point> {
    let mut v: Vec<Point> = (0..robots)
        .map(|_| Point::new(rng.gen_range(0..n as i64), 0))
        .collect();
    v.sort_unstable();
    v
}

/// The snapshot of robots at (node, colour) on a ring, for the ring plug-ins' tests.
#[cfg(test)]
pub fn snapshot_of(robots: &[(i64, u8)]) -> Vec<algorithm::Occupied> {
    let mut v = robots.to_vec();
    v.sort_unstable();
    let mut out: Vec<algorithm::Occupied> = Vec::new();
    for (x, c) in v {
        match out.last_mut() {
            Some(o) if o.at.x == x => {
                o.count += 1;
                o.lights |= 1 << c;
            }
            _ => out.push(algorithm::Occupied {
                at: Point::new(x, 0),
                count: 1,
                lights: 1 << c,
            }),
        }
    }
    out
}

/// The distinct (physical step +1 / -1 / 0, new colour) decisions of the robot `robots[me]`
/// (node, colour) under `robogram`, over every frame `model` offers: what the ring plug-ins'
/// rule tests check in both orientations.
#[cfg(test)]
pub fn decisions_of(
    robogram: &dyn algorithm::Robogram,
    model: &algorithm::ModelOptions,
    robots: &[(i64, u8)],
    me: usize,
) -> Vec<(i64, Option<u8>)> {
    let (x, c) = robots[me];
    let snapshot = snapshot_of(robots);
    let mut v: Vec<(i64, Option<u8>)> = model
        .frames()
        .iter()
        .filter_map(|&f| {
            algorithm::activate(
                robogram,
                &snapshot,
                Point::new(x, 0),
                c,
                f,
                model,
                algorithm::Input(0),
            )
        })
        .map(|a| (a.world_move.vector().x, a.decision.light))
        .collect();
    v.sort_unstable();
    v.dedup();
    v
}
