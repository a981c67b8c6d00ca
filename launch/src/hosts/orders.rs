//! What a launcher says to a worker host and what the worker answers: the orders (start a run's
//! agents, faults on them and on the host's network, figures, stop), each signed with the
//! host key and a counter that only grows, and the worker's events. No zenoh and no process.

use messages::auth::{order_tag, verify_order, Key};
use scenario::faults::NetFault;
use serde::{Deserialize, Serialize};

/// One agent the worker starts: its slot, private input, slot key (hex) and, for an agent of
/// the researcher's own, its command.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct AgentOrder {
    pub slot: u32,
    pub input: u32,
    pub key: String,
    #[serde(default)]
    pub command: Option<Vec<String>>,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub enum Order {
    /// The run's first order: the worker is the run's if it can carry out these network
    /// faults (a relay is put in front of its endpoint for net-delay).
    Probe {
        network_faults: Vec<String>,
    },
    /// Start these agents of the run; `setup` is the agents' setup (JSON).
    Start {
        setup: String,
        agents: Vec<AgentOrder>,
        nice: i32,
    },
    Kill {
        slot: u32,
    },
    Restart {
        slot: u32,
        key: String,
    },
    Pause {
        slot: u32,
    },
    Resume {
        slot: u32,
    },
    Network {
        fault: NetFault,
        lasts_ms: u64,
    },
    Figures,
    Stop,
}

impl Order {
    pub fn name(&self) -> &'static str {
        match self {
            Order::Probe { .. } => "probe",
            Order::Start { .. } => "start",
            Order::Kill { .. } => "kill",
            Order::Restart { .. } => "restart",
            Order::Pause { .. } => "pause",
            Order::Resume { .. } => "resume",
            Order::Network { .. } => "network",
            Order::Figures => "figures",
            Order::Stop => "stop",
        }
    }
}

/// What a worker's agents used, for the report's per-host section.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct HostFigures {
    /// (slot, pid) of every agent it started (restarts included).
    pub agent_pids: Vec<(u32, u32)>,
    /// CPU of the agents it has waited for (all of them after `Stop`).
    pub cpu_ms_agents: f64,
    pub agent_rss_kib_median: u64,
    /// Network faults it applied, in words.
    pub network: Vec<String>,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub enum Answer {
    /// Probe: where the launcher's router connects for the run's traffic, when not the
    /// worker's endpoint (its relay).
    Claimed {
        connect: Option<String>,
    },
    /// Start: (slot, pid) of each agent.
    Started {
        pids: Vec<(u32, u32)>,
    },
    Pid(u32),
    Done(String),
    Figures(HostFigures),
    Refused(String),
}

/// Something that happened on a worker: an agent of the run ended by itself.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct AgentEnded {
    pub run: String,
    pub slot: u32,
    pub status: String,
}

/// An order as it travels: the run it belongs to, a counter that grows with every order to
/// this worker in the run (a copy is refused), and the order.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Envelope {
    pub run: String,
    pub counter: u64,
    pub order: Order,
}

/// The bytes on the wire: the envelope's JSON and its tag under the host key.
#[derive(Serialize, Deserialize)]
struct Signed {
    body: String,
    tag: String,
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

fn unhex16(s: &str) -> Option<[u8; 16]> {
    if s.len() != 32 || !s.is_ascii() {
        return None;
    }
    let mut t = [0u8; 16];
    for (i, b) in t.iter_mut().enumerate() {
        *b = u8::from_str_radix(&s[2 * i..2 * i + 2], 16).ok()?;
    }
    Some(t)
}

pub fn seal(key: &Key, e: &Envelope) -> Vec<u8> {
    let body = serde_json::to_string(e).unwrap_or_default();
    let tag = hex(&order_tag(key, body.as_bytes()));
    serde_json::to_vec(&Signed { body, tag }).unwrap_or_default()
}

/// Why an order was not opened.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum OpenError {
    #[error("not an order of this protocol")]
    Malformed,
    #[error("the order does not carry this worker's secret")]
    BadSecret,
}

/// The envelope, if `bytes` are a well-formed order signed with `key`.
pub fn open(key: &Key, bytes: &[u8]) -> Result<Envelope, OpenError> {
    let s: Signed = serde_json::from_slice(bytes).map_err(|_| OpenError::Malformed)?;
    let tag = unhex16(&s.tag).ok_or(OpenError::Malformed)?;
    if !verify_order(key, s.body.as_bytes(), &tag) {
        return Err(OpenError::BadSecret);
    }
    serde_json::from_str(&s.body).map_err(|_| OpenError::Malformed)
}

pub fn encode<T: Serialize>(v: &T) -> Vec<u8> {
    serde_json::to_vec(v).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn envelope() -> Envelope {
        Envelope {
            run: "12x34".into(),
            counter: 3,
            order: Order::Kill { slot: 5 },
        }
    }

    #[test]
    fn a_sealed_order_opens_with_its_key_only() {
        let key = messages::auth::host_key(b"shared secret");
        let sealed = seal(&key, &envelope());
        assert_eq!(open(&key, &sealed), Ok(envelope()));
        let other = messages::auth::host_key(b"another secret");
        assert_eq!(open(&other, &sealed), Err(OpenError::BadSecret));
    }

    #[test]
    fn a_changed_body_does_not_verify() {
        let key = messages::auth::host_key(b"s");
        let sealed = String::from_utf8(seal(&key, &envelope())).unwrap();
        let changed = sealed.replace("\\\"slot\\\":5", "\\\"slot\\\":6");
        assert_ne!(changed, sealed);
        assert_eq!(open(&key, changed.as_bytes()), Err(OpenError::BadSecret));
    }

    proptest! {
        #[test]
        fn any_bytes_open_to_an_error_or_an_order_never_a_panic(
            bytes in proptest::collection::vec(any::<u8>(), 0..300)
        ) {
            let key = messages::auth::host_key(b"s");
            prop_assert!(open(&key, &bytes).is_err());
        }
    }
}
