//! The report of one run, the same for both runtimes: outcome, counters, the final positions.
//! Plain data with serde (JSON on the command line); it computes nothing itself.

use algorithm::Team;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

#[derive(Copy, Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Outcome {
    Success,
    Collision,
    Stuck,
    Timeout,
}

impl std::fmt::Display for Outcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Outcome::Success => "success",
            Outcome::Collision => "collision",
            Outcome::Stuck => "stuck",
            Outcome::Timeout => "timeout",
        })
    }
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct FinalRobot {
    pub at: [i64; 2],
    pub team: Team,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Report {
    pub success: bool,
    pub outcome: Outcome,
    /// Why the run ended as it did, in words.
    pub reason: String,
    pub runtime: String,
    pub scheduler: String,
    pub seed: u64,
    pub robots: usize,
    pub collisions: u64,
    pub max_multiplicity_points: usize,
    pub moves: u64,
    pub activations: u64,
    pub epochs: u64,
    /// Σ of the lower bounds of spec section 8 for this start.
    pub move_lower_bound: u64,
    /// Looks whose decision was Symmetric or Undefined (0 in every valid run).
    pub irregular_decisions: u64,
    /// Cycles (steps or null moves) that landed on a newer configuration than their Look saw.
    pub stale_landings: u64,
    /// Most robots enabled at once, when the unique-mover check ran.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_enabled: Option<usize>,
    pub moves_by_stage: BTreeMap<String, u64>,
    pub gathering_vertex: Option<[i64; 2]>,
    pub wall_ms: f64,
    #[serde(rename = "final")]
    pub final_positions: Vec<FinalRobot>,
}

impl Report {
    /// A few human lines for the terminal.
    pub fn summary(&self) -> String {
        let mut s = format!(
            "outcome: {} ({})\nrobots: {}  scheduler: {}  seed: {}  runtime: {}\n\
             moves: {} (lower bound {})  activations: {}  epochs: {}\n\
             collisions: {}  max multiplicity points: {}  irregular decisions: {}  stale landings: {}\n",
            self.outcome,
            self.reason,
            self.robots,
            self.scheduler,
            self.seed,
            self.runtime,
            self.moves,
            self.move_lower_bound,
            self.activations,
            self.epochs,
            self.collisions,
            self.max_multiplicity_points,
            self.irregular_decisions,
            self.stale_landings,
        );
        if let Some(m) = self.max_enabled {
            s.push_str(&format!("most robots enabled at once: {m}\n"));
        }
        if let Some(g) = self.gathering_vertex {
            s.push_str(&format!("gathering vertex: ({}, {})\n", g[0], g[1]));
        }
        let stages: Vec<String> = self
            .moves_by_stage
            .iter()
            .map(|(k, v)| format!("{k} {v}"))
            .collect();
        s.push_str(&format!("moves by stage: {}\n", stages.join(", ")));
        s.push_str(&format!("wall time: {:.1} ms", self.wall_ms));
        s
    }
}
