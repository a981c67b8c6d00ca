//! The two-team algorithm of Ghosh, Sharma, Goswami and Sau (gathering + arbitrary pattern
//! formation on the grid), as repaired in `docs/algorithm.md`: a pure function from a Look to a
//! move. It does no I/O and knows nothing of processes, time, iceoryx2 or the world's true frame.

mod decide;
mod dispatch;
mod frames;
mod look;
mod pattern;
mod preconditions;
mod preline;
mod routes;

pub use decide::{decide, Decision, Robogram, Stage, TwoTeams};
pub use dispatch::{analyze_dispatch, DispatchState};
pub use frames::{lp1_frame, Lp1};
pub use look::{Look, LookCell, LookError, Team};
pub use pattern::{PatternError, PatternPlan};
pub use preconditions::mid_run_reason;
