//! The algorithm API: what a robot algorithm for the Look-Compute-Move model is given (a Look
//! under the scenario's model options, its private input) and must give back (a Decision), and
//! the problem's side the tools ask it (goal, collisions, preconditions, generator, pictures).
//! It does no I/O and knows nothing of processes, time, transports or any one algorithm.

pub mod bounds;
mod decision;
pub mod gen;
mod look;
mod model;
pub mod params;
mod plugin;

pub use decision::{Decision, Label, LabelInfo};
pub use look::{observe, Look, LookCell, LookError, Occupied, SpaceView};
pub use model::{
    Axes, ModelOptions, Multiplicity, Requirements, Visibility, GRID_ONLY, MAX_COLORS,
};
pub use params::{ParamError, ParamInfo};
pub use plugin::{
    activate, activate_all, referee_for, Activation, Ask, Configured, CorrectRobots,
    GatherAnywhere, GenRequest, Generated, Goal, Input, Landmark, Moved, Plugin, Problem, Referee,
    Refusal, Robogram, RobotCount, Start, StartShape, Style, Synchrony,
};
