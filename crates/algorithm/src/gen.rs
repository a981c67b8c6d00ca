//! Building blocks for generators of random starts (every plug-in's `generate` may use them):
//! start positions of the common shapes, drawn from a seeded stream. Geometry only; which starts
//! are valid is each algorithm's own business.

use crate::plugin::{GenRequest, StartShape};
use grid::Point;
use rand::seq::SliceRandom;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// The most robots a generator is asked for (far beyond what one machine runs as processes).
pub const MAX_ROBOTS: usize = 1 << 20;

/// A start box side for `robots` robots: room for each, and not so sparse that runs are long.
pub fn default_spread(robots: usize) -> i64 {
    ((robots as f64).sqrt() * 2.0).ceil() as i64 + 2
}

/// Any `req.robots` distinct positions of the requested shape and spread, from its seed: the
/// start of an algorithm that accepts every start (symmetric ones included).
pub fn any_distinct_start(req: &GenRequest) -> Result<Vec<Point>, String> {
    use rand::SeedableRng;
    if req.robots == 0 {
        return Err("at least one robot".into());
    }
    let side = if req.spread > 0 {
        req.spread
    } else {
        default_spread(req.robots)
    };
    if let Some(why) = box_problem(req.shape, req.robots, side) {
        return Err(why);
    }
    let (w, h) = shape_box(req.shape, req.robots, side);
    let mut rng = ChaCha8Rng::seed_from_u64(req.seed);
    Ok(start_positions(&mut rng, req.shape, req.robots, w, h))
}

/// The box (width, height) a shape draws `robots` robots in, for a given side.
pub fn shape_box(shape: StartShape, robots: usize, side: i64) -> (i64, i64) {
    match shape {
        StartShape::Tall => ((side / 2).max(1), side.saturating_mul(2)),
        StartShape::Line | StartShape::LinePlusOne => (side.max(robots as i64 + 2), 1),
        StartShape::Box => (side, side),
    }
}

/// `robots` distinct positions of `shape` in a `w × h` box.
pub fn start_positions(
    rng: &mut ChaCha8Rng,
    shape: StartShape,
    robots: usize,
    w: i64,
    h: i64,
) -> Vec<Point> {
    match shape {
        StartShape::Box | StartShape::Tall => {
            if w.saturating_mul(h) as usize <= robots * 4 {
                let mut cells: Vec<Point> = (0..w)
                    .flat_map(|x| (0..h).map(move |y| Point::new(x, y)))
                    .collect();
                cells.shuffle(rng);
                return cells.into_iter().take(robots).collect();
            }
            let mut set = std::collections::BTreeSet::new();
            while set.len() < robots {
                set.insert(Point::new(rng.gen_range(0..w), rng.gen_range(0..h)));
            }
            let mut v: Vec<Point> = set.into_iter().collect();
            v.shuffle(rng);
            v
        }
        StartShape::Line => {
            let mut xs: Vec<i64> = (0..w).collect();
            xs.shuffle(rng);
            xs.into_iter()
                .take(robots)
                .map(|x| Point::new(x, 0))
                .collect()
        }
        StartShape::LinePlusOne => {
            let line = robots.saturating_sub(1);
            let mut v: Vec<Point> = (0..line as i64).map(|x| Point::new(x, 0)).collect();
            let off = Point::new(
                rng.gen_range(-2..line as i64 + 3),
                rng.gen_range(1..(w.max(3))),
            );
            v.push(off);
            v
        }
    }
}

/// Why a shape cannot hold `robots` distinct robots in a box of this side, if it cannot.
pub fn box_problem(shape: StartShape, robots: usize, side: i64) -> Option<String> {
    if robots > MAX_ROBOTS {
        return Some(format!(
            "{robots} robots: at most {MAX_ROBOTS} can be generated"
        ));
    }
    let (w, h) = shape_box(shape, robots, side);
    (w.saturating_mul(h) < robots as i64 && shape != StartShape::LinePlusOne).then(|| {
        format!("a {side}×{side} box cannot hold {robots} distinct robots; raise --spread")
    })
}
