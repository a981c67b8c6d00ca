//! Random valid scenarios: asymmetric starts that satisfy every precondition, random patterns,
//! and the families the property tests sweep (sparse, dense, lines, square boxes). Seeded.

use crate::scenario::Scenario;
use algorithm::{mid_run_reason, PatternPlan, Team};
use grid::{symmetry_of, Point};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use scheduler::Policy;
use thiserror::Error;

#[derive(Debug, Error, PartialEq, Eq)]
pub enum GenerateError {
    #[error(
        "--apf {apf} leaves {gather} gather robot(s) of {robots}: the algorithm needs at least 3"
    )]
    TooFewGather {
        robots: usize,
        apf: usize,
        gather: usize,
    },
    #[error("--apf must be at least 1 (the pattern needs a point)")]
    NoApf,
    #[error("a {side}×{side} box cannot hold {robots} distinct robots; raise --spread")]
    BoxTooSmall { side: i64, robots: usize },
    #[error("no valid start found in {tries} tries (spread {side}); try another seed or spread")]
    GaveUp { tries: usize, side: i64 },
}

/// The shape of the start configuration.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum StartShape {
    /// Uniform in a `spread × spread` box.
    Box,
    /// Uniform in a tall `spread/2 × spread·2` box.
    Tall,
    /// All robots on one horizontal line (with gaps), which is asymmetric when its gaps are.
    Line,
    /// A line with one robot off it (the paper's Stage-5 situation, LP1).
    LinePlusOne,
}

#[derive(Clone, Debug)]
pub struct GenSpec {
    pub robots: usize,
    pub apf: usize,
    pub seed: u64,
    /// Side of the start box; 0 picks one from the robot count.
    pub spread: i64,
    pub shape: StartShape,
    /// Side of the box the pattern is drawn in; 0 picks one from the pattern size.
    pub pattern_box: i64,
    /// Draw the pattern on one line.
    pub line_pattern: bool,
    pub policy: Policy,
}

impl GenSpec {
    pub fn new(robots: usize, apf: usize, seed: u64) -> GenSpec {
        GenSpec {
            robots,
            apf,
            seed,
            spread: 0,
            shape: StartShape::Box,
            pattern_box: 0,
            line_pattern: false,
            policy: Policy::Async,
        }
    }
}

fn default_spread(robots: usize) -> i64 {
    ((robots as f64).sqrt() * 2.0).ceil() as i64 + 2
}

/// A random scenario meeting every precondition, or why none was found.
pub fn generate(spec: &GenSpec) -> Result<Scenario, GenerateError> {
    let (robots, apf) = (spec.robots, spec.apf);
    if apf == 0 {
        return Err(GenerateError::NoApf);
    }
    if robots < apf + 3 {
        return Err(GenerateError::TooFewGather {
            robots,
            apf,
            gather: robots.saturating_sub(apf),
        });
    }
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let side = if spec.spread > 0 {
        spec.spread
    } else {
        default_spread(robots)
    };
    let (w, h) = match spec.shape {
        StartShape::Tall => ((side / 2).max(1), side * 2),
        StartShape::Line | StartShape::LinePlusOne => (side.max(robots as i64 + 2), 1),
        StartShape::Box => (side, side),
    };
    if (w * h) < robots as i64 && spec.shape != StartShape::LinePlusOne {
        return Err(GenerateError::BoxTooSmall { side, robots });
    }
    let pbox = if spec.pattern_box > 0 {
        spec.pattern_box
    } else {
        ((apf as f64).sqrt().ceil() as i64 + 1).max(2)
    };
    let tries = 2000;
    for _ in 0..tries {
        let positions = start_positions(&mut rng, spec.shape, robots, w, h);
        if positions.len() != robots || symmetry_of(&positions, &[]).is_some() {
            continue;
        }
        let pattern = pattern_points(&mut rng, apf, pbox, spec.line_pattern);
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
        return Ok(Scenario {
            seed: spec.seed,
            policy: spec.policy,
            ssync_probability: 0.5,
            max_activations: None,
            pattern,
            positions,
            teams,
            look_delay: scheduler::delay::DEFAULT_LOOK,
            land_delay: scheduler::delay::DEFAULT_LAND,
            faults: Vec::new(),
        });
    }
    Err(GenerateError::GaveUp { tries, side })
}

fn start_positions(
    rng: &mut ChaCha8Rng,
    shape: StartShape,
    robots: usize,
    w: i64,
    h: i64,
) -> Vec<Point> {
    match shape {
        StartShape::Box | StartShape::Tall => {
            let mut set = std::collections::BTreeSet::new();
            if (w * h) as usize <= robots * 4 {
                let mut cells: Vec<Point> = (0..w)
                    .flat_map(|x| (0..h).map(move |y| Point::new(x, y)))
                    .collect();
                cells.shuffle(rng);
                return cells.into_iter().take(robots).collect();
            }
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
            let line = robots - 1;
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn generated_scenarios_validate() {
        for seed in 0..30 {
            for shape in [
                StartShape::Box,
                StartShape::Tall,
                StartShape::Line,
                StartShape::LinePlusOne,
            ] {
                let mut spec = GenSpec::new(9, 3, seed);
                spec.shape = shape;
                let Ok(s) = generate(&spec) else { continue };
                let text = toml::to_string(&s.to_file()).unwrap();
                let back = Scenario::from_toml(&text, Path::new("gen")).unwrap();
                assert_eq!(back, s);
            }
        }
    }

    #[test]
    fn refuses_impossible_requests() {
        assert!(matches!(
            generate(&GenSpec::new(4, 2, 0)),
            Err(GenerateError::TooFewGather { .. })
        ));
        assert_eq!(generate(&GenSpec::new(4, 0, 0)), Err(GenerateError::NoApf));
    }
}
