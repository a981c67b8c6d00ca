//! The launcher's side of its worker hosts: claims each worker for the run, starts its share of
//! the agents, carries the injector's faults to the worker that runs the robot (or to the host
//! a network fault names), follows the workers' events and liveliness, and collects each host's
//! figures at the end. It decides no fault and no outcome.

use crate::hosts::orders::{
    open, seal, AgentOrder, Answer, AnswerEnvelope, Envelope, EventEnvelope, HostFigures, Order,
    Sealed,
};
use crate::hosts::HostsPlan;
use anyhow::{bail, Context};
use messages::auth::Key;
use messages::zenoh_hosts::{HostClient, Reply};
use scenario::faults::{FaultSpec, NetFault};
use serde::Serialize;
use std::collections::HashMap;
use std::time::Duration;
use tracing::{info, warn};

/// How long an order may take to be answered (starting a worker's agents: `START_TIMEOUT`).
pub const ORDER_TIMEOUT: Duration = Duration::from_secs(5);
pub const START_TIMEOUT: Duration = Duration::from_secs(60);

/// One worker host as the report shows it.
#[derive(Clone, Debug, Default, Serialize)]
pub struct HostReport {
    pub endpoint: String,
    /// The worker's zenoh id.
    pub worker: String,
    pub robots: usize,
    #[serde(flatten)]
    pub figures: HostFigures,
    /// Why the run lost this worker, if it did.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lost: Option<String>,
}

/// A worker refused an order: the hosts file's secret, a busy worker, a fault it cannot apply.
#[derive(Debug, thiserror::Error)]
#[error("the worker at {endpoint} refused {order}: {why}")]
pub struct Refused {
    pub endpoint: String,
    pub order: &'static str,
    pub why: String,
}

struct RemoteHost {
    endpoint: String,
    client: HostClient,
    counter: u64,
    /// The challenge the worker issued, carried by the Probe.
    challenge: String,
    /// The number of the worker's last event taken (a later one must carry a larger one).
    event_seq: u64,
    slots: Vec<u32>,
    /// Where the launcher's router connects for this host (its relay, or its endpoint).
    connect: String,
    lost: Option<String>,
    figures: HostFigures,
}

/// The run's workers.
pub struct Workers {
    run: String,
    key: Key,
    hosts: Vec<RemoteHost>,
    /// Which host runs each slot.
    host_of: Vec<usize>,
    /// Agents that ended by themselves (or with their host), with how.
    ended: HashMap<u32, String>,
    /// Agents the launcher killed, whose end is not news.
    killed: std::collections::HashSet<u32>,
    /// The workers were told to stop (their figures are in).
    stopped: bool,
}

impl Workers {
    /// Connects to every worker of `plan` and claims it for run `run`, with the network faults
    /// it will be asked for (a worker that cannot apply one refuses, with the reason).
    pub fn claim(plan: &HostsPlan, run: &str, faults: &[FaultSpec]) -> anyhow::Result<Workers> {
        let key = messages::auth::host_key(&plan.secret);
        let mut host_of = Vec::new();
        let mut workers = Workers {
            run: run.to_string(),
            key,
            hosts: Vec::new(),
            host_of: Vec::new(),
            ended: HashMap::new(),
            killed: Default::default(),
            stopped: false,
        };
        for (h, w) in plan.workers.iter().enumerate() {
            let client = HostClient::connect(&w.endpoint, run)?;
            workers.hosts.push(RemoteHost {
                endpoint: w.endpoint.clone(),
                client,
                counter: 0,
                challenge: String::new(),
                event_seq: 0,
                slots: w.slots.clone(),
                connect: w.endpoint.clone(),
                lost: None,
                figures: HostFigures::default(),
            });
            for &s in &w.slots {
                if host_of.len() <= s as usize {
                    host_of.resize(s as usize + 1, 0);
                }
                host_of[s as usize] = h;
            }
            let network_faults: Vec<String> = faults
                .iter()
                .filter(|f| f.kind.is_network() && f.host as usize == h)
                .map(|f| f.kind.name().to_string())
                .collect();
            match workers.order(h, Order::Challenge, ORDER_TIMEOUT)? {
                Answer::Challenge { challenge } => workers.hosts[h].challenge = challenge,
                other => bail!(
                    "the worker at {} answered {other:?} to a challenge",
                    w.endpoint
                ),
            }
            match workers.order(h, Order::Probe { network_faults }, ORDER_TIMEOUT)? {
                Answer::Claimed { connect } => {
                    if let Some(c) = connect {
                        workers.hosts[h].connect = c;
                    }
                }
                other => bail!(
                    "the worker at {} answered {other:?} to its claim",
                    w.endpoint
                ),
            }
            info!(endpoint = %w.endpoint, worker = workers.hosts[h].client.id(), "worker claimed");
        }
        workers.host_of = host_of;
        Ok(workers)
    }

    /// Where the launcher's router connects: each host's endpoint (or relay).
    pub fn router_peers(&self) -> Vec<String> {
        self.hosts.iter().map(|h| h.connect.clone()).collect()
    }

    pub fn host_count(&self) -> usize {
        self.hosts.len()
    }

    /// Sends an order to host `h`, bound to that worker (and, for the Probe, to its challenge),
    /// and takes the first reply that opens under the host key as this order's answer.
    fn order(&mut self, h: usize, order: Order, timeout: Duration) -> anyhow::Result<Answer> {
        let host = &mut self.hosts[h];
        host.counter += 1;
        let name = order.name();
        let challenge = match order {
            Order::Probe { .. } => std::mem::take(&mut host.challenge),
            _ => String::new(),
        };
        let worker = host.client.id().to_string();
        let envelope = Envelope {
            run: self.run.clone(),
            worker: worker.clone(),
            challenge,
            counter: host.counter,
            order,
        };
        let (key, run, counter) = (&self.key, self.run.as_str(), host.counter);
        let answer_of = |bytes: &[u8]| {
            open::<AnswerEnvelope>(key, Sealed::Answer, bytes)
                .ok()
                .filter(|a| a.worker == worker && a.run == run && a.counter == counter)
        };
        let reply = host
            .client
            .order(seal(key, Sealed::Order, &envelope), timeout, |b| {
                answer_of(b).is_some()
            })
            .with_context(|| format!("order {name} to the worker at {}", host.endpoint))?;
        let answer = match reply {
            Reply::Genuine(bytes) => answer_of(&bytes).map(|a| a.answer),
            Reply::Unverified(replies) => {
                // A worker that cannot open an order (another secret) says so in clear: a
                // refusal taken as such, never as an answer.
                let why = replies
                    .iter()
                    .find_map(|b| match serde_json::from_slice::<Answer>(b) {
                        Ok(Answer::Refused(why)) => Some(why),
                        _ => None,
                    })
                    .unwrap_or_else(|| {
                        format!(
                            "{} replies, none sealed under the host secret",
                            replies.len()
                        )
                    });
                return Err(Refused {
                    endpoint: host.endpoint.clone(),
                    order: name,
                    why: format!("{why} (an unauthenticated reply)"),
                }
                .into());
            }
        };
        match answer {
            Some(Answer::Refused(why)) => Err(Refused {
                endpoint: host.endpoint.clone(),
                order: name,
                why,
            }
            .into()),
            Some(a) => Ok(a),
            None => bail!("the worker at {} answered garbage", host.endpoint),
        }
    }

    /// Starts every worker's agents; the pid of each slot.
    pub fn start(
        &mut self,
        setup_json: &str,
        agents: impl Fn(u32) -> AgentOrder,
        nice: i32,
    ) -> anyhow::Result<Vec<u32>> {
        let mut pids = vec![0; self.host_of.len()];
        for h in 0..self.hosts.len() {
            let orders = self.hosts[h].slots.iter().map(|&s| agents(s)).collect();
            let order = Order::Start {
                setup: setup_json.to_string(),
                agents: orders,
                nice,
            };
            match self.order(h, order, START_TIMEOUT)? {
                Answer::Started { pids: p } => {
                    for (slot, pid) in p {
                        if let Some(x) = pids.get_mut(slot as usize) {
                            *x = pid;
                        }
                    }
                }
                other => bail!(
                    "the worker at {} answered {other:?} to start",
                    self.hosts[h].endpoint
                ),
            }
        }
        Ok(pids)
    }

    fn host(&self, slot: u32) -> usize {
        self.host_of.get(slot as usize).copied().unwrap_or(0)
    }

    /// SIGKILL to a slot's agent on its worker; the pid it had (0 if the worker did not answer).
    pub fn kill(&mut self, slot: u32) -> u32 {
        self.killed.insert(slot);
        match self.order(self.host(slot), Order::Kill { slot }, ORDER_TIMEOUT) {
            Ok(Answer::Pid(p)) => p,
            Ok(_) => 0,
            Err(e) => {
                warn!("{e:#}");
                0
            }
        }
    }

    pub fn restart(&mut self, slot: u32, key: &Key) -> anyhow::Result<u32> {
        let order = Order::Restart {
            slot,
            key: key.to_hex(),
        };
        match self.order(self.host(slot), order, START_TIMEOUT)? {
            Answer::Pid(p) => {
                self.killed.remove(&slot);
                self.ended.remove(&slot);
                Ok(p)
            }
            other => bail!("the worker answered {other:?} to a restart"),
        }
    }

    /// SIGSTOP (`pause`) or SIGCONT to a slot's agent.
    pub fn pause(&mut self, slot: u32, pause: bool) {
        let order = if pause {
            Order::Pause { slot }
        } else {
            Order::Resume { slot }
        };
        if let Err(e) = self.order(self.host(slot), order, ORDER_TIMEOUT) {
            warn!("{e:#}");
        }
    }

    pub fn network(&mut self, host: u32, fault: NetFault, lasts_ms: u64) -> anyhow::Result<String> {
        let h = host as usize;
        if h >= self.hosts.len() {
            bail!(
                "host {host}: the hosts file names {} workers",
                self.hosts.len()
            );
        }
        match self.order(h, Order::Network { fault, lasts_ms }, ORDER_TIMEOUT)? {
            Answer::Done(effect) => Ok(format!(
                "{} on the worker at {}",
                effect, self.hosts[h].endpoint
            )),
            other => bail!("the worker answered {other:?} to a network fault"),
        }
    }

    /// Takes in the workers' events and sees whether each is still there; whether an agent
    /// ended since the last call.
    pub fn poll(&mut self) -> bool {
        let mut news = false;
        for h in 0..self.hosts.len() {
            while let Some(bytes) = self.hosts[h].client.next_event() {
                let host = &mut self.hosts[h];
                // Only the worker's own events count, each once: sealed under the host key,
                // naming this worker and this run, numbered above the last one taken.
                let Ok(sealed) = open::<EventEnvelope>(&self.key, Sealed::Event, &bytes) else {
                    warn!(endpoint = %host.endpoint, "an event that does not verify was ignored");
                    continue;
                };
                if sealed.worker != host.client.id() || sealed.seq <= host.event_seq {
                    warn!(endpoint = %host.endpoint, "a copied event was ignored");
                    continue;
                }
                host.event_seq = sealed.seq;
                let e = sealed.event;
                if e.run == self.run && !self.killed.contains(&e.slot) {
                    self.ended.insert(e.slot, e.status);
                    news = true;
                }
            }
            let host = &mut self.hosts[h];
            if host.lost.is_none() && !host.client.alive() {
                let why = format!(
                    "the worker at {} was lost: its liveliness token went away (it ended, or \
                     the link to it was down for longer than zenoh's lease)",
                    host.endpoint
                );
                warn!("{why}");
                for &s in &host.slots {
                    self.ended.entry(s).or_insert_with(|| why.clone());
                }
                host.lost = Some(why);
                news = true;
            }
        }
        news
    }

    /// How the agent of `slot` ended, if it did by itself (or with its worker).
    pub fn ended(&self, slot: u32) -> Option<String> {
        self.ended.get(&slot).cloned()
    }

    /// Stops every worker's agents and collects each host's figures.
    pub fn stop(&mut self) -> Vec<HostReport> {
        if std::mem::replace(&mut self.stopped, true) {
            return self.reports();
        }
        for h in 0..self.hosts.len() {
            if self.hosts[h].lost.is_some() {
                continue;
            }
            match self.order(h, Order::Stop, ORDER_TIMEOUT) {
                Ok(Answer::Figures(f)) => self.hosts[h].figures = f,
                Ok(_) => {}
                Err(e) => warn!("{e:#}"),
            }
        }
        self.reports()
    }

    pub fn reports(&self) -> Vec<HostReport> {
        self.hosts
            .iter()
            .map(|h| HostReport {
                endpoint: h.endpoint.clone(),
                worker: h.client.id().to_string(),
                robots: h.slots.len(),
                figures: h.figures.clone(),
                lost: h.lost.clone(),
            })
            .collect()
    }
}
