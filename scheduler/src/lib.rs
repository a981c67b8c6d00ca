//! Scheduler policies ("demons"): the adversary that decides who Looks when, in which private
//! frame, and when a computed move lands. Shared by both runtimes; it never sees the algorithm's
//! decisions beyond "this pending move is a step", and it never touches positions.

pub mod delay;
pub mod demon;
pub mod process;

pub use delay::Delay;
pub use demon::{Demon, Policy, RobotPhase, Step};
pub use world_server::journal::{Cycle, ScheduleEvent};
