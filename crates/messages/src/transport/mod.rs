//! The iceoryx2 transport: service names, limits and the per-run domain (its own prefix and
//! root path), typed port bundles per role, and their role links (`links`). The launcher
//! creates every service with limits sized for N; the others open.

mod links;
pub use crate::link::BusError;
pub use links::IceoryxInjector;

use crate::types::*;
use iceoryx2::config::Config;
use iceoryx2::node::NodeView;
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};

use std::path::{Path as StdPath, PathBuf};
use std::time::Duration;

pub type Svc = ipc::Service;

/// How long opening a service waits for another process that is still creating it.
pub const SERVICE_CREATION_TIMEOUT: Duration = Duration::from_secs(5);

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
    /// Where a zenoh client of the run connects, when not to the router in the run's folder:
    /// the agents on a worker host connect to their worker's router.
    pub router: Option<String>,
    /// The run's zenoh message key (`auth::Key::bus`): every zenoh message of the run carries
    /// its tag, and one without is dropped. Needed by the zenoh transport only.
    pub bus_key: Option<crate::auth::Key>,
}

impl Domain {
    /// The domain of run `id` (letters and digits): files `/dev/shm/r<id>_*` and the root
    /// folder `/dev/shm/robots-run-<id>/`.
    pub fn for_run(id: &str) -> Domain {
        Domain {
            prefix: format!("r{id}_"),
            root: PathBuf::from(format!("/dev/shm/robots-run-{id}/")),
            router: None,
            bus_key: None,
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

    /// The run's activation mailboxes (`crate::mailbox`), inside its root folder.
    pub fn mailboxes(&self) -> PathBuf {
        self.root.join("mailboxes")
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
pub const LAND: &str = "robots/land";
pub const NOTES: &str = "robots/notes";
pub const SCHEDULER_INBOX: &str = "robots/scheduler-inbox";
pub const CONTROL: &str = "robots/control";

/// How many world-server incarnations (a start and its restarts) a run may have: each writes
/// snapshot entries of its own (see `crate::mailbox::Incarnation`).
pub const MAX_INCARNATIONS: u32 = 16;

fn service_name(s: &str) -> Result<ServiceName, BusError> {
    ServiceName::new(s).map_err(err(format!("service name {s}")))
}

/// A node of the run with the run's config.
pub struct Bus {
    pub node: Node<Svc>,
    robots: usize,
    mailboxes: PathBuf,
}

type SnapFactory = iceoryx2::service::port_factory::blackboard::PortFactory<Svc, u32>;
type MoveFactory = publish_subscribe::PortFactory<Svc, MoveMsg, ()>;
type LandFactory = publish_subscribe::PortFactory<Svc, [LandEntry], LandHeader>;
type NoteFactory = publish_subscribe::PortFactory<Svc, WorldNote, ()>;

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
    mailboxes: crate::mailbox::Mailboxes,
}

impl Services {
    /// Announces the world-server's next incarnation (before it is started).
    pub fn set_world_incarnation(&self, k: u32) {
        self.mailboxes
            .set_incarnation(crate::mailbox::Incarnation::World, k);
    }
}

pub struct WorldPorts {
    pub control: Subscriber<Svc, ControlMsg, ()>,
    pub snapshot: SnapshotWriter,
    pub moves: Subscriber<Svc, MoveMsg, ()>,
    pub land: Subscriber<Svc, [LandEntry], LandHeader>,
    pub notes: Publisher<Svc, WorldNote, ()>,
    /// Rings seen on the world-server's doorbell (`Mailboxes::ring_world`) when it last woke.
    pub rings_seen: u32,
    pub scheduler: Notifier<Svc>,
    /// Where the world acknowledges each agent's hello (`Mailboxes::acknowledge_hello`).
    pub mailboxes: crate::mailbox::Mailboxes,
    /// This world-server's incarnation (0 for the first).
    pub incarnation: u32,
}

pub struct SchedulerPorts {
    pub control: Subscriber<Svc, ControlMsg, ()>,
    pub land: Publisher<Svc, [LandEntry], LandHeader>,
    pub notes: Subscriber<Svc, WorldNote, ()>,
    pub inbox: Listener<Svc>,
    /// Every agent's mailbox: a post wakes that agent alone; and the world-server's doorbell.
    pub mailboxes: crate::mailbox::Mailboxes,
    pub robots: usize,
}

pub struct AgentPorts {
    pub snapshot: SnapshotReader,
    pub mailboxes: crate::mailbox::Mailboxes,
    pub slot: u32,
    /// The mailbox's sequence when the agent last waited, and of the activation last handed out.
    pub waited: u32,
    pub handed: Option<u32>,
    pub moves: Publisher<Svc, MoveMsg, ()>,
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
        Ok(Bus {
            node,
            robots,
            mailboxes: domain.mailboxes(),
        })
    }

    /// Room for every process of the run plus a few dead nodes not yet cleaned (a crashed
    /// agent's node stays until `remove_dead_nodes` runs).
    fn max_nodes(&self) -> usize {
        self.robots + 16
    }

    /// The process ids of the domain's live nodes: the run's own processes, and any other
    /// process of this user that opened the run's services.
    pub fn node_pids(&self) -> Result<Vec<u32>, BusError> {
        let mut pids = Vec::new();
        Node::<Svc>::list(self.node.config(), |state| {
            if let NodeState::Alive(view) = state {
                if let Some(d) = view.details() {
                    pids.push(d.process_id().value() as u32);
                }
            }
            CallbackProgression::Continue
        })
        .map_err(err("listing nodes"))?;
        Ok(pids)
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

    /// Chunk entries of the snapshot blackboard: room for the largest snapshot (every occupied
    /// vertex and every robot, 2N + 2 cells).
    fn snapshot_chunks(&self) -> u32 {
        (2 * self.robots + 2).div_ceil(SNAPSHOT_CHUNK_CELLS) as u32
    }

    /// The first key of world incarnation `g`'s snapshot entries: its head, then its chunks.
    fn snapshot_base(&self, g: u32) -> u32 {
        g * (self.snapshot_chunks() + 1)
    }

    /// The snapshot: one blackboard that the world-server writes in place and every reader
    /// copies from, so its memory is one snapshot (twice, for lock-free reads) whatever the
    /// number of readers. A publish-subscribe service preallocates a sample per possible
    /// holder: (2N + 2) samples of 2N + 2 cells, 1 GB at N = 4096.
    fn snapshot_service(&self, create: bool) -> Result<SnapFactory, BusError> {
        let name = service_name(SNAPSHOT)?;
        if create {
            let mut b = self
                .node
                .service_builder(&name)
                .blackboard_creator::<u32>()
                .max_readers(self.robots + 8)
                .max_nodes(self.max_nodes())
                .add_with_default::<SnapshotHead>(0);
            for g in 0..MAX_INCARNATIONS {
                let base = self.snapshot_base(g);
                if g > 0 {
                    b = b.add_with_default::<SnapshotHead>(base);
                }
                for k in 1..=self.snapshot_chunks() {
                    b = b.add_with_default::<SnapshotChunk>(base + k);
                }
            }
            b.create().map_err(err("creating the snapshot service"))
        } else {
            self.node
                .service_builder(&name)
                .blackboard_opener::<u32>()
                .open()
                .map_err(err("opening the snapshot service"))
        }
    }

    fn snapshot_reader(&self) -> Result<SnapshotReader, BusError> {
        let reader = self
            .snapshot_service(false)?
            .reader_builder()
            .create()
            .map_err(err("snapshot reader"))?;
        let mut r = SnapshotReader {
            head: None,
            chunks: Vec::new(),
            seen: None,
            incarnation: u32::MAX,
            base_of: self.snapshot_chunks() + 1,
            mailboxes: self.open_mailboxes()?,
            reader,
        };
        r.follow_incarnation()?;
        Ok(r)
    }

    /// The writer of world incarnation `incarnation`'s entries.
    fn snapshot_writer(&self, incarnation: u32) -> Result<SnapshotWriter, BusError> {
        if incarnation >= MAX_INCARNATIONS {
            return Err(BusError {
                what: "the snapshot".into(),
                detail: format!("a run has at most {MAX_INCARNATIONS} world-server incarnations"),
            });
        }
        let writer = self
            .snapshot_service(false)?
            .writer_builder()
            .create()
            .map_err(err("snapshot writer"))?;
        let base = self.snapshot_base(incarnation);
        let head = writer
            .entry::<SnapshotHead>(&base)
            .map_err(err("snapshot head entry"))?;
        let chunks = (1..=self.snapshot_chunks())
            .map(|k| writer.entry::<SnapshotChunk>(&(base + k)))
            .collect::<Result<Vec<_>, _>>()
            .map_err(err("snapshot chunk entry"))?;
        Ok(SnapshotWriter {
            head,
            chunks,
            scratch: Box::default(),
            last_stamp: 0,
            _writer: writer,
        })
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
        let events = vec![self.event(SCHEDULER_INBOX, false, true)?];
        let mailboxes = crate::mailbox::Mailboxes::create(&self.mailboxes, self.robots)
            .map_err(err(format!("creating {}", self.mailboxes.display())))?;
        Ok(Services {
            _snapshot: self.snapshot_service(true)?,
            _moves: self.pubsub_moves(true)?,
            _land: self.pubsub_land(true)?,
            _notes: self.pubsub_notes(true)?,
            _control: self.pubsub_control(true)?,
            _events: events,
            mailboxes,
        })
    }

    /// `incarnation`: 0 for the world-server's first start, then one more per restart.
    pub fn world_ports(&self, incarnation: u32) -> Result<WorldPorts, BusError> {
        let snapshot = self.snapshot_writer(incarnation)?;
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
            scheduler: self
                .event(SCHEDULER_INBOX, false, false)?
                .notifier_builder()
                .create()
                .map_err(err("scheduler notifier"))?,
            mailboxes: self.open_mailboxes()?,
            incarnation,
            rings_seen: 0,
        };
        ports
            .notes
            .update_connections()
            .map_err(err("notes connections"))?;
        Ok(ports)
    }

    pub fn scheduler_ports(&self) -> Result<SchedulerPorts, BusError> {
        let mailboxes = self.open_mailboxes()?;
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
            mailboxes,
            robots: self.robots,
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

    fn open_mailboxes(&self) -> Result<crate::mailbox::Mailboxes, BusError> {
        crate::mailbox::Mailboxes::open(&self.mailboxes, self.robots)
            .map_err(err(format!("opening {}", self.mailboxes.display())))
    }

    pub fn agent_ports(&self, slot: u32) -> Result<AgentPorts, BusError> {
        let ports = AgentPorts {
            snapshot: self.snapshot_reader()?,
            mailboxes: self.open_mailboxes()?,
            slot,
            waited: 0,
            handed: None,
            moves: self
                .pubsub_moves(false)?
                .publisher_builder()
                .create()
                .map_err(err("moves publisher"))?,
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
    pub snapshot: SnapshotReader,
    /// Where the world-server's doorbell is.
    pub mailboxes: crate::mailbox::Mailboxes,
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
            snapshot: self.snapshot_reader()?,
            mailboxes: self.open_mailboxes()?,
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

/// The world-server's side of the snapshot blackboard.
pub struct SnapshotWriter {
    head: EntryMutOf<SnapshotHead>,
    chunks: Vec<EntryMutOf<SnapshotChunk>>,
    scratch: Box<SnapshotChunk>,
    last_stamp: u64,
    _writer: iceoryx2::port::writer::Writer<Svc, u32>,
}

/// A reader's side of the snapshot blackboard: the entries of the world-server's current
/// incarnation (named in the mailboxes' directory), followed across restarts.
pub struct SnapshotReader {
    head: Option<EntryOf<SnapshotHead>>,
    chunks: Vec<EntryOf<SnapshotChunk>>,
    /// The head last read (`None` before the first read).
    seen: Option<iceoryx2::port::reader::BlackboardValue<SnapshotHead>>,
    incarnation: u32,
    /// Entries per incarnation (a head and the chunks).
    base_of: u32,
    mailboxes: crate::mailbox::Mailboxes,
    reader: iceoryx2::port::reader::Reader<Svc, u32>,
}

impl SnapshotReader {
    /// Writes the world-server's next incarnation into the directory (the launcher's reader).
    pub fn announce_world_incarnation(&self, k: u32) {
        self.mailboxes
            .set_incarnation(crate::mailbox::Incarnation::World, k);
    }

    /// Switches to the entries of the world-server's current incarnation if it changed.
    fn follow_incarnation(&mut self) -> Result<(), BusError> {
        let g = self
            .mailboxes
            .incarnation(crate::mailbox::Incarnation::World);
        if g == self.incarnation {
            return Ok(());
        }
        let base = g * self.base_of;
        self.chunks.clear();
        self.head = None;
        self.head = Some(
            self.reader
                .entry::<SnapshotHead>(&base)
                .map_err(err("snapshot head entry"))?,
        );
        for k in 1..self.base_of {
            self.chunks.push(
                self.reader
                    .entry::<SnapshotChunk>(&(base + k))
                    .map_err(err("snapshot chunk entry"))?,
            );
        }
        self.seen = None;
        self.incarnation = g;
        Ok(())
    }
}

type EntryOf<T> = iceoryx2::port::reader::EntryHandle<Svc, u32, T>;
type EntryMutOf<T> = iceoryx2::port::writer::EntryHandleMut<Svc, u32, T>;

/// How many times a reader starts a snapshot again when the world-server rewrote it meanwhile
/// (it writes in microseconds; each retry yields the CPU first).
pub const SNAPSHOT_READ_RETRIES: usize = 1000;

/// Publishes a snapshot: the chunks its cells need, then the head that makes them current.
pub fn publish_snapshot(
    w: &mut SnapshotWriter,
    header: SnapshotHeader,
    cells: &[Cell],
) -> Result<(), BusError> {
    let needed = cells.len().div_ceil(SNAPSHOT_CHUNK_CELLS);
    if needed > w.chunks.len() {
        return Err(BusError {
            what: "publishing a snapshot".into(),
            detail: format!("{} cells do not fit {} chunks", cells.len(), w.chunks.len()),
        });
    }
    let stamp = crate::clock::monotonic_ns().max(w.last_stamp + 1);
    w.last_stamp = stamp;
    for (k, part) in cells.chunks(SNAPSHOT_CHUNK_CELLS).enumerate() {
        w.scratch.stamp = stamp;
        w.scratch.cells[..part.len()].copy_from_slice(part);
        w.chunks[k].update_with_copy(*w.scratch);
    }
    w.head.update_with_copy(SnapshotHead {
        header,
        stamp,
        cells: cells.len() as u32,
        _pad: 0,
    });
    Ok(())
}

/// The newest snapshot, copied into `into`; `None` when nothing new was published since the
/// last call (or nothing yet). A snapshot rewritten while it was read is read again.
pub fn latest_snapshot(
    r: &mut SnapshotReader,
    into: &mut Vec<Cell>,
) -> Result<Option<SnapshotHeader>, BusError> {
    r.follow_incarnation()?;
    let Some(entry) = r.head.as_ref() else {
        return Ok(None);
    };
    for _ in 0..SNAPSHOT_READ_RETRIES {
        if r.seen.as_ref().is_some_and(|v| entry.is_up_to_date(v)) {
            return Ok(None);
        }
        let head = entry.get();
        if head.stamp == 0 {
            r.seen = Some(head);
            return Ok(None);
        }
        into.clear();
        let n = head.cells as usize;
        let mut whole = true;
        for (k, entry) in r
            .chunks
            .iter()
            .take(n.div_ceil(SNAPSHOT_CHUNK_CELLS))
            .enumerate()
        {
            let chunk = entry.get();
            if chunk.stamp != head.stamp {
                whole = false;
                break;
            }
            let take = (n - k * SNAPSHOT_CHUNK_CELLS).min(SNAPSHOT_CHUNK_CELLS);
            into.extend_from_slice(&chunk.cells[..take]);
        }
        if whole {
            let header = head.header;
            r.seen = Some(head);
            return Ok(Some(header));
        }
        std::thread::yield_now();
    }
    Err(BusError {
        what: "reading the snapshot".into(),
        detail: format!("it changed during each of {SNAPSHOT_READ_RETRIES} reads"),
    })
}

/// The newest snapshot's header (its head entry only); `None` before the first publication.
pub fn snapshot_header(r: &mut SnapshotReader) -> Result<Option<SnapshotHeader>, BusError> {
    r.follow_incarnation()?;
    Ok(r.head
        .as_ref()
        .map(|e| e.get())
        .filter(|h| h.stamp != 0)
        .map(|h| h.header))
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
