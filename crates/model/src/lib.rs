//! The model both runtimes share: the world (positions, multiplicities, lights, versions,
//! fingerprints), the scheduler's policies and delays, the journal and run-log formats, cycle
//! traces, epochs, the quiescence and outcome rule, and the report. It knows no algorithm
//! (the world asks the plug-in's referee) and no transport, process or clock.

pub mod byzantine;
pub mod cycle_trace;
mod delay;
mod epochs;
pub mod input_file;
pub mod journal;
mod legacy;
mod outcome;
mod report;
pub mod runlog;
mod schedule;
mod world;

pub use byzantine::{byzantine_move, byzantine_slots, ByzantineStrategy};
pub use delay::{Delay, DEFAULT_LAND, DEFAULT_LOOK};
pub use epochs::Epochs;
pub use journal::{Cycle, ScheduleEvent};
pub use outcome::{with_collisions, CorrectVersions, Outcome, Quiescence};
pub use report::{FinalRobot, Report};
pub use runlog::RunLog;
pub use schedule::{
    check_script, CycleEvents, Demon, LightShows, Policy, RobotPhase, Script, Scripted,
    SequentialOrder, Step, StepSource,
};
pub use world::{MoveError, World, MAX_WORLD_COORD};

/// A robot's index in the run, fixed at start. Robots themselves never see it.
pub type Slot = u32;

#[cfg(test)]
pub(crate) mod testing {
    use algorithm::{Goal, Input, Moved, Referee};
    use grid::Point;

    /// A referee for the model's own tests: no collisions, the goal never reached.
    #[derive(Clone)]
    pub struct Lenient;
    impl Referee for Lenient {
        fn start(&mut self, _: &[Point], _: &dyn Fn(Point) -> u32) -> u64 {
            0
        }
        fn judge(&mut self, _: &[Moved], _: &dyn Fn(Point) -> u32) -> u64 {
            0
        }
        fn goal(&self, _: &[Point]) -> Goal {
            Goal::NotYet {
                reason: "test".into(),
            }
        }
        fn box_clone(&self) -> Box<dyn Referee> {
            Box::new(self.clone())
        }
    }

    pub fn world(positions: &[Point]) -> crate::World {
        crate::World::new(
            positions.to_vec(),
            vec![Input(0); positions.len()],
            Box::new(Lenient),
            false,
        )
    }
}
