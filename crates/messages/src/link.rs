//! The transport-neutral ports of each role: what the world-server, the scheduler, an agent and
//! the launcher's injector send and receive, as traits, and the error every link returns. The
//! process loops see only these; each transport implements them in its own module
//! (`transport` for iceoryx2, `uds`, `zenoh_bus`, `memory`).

use crate::types::*;
use serde::{Deserialize, Serialize};
use std::time::Duration;
use thiserror::Error;

/// What went wrong in a transport: the operation, and the transport's own words.
#[derive(Debug, Error)]
#[error("{what}: {detail}")]
pub struct BusError {
    pub what: String,
    pub detail: String,
}

/// Which transport carries a run's messages.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Transport {
    /// iceoryx2 shared-memory publish-subscribe with event wake-ups (the design).
    #[default]
    Iceoryx2,
    /// Unix domain stream sockets driven by tokio (the peer a user would otherwise write).
    Uds,
    /// zenoh publish-subscribe through the run's router (the transport between hosts).
    Zenoh,
}

impl Transport {
    pub fn name(self) -> &'static str {
        match self {
            Transport::Iceoryx2 => "iceoryx2",
            Transport::Uds => "uds",
            Transport::Zenoh => "zenoh",
        }
    }
}

impl std::str::FromStr for Transport {
    type Err = String;
    fn from_str(s: &str) -> Result<Transport, String> {
        match s {
            "iceoryx2" => Ok(Transport::Iceoryx2),
            "uds" => Ok(Transport::Uds),
            "zenoh" => Ok(Transport::Zenoh),
            other => Err(format!(
                "unknown transport `{other}`: expected `iceoryx2`, `uds` or `zenoh`"
            )),
        }
    }
}

/// The world-server's side: moves, landings and control in; snapshots and notes out.
pub trait WorldLink {
    /// Blocks until something may have arrived, or `timeout` passes.
    fn wait(&mut self, timeout: Duration) -> Result<(), BusError>;
    fn next_control(&mut self) -> Result<Option<ControlMsg>, BusError>;
    /// The next move or hello, with the identity of the port (or connection) that sent it.
    fn next_move(&mut self) -> Result<Option<(MoveMsg, u128)>, BusError>;
    /// What an agent's binding proof names for this sender: the port's identity where every
    /// subscriber sees the same one (shared memory), 0 where the connection itself is private.
    /// Whether the sender identity `next_move` gives names one port (iceoryx2's publisher
    /// ids, a socket's connection). Where it does not (zenoh: every sample is from "someone"),
    /// the world-server checks the slot's proof on every message, not only on the hello.
    fn identifies_senders(&self) -> bool {
        true
    }
    fn binding_of(&self, sender: u128) -> u128 {
        sender
    }
    /// The next landing order; its entries replace the contents of `entries`.
    fn next_land(&mut self, entries: &mut Vec<LandEntry>) -> Result<Option<LandHeader>, BusError>;
    fn publish_snapshot(&mut self, header: SnapshotHeader, cells: &[Cell]) -> Result<(), BusError>;
    fn note(&mut self, note: WorldNote) -> Result<(), BusError>;
    /// Wakes the scheduler (and the launcher) after a batch of notes.
    fn wake_scheduler(&mut self) -> Result<(), BusError>;
    /// Tells agent `slot` that its hello arrived, where the link can (so it stops repeating it).
    fn acknowledge_hello(&mut self, _slot: u32) {}
}

/// The scheduler's side: notes and control in; activations and landing orders out.
pub trait SchedulerLink {
    fn wait(&mut self, timeout: Duration) -> Result<(), BusError>;
    /// Takes in whatever arrived, without blocking.
    fn poll(&mut self) -> Result<(), BusError>;
    fn next_note(&mut self) -> Result<Option<WorldNote>, BusError>;
    fn next_control(&mut self) -> Result<Option<ControlMsg>, BusError>;
    /// Sends an activation to robot `slot` and wakes it.
    fn activate(&mut self, slot: u32, activation: Activation) -> Result<(), BusError>;
    fn land(&mut self, header: LandHeader, entries: &[LandEntry]) -> Result<(), BusError>;
    fn wake_world(&mut self) -> Result<(), BusError>;
    /// Wakes every agent (at the end of a run, so that each sees the final snapshot at once).
    /// Transports whose agents read the end from their own connection need nothing.
    fn wake_all_agents(&mut self) -> Result<(), BusError> {
        Ok(())
    }
}

/// An agent's side: snapshots and activations in; moves out.
pub trait AgentLink {
    fn wait(&mut self, timeout: Duration) -> Result<(), BusError>;
    /// The newest snapshot since the last call, copied into `cells`.
    fn latest_snapshot(
        &mut self,
        cells: &mut Vec<Cell>,
    ) -> Result<Option<SnapshotHeader>, BusError>;
    /// The newest activation since the last call.
    fn latest_activation(&mut self) -> Result<Option<Activation>, BusError>;
    /// Sends a move (or hello) to the world-server and wakes it.
    fn send_move(&mut self, m: MoveMsg) -> Result<(), BusError>;
    /// What this agent's binding proof names (see `WorldLink::binding_of`).
    fn binding(&self) -> u128;
    /// The newest snapshot's header, read without copying the snapshot (an idle agent asks
    /// at every wake-up whether the run is over, and whether every agent's hello arrived);
    /// `None` where the link cannot tell without `latest_snapshot`.
    fn snapshot_header(&mut self) -> Result<Option<SnapshotHeader>, BusError> {
        Ok(None)
    }
    /// Whether the world-server said it took in this agent's hello (`false` where it cannot).
    fn hello_acknowledged(&mut self) -> bool {
        false
    }
}

/// The launcher's fault injector: control out; the world's notes and snapshots in.
pub trait InjectorLink {
    fn control(&mut self, c: ControlMsg) -> Result<(), BusError>;
    fn next_note(&mut self) -> Result<Option<WorldNote>, BusError>;
    /// Whether notes are followed at all (only when faults need triggers).
    fn follows_notes(&self) -> bool;
    fn latest_snapshot(
        &mut self,
        cells: &mut Vec<Cell>,
    ) -> Result<Option<SnapshotHeader>, BusError>;
    /// The newest snapshot's header, without its cells where the link can (the launcher reads
    /// it at every tick for `finished` and `connected`); `scratch` holds the cells elsewhere.
    fn snapshot_header(
        &mut self,
        scratch: &mut Vec<Cell>,
    ) -> Result<Option<SnapshotHeader>, BusError> {
        self.latest_snapshot(scratch)
    }
    /// Removes what crashed processes left behind in the run's domain; how many were removed.
    fn remove_dead(&mut self) -> Result<usize, BusError>;
    /// Tells the readers of the snapshot that the world-server's incarnation `k` comes next.
    fn announce_world_incarnation(&mut self, _k: u32) -> Result<(), BusError> {
        Ok(())
    }
}
