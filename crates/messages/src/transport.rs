//! Service names, limits and the per-run domain (its own prefix and root path), and typed port
//! bundles per role. The launcher creates every service with limits sized for N; the others open.

use crate::types::*;
use iceoryx2::config::Config;
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};
use std::path::{Path as StdPath, PathBuf};
use std::time::Duration;
use thiserror::Error;

pub type Svc = ipc::Service;

/// How long opening a service waits for another process that is still creating it.
pub const SERVICE_CREATION_TIMEOUT: Duration = Duration::from_secs(5);

#[derive(Debug, Error)]
#[error("{what}: {detail}")]
pub struct BusError {
    pub what: String,
    pub detail: String,
}

fn err<E: std::fmt::Debug>(what: impl Into<String>) -> impl FnOnce(E) -> BusError {
    let what = what.into();
    move |e| BusError {
        what,
        detail: format!("{e:?}"),
    }
}

/// One run's isolated iceoryx2 domain: every file it makes starts with `prefix` or lies under
/// `root`, so two runs never see each other and clean-up removes exactly this run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Domain {
    pub prefix: String,
    pub root: PathBuf,
}

impl Domain {
    /// The domain of run `id` (letters and digits): files `/dev/shm/r<id>_*` and the root
    /// folder `/dev/shm/robots-run-<id>/`.
    pub fn for_run(id: &str) -> Domain {
        Domain {
            prefix: format!("r{id}_"),
            root: PathBuf::from(format!("/dev/shm/robots-run-{id}/")),
        }
    }

    /// The config every process of the run shares: our prefix and root on tmpfs, and no
    /// automatic dead-node scans (they dominate start-up with many processes; the launcher
    /// removes the whole domain at the end instead).
    pub fn config(&self) -> Result<Config, BusError> {
        let mut cfg = Config::default();
        cfg.global.prefix = FileName::new(self.prefix.as_bytes()).map_err(err("run prefix"))?;
        let mut root = self.root.to_string_lossy().into_owned();
        if !root.ends_with('/') {
            root.push('/');
        }
        cfg.global
            .set_root_path(&Path::new(root.as_bytes()).map_err(err("run root path"))?);
        cfg.global.node.cleanup_dead_nodes_on_creation = false;
        cfg.global.node.cleanup_dead_nodes_on_destruction = false;
        cfg.global.service.cleanup_dead_nodes_on_open = false;
        cfg.global.creation_timeout = SERVICE_CREATION_TIMEOUT;
        Ok(cfg)
    }

    pub fn root(&self) -> &StdPath {
        &self.root
    }
}

/// Which process a node belongs to (its node name, for `iox2` tools and logs).
#[derive(Copy, Clone, Debug)]
pub enum Role {
    Launcher,
    World,
    Scheduler,
    Agent(u32),
}

pub const SNAPSHOT: &str = "robots/snapshot";
pub const MOVES: &str = "robots/moves";
pub const WORLD_INBOX: &str = "robots/world-inbox";
pub const LAND: &str = "robots/land";
pub const NOTES: &str = "robots/notes";
pub const SCHEDULER_INBOX: &str = "robots/scheduler-inbox";
pub const CONTROL: &str = "robots/control";

fn activation_name(slot: u32) -> String {
    format!("robots/agent/{slot}/activate")
}

fn wake_name(slot: u32) -> String {
    format!("robots/agent/{slot}/wake")
}

fn service_name(s: &str) -> Result<ServiceName, BusError> {
    ServiceName::new(s).map_err(err(format!("service name {s}")))
}

/// A node of the run with the run's config.
pub struct Bus {
    pub node: Node<Svc>,
    robots: usize,
}

type SnapFactory = publish_subscribe::PortFactory<Svc, [Cell], SnapshotHeader>;
type MoveFactory = publish_subscribe::PortFactory<Svc, MoveMsg, ()>;
type LandFactory = publish_subscribe::PortFactory<Svc, [LandEntry], LandHeader>;
type NoteFactory = publish_subscribe::PortFactory<Svc, WorldNote, ()>;
type ActFactory = publish_subscribe::PortFactory<Svc, Activation, ()>;
type ControlFactory = publish_subscribe::PortFactory<Svc, ControlMsg, ()>;
type EventFactory = event::PortFactory<Svc>;

/// Every service of a run, held open by the launcher for the run's lifetime.
pub struct Services {
    _snapshot: SnapFactory,
    _moves: MoveFactory,
    _land: LandFactory,
    _notes: NoteFactory,
    _control: ControlFactory,
    _events: Vec<EventFactory>,
    _activations: Vec<ActFactory>,
}

pub struct WorldPorts {
    pub control: Subscriber<Svc, ControlMsg, ()>,
    pub snapshot: Publisher<Svc, [Cell], SnapshotHeader>,
    pub moves: Subscriber<Svc, MoveMsg, ()>,
    pub land: Subscriber<Svc, [LandEntry], LandHeader>,
    pub notes: Publisher<Svc, WorldNote, ()>,
    pub inbox: Listener<Svc>,
    pub scheduler: Notifier<Svc>,
}

pub struct SchedulerPorts {
    pub control: Subscriber<Svc, ControlMsg, ()>,
    pub land: Publisher<Svc, [LandEntry], LandHeader>,
    pub notes: Subscriber<Svc, WorldNote, ()>,
    pub inbox: Listener<Svc>,
    pub world: Notifier<Svc>,
    pub activate: Vec<Publisher<Svc, Activation, ()>>,
    pub wake: Vec<Notifier<Svc>>,
}

pub struct AgentPorts {
    pub snapshot: Subscriber<Svc, [Cell], SnapshotHeader>,
    pub activation: Subscriber<Svc, Activation, ()>,
    pub wake: Listener<Svc>,
    pub moves: Publisher<Svc, MoveMsg, ()>,
    pub world: Notifier<Svc>,
}

impl Bus {
    pub fn new(domain: &Domain, role: Role, robots: usize) -> Result<Bus, BusError> {
        // iceoryx2's own warnings go to stdout; our logs go through tracing.
        set_log_level_from_env_or(LogLevel::Error);
        let cfg = domain.config()?;
        let name = match role {
            Role::Launcher => "launch".to_string(),
            Role::World => "world-server".to_string(),
            Role::Scheduler => "scheduler".to_string(),
            Role::Agent(i) => format!("robot-agent-{i}"),
        };
        let node = NodeBuilder::new()
            .name(&NodeName::new(&name).map_err(err("node name"))?)
            .config(&cfg)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Svc>()
            .map_err(err(format!("creating node {name}")))?;
        Ok(Bus { node, robots })
    }

    /// Room for every process of the run plus a few dead nodes not yet cleaned (a crashed
    /// agent's node stays until `remove_dead_nodes` runs).
    fn max_nodes(&self) -> usize {
        self.robots + 16
    }

    /// Removes the resources of the run's dead nodes (processes killed without clean-up, such as
    /// a crashed agent); returns how many were removed. About 12 ms per node here.
    pub fn remove_dead_nodes(&self) -> Result<usize, BusError> {
        let mut dead = Vec::new();
        Node::<Svc>::list(self.node.config(), |state| {
            if let NodeState::Dead(view) = state {
                dead.push(view);
            }
            CallbackProgression::Continue
        })
        .map_err(err("listing nodes"))?;
        let mut removed = 0;
        for view in dead {
            if view.try_remove_stale_resources().is_ok() {
                removed += 1;
            }
        }
        Ok(removed)
    }

    fn pubsub_snapshot(&self, create: bool) -> Result<SnapFactory, BusError> {
        let b = self
            .node
            .service_builder(&service_name(SNAPSHOT)?)
            .publish_subscribe::<[Cell]>()
            .user_header::<SnapshotHeader>();
        if create {
            b.max_publishers(2)
                .max_subscribers(self.robots + 4)
                .max_nodes(self.max_nodes())
                .history_size(1)
                .subscriber_max_buffer_size(1)
                .subscriber_max_borrowed_samples(1)
                .enable_safe_overflow(true)
                .create()
                .map_err(err("creating the snapshot service"))
        } else {
            b.open().map_err(err("opening the snapshot service"))
        }
    }

    fn pubsub_moves(&self, create: bool) -> Result<MoveFactory, BusError> {
        let b = self
            .node
            .service_builder(&service_name(MOVES)?)
            .publish_subscribe::<MoveMsg>();
        if create {
            b.max_publishers(self.robots + 4)
                .max_subscribers(2)
                .max_nodes(self.max_nodes())
                .subscriber_max_buffer_size(16)
                // A subscriber that never reads (a foreign or dead process) must not block any
                // agent: with safe overflow the oldest of a full queue is overwritten. A move lost
                // that way costs a re-sent activation, never the run.
                .enable_safe_overflow(true)
                .create()
                .map_err(err("creating the moves service"))
        } else {
            b.open().map_err(err("opening the moves service"))
        }
    }

    fn pubsub_land(&self, create: bool) -> Result<LandFactory, BusError> {
        let b = self
            .node
            .service_builder(&service_name(LAND)?)
            .publish_subscribe::<[LandEntry]>()
            .user_header::<LandHeader>();
        if create {
            b.max_publishers(2)
                .max_subscribers(2)
                .max_nodes(self.max_nodes())
                .subscriber_max_buffer_size(1024)
                // Never block the scheduler on the world: with the world blocked on notes to
                // the scheduler that would be a circular wait. A landing lost to overflow is
                // released by the scheduler's landing timeout.
                .enable_safe_overflow(true)
                .create()
                .map_err(err("creating the land service"))
        } else {
            b.open().map_err(err("opening the land service"))
        }
    }

    fn pubsub_notes(&self, create: bool) -> Result<NoteFactory, BusError> {
        let b = self
            .node
            .service_builder(&service_name(NOTES)?)
            .publish_subscribe::<WorldNote>();
        if create {
            b.max_publishers(2)
                .max_subscribers(4)
                .max_nodes(self.max_nodes())
                .subscriber_max_buffer_size(16 * self.robots + 4096)
                // The world-server must never block on a slow or dead reader (a crashed
                // scheduler's queue fills up). A lost note costs a re-sent activation or a
                // landing timeout, never the run.
                .enable_safe_overflow(true)
                .create()
                .map_err(err("creating the notes service"))
        } else {
            b.open().map_err(err("opening the notes service"))
        }
    }

    fn pubsub_control(&self, create: bool) -> Result<ControlFactory, BusError> {
        let b = self
            .node
            .service_builder(&service_name(CONTROL)?)
            .publish_subscribe::<ControlMsg>();
        if create {
            b.max_publishers(2)
                .max_subscribers(4)
                .max_nodes(self.max_nodes())
                .subscriber_max_buffer_size(256)
                // The launcher must never block on a busy world-server or scheduler.
                .enable_safe_overflow(true)
                .create()
                .map_err(err("creating the control service"))
        } else {
            b.open().map_err(err("opening the control service"))
        }
    }

    fn pubsub_activation(&self, slot: u32, create: bool) -> Result<ActFactory, BusError> {
        let b = self
            .node
            .service_builder(&service_name(&activation_name(slot))?)
            .publish_subscribe::<Activation>();
        if create {
            b.max_publishers(2)
                .max_subscribers(2)
                .max_nodes(16)
                .history_size(1)
                .subscriber_max_buffer_size(4)
                .enable_safe_overflow(true)
                .create()
                .map_err(err(format!("creating activation service {slot}")))
        } else {
            b.open()
                .map_err(err(format!("opening activation service {slot}")))
        }
    }

    fn event(
        &self,
        name: &str,
        many_notifiers: bool,
        create: bool,
    ) -> Result<EventFactory, BusError> {
        let b = self.node.service_builder(&service_name(name)?).event();
        if create {
            // Room for a restarted process whose dead predecessor is not cleaned up yet.
            let notifiers = if many_notifiers { self.robots + 4 } else { 4 };
            b.max_notifiers(notifiers)
                .max_listeners(2)
                .max_nodes(if many_notifiers { self.max_nodes() } else { 16 })
                .event_id_max_value(8)
                .create()
                .map_err(err(format!("creating event service {name}")))
        } else {
            b.open()
                .map_err(err(format!("opening event service {name}")))
        }
    }

    /// The launcher: create every service of the run with explicit limits.
    pub fn create_services(&self) -> Result<Services, BusError> {
        let mut events = vec![
            self.event(WORLD_INBOX, true, true)?,
            self.event(SCHEDULER_INBOX, false, true)?,
        ];
        let mut activations = Vec::with_capacity(self.robots);
        for slot in 0..self.robots as u32 {
            activations.push(self.pubsub_activation(slot, true)?);
            events.push(self.event(&wake_name(slot), false, true)?);
        }
        Ok(Services {
            _snapshot: self.pubsub_snapshot(true)?,
            _moves: self.pubsub_moves(true)?,
            _land: self.pubsub_land(true)?,
            _notes: self.pubsub_notes(true)?,
            _control: self.pubsub_control(true)?,
            _events: events,
            _activations: activations,
        })
    }

    pub fn world_ports(&self) -> Result<WorldPorts, BusError> {
        let snapshot = self
            .pubsub_snapshot(false)?
            .publisher_builder()
            .initial_max_slice_len(2 * self.robots + 2)
            .allocation_strategy(AllocationStrategy::Static)
            .create()
            .map_err(err("snapshot publisher"))?;
        let notes = self
            .pubsub_notes(false)?
            .publisher_builder()
            .create()
            .map_err(err("notes publisher"))?;
        let ports = WorldPorts {
            control: self
                .pubsub_control(false)?
                .subscriber_builder()
                .create()
                .map_err(err("control subscriber"))?,
            snapshot,
            moves: self
                .pubsub_moves(false)?
                .subscriber_builder()
                .create()
                .map_err(err("moves subscriber"))?,
            land: self
                .pubsub_land(false)?
                .subscriber_builder()
                .create()
                .map_err(err("land subscriber"))?,
            notes,
            inbox: self
                .event(WORLD_INBOX, true, false)?
                .listener_builder()
                .create()
                .map_err(err("world inbox"))?,
            scheduler: self
                .event(SCHEDULER_INBOX, false, false)?
                .notifier_builder()
                .create()
                .map_err(err("scheduler notifier"))?,
        };
        ports
            .snapshot
            .update_connections()
            .map_err(err("snapshot connections"))?;
        ports
            .notes
            .update_connections()
            .map_err(err("notes connections"))?;
        Ok(ports)
    }

    pub fn scheduler_ports(&self) -> Result<SchedulerPorts, BusError> {
        let mut activate = Vec::with_capacity(self.robots);
        let mut wake = Vec::with_capacity(self.robots);
        for slot in 0..self.robots as u32 {
            activate.push(
                self.pubsub_activation(slot, false)?
                    .publisher_builder()
                    .create()
                    .map_err(err(format!("activation publisher {slot}")))?,
            );
            wake.push(
                self.event(&wake_name(slot), false, false)?
                    .notifier_builder()
                    .create()
                    .map_err(err(format!("wake notifier {slot}")))?,
            );
        }
        Ok(SchedulerPorts {
            control: self
                .pubsub_control(false)?
                .subscriber_builder()
                .create()
                .map_err(err("control subscriber"))?,
            land: self
                .pubsub_land(false)?
                .publisher_builder()
                .initial_max_slice_len(self.robots.max(1))
                .allocation_strategy(AllocationStrategy::Static)
                .create()
                .map_err(err("land publisher"))?,
            notes: self
                .pubsub_notes(false)?
                .subscriber_builder()
                .create()
                .map_err(err("notes subscriber"))?,
            inbox: self
                .event(SCHEDULER_INBOX, false, false)?
                .listener_builder()
                .create()
                .map_err(err("scheduler inbox"))?,
            world: self
                .event(WORLD_INBOX, true, false)?
                .notifier_builder()
                .create()
                .map_err(err("world notifier"))?,
            activate,
            wake,
        })
    }

    /// A subscriber of the moves service, for tools that watch the agents' moves (it must be
    /// read; one that is not never blocks an agent, whose oldest unread moves it loses).
    pub fn moves_subscriber(&self) -> Result<Subscriber<Svc, MoveMsg, ()>, BusError> {
        self.pubsub_moves(false)?
            .subscriber_builder()
            .create()
            .map_err(err("moves subscriber"))
    }

    pub fn agent_ports(&self, slot: u32) -> Result<AgentPorts, BusError> {
        let ports = AgentPorts {
            snapshot: self
                .pubsub_snapshot(false)?
                .subscriber_builder()
                .create()
                .map_err(err("snapshot subscriber"))?,
            activation: self
                .pubsub_activation(slot, false)?
                .subscriber_builder()
                .create()
                .map_err(err("activation subscriber"))?,
            wake: self
                .event(&wake_name(slot), false, false)?
                .listener_builder()
                .create()
                .map_err(err("wake listener"))?,
            moves: self
                .pubsub_moves(false)?
                .publisher_builder()
                .create()
                .map_err(err("moves publisher"))?,
            world: self
                .event(WORLD_INBOX, true, false)?
                .notifier_builder()
                .create()
                .map_err(err("world notifier"))?,
        };
        ports
            .moves
            .update_connections()
            .map_err(err("moves connections"))?;
        Ok(ports)
    }
}

/// The launcher's fault-injection ports: it publishes control messages, wakes the world and the
/// scheduler, and follows the world's notes (to count moves and activations for triggers).
pub struct InjectorPorts {
    pub control: Publisher<Svc, ControlMsg, ()>,
    /// Only when faults need triggers: a notes subscriber that is not drained would hold the
    /// world-server back.
    pub notes: Option<Subscriber<Svc, WorldNote, ()>>,
    /// The latest snapshot tells when the run is over.
    pub snapshot: Subscriber<Svc, [Cell], SnapshotHeader>,
    pub world: Notifier<Svc>,
    pub scheduler: Notifier<Svc>,
}

impl Bus {
    pub fn injector_ports(&self, follow_notes: bool) -> Result<InjectorPorts, BusError> {
        let notes = match follow_notes {
            true => Some(
                self.pubsub_notes(false)?
                    .subscriber_builder()
                    .create()
                    .map_err(err("notes subscriber"))?,
            ),
            false => None,
        };
        Ok(InjectorPorts {
            control: self
                .pubsub_control(false)?
                .publisher_builder()
                .create()
                .map_err(err("control publisher"))?,
            notes,
            snapshot: self
                .pubsub_snapshot(false)?
                .subscriber_builder()
                .create()
                .map_err(err("snapshot subscriber"))?,
            world: self
                .event(WORLD_INBOX, true, false)?
                .notifier_builder()
                .create()
                .map_err(err("world notifier"))?,
            scheduler: self
                .event(SCHEDULER_INBOX, false, false)?
                .notifier_builder()
                .create()
                .map_err(err("scheduler notifier"))?,
        })
    }
}

/// The next move on the world's subscriber with the identity of the port that published it
/// (`UniquePublisherId::value`), which the world maps to a robot slot at its hello.
pub fn receive_move(
    sub: &Subscriber<Svc, MoveMsg, ()>,
) -> Result<Option<(MoveMsg, u128)>, BusError> {
    Ok(sub
        .receive()
        .map_err(err("receiving moves"))?
        .map(|s| (*s.payload(), s.header().publisher_id().value())))
}

/// Blocks until `listener` is notified or `timeout` passes; returns whether it was notified.
/// A signal that interrupts the wait (SIGSTOP/SIGCONT of a paused process, say) counts as a
/// spurious wake-up, not as an error.
///
/// The listener's own timed wait sleeps in whole kernel ticks here (a 50 µs timeout came back
/// after up to 8 ms, seen in the traces as the scheduler's lag past a delay's due time), so
/// the wait is a `ppoll` on the listener's descriptor, which has high-resolution timeouts, and
/// the notifications are then taken without blocking.
pub fn wait(listener: &Listener<Svc>, timeout: Duration) -> Result<bool, BusError> {
    // SAFETY: the descriptor belongs to `listener`, which outlives this call; it is only polled.
    let fd = unsafe { listener.file_descriptor().native_handle() };
    let mut pfd = libc::pollfd {
        fd,
        events: libc::POLLIN,
        revents: 0,
    };
    let ts = libc::timespec {
        tv_sec: timeout.as_secs() as libc::time_t,
        tv_nsec: timeout.subsec_nanos() as libc::c_long,
    };
    // SAFETY: one valid pollfd, a valid timespec, no signal mask change.
    let r = unsafe { libc::ppoll(&mut pfd, 1, &ts, std::ptr::null()) };
    if r < 0 && std::io::Error::last_os_error().kind() != std::io::ErrorKind::Interrupted {
        return Err(err("waiting on a listener")(std::io::Error::last_os_error()));
    }
    drain(listener)
}

/// Drains pending notifications without blocking.
pub fn drain(listener: &Listener<Svc>) -> Result<bool, BusError> {
    let mut got = false;
    match listener.try_wait(|_| got = true) {
        Ok(_) | Err(ListenerWaitError::InterruptSignal) => Ok(got),
        Err(e) => Err(err("draining a listener")(e)),
    }
}

/// Sends one plain value.
/// Connections are refreshed first, so a subscriber that appeared since the last send gets it.
pub fn send<T: std::fmt::Debug + ZeroCopySend + Copy>(
    p: &Publisher<Svc, T, ()>,
    v: T,
) -> Result<(), BusError> {
    p.update_connections()
        .map_err(err("updating connections"))?;
    p.send_copy(v).map_err(err("sending"))?;
    Ok(())
}

/// Wakes a listener.
pub fn notify(n: &Notifier<Svc>) -> Result<(), BusError> {
    n.update_connections()
        .map_err(err("updating listener connections"))?;
    n.notify().map_err(err("notifying"))?;
    Ok(())
}

/// Publishes a snapshot: the header and the occupied cells.
pub fn publish_snapshot(
    p: &Publisher<Svc, [Cell], SnapshotHeader>,
    header: SnapshotHeader,
    cells: &[Cell],
) -> Result<(), BusError> {
    p.update_connections()
        .map_err(err("updating connections"))?;
    let mut s = p
        .loan_slice_uninit(cells.len().max(1))
        .map_err(err("loaning a snapshot"))?;
    *s.user_header_mut() = header;
    let s = s.write_from_fn(|i| cells.get(i).copied().unwrap_or_default());
    s.send().map_err(err("sending a snapshot"))?;
    Ok(())
}

/// Publishes a landing order.
pub fn publish_land(
    p: &Publisher<Svc, [LandEntry], LandHeader>,
    header: LandHeader,
    entries: &[LandEntry],
) -> Result<(), BusError> {
    p.update_connections()
        .map_err(err("updating connections"))?;
    let mut s = p
        .loan_slice_uninit(entries.len().max(1))
        .map_err(err("loaning a landing"))?;
    *s.user_header_mut() = header;
    let s = s.write_from_fn(|i| entries.get(i).copied().unwrap_or_default());
    s.send().map_err(err("sending a landing"))?;
    Ok(())
}

/// The newest snapshot waiting on `sub`, copied out (older ones are dropped); `None` when no
/// new snapshot arrived since the last call.
pub fn latest_snapshot(
    sub: &Subscriber<Svc, [Cell], SnapshotHeader>,
    into: &mut Vec<Cell>,
) -> Result<Option<SnapshotHeader>, BusError> {
    let mut header = None;
    while let Some(s) = sub.receive().map_err(err("receiving a snapshot"))? {
        into.clear();
        into.extend_from_slice(s.payload());
        header = Some(*s.user_header());
    }
    Ok(header)
}
