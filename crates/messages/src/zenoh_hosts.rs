//! The zenoh plumbing of runs across hosts: a worker host's router (it listens where it is
//! told and answers orders as queries), a launcher's client of one worker, the worker's events,
//! and the liveliness tokens by which each side sees whether the other is still there.
//! Payloads are opaque bytes here: what an order says, its signature and what it does belong
//! to the launcher (`launch::hosts`).

use crate::link::BusError;
use crate::zenoh_bus::{blocking, close, config, err};
use std::sync::mpsc::{channel, Receiver};
use std::time::Duration;
use zenoh::liveliness::LivelinessToken;
use zenoh::query::Query;
use zenoh::sample::SampleKind;
use zenoh::{Session, Wait};

/// A worker's keys: `robots/host/<zid>/order` (queryable), `robots/host/<zid>/events` (puts),
/// `robots/host/<zid>` (its liveliness token). A launcher's token: `robots/launcher/<run>`.
fn host_key(zid: &str, leaf: &str) -> String {
    if leaf.is_empty() {
        format!("robots/host/{zid}")
    } else {
        format!("robots/host/{zid}/{leaf}")
    }
}

fn launcher_token(run: &str) -> String {
    format!("robots/launcher/{run}")
}

fn closed() -> BusError {
    BusError {
        what: "zenoh session".into(),
        detail: "closed".into(),
    }
}

/// An order that arrived at a worker: its bytes, and the query to answer.
pub struct Order {
    pub body: Vec<u8>,
    query: Query,
}

/// A worker host's side: a zenoh router listening on the worker's endpoint.
pub struct HostServer {
    /// `None` only while being dropped.
    session: Option<Session>,
    zid: String,
    orders: Receiver<Query>,
    launcher_events: Receiver<(String, bool)>,
    /// The declarations, undeclared (off any runtime) before the session closes.
    declared: Option<(
        zenoh::query::Queryable<()>,
        zenoh::pubsub::Subscriber<()>,
        LivelinessToken,
    )>,
}

impl HostServer {
    /// Listens on `endpoint` (a router: the launcher's router and this host's agents connect
    /// to it), with no scouting of any kind.
    pub fn listen(endpoint: &str) -> Result<HostServer, BusError> {
        let cfg = config("router", &[endpoint.to_string()], &[])?;
        let session = blocking(|| zenoh::open(cfg).wait()).map_err(err("zenoh worker router"))?;
        let zid = session.zid().to_string();
        let (order_tx, orders) = channel();
        let queryable = blocking(|| {
            session
                .declare_queryable(host_key(&zid, "order"))
                .callback(move |q| {
                    let _ = order_tx.send(q);
                })
                .wait()
        })
        .map_err(err("zenoh queryable"))?;
        let (launcher_tx, launcher_events) = channel();
        let launchers = blocking(|| {
            session
                .liveliness()
                .declare_subscriber("robots/launcher/*")
                .callback(move |s| {
                    let run = s.key_expr().as_str().rsplit('/').next().unwrap_or("");
                    let _ = launcher_tx.send((run.to_string(), s.kind() == SampleKind::Put));
                })
                .wait()
        })
        .map_err(err("zenoh liveliness subscriber"))?;
        let token = blocking(|| {
            session
                .liveliness()
                .declare_token(host_key(&zid, ""))
                .wait()
        })
        .map_err(err("zenoh liveliness token"))?;
        Ok(HostServer {
            session: Some(session),
            zid,
            orders,
            launcher_events,
            declared: Some((queryable, launchers, token)),
        })
    }

    /// The worker's zenoh id, which names its keys.
    pub fn id(&self) -> &str {
        &self.zid
    }

    /// The next order, waiting up to `timeout`.
    pub fn next_order(&self, timeout: Duration) -> Option<Order> {
        let query = self.orders.recv_timeout(timeout).ok()?;
        let body = query
            .payload()
            .map(|p| p.to_bytes().into_owned())
            .unwrap_or_default();
        Some(Order { body, query })
    }

    pub fn answer(&self, order: Order, bytes: Vec<u8>) -> Result<(), BusError> {
        let key = order.query.key_expr().clone();
        blocking(|| order.query.reply(key, bytes).wait()).map_err(err("zenoh reply"))
    }

    /// Tells the launchers something that happened (an agent ended).
    pub fn publish_event(&self, bytes: Vec<u8>) -> Result<(), BusError> {
        let session = self.session.as_ref().ok_or_else(closed)?;
        let key = host_key(&self.zid, "events");
        blocking(|| session.put(key, bytes).wait()).map_err(err("zenoh put"))
    }

    /// The runs whose launcher's token went away since the last call.
    pub fn launchers_gone(&self) -> Vec<String> {
        self.launcher_events
            .try_iter()
            .filter(|(_, alive)| !alive)
            .map(|(run, _)| run)
            .collect()
    }
}

impl Drop for HostServer {
    fn drop(&mut self) {
        close(self.declared.take(), self.session.take());
    }
}

/// The answer to an order: the first reply the caller found genuine, or, when none was, the
/// replies that did not verify (at most `MAX_UNVERIFIED_REPLIES`), for the caller to report.
pub enum Reply {
    Genuine(Vec<u8>),
    Unverified(Vec<Vec<u8>>),
}

/// The most replies that do not verify an order keeps.
pub const MAX_UNVERIFIED_REPLIES: usize = 8;

/// How long a launcher waits for a worker's router when it connects.
pub const HOST_CONNECT_TIMEOUT: Duration = Duration::from_secs(5);

/// A launcher's client of one worker host: a session connected to that worker's endpoint
/// only, so that its orders reach that worker whatever else the routers are joined to.
pub struct HostClient {
    /// `None` only while being dropped.
    session: Option<Session>,
    zid: String,
    events: Receiver<Vec<u8>>,
    presence: Receiver<bool>,
    alive: bool,
    /// The declarations, undeclared (off any runtime) before the session closes.
    declared: Option<(
        zenoh::pubsub::Subscriber<()>,
        zenoh::pubsub::Subscriber<()>,
        LivelinessToken,
    )>,
}

impl HostClient {
    /// Connects to the worker at `endpoint` and announces run `run` (the worker stops the
    /// run's agents when this client's token goes away).
    pub fn connect(endpoint: &str, run: &str) -> Result<HostClient, BusError> {
        let mut cfg = config("client", &[], &[endpoint.to_string()])?;
        let timeout = HOST_CONNECT_TIMEOUT.as_millis().to_string();
        cfg.insert_json5("connect/timeout_ms", &timeout)
            .map_err(err("zenoh configuration"))?;
        let session = blocking(|| zenoh::open(cfg).wait())
            .map_err(err(&format!("connecting to the worker at {endpoint}")))?;
        let zid = blocking(|| session.info().routers_zid().wait().next())
            .map(|z| z.to_string())
            .ok_or_else(|| BusError {
                what: format!("the worker at {endpoint}"),
                detail: "no zenoh router answered there".into(),
            })?;
        let (tx, events) = channel();
        let subscriber = blocking(|| {
            session
                .declare_subscriber(host_key(&zid, "events"))
                .callback(move |s| {
                    let _ = tx.send(s.payload().to_bytes().into_owned());
                })
                .wait()
        })
        .map_err(err("zenoh subscriber"))?;
        let (ptx, presence) = channel();
        let presence_sub = blocking(|| {
            session
                .liveliness()
                .declare_subscriber(host_key(&zid, ""))
                .history(true)
                .callback(move |s| {
                    let _ = ptx.send(s.kind() == SampleKind::Put);
                })
                .wait()
        })
        .map_err(err("zenoh liveliness subscriber"))?;
        let token = blocking(|| {
            session
                .liveliness()
                .declare_token(launcher_token(run))
                .wait()
        })
        .map_err(err("zenoh liveliness token"))?;
        Ok(HostClient {
            session: Some(session),
            zid,
            events,
            presence,
            alive: true,
            declared: Some((subscriber, presence_sub, token)),
        })
    }

    pub fn id(&self) -> &str {
        &self.zid
    }

    /// Sends an order and waits up to `timeout` for the worker's answer: the first reply that
    /// `genuine` accepts (any peer of the worker's router may reply; a forged reply is passed
    /// over, never taken for the answer).
    pub fn order(
        &self,
        body: Vec<u8>,
        timeout: Duration,
        genuine: impl Fn(&[u8]) -> bool + Send + Sync,
    ) -> Result<Reply, BusError> {
        let session = self.session.as_ref().ok_or_else(closed)?;
        let key = host_key(&self.zid, "order");
        let who = format!("worker {}", self.zid);
        let no_answer = || BusError {
            what: who.clone(),
            detail: format!("no answer to an order within {timeout:?}"),
        };
        blocking(|| {
            // Every queryable on the key gets the order, and every reply comes back (none is
            // consolidated away): a peer that declares a queryable of its own cannot take the
            // worker's place, only add replies that do not verify.
            let replies = session
                .get(key)
                .payload(body)
                .target(zenoh::query::QueryTarget::All)
                .consolidation(zenoh::query::ConsolidationMode::None)
                .timeout(timeout)
                .wait()
                .map_err(err("zenoh query"))?;
            let mut unverified = Vec::new();
            while let Ok(reply) = replies.recv() {
                let bytes = match reply.into_result() {
                    Ok(sample) => sample.payload().to_bytes().into_owned(),
                    Err(e) => e.payload().to_bytes().into_owned(),
                };
                if genuine(&bytes) {
                    return Ok(Reply::Genuine(bytes));
                }
                if unverified.len() < MAX_UNVERIFIED_REPLIES {
                    unverified.push(bytes);
                }
            }
            if unverified.is_empty() {
                return Err(no_answer());
            }
            Ok(Reply::Unverified(unverified))
        })
    }

    /// The worker's next event, if one is waiting.
    pub fn next_event(&self) -> Option<Vec<u8>> {
        self.events.try_recv().ok()
    }

    /// Whether the worker's liveliness token is still seen (false once it went away: the
    /// worker ended, or the link to it was lost for longer than zenoh's lease).
    pub fn alive(&mut self) -> bool {
        for p in self.presence.try_iter() {
            self.alive = p;
        }
        self.alive
    }
}

impl Drop for HostClient {
    fn drop(&mut self) {
        close(self.declared.take(), self.session.take());
    }
}
