//! `external`: an algorithm whose robots are other programs (a Python robot, any process that
//! speaks `docs/wire-abi.md`), so that a researcher can run a brain the project has never seen.
//! It owns only the problem's side: the goal the scenario names, no collisions, and up to 16
//! generic labels; it has no robogram, so only `launch run` with an agent command per robot runs
//! it, and replay checks its runs without re-deciding (the recorded moves are the decisions).

use algorithm::gen::any_distinct_start;
use algorithm::params::{self, ParamError, ParamInfo, Table};
use algorithm::{
    Configured, Decision, GenRequest, Generated, Goal, Input, Label, LabelInfo, Look, ModelOptions,
    Moved, Plugin, Problem, Referee, Refusal, Requirements, Robogram, Start,
};
use grid::Point;
use std::sync::Arc;

pub struct External;

pub static PLUGIN: External = External;

/// The labels an external robot may send (its own meaning, by index).
const LABELS: [LabelInfo; 16] = [
    LabelInfo::regular("label_0"),
    LabelInfo::regular("label_1"),
    LabelInfo::regular("label_2"),
    LabelInfo::regular("label_3"),
    LabelInfo::regular("label_4"),
    LabelInfo::regular("label_5"),
    LabelInfo::regular("label_6"),
    LabelInfo::regular("label_7"),
    LabelInfo::regular("label_8"),
    LabelInfo::regular("label_9"),
    LabelInfo::regular("label_10"),
    LabelInfo::regular("label_11"),
    LabelInfo::regular("label_12"),
    LabelInfo::regular("label_13"),
    LabelInfo::regular("label_14"),
    LabelInfo::regular("label_15"),
];

const GOALS: [&str; 2] = ["gathering", "none"];

const PARAMS: [ParamInfo; 2] = [
    ParamInfo {
        key: "goal",
        help: "\"gathering\" (every robot on one vertex) or \"none\" (the run ends when every \
               robot stays put, and that is success); default none",
        required: false,
    },
    ParamInfo {
        key: "problem",
        help: "a registered algorithm whose problem the program solves: its goal, collision \
               rules, referee and start generator (its own parameters beside this one); \
               instead of goal",
        required: false,
    },
];

const ROBOT_KEYS: [ParamInfo; 1] = [ParamInfo {
    key: "input",
    help: "the robot's private input, 0 to 255 (the agent gets it as --input)",
    required: false,
}];

/// Stands where a robogram must be: never asked, since the tools that decide in-process refuse
/// an algorithm that does not decide in-process (`Plugin::decides_in_process`).
struct Elsewhere;

impl Robogram for Elsewhere {
    fn decide(&self, _look: &Look, _input: Input) -> Decision {
        Decision::stay(Label(0))
    }
}

struct ExternalProblem {
    gathering: bool,
}

impl Problem for ExternalProblem {
    fn check_start(&self, _start: &Start) -> Result<(), Refusal> {
        Ok(())
    }

    fn referee(&self, _inputs: &[Input]) -> Box<dyn Referee> {
        Box::new(Judge {
            gathering: self.gathering,
        })
    }
}

/// No collisions (the problem is the researcher's); the goal the scenario names.
#[derive(Clone)]
struct Judge {
    gathering: bool,
}

impl Referee for Judge {
    fn start(&mut self, _: &[Point], _: &dyn Fn(Point) -> u32) -> u64 {
        0
    }

    fn judge(&mut self, _: &[Moved], _: &dyn Fn(Point) -> u32) -> u64 {
        0
    }

    fn goal(&self, positions: &[Point]) -> Goal {
        match self.gathering {
            true => Goal::all_on_one_vertex(positions),
            false => Goal::Reached,
        }
    }

    fn box_clone(&self) -> Box<dyn Referee> {
        Box::new(self.clone())
    }
}

impl Plugin for External {
    fn name(&self) -> &'static str {
        "external"
    }

    fn summary(&self) -> &'static str {
        "robots that are other programs (agent commands, e.g. Python): the goal as named, no \
         collisions; only `launch run` runs it"
    }

    fn params(&self) -> &'static [ParamInfo] {
        &PARAMS
    }

    fn robot_keys(&self) -> &'static [ParamInfo] {
        &ROBOT_KEYS
    }

    fn labels(&self) -> &'static [LabelInfo] {
        &LABELS
    }

    fn requires(&self) -> Requirements {
        // The program decides; the world refuses its moves that leave along no edge. The
        // Python package has no graph Look yet.
        Requirements {
            spaces: &[
                grid::SpaceKind::Grid,
                grid::SpaceKind::Ring,
                grid::SpaceKind::Line,
                grid::SpaceKind::FiniteGrid,
            ],
            ..Requirements::default()
        }
    }

    fn decides_in_process(&self) -> bool {
        false
    }

    fn input(&self, robot: &Table) -> Result<Input, ParamError> {
        params::refuse_unknown(robot, &ROBOT_KEYS)?;
        match robot.get("input") {
            None => Ok(Input(0)),
            Some(v) => v
                .as_integer()
                .and_then(|i| u8::try_from(i).ok())
                .map(|i| Input(u32::from(i)))
                .ok_or_else(|| ParamError::new("input", format!("{v} is not in 0..=255"))),
        }
    }

    fn input_table(&self, input: Input) -> Table {
        let mut t = Table::new();
        if input.0 != 0 {
            t.insert("input".into(), i64::from(input.0).into());
        }
        t
    }

    fn configure(&self, params: &Table, model: &ModelOptions) -> Result<Configured, ParamError> {
        if let Some(problem) = params.get("problem") {
            return configure_as(problem, params, model);
        }
        params::refuse_unknown(params, &PARAMS)?;
        let goal = params::choice(params, "goal", &GOALS)?.unwrap_or("none");
        Ok(Configured {
            robogram: Arc::new(Elsewhere),
            problem: Arc::new(ExternalProblem {
                gathering: goal == "gathering",
            }),
        })
    }

    fn generate(&self, req: &GenRequest) -> Result<Generated, String> {
        let positions = any_distinct_start(req)?;
        Ok(Generated {
            inputs: vec![Input(0); positions.len()],
            positions,
            params: Table::new(),
            model: ModelOptions::default(),
        })
    }
}

/// The problem of the registered algorithm `problem` names, configured with the other
/// parameters (its own); the program decides.
fn configure_as(
    problem: &toml::Value,
    params: &Table,
    model: &ModelOptions,
) -> Result<Configured, ParamError> {
    let refuse = |why: String| ParamError::new("problem", why);
    let name = problem
        .as_str()
        .ok_or_else(|| refuse(format!("{problem} is not an algorithm's name")))?;
    let plugin = crate::find(name)
        .filter(|p| p.name() != PLUGIN.name())
        .ok_or_else(|| {
            refuse(format!(
                "`{name}` is not a registered algorithm with a problem; registered: {}",
                crate::names().join(", ")
            ))
        })?;
    if params.contains_key("goal") {
        return Err(ParamError::new(
            "goal",
            format!("the goal is {name}'s: give `problem` or `goal`, not both"),
        ));
    }
    let mut own = params.clone();
    own.remove("problem");
    let configured = plugin.configure(&own, model)?;
    Ok(Configured {
        robogram: Arc::new(Elsewhere),
        problem: configured.problem,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_goal_is_the_one_named_and_inputs_are_bytes() {
        let m = ModelOptions::default();
        let mut p = Table::new();
        p.insert("goal".into(), "gathering".into());
        let c = PLUGIN.configure(&p, &m).unwrap();
        let r = c.problem.referee(&[]);
        assert!(matches!(
            r.goal(&[Point::new(1, 1), Point::new(1, 1)]),
            Goal::Reached
        ));
        assert!(matches!(
            r.goal(&[Point::new(1, 1), Point::new(0, 1)]),
            Goal::NotYet { .. }
        ));
        p.insert("goal".into(), "everywhere".into());
        assert_eq!(PLUGIN.configure(&p, &m).err().unwrap().field, "goal");
        let mut robot = Table::new();
        robot.insert("input".into(), 7.into());
        assert_eq!(PLUGIN.input(&robot).unwrap(), Input(7));
        robot.insert("input".into(), 300.into());
        assert!(PLUGIN.input(&robot).is_err());
        assert!(!PLUGIN.decides_in_process());
    }
}
