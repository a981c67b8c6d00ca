//! The Unix-domain-socket peer transport: the same role ports as the iceoryx2 one, over tokio
//! stream sockets in the run's folder. A frame is a tag, a length and the message's plain bytes.
//! It exists to be measured against (`launch bench`); it carries no fault control for restarts.

use crate::auth::{self, Key};
use crate::link::BusError;
use crate::link::{AgentLink, InjectorLink, SchedulerLink, WorldLink};
use crate::types::*;
use std::collections::{HashMap, VecDeque};
use std::io::{ErrorKind, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::unix::{OwnedReadHalf, OwnedWriteHalf};
use tokio::net::{UnixListener, UnixStream};
use tokio::runtime::Runtime;
use tokio::sync::mpsc;

use crate::wire::{
    bytes_of, encode_snapshot, read_many, read_one, take_snapshot, FrameKind, PeerRole,
};

/// Frames larger than this are refused (a snapshot of 4 million robots).
const MAX_FRAME: usize = 64 << 20;
/// How long a process waits for the socket it connects to to appear.
const CONNECT_TIMEOUT: Duration = Duration::from_secs(30);
/// The pause between two connection attempts.
const CONNECT_RETRY: Duration = Duration::from_millis(5);
/// The injector gives up a frame its peer has not taken in this long.
const WRITE_TIMEOUT: Duration = Duration::from_secs(1);
const WRITE_RETRY: Duration = Duration::from_micros(100);

pub fn world_socket(root: &Path) -> PathBuf {
    root.join("world.sock")
}

pub fn scheduler_socket(root: &Path) -> PathBuf {
    root.join("scheduler.sock")
}

fn frame(kind: FrameKind, parts: &[&[u8]]) -> Vec<u8> {
    let len: usize = parts.iter().map(|p| p.len()).sum();
    let mut buf = Vec::with_capacity(5 + len);
    buf.push(kind as u8);
    buf.extend_from_slice(&(len as u32).to_le_bytes());
    for p in parts {
        buf.extend_from_slice(p);
    }
    buf
}

/// A connection's introduction: role, a flag, the slot, and (agents) the slot's binding proof.
fn ident(role: PeerRole, slot: u32, flag: u8, tag: [u8; 16]) -> Vec<u8> {
    let mut b = vec![role as u8, flag, 0, 0];
    b.extend_from_slice(&slot.to_le_bytes());
    b.extend_from_slice(&tag);
    frame(FrameKind::Ident, &[&b])
}

fn parse_ident(b: &[u8]) -> Option<(PeerRole, u32, u8, [u8; 16])> {
    if b.len() < 24 {
        return None;
    }
    let mut tag = [0u8; 16];
    tag.copy_from_slice(&b[8..24]);
    Some((
        PeerRole::try_from(b[0]).ok()?,
        u32::from_le_bytes([b[4], b[5], b[6], b[7]]),
        b[1],
        tag,
    ))
}

fn io_err(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> BusError {
    let what = what.into();
    move |e| BusError {
        what,
        detail: e.to_string(),
    }
}

enum Event {
    Connected(u64, OwnedWriteHalf),
    Frame(u64, FrameKind, Vec<u8>),
    Closed(u64),
}

async fn read_frames(id: u64, mut r: OwnedReadHalf, tx: mpsc::UnboundedSender<Event>) {
    let mut head = [0u8; 5];
    loop {
        if r.read_exact(&mut head).await.is_err() {
            break;
        }
        let len = u32::from_le_bytes([head[1], head[2], head[3], head[4]]) as usize;
        if len > MAX_FRAME {
            break;
        }
        let mut body = vec![0u8; len];
        if r.read_exact(&mut body).await.is_err() {
            break;
        }
        // A frame of a kind this build does not know is dropped.
        let Ok(kind) = FrameKind::try_from(head[0]) else {
            continue;
        };
        if tx.send(Event::Frame(id, kind, body)).is_err() {
            return;
        }
    }
    let _ = tx.send(Event::Closed(id));
}

/// One process's sockets: a current-thread tokio runtime that runs the readers whenever the
/// process waits, so that no extra thread sits between a socket and the loop.
struct Hub {
    rt: Runtime,
    tx: mpsc::UnboundedSender<Event>,
    rx: mpsc::UnboundedReceiver<Event>,
    writers: HashMap<u64, OwnedWriteHalf>,
    next_id: Arc<AtomicU64>,
}

impl Hub {
    fn new() -> Result<Hub, BusError> {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(io_err("starting the socket runtime"))?;
        let (tx, rx) = mpsc::unbounded_channel();
        Ok(Hub {
            rt,
            tx,
            rx,
            writers: HashMap::new(),
            next_id: Arc::new(AtomicU64::new(1)),
        })
    }

    fn listen(&mut self, path: &Path) -> Result<(), BusError> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(io_err(format!("creating {}", dir.display())))?;
        }
        let _ = std::fs::remove_file(path);
        let listener = {
            let _guard = self.rt.enter();
            UnixListener::bind(path).map_err(io_err(format!("binding {}", path.display())))?
        };
        let tx = self.tx.clone();
        let next = self.next_id.clone();
        self.rt.spawn(async move {
            while let Ok((stream, _)) = listener.accept().await {
                let id = next.fetch_add(1, Ordering::Relaxed);
                let (r, w) = stream.into_split();
                tokio::spawn(read_frames(id, r, tx.clone()));
                if tx.send(Event::Connected(id, w)).is_err() {
                    return;
                }
            }
        });
        Ok(())
    }

    /// Connects to `path` (waiting up to 30 s for it to appear) and introduces itself.
    fn connect(&mut self, path: &Path, hello: Vec<u8>) -> Result<u64, BusError> {
        let deadline = Instant::now() + CONNECT_TIMEOUT;
        let stream = loop {
            match self.rt.block_on(UnixStream::connect(path)) {
                Ok(s) => break s,
                Err(e) if Instant::now() > deadline => {
                    return Err(io_err(format!("connecting to {}", path.display()))(e))
                }
                Err(_) => std::thread::sleep(CONNECT_RETRY),
            }
        };
        let id = self.next_id.fetch_add(1, Ordering::Relaxed);
        let (r, w) = stream.into_split();
        self.rt.spawn(read_frames(id, r, self.tx.clone()));
        self.writers.insert(id, w);
        self.send(id, &hello);
        Ok(id)
    }

    /// Writes one frame; a peer that has gone is forgotten (like a subscriber that left).
    fn send(&mut self, conn: u64, bytes: &[u8]) -> bool {
        let Some(w) = self.writers.get_mut(&conn) else {
            return false;
        };
        if self.rt.block_on(w.write_all(bytes)).is_err() {
            self.writers.remove(&conn);
            return false;
        }
        true
    }

    /// Waits up to `timeout` for the first event, then takes every event already there.
    fn wait(&mut self, timeout: Duration, out: &mut Vec<Event>) {
        let rx = &mut self.rx;
        if let Ok(Some(e)) = self
            .rt
            .block_on(async { tokio::time::timeout(timeout, rx.recv()).await })
        {
            out.push(e);
        }
        self.take(out);
    }

    /// Lets the readers run once (the I/O driver is polled), then takes what arrived.
    fn poll(&mut self, out: &mut Vec<Event>) {
        self.rt.block_on(async {
            tokio::task::yield_now().await;
            tokio::task::yield_now().await;
        });
        self.take(out);
    }

    /// Keeps the writer of a new connection and forgets that of a closed one; returns the
    /// events the role itself must look at (frames, and closings to clean up after).
    fn admit(&mut self, e: Event) -> Option<Event> {
        match e {
            Event::Connected(id, w) => {
                self.writers.insert(id, w);
                None
            }
            Event::Closed(id) => {
                self.writers.remove(&id);
                Some(Event::Closed(id))
            }
            frame => Some(frame),
        }
    }

    fn take(&mut self, out: &mut Vec<Event>) {
        while let Ok(e) = self.rx.try_recv() {
            out.push(e);
        }
    }
}

/// The world-server over sockets: it listens; the scheduler, agents and injector connect.
pub struct UdsWorld {
    hub: Hub,
    events: Vec<Event>,
    /// Connections that receive snapshots (agents, the injector) and notes (the scheduler, and
    /// the injector when it follows them).
    snapshot_to: Vec<u64>,
    notes_to: Vec<u64>,
    last_snapshot: Option<Vec<u8>>,
    controls: VecDeque<ControlMsg>,
    moves: VecDeque<(MoveMsg, u128)>,
    lands: VecDeque<(LandHeader, Vec<LandEntry>)>,
}

impl UdsWorld {
    pub fn bind(root: &Path) -> Result<UdsWorld, BusError> {
        let mut hub = Hub::new()?;
        hub.listen(&world_socket(root))?;
        Ok(UdsWorld {
            hub,
            events: Vec::new(),
            snapshot_to: Vec::new(),
            notes_to: Vec::new(),
            last_snapshot: None,
            controls: VecDeque::new(),
            moves: VecDeque::new(),
            lands: VecDeque::new(),
        })
    }

    fn sort(&mut self) {
        for e in std::mem::take(&mut self.events) {
            let Some(e) = self.hub.admit(e) else { continue };
            match e {
                Event::Closed(id) => {
                    self.snapshot_to.retain(|&c| c != id);
                    self.notes_to.retain(|&c| c != id);
                }
                Event::Frame(id, FrameKind::Ident, b) => match parse_ident(&b) {
                    Some((PeerRole::Scheduler, _, _, _)) => self.notes_to.push(id),
                    Some((role @ (PeerRole::Agent | PeerRole::Injector), _, flag, _)) => {
                        self.snapshot_to.push(id);
                        if role == PeerRole::Injector && flag == 1 {
                            self.notes_to.push(id);
                        }
                        if let Some(s) = self.last_snapshot.clone() {
                            self.hub.send(id, &s);
                        }
                    }
                    _ => {}
                },
                Event::Frame(id, FrameKind::Move, b) => {
                    if let Some(m) = read_one::<MoveMsg>(&b) {
                        self.moves.push_back((m, id as u128));
                    }
                }
                Event::Frame(_, FrameKind::Control, b) => {
                    if let Some(c) = read_one::<ControlMsg>(&b) {
                        self.controls.push_back(c);
                    }
                }
                Event::Frame(_, FrameKind::Land, b) => {
                    let size = std::mem::size_of::<LandHeader>();
                    if let Some(h) = read_one::<LandHeader>(&b) {
                        let mut entries = Vec::new();
                        read_many(&b[size..], &mut entries);
                        self.lands.push_back((h, entries));
                    }
                }
                Event::Frame(..) | Event::Connected(..) => {}
            }
        }
    }
}

impl WorldLink for UdsWorld {
    fn wait(&mut self, timeout: Duration) -> Result<(), BusError> {
        self.hub.wait(timeout, &mut self.events);
        self.sort();
        Ok(())
    }
    fn next_control(&mut self) -> Result<Option<ControlMsg>, BusError> {
        Ok(self.controls.pop_front())
    }
    /// A connection is private to its two ends: the proof names no port.
    fn binding_of(&self, _sender: u128) -> u128 {
        0
    }
    fn next_move(&mut self) -> Result<Option<(MoveMsg, u128)>, BusError> {
        Ok(self.moves.pop_front())
    }
    fn next_land(&mut self, entries: &mut Vec<LandEntry>) -> Result<Option<LandHeader>, BusError> {
        Ok(self.lands.pop_front().map(|(h, e)| {
            *entries = e;
            h
        }))
    }
    fn publish_snapshot(&mut self, header: SnapshotHeader, cells: &[Cell]) -> Result<(), BusError> {
        let f = frame(FrameKind::Snapshot, &encode_snapshot(&header, cells));
        for c in self.snapshot_to.clone() {
            self.hub.send(c, &f);
        }
        self.last_snapshot = Some(f);
        Ok(())
    }
    fn note(&mut self, note: WorldNote) -> Result<(), BusError> {
        let f = frame(FrameKind::Note, &[bytes_of(&[note])]);
        for c in self.notes_to.clone() {
            self.hub.send(c, &f);
        }
        Ok(())
    }
    fn wake_scheduler(&mut self) -> Result<(), BusError> {
        Ok(())
    }
}

/// The scheduler over sockets: it listens for agents (and the injector) and connects to the
/// world-server.
pub struct UdsScheduler {
    hub: Hub,
    events: Vec<Event>,
    world: u64,
    agents: HashMap<u32, u64>,
    run_key: Key,
    /// Agent introductions refused (a bad proof, or a slot already held).
    pub refused_agents: u64,
    /// Activations for agents that have not introduced themselves yet.
    waiting: HashMap<u32, Vec<u8>>,
    notes: VecDeque<WorldNote>,
    controls: VecDeque<ControlMsg>,
}

impl UdsScheduler {
    /// Connects to the world-server and listens for agents; an agent is given its slot only
    /// if its binding proof verifies with `run_key`, and only while no live connection holds
    /// the slot.
    pub fn connect(root: &Path, run_key: Key) -> Result<UdsScheduler, BusError> {
        let mut hub = Hub::new()?;
        hub.listen(&scheduler_socket(root))?;
        let world = hub.connect(
            &world_socket(root),
            ident(PeerRole::Scheduler, 0, 0, [0; 16]),
        )?;
        Ok(UdsScheduler {
            run_key,
            refused_agents: 0,
            hub,
            events: Vec::new(),
            world,
            agents: HashMap::new(),
            waiting: HashMap::new(),
            notes: VecDeque::new(),
            controls: VecDeque::new(),
        })
    }

    fn sort(&mut self) {
        for e in std::mem::take(&mut self.events) {
            let Some(e) = self.hub.admit(e) else { continue };
            match e {
                Event::Closed(id) => {
                    self.agents.retain(|_, c| *c != id);
                }
                Event::Frame(id, FrameKind::Ident, b) => {
                    if let Some((PeerRole::Agent, slot, _, tag)) = parse_ident(&b) {
                        // The socket sees no restart: incarnation 0 is the only one.
                        let proof =
                            auth::verify_binding(&self.run_key.agent(slot, 0), slot, 0, &tag);
                        if !proof || self.agents.contains_key(&slot) {
                            self.refused_agents += 1;
                            tracing::warn!(slot, "an agent introduction was refused");
                            continue;
                        }
                        self.agents.insert(slot, id);
                        if let Some(f) = self.waiting.remove(&slot) {
                            self.hub.send(id, &f);
                        }
                    }
                }
                Event::Frame(_, FrameKind::Note, b) => {
                    if let Some(n) = read_one::<WorldNote>(&b) {
                        self.notes.push_back(n);
                    }
                }
                Event::Frame(_, FrameKind::Control, b) => {
                    if let Some(c) = read_one::<ControlMsg>(&b) {
                        self.controls.push_back(c);
                    }
                }
                Event::Frame(..) | Event::Connected(..) => {}
            }
        }
    }
}

impl SchedulerLink for UdsScheduler {
    fn wait(&mut self, timeout: Duration) -> Result<(), BusError> {
        self.hub.wait(timeout, &mut self.events);
        self.sort();
        Ok(())
    }
    fn poll(&mut self) -> Result<(), BusError> {
        self.hub.poll(&mut self.events);
        self.sort();
        Ok(())
    }
    fn next_note(&mut self) -> Result<Option<WorldNote>, BusError> {
        Ok(self.notes.pop_front())
    }
    fn next_control(&mut self) -> Result<Option<ControlMsg>, BusError> {
        Ok(self.controls.pop_front())
    }
    fn activate(&mut self, slot: u32, activation: Activation) -> Result<(), BusError> {
        let f = frame(FrameKind::Activation, &[bytes_of(&[activation])]);
        match self.agents.get(&slot) {
            Some(&c) if self.hub.send(c, &f) => {}
            _ => {
                self.waiting.insert(slot, f);
            }
        }
        Ok(())
    }
    fn land(&mut self, header: LandHeader, entries: &[LandEntry]) -> Result<(), BusError> {
        let f = frame(FrameKind::Land, &[bytes_of(&[header]), bytes_of(entries)]);
        // A world-server that has ended the run closes its socket; its final note is on the
        // way (like a publisher whose subscriber left, this is not an error).
        if !self.hub.send(self.world, &f) {
            tracing::debug!("landing not sent: the world-server's socket is closed");
        }
        Ok(())
    }
    fn wake_world(&mut self) -> Result<(), BusError> {
        Ok(())
    }
}

/// An agent over sockets: connected to the scheduler (activations) and the world (snapshots in,
/// moves out).
pub struct UdsAgent {
    hub: Hub,
    events: Vec<Event>,
    world: u64,
    snapshot: Option<Vec<u8>>,
    activation: Option<Activation>,
}

impl UdsAgent {
    /// `proof`: the slot's binding proof (`auth::binding_tag` with binding 0).
    pub fn connect(root: &Path, slot: u32, proof: [u8; 16]) -> Result<UdsAgent, BusError> {
        let mut hub = Hub::new()?;
        // The scheduler first: by the time the world counts this agent, the scheduler can
        // reach it.
        hub.connect(
            &scheduler_socket(root),
            ident(PeerRole::Agent, slot, 0, proof),
        )?;
        let world = hub.connect(&world_socket(root), ident(PeerRole::Agent, slot, 0, proof))?;
        Ok(UdsAgent {
            hub,
            events: Vec::new(),
            world,
            snapshot: None,
            activation: None,
        })
    }

    fn sort(&mut self) {
        for e in std::mem::take(&mut self.events) {
            match e {
                Event::Frame(_, FrameKind::Snapshot, b) => self.snapshot = Some(b),
                Event::Frame(_, FrameKind::Activation, b) => {
                    if let Some(a) = read_one::<Activation>(&b) {
                        self.activation = Some(a);
                    }
                }
                _ => {}
            }
        }
    }
}

impl AgentLink for UdsAgent {
    fn wait(&mut self, timeout: Duration) -> Result<(), BusError> {
        self.hub.wait(timeout, &mut self.events);
        self.sort();
        Ok(())
    }
    fn latest_snapshot(
        &mut self,
        cells: &mut Vec<Cell>,
    ) -> Result<Option<SnapshotHeader>, BusError> {
        self.hub.take(&mut self.events);
        self.sort();
        Ok(take_snapshot(&mut self.snapshot, cells))
    }
    fn latest_activation(&mut self) -> Result<Option<Activation>, BusError> {
        Ok(self.activation.take())
    }
    fn binding(&self) -> u128 {
        0
    }
    fn send_move(&mut self, m: MoveMsg) -> Result<(), BusError> {
        let f = frame(FrameKind::Move, &[bytes_of(&[m])]);
        // The world-server closes its socket when the run ends; the final snapshot says so.
        if !self.hub.send(self.world, &f) {
            tracing::debug!("move not sent: the world-server's socket is closed");
        }
        Ok(())
    }
}

/// A blocking-free frame reader over a std socket, for the launcher (which runs inside its own
/// tokio runtime and so cannot drive a `Hub`).
struct StdConn {
    stream: std::os::unix::net::UnixStream,
    buf: Vec<u8>,
}

impl StdConn {
    fn connect(path: &Path, hello: &[u8]) -> Option<StdConn> {
        let stream = std::os::unix::net::UnixStream::connect(path).ok()?;
        let mut c = StdConn {
            stream,
            buf: Vec::new(),
        };
        c.write(hello).ok()?;
        c.stream.set_nonblocking(true).ok()?;
        Some(c)
    }

    /// Writes the whole frame, or gives up after `WRITE_TIMEOUT` (a peer that does not read
    /// must not stall the injector).
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<()> {
        let deadline = Instant::now() + WRITE_TIMEOUT;
        let mut rest = bytes;
        while !rest.is_empty() {
            match self.stream.write(rest) {
                Ok(0) => return Err(ErrorKind::WriteZero.into()),
                Ok(k) => rest = &rest[k..],
                Err(e) if e.kind() == ErrorKind::WouldBlock && Instant::now() < deadline => {
                    std::thread::sleep(WRITE_RETRY)
                }
                Err(e) => return Err(e),
            }
        }
        Ok(())
    }

    /// Every complete frame readable now.
    fn frames(&mut self) -> Vec<(u8, Vec<u8>)> {
        let mut chunk = [0u8; 16384];
        loop {
            match self.stream.read(&mut chunk) {
                Ok(0) => break,
                Ok(k) => self.buf.extend_from_slice(&chunk[..k]),
                Err(_) => break,
            }
        }
        let mut out = Vec::new();
        let mut at = 0;
        while self.buf.len() - at >= 5 {
            let b = &self.buf[at..];
            let len = u32::from_le_bytes([b[1], b[2], b[3], b[4]]) as usize;
            if b.len() < 5 + len {
                break;
            }
            out.push((b[0], b[5..5 + len].to_vec()));
            at += 5 + len;
        }
        self.buf.drain(..at);
        out
    }
}

/// The launcher's injector over sockets; it connects once the servers listen.
pub struct UdsInjector {
    root: PathBuf,
    follow_notes: bool,
    world: Option<StdConn>,
    scheduler: Option<StdConn>,
    notes: VecDeque<WorldNote>,
    snapshot: Option<Vec<u8>>,
}

impl UdsInjector {
    pub fn new(root: &Path, follow_notes: bool) -> UdsInjector {
        UdsInjector {
            root: root.to_path_buf(),
            follow_notes,
            world: None,
            scheduler: None,
            notes: VecDeque::new(),
            snapshot: None,
        }
    }

    fn pump(&mut self) {
        if self.world.is_none() {
            self.world = StdConn::connect(
                &world_socket(&self.root),
                &ident(PeerRole::Injector, 0, self.follow_notes as u8, [0; 16]),
            );
        }
        if self.scheduler.is_none() {
            self.scheduler = StdConn::connect(
                &scheduler_socket(&self.root),
                &ident(PeerRole::Injector, 0, 0, [0; 16]),
            );
        }
        if let Some(w) = &mut self.world {
            for (tag, b) in w.frames() {
                match FrameKind::try_from(tag) {
                    Ok(FrameKind::Snapshot) => self.snapshot = Some(b),
                    Ok(FrameKind::Note) => self.notes.extend(read_one::<WorldNote>(&b)),
                    _ => {}
                }
            }
        }
        if let Some(s) = &mut self.scheduler {
            let _ = s.frames();
        }
    }
}

impl InjectorLink for UdsInjector {
    fn control(&mut self, c: ControlMsg) -> Result<(), BusError> {
        self.pump();
        let f = frame(FrameKind::Control, &[bytes_of(&[c])]);
        // A server that has ended the run has closed its socket: like a publisher whose
        // subscriber left, the message goes nowhere.
        for conn in [&mut self.world, &mut self.scheduler] {
            if conn.as_mut().is_some_and(|s| s.write(&f).is_err()) {
                *conn = None;
            }
        }
        Ok(())
    }
    fn next_note(&mut self) -> Result<Option<WorldNote>, BusError> {
        if self.notes.is_empty() {
            self.pump();
        }
        Ok(self.notes.pop_front())
    }
    fn follows_notes(&self) -> bool {
        self.follow_notes
    }
    fn latest_snapshot(
        &mut self,
        cells: &mut Vec<Cell>,
    ) -> Result<Option<SnapshotHeader>, BusError> {
        self.pump();
        Ok(take_snapshot(&mut self.snapshot, cells))
    }
    fn remove_dead(&mut self) -> Result<usize, BusError> {
        Ok(0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_values_survive_their_bytes() {
        let m = MoveMsg {
            slot: 7,
            pid: 42,
            dir: 3,
            seq: u64::MAX - 1,
            sent_ns: 123_456_789,
            ..Default::default()
        };
        let back: MoveMsg = read_one(bytes_of(&[m])).unwrap();
        assert_eq!(
            (back.slot, back.pid, back.dir, back.seq, back.sent_ns),
            (7, 42, 3, u64::MAX - 1, 123_456_789)
        );
        let cells = [
            Cell {
                x: -3,
                y: 9,
                count: 2,
                lights: 0,
            },
            Cell {
                x: 5,
                y: -1,
                count: 0,
                lights: 0,
            },
        ];
        let mut out: Vec<Cell> = Vec::new();
        read_many(bytes_of(&cells), &mut out);
        assert_eq!(out.len(), 2);
        assert_eq!((out[0].x, out[0].y, out[0].count, out[1].x), (-3, 9, 2, 5));
        assert!(read_one::<MoveMsg>(&[0u8; 8]).is_none());
    }

    #[test]
    fn world_scheduler_and_agent_talk_over_sockets() {
        let root = std::env::temp_dir().join(format!("uds-link-test-{}", std::process::id()));
        let mut world = UdsWorld::bind(&root).unwrap();
        let root2 = root.clone();
        let key = Key::random();
        let (key2, proof) = (key.clone(), auth::binding_tag(&key.agent(0, 0), 0, 0));
        // The scheduler and the agent connect from their own threads (as their own processes
        // would), so that the world can accept them.
        let sched = std::thread::spawn(move || {
            let mut s = UdsScheduler::connect(&root2, key2).unwrap();
            let deadline = Instant::now() + Duration::from_secs(10);
            // Wait for the agent, activate it, then wait for the world's note.
            loop {
                s.wait(Duration::from_millis(10)).unwrap();
                if s.agents.contains_key(&0) || Instant::now() > deadline {
                    break;
                }
            }
            s.activate(
                0,
                Activation {
                    seq: 5,
                    ..Default::default()
                },
            )
            .unwrap();
            loop {
                s.wait(Duration::from_millis(10)).unwrap();
                if let Some(n) = s.next_note().unwrap() {
                    return n.seq;
                }
                assert!(Instant::now() < deadline, "no note");
            }
        });
        let root3 = root.clone();
        let agent = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(50));
            // A forger first: its introduction for slot 0 carries no valid proof.
            let _forger = UdsAgent::connect(&root3, 0, [7; 16]).unwrap();
            let mut a = UdsAgent::connect(&root3, 0, proof).unwrap();
            let deadline = Instant::now() + Duration::from_secs(10);
            loop {
                a.wait(Duration::from_millis(10)).unwrap();
                if let Some(act) = a.latest_activation().unwrap() {
                    a.send_move(MoveMsg {
                        seq: act.seq,
                        dir: 1,
                        ..Default::default()
                    })
                    .unwrap();
                    return;
                }
                assert!(Instant::now() < deadline, "no activation");
            }
        });
        let deadline = Instant::now() + Duration::from_secs(10);
        let got = loop {
            world.wait(Duration::from_millis(10)).unwrap();
            if let Some((m, _)) = world.next_move().unwrap() {
                break m;
            }
            assert!(Instant::now() < deadline, "no move");
        };
        assert_eq!((got.seq, got.dir), (5, 1));
        world
            .note(WorldNote {
                kind: NOTE_RECEIVED,
                seq: got.seq,
                ..Default::default()
            })
            .unwrap();
        // Keep serving until the scheduler has its note.
        while !sched.is_finished() {
            world.wait(Duration::from_millis(5)).unwrap();
        }
        assert_eq!(sched.join().unwrap(), 5);
        agent.join().unwrap();
        let _ = std::fs::remove_dir_all(&root);
    }
}
