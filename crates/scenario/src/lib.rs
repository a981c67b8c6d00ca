//! The experiment's file formats and their validation: scenario files (the algorithm and its
//! parameters, the model, robots, scheduler, faults), fault descriptions and triggers, the
//! generator front for every algorithm, sweep files and batch results. Nothing here runs a run.

pub mod faults;
mod file;
mod generate;
pub mod results;
pub mod script;
pub mod sweep;
mod validate;

pub use file::{
    coordinate_problem, At, DelayEntry, PatternSection, Prepared, RobotEntry, Scenario,
    ScenarioError, ScenarioFile, SchedulerSection, MAX_ROBOTS, MAX_SCENARIO_BYTES,
};
pub use generate::{generate, GenSpec, GenerateError};
pub use validate::{read_graph_file, MAX_GRAPH_FILE_BYTES};
