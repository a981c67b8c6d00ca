//! The single-team grid APF of Bose, Adhikary, Kundu and Sau (WALCOM 2019, TCS 815, 2020):
//! oblivious robots with no common axes or chirality form any pattern from any asymmetric start
//! under ASYNC. Owns the plug-in (parameters, preconditions, referee, generator); the frame is
//! in `frame` and the rules in `rules`. docs/algorithms/bose-apf.md tells what is the paper's,
//! what is the Java peer's (TPeterdi/async-apf-swarm) and what this version changes.

mod frame;
mod rules;

pub use frame::{orient, path_index, Oriented};
pub use rules::{Phase, Rules, Situation, Step};

use algorithm::gen::{box_problem, default_spread, shape_box, start_positions};
use algorithm::params::{self, points_value, ParamError, ParamInfo, Table};
use algorithm::{GRID_ONLY, 
    Axes, Configured, Decision, GenRequest, Generated, Goal, Input, Label, LabelInfo, Look,
    ModelOptions, Moved, Multiplicity, Plugin, Problem, Referee, Refusal, Requirements, Robogram,
    Start,
};
use grid::{same_pattern, symmetry_of, Move, Point};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

pub struct BoseApf;

pub static PLUGIN: BoseApf = BoseApf;

/// The largest pattern accepted (frames cost O(k log k) per Look).
const MAX_PATTERN: usize = 1 << 16;
/// The fewest robots the algorithm takes: a head, a tail and one inner robot.
pub const MIN_ROBOTS: usize = 3;
/// Starts and patterns tried before the generator gives up.
const TRIES: usize = 2000;

/// One label per phase (reports count moves by it), then the terminal state and a Look the
/// rules cannot read (only a broken precondition gives one).
const LABELS: [LabelInfo; 9] = [
    LabelInfo::regular("phase_i"),
    LabelInfo::regular("phase_ii"),
    LabelInfo::regular("phase_iii"),
    LabelInfo {
        name: "phase_iv",
        regular: true,
        shows_targets: true,
    },
    LabelInfo::regular("phase_v"),
    LabelInfo::regular("phase_vi"),
    LabelInfo::regular("phase_vii"),
    LabelInfo::regular("formed"),
    LabelInfo {
        name: "undefined",
        regular: false,
        shows_targets: false,
    },
];
const UNDEFINED: Label = Label(8);

const PARAMS: [ParamInfo; 2] = [
    ParamInfo {
        key: "pattern",
        help: "the pattern, [[x, y], ...] (one point per robot)",
        required: true,
    },
    ParamInfo {
        key: "rules",
        help: "\"fixed\" (default: the peer's defects repaired) or \"peer\" (the Java peer's \
               rules, defects included, for cross-checks)",
        required: false,
    },
];

const GEN_AXES: [ParamInfo; 1] = [ParamInfo {
    key: "pattern_box",
    help: "side of the box the random pattern is drawn in (0: from the robot count)",
    required: false,
}];

/// The robot's brain: orient the Look and the pattern, find the phase, map the step back.
struct Robot {
    target: Oriented,
    rules: Rules,
}

impl Robogram for Robot {
    fn decide(&self, look: &Look, _input: Input) -> Decision {
        let points: Vec<Point> = look.points().collect();
        let Some((frame, c)) = orient(&points) else {
            return Decision::stay(UNDEFINED);
        };
        if c.len() != self.target.len() || c.len() != points.len() {
            return Decision::stay(UNDEFINED);
        }
        let s = Situation {
            c: &c,
            t: &self.target,
            rules: self.rules,
        };
        let (phase, step) = s.decide(frame.to_canonical(Point::ORIGIN));
        let label = Label(phase.index() as u8);
        match step.and_then(|st| Move::from_vector(st.vector())) {
            Some(mv) => Decision::step(frame.move_back(mv), label),
            None => Decision::stay(label),
        }
    }
}

/// The problem: form the pattern (up to translation, rotation and reflection) with no two
/// robots ever on one vertex.
struct PatternFormation {
    pattern: Vec<Point>,
}

fn refuse(field: &str, reason: String) -> Result<(), Refusal> {
    Err(Refusal {
        field: field.into(),
        reason,
    })
}

impl Problem for PatternFormation {
    fn check_start(&self, start: &Start) -> Result<(), Refusal> {
        let k = start.positions.len();
        if self.pattern.len() != k {
            return refuse(
                "algorithm.pattern",
                format!(
                    "the pattern has {} point(s) but there are {k} robots: they must be equal",
                    self.pattern.len()
                ),
            );
        }
        if k < MIN_ROBOTS {
            return refuse(
                "robots",
                format!(
                    "{k} robot(s): the algorithm needs at least {MIN_ROBOTS} (a head, a tail and \
                     an inner robot)"
                ),
            );
        }
        if let Some(g) = symmetry_of(start.positions, &[]) {
            return refuse(
                "robots",
                format!(
                    "the start configuration is symmetric: it is fixed by a {} (with a \
                     translation), so the robots cannot agree on a frame; asymmetric starts only",
                    g.name()
                ),
            );
        }
        Ok(())
    }

    fn referee(&self, _inputs: &[Input]) -> Box<dyn Referee> {
        Box::new(NoSharing {
            pattern: self.pattern.clone(),
        })
    }

    fn move_lower_bound(&self, start: &Start) -> Option<u64> {
        Some(algorithm::bounds::apf_bound(start.positions, &self.pattern))
    }

    fn targets(&self, final_positions: &[Point], _: &[Input], goal: &Goal) -> Option<Vec<Point>> {
        (*goal == Goal::Reached).then(|| final_positions.to_vec())
    }

    fn multiplicity_bound(&self) -> Option<usize> {
        Some(0)
    }
}

/// Any two robots on one vertex is a collision; the goal is the pattern.
#[derive(Clone)]
struct NoSharing {
    pattern: Vec<Point>,
}

/// How many distinct vertices among `touched` hold more than one robot.
fn shared_vertices(mut touched: Vec<Point>, count: &dyn Fn(Point) -> u32) -> u64 {
    touched.sort_unstable();
    touched.dedup();
    touched.into_iter().filter(|&p| count(p) >= 2).count() as u64
}

impl Referee for NoSharing {
    fn start(&mut self, positions: &[Point], count: &dyn Fn(Point) -> u32) -> u64 {
        shared_vertices(positions.to_vec(), count)
    }

    fn judge(&mut self, moved: &[Moved], count: &dyn Fn(Point) -> u32) -> u64 {
        shared_vertices(moved.iter().map(|m| m.to).collect(), count)
    }

    fn goal(&self, positions: &[Point]) -> Goal {
        let mut distinct = positions.to_vec();
        distinct.sort_unstable();
        distinct.dedup();
        if distinct.len() != positions.len() {
            return Goal::NotYet {
                reason: "two robots share a vertex".into(),
            };
        }
        if !same_pattern(positions, &self.pattern) {
            return Goal::NotYet {
                reason: "the robots do not form the pattern".into(),
            };
        }
        Goal::Reached
    }

    fn box_clone(&self) -> Box<dyn Referee> {
        Box::new(self.clone())
    }
}

impl Plugin for BoseApf {
    fn name(&self) -> &'static str {
        "bose-apf"
    }

    fn summary(&self) -> &'static str {
        "Bose et al.: one team forms any pattern from any asymmetric start (ASYNC, no common \
         axes, no chirality, no multiplicity detection), cross-checked with the Java peer"
    }

    fn params(&self) -> &'static [ParamInfo] {
        &PARAMS
    }

    fn labels(&self) -> &'static [LabelInfo] {
        &LABELS
    }

    fn requires(&self) -> Requirements {
        Requirements {
            multiplicity: Multiplicity::None,
            axes: Axes::None,
            unlimited_visibility: true,
            colors: 0,
            spaces: GRID_ONLY,
        }
    }

    fn input(&self, robot: &Table) -> Result<Input, ParamError> {
        params::refuse_unknown(robot, &[])?;
        Ok(Input(0))
    }

    fn configure(&self, params: &Table, _model: &ModelOptions) -> Result<Configured, ParamError> {
        params::refuse_unknown(params, &PARAMS)?;
        let pattern = params::distinct_points(params, "pattern", MAX_PATTERN)?;
        let Some((_, target)) = orient(&pattern) else {
            return Err(ParamError::new("pattern", "the pattern needs at least one point"));
        };
        let rules = match params::choice(params, "rules", &["fixed", "peer"])? {
            Some("peer") => Rules::Peer,
            _ => Rules::Fixed,
        };
        Ok(Configured {
            robogram: Arc::new(Robot { target, rules }),
            problem: Arc::new(PatternFormation { pattern }),
        })
    }

    fn gen_axes(&self) -> &'static [ParamInfo] {
        &GEN_AXES
    }

    fn generate(&self, req: &GenRequest) -> Result<Generated, String> {
        generate(req)
    }

    /// Pattern formation by all robots: `[algorithm] pattern` and robots with `at` only.
    fn start_family(&self) -> Option<&'static str> {
        Some("pattern-formation")
    }
}

/// A random asymmetric start of the requested shape and a random pattern of as many points.
fn generate(req: &GenRequest) -> Result<Generated, String> {
    let k = req.robots;
    if k < MIN_ROBOTS {
        return Err(format!("{k} robot(s): bose-apf needs at least {MIN_ROBOTS}"));
    }
    let side = if req.spread > 0 {
        req.spread
    } else {
        default_spread(k)
    };
    if let Some(why) = box_problem(req.shape, k, side) {
        return Err(why);
    }
    let (w, h) = shape_box(req.shape, k, side);
    let pbox = match req.axis("pattern_box") {
        Some(b) if b > 0 => b,
        _ => ((k as f64).sqrt().ceil() as i64 + 1).max(2),
    };
    if pbox.saturating_mul(pbox) < k as i64 {
        return Err(format!("a {pbox}×{pbox} pattern box cannot hold {k} points"));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(req.seed);
    for _ in 0..TRIES {
        let positions = start_positions(&mut rng, req.shape, k, w, h);
        if positions.len() != k || symmetry_of(&positions, &[]).is_some() {
            continue;
        }
        let mut pattern = std::collections::BTreeSet::new();
        while pattern.len() < k {
            pattern.insert(Point::new(rng.gen_range(0..pbox), rng.gen_range(0..pbox)));
        }
        let pattern: Vec<Point> = pattern.into_iter().collect();
        let mut params = Table::new();
        params.insert("pattern".into(), points_value(&pattern));
        return Ok(Generated {
            positions,
            inputs: vec![Input(0); k],
            params,
            model: ModelOptions {
                multiplicity: Multiplicity::None,
                ..ModelOptions::default()
            },
        });
    }
    Err(format!(
        "no asymmetric start found in {TRIES} tries (spread {side}); try another seed or spread"
    ))
}

#[cfg(test)]
mod tests;
