//! The launcher's library: scenario files and their validation, the deterministic in-process
//! runtime, reports, lower bounds and the scenario generator. The binary is a thin CLI over it.

pub mod batch;
pub mod bench;
pub mod bounds;
pub mod chrome_trace;
pub mod faults;
pub mod frames;
pub mod generate;
pub mod inprocess;
pub mod input;
pub mod latency;
pub mod multiprocess;
pub mod plot;
pub mod render;
pub mod report;
pub mod run_files;
pub mod runlog;
pub mod runtime_bench;
pub mod scenario;
pub mod watch;

pub use inprocess::{run_in_process, SimOptions, SimResult};
pub use report::{Outcome, Report};
pub use scenario::{Scenario, ScenarioError};
