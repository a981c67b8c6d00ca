//! The zenoh transport: the role links over zenoh publish-subscribe, one key space per run
//! (`robots/<run>/...`), the same `#[repr(C)]` bytes as every other transport (`wire`). The
//! launcher holds the run's zenoh router; every process is a client of it, with multicast and
//! gossip scouting off, so a run reaches only the endpoints it was given. No message logic.

use crate::auth::{bus_tag, verify_bus, Key};
use crate::link::BusError;
use crate::link::{AgentLink, InjectorLink, SchedulerLink, WorldLink};
use crate::transport::Domain;
use crate::types::*;
use crate::wire::{bytes_of, encode_snapshot, read_many, read_one, take_snapshot};
use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::Arc;
use std::time::Duration;
use tracing::warn;
use zenoh::qos::CongestionControl;
use zenoh::{Session, Wait};

/// What a subscription delivers: which stream, and the payload.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
enum Stream {
    Snapshot,
    Move,
    Land,
    Note,
    Control,
    Activation,
}

/// The run's keys: `robots/<run>/<stream>`, activations per slot.
#[derive(Clone, Debug)]
struct Keys {
    base: String,
}

impl Keys {
    fn of(domain: &Domain) -> Keys {
        Keys {
            base: format!("robots/{}", domain.prefix.trim_end_matches('_')),
        }
    }

    fn of_stream(&self, s: Stream) -> String {
        let leaf = match s {
            Stream::Snapshot => "snapshot",
            Stream::Move => "moves",
            Stream::Land => "land",
            Stream::Note => "notes",
            Stream::Control => "control",
            Stream::Activation => "activate/*",
        };
        format!("{}/{leaf}", self.base)
    }

    fn activation(&self, slot: u32) -> String {
        format!("{}/activate/{slot}", self.base)
    }
}

pub(crate) fn err<E: std::fmt::Display>(what: &str) -> impl FnOnce(E) -> BusError + '_ {
    move |e| BusError {
        what: what.to_string(),
        detail: e.to_string(),
    }
}

/// Runs a blocking zenoh call. zenoh's `wait` refuses to run inside a current-thread tokio
/// runtime (the launcher's supervisor is one), so there it runs on a scoped thread of its own.
pub(crate) fn blocking<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    if tokio::runtime::Handle::try_current().is_err() {
        return f();
    }
    std::thread::scope(|s| match s.spawn(f).join() {
        Ok(v) => v,
        Err(panic) => std::panic::resume_unwind(panic),
    })
}

/// The run's router endpoint on this host: a Unix socket in the run's folder.
pub fn router_endpoint(domain: &Domain) -> String {
    format!("unixsock-stream/{}", socket_path(domain).display())
}

fn socket_path(domain: &Domain) -> PathBuf {
    domain.root().join("zenoh.sock")
}

/// How many clients a router handshakes with at once, and holds: a run's every process, with
/// room (the most robots a run starts is bounded by `supervisor::limits`).
pub const ROUTER_ACCEPT_PENDING: usize = 8192;
pub const ROUTER_MAX_SESSIONS: usize = 20_000;

/// A session configuration: no scouting of any kind; `mode` with these endpoints only.
pub(crate) fn config(
    mode: &str,
    listen: &[String],
    connect: &[String],
) -> Result<zenoh::Config, BusError> {
    let mut c = zenoh::Config::default();
    let list = |v: &[String]| {
        format!(
            "[{}]",
            v.iter()
                .map(|e| format!("{e:?}"))
                .collect::<Vec<_>>()
                .join(",")
        )
    };
    for (key, value) in [
        ("mode", format!("{mode:?}")),
        ("scouting/multicast/enabled", "false".to_string()),
        ("scouting/gossip/enabled", "false".to_string()),
        ("listen/endpoints", list(listen)),
        ("connect/endpoints", list(connect)),
    ] {
        c.insert_json5(key, &value)
            .map_err(err("zenoh configuration"))?;
    }
    if mode == "router" {
        // Every agent of a run connects at once: zenoh's defaults (100 links pending, 1,000
        // sessions) refused the rest of 256 agents starting on one worker.
        for (key, value) in [
            ("transport/unicast/accept_pending", ROUTER_ACCEPT_PENDING),
            ("transport/unicast/max_sessions", ROUTER_MAX_SESSIONS),
        ] {
            c.insert_json5(key, &value.to_string())
                .map_err(err("zenoh configuration"))?;
        }
    }
    Ok(c)
}

/// The run's router, held by the launcher for the whole run.
pub struct ZenohRouter {
    /// `None` only while being dropped.
    session: Option<Session>,
    socket: PathBuf,
}

impl ZenohRouter {
    /// Listens on the run's endpoint (`router_endpoint`), a socket the run creates in its own
    /// folder, and connects to `peers` (the routers of the run's worker hosts).
    pub fn open(domain: &Domain, peers: &[String]) -> Result<ZenohRouter, BusError> {
        let cfg = config("router", &[router_endpoint(domain)], peers)?;
        let session = blocking(|| zenoh::open(cfg).wait()).map_err(err("zenoh router"))?;
        Ok(ZenohRouter {
            session: Some(session),
            socket: socket_path(domain),
        })
    }
}

/// Undeclares `declarations`, then closes `session`: both block, so off the caller's runtime,
/// like every call.
pub(crate) fn close<T: Send>(declarations: T, session: Option<Session>) {
    blocking(move || {
        drop(declarations);
        if let Some(s) = session {
            let _ = s.close().wait();
        }
    });
}

impl Drop for ZenohRouter {
    fn drop(&mut self) {
        close((), self.session.take());
        // The socket is this run's own (in the run's folder, created by this router).
        let _ = std::fs::remove_file(&self.socket);
    }
}

/// A client session of the run's router with the subscriptions it asked for, all delivering to
/// one channel (so that `wait` blocks on one thing).
struct Client {
    /// `None` only while being dropped.
    session: Option<Session>,
    keys: Keys,
    /// Tags what this client publishes and checks what it receives (`auth::bus_tag`).
    bus_key: Key,
    /// Messages dropped because their tag did not verify (a peer without the run's key).
    forged: Arc<AtomicU64>,
    rx: Receiver<(Stream, Vec<u8>)>,
    tx: Sender<(Stream, Vec<u8>)>,
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
}

impl Client {
    fn open(domain: &Domain) -> Result<Client, BusError> {
        let router = domain
            .router
            .clone()
            .unwrap_or_else(|| router_endpoint(domain));
        let bus_key = domain.bus_key.clone().ok_or_else(|| BusError {
            what: "zenoh session".into(),
            detail: "the run's zenoh message key was not given".into(),
        })?;
        let cfg = config("client", &[], &[router])?;
        let session = blocking(|| zenoh::open(cfg).wait()).map_err(err("zenoh session"))?;
        let (tx, rx) = channel();
        Ok(Client {
            session: Some(session),
            keys: Keys::of(domain),
            bus_key,
            forged: Arc::new(AtomicU64::new(0)),
            rx,
            tx,
            _subscribers: Vec::new(),
        })
    }

    fn subscribe(&mut self, stream: Stream, key: String) -> Result<(), BusError> {
        let tx = self.tx.clone();
        let (bus_key, forged) = (self.bus_key.clone(), self.forged.clone());
        let session = self.session()?;
        let sub = blocking(|| {
            session
                .declare_subscriber(key)
                .callback(move |sample| {
                    let bytes = sample.payload().to_bytes();
                    match untagged(&bus_key, sample.key_expr().as_str(), &bytes) {
                        Some(body) => {
                            let _ = tx.send((stream, body.to_vec()));
                        }
                        None => {
                            if forged.fetch_add(1, Ordering::Relaxed) == 0 {
                                warn!(
                                    key = %sample.key_expr(),
                                    "a zenoh message without the run's tag was dropped"
                                );
                            }
                        }
                    }
                })
                .wait()
        })
        .map_err(err("zenoh subscriber"))?;
        self._subscribers.push(sub);
        Ok(())
    }

    fn session(&self) -> Result<&Session, BusError> {
        self.session.as_ref().ok_or_else(|| BusError {
            what: "zenoh session".into(),
            detail: "closed".into(),
        })
    }

    fn put(&self, key: String, mut bytes: Vec<u8>) -> Result<(), BusError> {
        let tag = bus_tag(&self.bus_key, &key, &bytes);
        bytes.extend_from_slice(&tag);
        let session = self.session()?;
        blocking(|| {
            session
                .put(key, bytes)
                .congestion_control(CongestionControl::Block)
                .wait()
        })
        .map_err(err("zenoh put"))
    }

    /// Waits up to `timeout` for something, then takes everything waiting.
    fn wait(&self, timeout: Duration, out: &mut Vec<(Stream, Vec<u8>)>) {
        if let Ok(first) = self.rx.recv_timeout(timeout) {
            out.push(first);
        }
        self.take(out);
    }

    fn take(&self, out: &mut Vec<(Stream, Vec<u8>)>) {
        while let Ok(e) = self.rx.try_recv() {
            out.push(e);
        }
    }
}

impl Drop for Client {
    fn drop(&mut self) {
        close(std::mem::take(&mut self._subscribers), self.session.take());
    }
}

/// A message's bytes without its tag, if the tag verifies for the key expression it came on.
fn untagged<'a>(bus_key: &Key, key_expr: &str, bytes: &'a [u8]) -> Option<&'a [u8]> {
    let split = bytes.len().checked_sub(BUS_TAG_BYTES)?;
    let (body, tag) = bytes.split_at(split);
    let tag: &[u8; BUS_TAG_BYTES] = tag.try_into().ok()?;
    verify_bus(bus_key, key_expr, body, tag).then_some(body)
}

/// The bytes of the tag every zenoh message of a run ends with.
pub const BUS_TAG_BYTES: usize = 16;

fn joined(parts: &[&[u8]]) -> Vec<u8> {
    parts.concat()
}

/// The world-server over zenoh: moves, landings and control in; snapshots and notes out. The
/// latest snapshot is published again whenever a hello (a move it has not seen this slot send)
/// arrives, so that an agent that subscribed after the last change still gets it.
pub struct ZenohWorld {
    client: Client,
    events: Vec<(Stream, Vec<u8>)>,
    last_snapshot: Option<Vec<u8>>,
    republish: bool,
    controls: VecDeque<ControlMsg>,
    moves: VecDeque<(MoveMsg, u128)>,
    lands: VecDeque<(LandHeader, Vec<LandEntry>)>,
}

impl ZenohWorld {
    pub fn open(domain: &Domain) -> Result<ZenohWorld, BusError> {
        let mut client = Client::open(domain)?;
        for s in [Stream::Move, Stream::Land, Stream::Control] {
            let key = client.keys.of_stream(s);
            client.subscribe(s, key)?;
        }
        Ok(ZenohWorld {
            client,
            events: Vec::new(),
            last_snapshot: None,
            republish: false,
            controls: VecDeque::new(),
            moves: VecDeque::new(),
            lands: VecDeque::new(),
        })
    }

    fn sort(&mut self) {
        for (stream, b) in std::mem::take(&mut self.events) {
            match stream {
                Stream::Move => {
                    if let Some(m) = read_one::<MoveMsg>(&b) {
                        if m.kind == MOVE_KIND_HELLO {
                            self.republish = true;
                        }
                        self.moves.push_back((m, 0));
                    }
                }
                Stream::Control => self.controls.extend(read_one::<ControlMsg>(&b)),
                Stream::Land => {
                    if let Some(h) = read_one::<LandHeader>(&b) {
                        let mut entries = Vec::new();
                        read_many(&b[std::mem::size_of::<LandHeader>()..], &mut entries);
                        self.lands.push_back((h, entries));
                    }
                }
                _ => {}
            }
        }
        if std::mem::take(&mut self.republish) {
            if let Some(s) = &self.last_snapshot {
                let key = self.client.keys.of_stream(Stream::Snapshot);
                let _ = self.client.put(key, s.clone());
            }
        }
    }
}

impl WorldLink for ZenohWorld {
    fn wait(&mut self, timeout: Duration) -> Result<(), BusError> {
        self.client.wait(timeout, &mut self.events);
        self.sort();
        Ok(())
    }
    fn next_control(&mut self) -> Result<Option<ControlMsg>, BusError> {
        Ok(self.controls.pop_front())
    }
    /// A zenoh sample does not say which session sent it: each message's proof is checked.
    fn identifies_senders(&self) -> bool {
        false
    }
    /// A zenoh sample does not say which port sent it: the proof names no port.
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
        let b = joined(&encode_snapshot(&header, cells));
        let key = self.client.keys.of_stream(Stream::Snapshot);
        self.client.put(key, b.clone())?;
        self.last_snapshot = Some(b);
        Ok(())
    }
    fn note(&mut self, note: WorldNote) -> Result<(), BusError> {
        let key = self.client.keys.of_stream(Stream::Note);
        self.client.put(key, bytes_of(&[note]).to_vec())
    }
    fn wake_scheduler(&mut self) -> Result<(), BusError> {
        Ok(())
    }
}

/// The scheduler over zenoh: notes and control in; activations and landing orders out.
pub struct ZenohScheduler {
    client: Client,
    events: Vec<(Stream, Vec<u8>)>,
    notes: VecDeque<WorldNote>,
    controls: VecDeque<ControlMsg>,
}

impl ZenohScheduler {
    pub fn open(domain: &Domain) -> Result<ZenohScheduler, BusError> {
        let mut client = Client::open(domain)?;
        for s in [Stream::Note, Stream::Control] {
            let key = client.keys.of_stream(s);
            client.subscribe(s, key)?;
        }
        Ok(ZenohScheduler {
            client,
            events: Vec::new(),
            notes: VecDeque::new(),
            controls: VecDeque::new(),
        })
    }

    fn sort(&mut self) {
        for (stream, b) in std::mem::take(&mut self.events) {
            match stream {
                Stream::Note => self.notes.extend(read_one::<WorldNote>(&b)),
                Stream::Control => self.controls.extend(read_one::<ControlMsg>(&b)),
                _ => {}
            }
        }
    }
}

impl SchedulerLink for ZenohScheduler {
    fn wait(&mut self, timeout: Duration) -> Result<(), BusError> {
        self.client.wait(timeout, &mut self.events);
        self.sort();
        Ok(())
    }
    fn poll(&mut self) -> Result<(), BusError> {
        self.client.take(&mut self.events);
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
        // An agent that has not subscribed yet misses it; the scheduler sends it again.
        self.client.put(
            self.client.keys.activation(slot),
            bytes_of(&[activation]).to_vec(),
        )
    }
    fn land(&mut self, header: LandHeader, entries: &[LandEntry]) -> Result<(), BusError> {
        let b = joined(&[bytes_of(&[header]), bytes_of(entries)]);
        self.client.put(self.client.keys.of_stream(Stream::Land), b)
    }
    fn wake_world(&mut self) -> Result<(), BusError> {
        Ok(())
    }
}

/// An agent over zenoh: snapshots and its own activations in; moves out.
pub struct ZenohAgent {
    client: Client,
    events: Vec<(Stream, Vec<u8>)>,
    snapshot: Option<Vec<u8>>,
    activation: Option<Activation>,
}

impl ZenohAgent {
    pub fn open(domain: &Domain, slot: u32) -> Result<ZenohAgent, BusError> {
        let mut client = Client::open(domain)?;
        let key = client.keys.activation(slot);
        client.subscribe(Stream::Activation, key)?;
        let key = client.keys.of_stream(Stream::Snapshot);
        client.subscribe(Stream::Snapshot, key)?;
        Ok(ZenohAgent {
            client,
            events: Vec::new(),
            snapshot: None,
            activation: None,
        })
    }

    fn sort(&mut self) {
        for (stream, b) in std::mem::take(&mut self.events) {
            match stream {
                Stream::Snapshot => self.snapshot = Some(b),
                Stream::Activation => {
                    if let Some(a) = read_one::<Activation>(&b) {
                        self.activation = Some(a);
                    }
                }
                _ => {}
            }
        }
    }
}

impl AgentLink for ZenohAgent {
    fn wait(&mut self, timeout: Duration) -> Result<(), BusError> {
        self.client.wait(timeout, &mut self.events);
        self.sort();
        Ok(())
    }
    fn latest_snapshot(
        &mut self,
        cells: &mut Vec<Cell>,
    ) -> Result<Option<SnapshotHeader>, BusError> {
        self.client.take(&mut self.events);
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
        self.client.put(
            self.client.keys.of_stream(Stream::Move),
            bytes_of(&[m]).to_vec(),
        )
    }
}

/// The launcher's fault injector over zenoh: control out; notes (when followed) and snapshots
/// in.
pub struct ZenohInjector {
    client: Client,
    follow_notes: bool,
    events: Vec<(Stream, Vec<u8>)>,
    notes: VecDeque<WorldNote>,
    snapshot: Option<Vec<u8>>,
}

impl ZenohInjector {
    pub fn open(domain: &Domain, follow_notes: bool) -> Result<ZenohInjector, BusError> {
        let mut client = Client::open(domain)?;
        let key = client.keys.of_stream(Stream::Snapshot);
        client.subscribe(Stream::Snapshot, key)?;
        if follow_notes {
            let key = client.keys.of_stream(Stream::Note);
            client.subscribe(Stream::Note, key)?;
        }
        Ok(ZenohInjector {
            client,
            follow_notes,
            events: Vec::new(),
            notes: VecDeque::new(),
            snapshot: None,
        })
    }

    fn pump(&mut self) {
        self.client.take(&mut self.events);
        for (stream, b) in std::mem::take(&mut self.events) {
            match stream {
                Stream::Snapshot => self.snapshot = Some(b),
                Stream::Note => self.notes.extend(read_one::<WorldNote>(&b)),
                _ => {}
            }
        }
    }
}

impl InjectorLink for ZenohInjector {
    fn control(&mut self, c: ControlMsg) -> Result<(), BusError> {
        self.client.put(
            self.client.keys.of_stream(Stream::Control),
            bytes_of(&[c]).to_vec(),
        )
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
