//! Random valid two-team starts: asymmetric positions of the requested shape, a random pattern
//! for the APF team, and teams shuffled, retried until every precondition holds. Seeded: the
//! same request always gives the same start.

use super::pattern::PatternPlan;
use super::problem::mid_run_reason;
use super::team::Team;
use algorithm::gen::{box_problem, default_spread, shape_box, start_positions};
use algorithm::params::points_value;
use algorithm::{GenRequest, Generated, Input, ModelOptions};
use grid::{symmetry_of, Point};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Starts tried before the generator gives up.
const TRIES: usize = 2000;

/// A random start meeting every precondition, or why none was found.
pub fn generate(req: &GenRequest) -> Result<Generated, String> {
    let robots = req.robots;
    let apf = match req.axis("apf") {
        Some(k) if k >= 1 => k as usize,
        Some(_) => return Err("apf must be at least 1 (the pattern needs a point)".into()),
        None => return Err("give the APF team's size (apf = K, or --apf K)".into()),
    };
    if robots < apf.saturating_add(3) {
        return Err(format!(
            "apf = {apf} leaves {} gather robot(s) of {robots}: the algorithm needs at least 3",
            robots.saturating_sub(apf)
        ));
    }
    let side = if req.spread > 0 {
        req.spread
    } else {
        default_spread(robots)
    };
    if let Some(why) = box_problem(req.shape, robots, side) {
        return Err(why);
    }
    let (w, h) = shape_box(req.shape, robots, side);
    let pbox = match req.axis("pattern_box") {
        Some(b) if b > 0 => b,
        _ => ((apf as f64).sqrt().ceil() as i64 + 1).max(2),
    };
    let line_pattern = req.axis("line_pattern").unwrap_or(0) != 0;
    let mut rng = ChaCha8Rng::seed_from_u64(req.seed);
    for _ in 0..TRIES {
        let positions = start_positions(&mut rng, req.shape, robots, w, h);
        if positions.len() != robots || symmetry_of(&positions, &[]).is_some() {
            continue;
        }
        let pattern = pattern_points(&mut rng, apf, pbox, line_pattern);
        let Ok(plan) = PatternPlan::new(&pattern) else {
            continue;
        };
        if mid_run_reason(&positions, &plan).is_some() {
            continue;
        }
        let mut teams: Vec<Team> = (0..robots)
            .map(|i| if i < apf { Team::Apf } else { Team::Gather })
            .collect();
        teams.shuffle(&mut rng);
        let mut params = algorithm::params::Table::new();
        params.insert("pattern".into(), points_value(&pattern));
        return Ok(Generated {
            positions,
            inputs: teams.iter().map(|t| t.input()).collect::<Vec<Input>>(),
            params,
            model: ModelOptions::default(),
        });
    }
    Err(format!(
        "no valid start found in {TRIES} tries (spread {side}); try another seed or spread"
    ))
}

fn pattern_points(rng: &mut ChaCha8Rng, k: usize, side: i64, line: bool) -> Vec<Point> {
    if line {
        let len = (k as i64 + rng.gen_range(0..=k as i64)).max(k as i64);
        let mut xs: Vec<i64> = (0..len).collect();
        xs.shuffle(rng);
        return xs.into_iter().take(k).map(|x| Point::new(x, 0)).collect();
    }
    let side = side.max((k as f64).sqrt().ceil() as i64);
    let mut cells: Vec<Point> = (0..side)
        .flat_map(|x| (0..side).map(move |y| Point::new(x, y)))
        .collect();
    cells.shuffle(rng);
    cells.truncate(k);
    cells
}
