//! The transport-neutral ports of each role: what the world-server, the scheduler, an agent and
//! the launcher's injector send and receive, as traits, with the iceoryx2 implementation.
//! The process loops see only these traits; `uds` is the Unix-socket peer implementation.

use crate::transport::{
    drain, latest_snapshot, notify, publish_land, publish_snapshot, receive_move, send, wait,
    AgentPorts, Bus, BusError, InjectorPorts, SchedulerPorts, WorldPorts,
};
use crate::types::*;
use serde::{Deserialize, Serialize};
use std::time::Duration;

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

fn recv_err<E: std::fmt::Debug>(what: &str) -> impl FnOnce(E) -> BusError + '_ {
    move |e| BusError {
        what: what.to_string(),
        detail: format!("{e:?}"),
    }
}

/// The next value waiting on a subscriber of plain values.
fn next_value<T: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend + Copy>(
    sub: &iceoryx2::port::subscriber::Subscriber<crate::transport::Svc, T, ()>,
    what: &str,
) -> Result<Option<T>, BusError> {
    Ok(sub.receive().map_err(recv_err(what))?.map(|s| *s.payload()))
}

impl WorldLink for WorldPorts {
    fn wait(&mut self, timeout: Duration) -> Result<(), BusError> {
        wait(&self.inbox, timeout)?;
        drain(&self.inbox)?;
        Ok(())
    }
    fn next_control(&mut self) -> Result<Option<ControlMsg>, BusError> {
        next_value(&self.control, "receiving control")
    }
    fn next_move(&mut self) -> Result<Option<(MoveMsg, u128)>, BusError> {
        receive_move(&self.moves)
    }
    fn next_land(&mut self, entries: &mut Vec<LandEntry>) -> Result<Option<LandHeader>, BusError> {
        Ok(self
            .land
            .receive()
            .map_err(recv_err("receiving landings"))?
            .map(|s| {
                entries.clear();
                entries.extend_from_slice(s.payload());
                *s.user_header()
            }))
    }
    fn publish_snapshot(&mut self, header: SnapshotHeader, cells: &[Cell]) -> Result<(), BusError> {
        publish_snapshot(&mut self.snapshot, header, cells)
    }
    fn note(&mut self, note: WorldNote) -> Result<(), BusError> {
        send(&self.notes, note)
    }
    fn wake_scheduler(&mut self) -> Result<(), BusError> {
        notify(&self.scheduler)
    }
    fn acknowledge_hello(&mut self, slot: u32) {
        self.mailboxes
            .acknowledge_hello(slot as usize, self.incarnation);
    }
}

impl SchedulerLink for SchedulerPorts {
    fn wait(&mut self, timeout: Duration) -> Result<(), BusError> {
        wait(&self.inbox, timeout)?;
        drain(&self.inbox)?;
        Ok(())
    }
    fn poll(&mut self) -> Result<(), BusError> {
        drain(&self.inbox)?;
        Ok(())
    }
    fn next_note(&mut self) -> Result<Option<WorldNote>, BusError> {
        next_value(&self.notes, "receiving notes")
    }
    fn next_control(&mut self) -> Result<Option<ControlMsg>, BusError> {
        next_value(&self.control, "receiving control")
    }
    fn activate(&mut self, slot: u32, activation: Activation) -> Result<(), BusError> {
        if slot as usize >= self.robots {
            return Err(BusError {
                what: "activating".into(),
                detail: format!("no robot slot {slot}"),
            });
        }
        self.mailboxes.post(slot as usize, &activation);
        Ok(())
    }
    fn land(&mut self, header: LandHeader, entries: &[LandEntry]) -> Result<(), BusError> {
        publish_land(&self.land, header, entries)
    }
    fn wake_world(&mut self) -> Result<(), BusError> {
        notify(&self.world)
    }
    fn wake_all_agents(&mut self) -> Result<(), BusError> {
        for k in 0..self.robots {
            self.mailboxes.nudge(k);
        }
        Ok(())
    }
}

impl AgentLink for AgentPorts {
    fn wait(&mut self, timeout: Duration) -> Result<(), BusError> {
        let k = self.slot as usize;
        let now = self.mailboxes.sequence(k);
        self.waited = if now != self.waited {
            now
        } else {
            self.mailboxes.wait(k, now, timeout)
        };
        Ok(())
    }
    fn latest_snapshot(
        &mut self,
        cells: &mut Vec<Cell>,
    ) -> Result<Option<SnapshotHeader>, BusError> {
        latest_snapshot(&mut self.snapshot, cells)
    }
    fn latest_activation(&mut self) -> Result<Option<Activation>, BusError> {
        // Sequence 0: nothing was ever posted. A restarted agent gets the latest one, as a
        // late subscriber gets a service's history.
        match self.mailboxes.read(self.slot as usize) {
            Some((seq, a)) if seq != 0 && self.handed != Some(seq) => {
                self.handed = Some(seq);
                Ok(Some(a))
            }
            _ => Ok(None),
        }
    }
    fn send_move(&mut self, m: MoveMsg) -> Result<(), BusError> {
        send(&self.moves, m)?;
        notify(&self.world)
    }
    fn binding(&self) -> u128 {
        self.moves.id().value()
    }
    fn snapshot_header(&mut self) -> Result<Option<SnapshotHeader>, BusError> {
        crate::transport::snapshot_header(&mut self.snapshot)
    }
    fn hello_acknowledged(&mut self) -> bool {
        self.mailboxes.hello_acknowledged(self.slot as usize)
    }
}

/// The injector's iceoryx2 ports together with the node that can clean the run's domain.
pub struct IceoryxInjector<'a> {
    pub ports: InjectorPorts,
    pub bus: &'a Bus,
}

impl InjectorLink for IceoryxInjector<'_> {
    fn control(&mut self, c: ControlMsg) -> Result<(), BusError> {
        send(&self.ports.control, c)?;
        notify(&self.ports.world)?;
        notify(&self.ports.scheduler)
    }
    fn next_note(&mut self) -> Result<Option<WorldNote>, BusError> {
        match &self.ports.notes {
            None => Ok(None),
            Some(n) => next_value(n, "receiving notes"),
        }
    }
    fn follows_notes(&self) -> bool {
        self.ports.notes.is_some()
    }
    fn latest_snapshot(
        &mut self,
        cells: &mut Vec<Cell>,
    ) -> Result<Option<SnapshotHeader>, BusError> {
        latest_snapshot(&mut self.ports.snapshot, cells)
    }
    fn snapshot_header(&mut self, _: &mut Vec<Cell>) -> Result<Option<SnapshotHeader>, BusError> {
        crate::transport::snapshot_header(&mut self.ports.snapshot)
    }
    fn remove_dead(&mut self) -> Result<usize, BusError> {
        self.bus.remove_dead_nodes()
    }
    fn announce_world_incarnation(&mut self, k: u32) -> Result<(), BusError> {
        if k >= crate::transport::MAX_INCARNATIONS {
            return Err(BusError {
                what: "restarting the world-server".into(),
                detail: format!(
                    "a run has at most {} world-server incarnations",
                    crate::transport::MAX_INCARNATIONS
                ),
            });
        }
        self.ports.snapshot.announce_world_incarnation(k);
        Ok(())
    }
}
