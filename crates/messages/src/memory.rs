//! An in-memory link: every role's trait implemented over queues in one process, so that the
//! process loops' state types can be driven and inspected by unit tests without processes or
//! shared memory. Same semantics as the real transports (latest snapshot, queued messages).

use crate::link::BusError;
use crate::link::{AgentLink, InjectorLink, SchedulerLink, WorldLink};
use crate::types::*;
use std::cell::RefCell;
use std::collections::VecDeque;
use std::rc::Rc;
use std::time::Duration;

/// Everything in flight between the roles of one in-memory run.
#[derive(Default)]
pub struct Queues {
    pub controls_to_world: VecDeque<ControlMsg>,
    pub controls_to_scheduler: VecDeque<ControlMsg>,
    /// Moves and hellos with the identity of the port that sent them.
    pub moves: VecDeque<(MoveMsg, u128)>,
    pub lands: VecDeque<(LandHeader, Vec<LandEntry>)>,
    pub notes_to_scheduler: VecDeque<WorldNote>,
    pub notes_to_injector: VecDeque<WorldNote>,
    /// The newest snapshot (header and cells), as a "latest value" service keeps it.
    pub snapshot: Option<(SnapshotHeader, Vec<Cell>)>,
    /// Every snapshot published, in order (tests inspect them).
    pub snapshots_published: u64,
    /// The newest activation of each slot not yet taken.
    pub activations: Vec<Option<Activation>>,
    /// Every activation sent, in order: (slot, activation).
    pub activation_log: Vec<(u32, Activation)>,
    pub world_wakes: u64,
    pub scheduler_wakes: u64,
    /// Dead nodes `remove_dead` pretends to clean.
    pub dead: usize,
}

/// A handle on the queues; each role's link is one of these.
#[derive(Clone, Default)]
pub struct MemoryHub(pub Rc<RefCell<Queues>>);

impl MemoryHub {
    pub fn new(robots: usize) -> MemoryHub {
        let hub = MemoryHub::default();
        hub.0.borrow_mut().activations = vec![None; robots];
        hub
    }

    pub fn world(&self) -> MemoryWorld {
        MemoryWorld(self.clone())
    }

    pub fn scheduler(&self) -> MemoryScheduler {
        MemoryScheduler(self.clone())
    }

    /// The link of the agent of `slot`, whose move publisher has identity `port`.
    pub fn agent(&self, slot: u32, port: u128) -> MemoryAgent {
        MemoryAgent {
            hub: self.clone(),
            slot,
            port,
            seen_snapshots: 0,
        }
    }

    pub fn injector(&self) -> MemoryInjector {
        MemoryInjector(self.clone())
    }

    /// Takes every note the world sent to the scheduler so far.
    pub fn take_notes(&self) -> Vec<WorldNote> {
        self.0.borrow_mut().notes_to_scheduler.drain(..).collect()
    }
}

pub struct MemoryWorld(MemoryHub);
pub struct MemoryScheduler(MemoryHub);
pub struct MemoryInjector(MemoryHub);
pub struct MemoryAgent {
    hub: MemoryHub,
    slot: u32,
    port: u128,
    seen_snapshots: u64,
}

impl WorldLink for MemoryWorld {
    fn wait(&mut self, _timeout: Duration) -> Result<(), BusError> {
        Ok(())
    }
    fn next_control(&mut self) -> Result<Option<ControlMsg>, BusError> {
        Ok(self.0 .0.borrow_mut().controls_to_world.pop_front())
    }
    fn next_move(&mut self) -> Result<Option<(MoveMsg, u128)>, BusError> {
        Ok(self.0 .0.borrow_mut().moves.pop_front())
    }
    fn next_land(&mut self, entries: &mut Vec<LandEntry>) -> Result<Option<LandHeader>, BusError> {
        Ok(self.0 .0.borrow_mut().lands.pop_front().map(|(h, e)| {
            *entries = e;
            h
        }))
    }
    fn publish_snapshot(&mut self, header: SnapshotHeader, cells: &[Cell]) -> Result<(), BusError> {
        let mut q = self.0 .0.borrow_mut();
        q.snapshot = Some((header, cells.to_vec()));
        q.snapshots_published += 1;
        Ok(())
    }
    fn note(&mut self, note: WorldNote) -> Result<(), BusError> {
        let mut q = self.0 .0.borrow_mut();
        q.notes_to_scheduler.push_back(note);
        q.notes_to_injector.push_back(note);
        Ok(())
    }
    fn wake_scheduler(&mut self) -> Result<(), BusError> {
        self.0 .0.borrow_mut().scheduler_wakes += 1;
        Ok(())
    }
}

impl SchedulerLink for MemoryScheduler {
    fn wait(&mut self, _timeout: Duration) -> Result<(), BusError> {
        Ok(())
    }
    fn poll(&mut self) -> Result<(), BusError> {
        Ok(())
    }
    fn next_note(&mut self) -> Result<Option<WorldNote>, BusError> {
        Ok(self.0 .0.borrow_mut().notes_to_scheduler.pop_front())
    }
    fn next_control(&mut self) -> Result<Option<ControlMsg>, BusError> {
        Ok(self.0 .0.borrow_mut().controls_to_scheduler.pop_front())
    }
    fn activate(&mut self, slot: u32, activation: Activation) -> Result<(), BusError> {
        let mut q = self.0 .0.borrow_mut();
        let Some(a) = q.activations.get_mut(slot as usize) else {
            return Err(BusError {
                what: "activating".into(),
                detail: format!("no robot slot {slot}"),
            });
        };
        *a = Some(activation);
        q.activation_log.push((slot, activation));
        Ok(())
    }
    fn land(&mut self, header: LandHeader, entries: &[LandEntry]) -> Result<(), BusError> {
        self.0
             .0
            .borrow_mut()
            .lands
            .push_back((header, entries.to_vec()));
        Ok(())
    }
    fn wake_world(&mut self) -> Result<(), BusError> {
        self.0 .0.borrow_mut().world_wakes += 1;
        Ok(())
    }
}

impl AgentLink for MemoryAgent {
    fn wait(&mut self, _timeout: Duration) -> Result<(), BusError> {
        Ok(())
    }
    fn latest_snapshot(
        &mut self,
        cells: &mut Vec<Cell>,
    ) -> Result<Option<SnapshotHeader>, BusError> {
        let q = self.hub.0.borrow();
        if q.snapshots_published == self.seen_snapshots {
            return Ok(None);
        }
        self.seen_snapshots = q.snapshots_published;
        Ok(q.snapshot.as_ref().map(|(h, c)| {
            cells.clone_from(c);
            *h
        }))
    }
    fn latest_activation(&mut self) -> Result<Option<Activation>, BusError> {
        Ok(self
            .hub
            .0
            .borrow_mut()
            .activations
            .get_mut(self.slot as usize)
            .and_then(Option::take))
    }
    fn send_move(&mut self, m: MoveMsg) -> Result<(), BusError> {
        let mut q = self.hub.0.borrow_mut();
        q.moves.push_back((m, self.port));
        q.world_wakes += 1;
        Ok(())
    }
    fn binding(&self) -> u128 {
        self.port
    }
}

impl InjectorLink for MemoryInjector {
    fn control(&mut self, c: ControlMsg) -> Result<(), BusError> {
        let mut q = self.0 .0.borrow_mut();
        q.controls_to_world.push_back(c);
        q.controls_to_scheduler.push_back(c);
        Ok(())
    }
    fn next_note(&mut self) -> Result<Option<WorldNote>, BusError> {
        Ok(self.0 .0.borrow_mut().notes_to_injector.pop_front())
    }
    fn follows_notes(&self) -> bool {
        true
    }
    fn latest_snapshot(
        &mut self,
        cells: &mut Vec<Cell>,
    ) -> Result<Option<SnapshotHeader>, BusError> {
        let q = self.0 .0.borrow();
        Ok(q.snapshot.as_ref().map(|(h, c)| {
            cells.clone_from(c);
            *h
        }))
    }
    fn remove_dead(&mut self) -> Result<usize, BusError> {
        Ok(std::mem::take(&mut self.0 .0.borrow_mut().dead))
    }
}
