//! What the world-server is started with (a JSON file the launcher writes) and what it reports
//! at the end (a JSON file the launcher reads). Plain data; the rules are in `model`.

use algorithm::Input;
use algorithms::Selection;
use grid::Point;
use messages::Transport;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct WorldSetup {
    pub run_id: String,
    pub algorithm: Selection,
    pub positions: Vec<Point>,
    pub inputs: Vec<Input>,
    pub max_activations: u64,
    /// Report the run as stuck after this long without any accepted message.
    pub stall_ms: u64,
    /// End the run as a timeout after this long (wall clock, from the world-server's start).
    pub wall_limit_ms: u64,
    /// The journal file (append-only; the run log a replay follows).
    pub journal: PathBuf,
    /// Restarted after a crash: rebuild the state from the journal first.
    #[serde(default)]
    pub recover: bool,
    #[serde(default)]
    pub transport: Transport,
    /// Write one `CycleRecord` per cycle that reaches the world to this file.
    #[serde(default)]
    pub trace: Option<PathBuf>,
    /// Each slot's current incarnation (how many times its agent was restarted): its agent's
    /// key depends on it. Empty: all 0.
    #[serde(default)]
    pub incarnations: Vec<u32>,
    /// Which incarnation of the world-server this is: 0 at the start, one more per restart
    /// (each writes snapshot entries of its own).
    #[serde(default)]
    pub incarnation: u32,
    /// Control messages with counters up to this were sent before (a restarted world-server
    /// refuses copies of them).
    #[serde(default)]
    pub control_floor: u64,
    /// When a decided light shows (`Scenario::light_shows`, the rule the in-process runtime
    /// follows too): at the Look-Compute (ASYNC's default), at the robot's Compute order
    /// (separate events), or when its move or its round lands (so that every robot of a round
    /// Looks at the same configuration).
    #[serde(default)]
    pub light_shows: model::LightShows,
    /// The Byzantine robots: their moves are the adversary's (no irregular decision), the goal
    /// and collisions count the others, and quiescence waits for the others only.
    #[serde(default)]
    pub byzantine: Vec<u32>,
}

/// What the world-server reports at the end.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct WorldSummary {
    pub outcome: String,
    pub reason: String,
    pub collisions: u64,
    pub max_multiplicity_points: usize,
    pub moves: u64,
    pub activations: u64,
    pub epochs: u64,
    pub refused_moves: u64,
    /// Moves or hellos from a process that does not own the slot it names.
    pub forged_moves: u64,
    /// Control messages and landing orders whose tag or counter did not verify.
    pub forged_control: u64,
    pub forged_landings: u64,
    pub dropped_moves: u64,
    pub teleports: u64,
    pub moves_by_label: BTreeMap<String, u64>,
    /// Moves whose decision carried an irregular label (0 in valid runs).
    pub irregular_decisions: u64,
    /// Cycles (steps or null moves) that landed on a newer configuration than their Look saw.
    pub stale_landings: u64,
    pub positions: Vec<Point>,
    pub lights: Vec<u8>,
    pub landmarks: BTreeMap<String, [i64; 2]>,
    pub started_ns: u64,
    pub all_connected_ns: u64,
    pub finished_ns: u64,
    pub cpu_ms: f64,
}
