//! The robot-agent process: one robot. It blocks until the scheduler activates it, Looks at the
//! latest snapshot under the run's model, runs its algorithm's pure robogram and publishes one
//! move. Between activations it keeps its ports and a copy of the newest snapshot, nothing else.

pub mod agent;
pub mod hatchery;
pub mod process;

pub use agent::{Agent, AgentSetup};
