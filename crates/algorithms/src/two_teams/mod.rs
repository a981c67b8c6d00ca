//! The two-team algorithm of Ghosh, Sharma, Goswami and Sau (gathering + arbitrary pattern
//! formation on the grid), as repaired in `docs/algorithm.md`: a pure function from a Look and
//! the robot's team to a move. It does no I/O and knows nothing of processes, time or transports.

mod bounds;
mod dispatch;
mod frames;
mod generate;
mod pattern;
mod preline;
mod problem;
mod robogram;
mod routes;
mod team;

pub use bounds::move_lower_bound;
pub use dispatch::{analyze_dispatch, DispatchState};
pub use frames::{lp1_frame, Lp1};
pub use generate::generate;
pub use pattern::{PatternError, PatternPlan};
pub use problem::{mid_run_reason, TwoTeamsProblem};
pub use robogram::{decide, decide_with, Decision, Defect, Stage, TwoTeams, LABELS};
pub use team::Team;

use algorithm::params::{self, ParamError, ParamInfo, Table};
use algorithm::{GRID_ONLY, 
    Axes, Configured, GenRequest, Generated, Input, LabelInfo, ModelOptions, Multiplicity,
    Plugin, Requirements,
};
use std::sync::Arc;

/// The largest pattern accepted (the λ frames are O(R log R); this is far past any run).
pub const MAX_PATTERN: usize = 1 << 16;

pub struct TwoTeamsPlugin;

pub static PLUGIN: TwoTeamsPlugin = TwoTeamsPlugin;

const PARAMS: [ParamInfo; 2] = [
    ParamInfo {
        key: "pattern",
        help: "the APF team's pattern, [[x, y], ...] (one point per APF robot)",
        required: true,
    },
    ParamInfo {
        key: "planted_defect",
        help: "for checking the checkers only: \"several-line-movers\" or \"paper-stage5\" puts \
               back one of the paper's errors",
        required: false,
    },
];

const ROBOT_KEYS: [ParamInfo; 1] = [ParamInfo {
    key: "team",
    help: "\"gather\" or \"apf\" (the robot's private input)",
    required: true,
}];

const GEN_AXES: [ParamInfo; 3] = [
    ParamInfo {
        key: "apf",
        help: "the APF team's size (the pattern's point count)",
        required: true,
    },
    ParamInfo {
        key: "pattern_box",
        help: "side of the box the random pattern is drawn in (0: from its size)",
        required: false,
    },
    ParamInfo {
        key: "line_pattern",
        help: "1: draw the pattern on one line",
        required: false,
    },
];

impl Plugin for TwoTeamsPlugin {
    fn name(&self) -> &'static str {
        "two-teams"
    }

    fn summary(&self) -> &'static str {
        "Ghosh et al.: team gather meets at one vertex, team APF forms a pattern, no robot knows \
         another's team (ASYNC, no common axes, weak multiplicity), as repaired in docs/algorithm.md"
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
        Requirements {
            multiplicity: Multiplicity::Weak,
            axes: Axes::None,
            unlimited_visibility: true,
            colors: 0,
            spaces: GRID_ONLY,
        }
    }

    fn input(&self, robot: &Table) -> Result<Input, ParamError> {
        params::refuse_unknown(robot, &ROBOT_KEYS)?;
        match params::choice(robot, "team", &["gather", "apf"])? {
            Some("apf") => Ok(Team::Apf.input()),
            _ => Ok(Team::Gather.input()),
        }
    }

    fn input_table(&self, input: Input) -> Table {
        let mut t = Table::new();
        t.insert("team".into(), Team::of(input).name().into());
        t
    }

    fn configure(&self, params: &Table, _model: &ModelOptions) -> Result<Configured, ParamError> {
        params::refuse_unknown(params, &PARAMS)?;
        let pattern = params::distinct_points(params, "pattern", MAX_PATTERN)?;
        if pattern.is_empty() {
            return Err(ParamError::new("pattern", "the pattern needs at least one point"));
        }
        let plan =
            PatternPlan::new(&pattern).map_err(|e| ParamError::new("pattern", e.to_string()))?;
        let names: Vec<&str> = Defect::ALL.iter().map(|d| d.name()).collect();
        let defect = params::choice(params, "planted_defect", &names)?
            .and_then(|n| Defect::ALL.into_iter().find(|d| d.name() == n));
        Ok(Configured {
            robogram: Arc::new(TwoTeams::with_defect(plan.clone(), defect)),
            problem: Arc::new(TwoTeamsProblem::new(pattern, plan)),
        })
    }

    fn gen_axes(&self) -> &'static [ParamInfo] {
        &GEN_AXES
    }

    fn generate(&self, req: &GenRequest) -> Result<Generated, String> {
        generate(req)
    }
}
