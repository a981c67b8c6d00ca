//! The iceoryx2 implementations of the role links (`crate::link`) over the port bundles of
//! `transport`. No message logic beyond moving the bytes.

use super::{
    drain, latest_snapshot, notify, publish_land, publish_snapshot, receive_move, send, wait,
    AgentPorts, Bus, InjectorPorts, SchedulerPorts, WorldPorts,
};
use crate::link::{AgentLink, BusError, InjectorLink, SchedulerLink, WorldLink};
use crate::types::*;
use std::time::Duration;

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
        // A ring since the last wake-up: what it announced is waiting, take it now.
        if self.mailboxes.world_rings() == self.rings_seen {
            self.mailboxes.wait_world(self.rings_seen, timeout);
        }
        // Read after the wake-up: a ring that comes later is seen at the next wait.
        self.rings_seen = self.mailboxes.world_rings();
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
        self.mailboxes.ring_world();
        Ok(())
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
        self.mailboxes.ring_world();
        Ok(())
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
        self.ports.mailboxes.ring_world();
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
