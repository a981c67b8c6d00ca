//! What a launcher says to a worker host and what the worker answers: the orders (a challenge,
//! start a run's agents, faults on them and on the host's network, figures, stop), each bound
//! to one worker, one fresh challenge and a counter that only grows; the answers, bound to
//! their order; and the worker's events. Every one travels sealed under the host key
//! (ChaCha20-Poly1305): unreadable and unforgeable without the secret. No zenoh, no process.

use chacha20poly1305::aead::{Aead, KeyInit, Payload};
use chacha20poly1305::{ChaCha20Poly1305, Nonce};
use messages::auth::Key;
use scenario::faults::NetFault;
use serde::de::DeserializeOwned;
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
    /// Before a run's first order: the worker answers a fresh single-use challenge, which the
    /// Probe must carry (a recorded Probe is refused: its challenge was used or never issued).
    Challenge,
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
            Order::Challenge => "challenge",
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
    /// Challenge: the challenge (hex) the run's Probe must carry.
    Challenge {
        challenge: String,
    },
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

/// An order as it travels: the run it belongs to, the worker it is for (its zenoh id), the
/// challenge that worker issued (the Probe's; empty otherwise), a counter that grows with every
/// order to this worker in the run (a copy is refused), and the order.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Envelope {
    pub run: String,
    pub worker: String,
    #[serde(default)]
    pub challenge: String,
    pub counter: u64,
    pub order: Order,
}

/// A worker's answer as it travels: bound to the order it answers (worker, run, counter).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct AnswerEnvelope {
    pub worker: String,
    pub run: String,
    pub counter: u64,
    pub answer: Answer,
}

/// A worker's event as it travels: its worker, and a number that grows with each event.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct EventEnvelope {
    pub worker: String,
    pub seq: u64,
    pub event: AgentEnded,
}

/// What each sealed box is, bound into its seal: a box of one kind never opens as another.
#[derive(Copy, Clone, Debug)]
pub enum Sealed {
    Order,
    Answer,
    Event,
}

impl Sealed {
    fn label(self) -> &'static [u8] {
        match self {
            Sealed::Order => b"robots host order v2",
            Sealed::Answer => b"robots host answer v2",
            Sealed::Event => b"robots host event v2",
        }
    }
}

/// The bytes on the wire: a random nonce and the AEAD box of the JSON, both hex.
#[derive(Serialize, Deserialize)]
struct Boxed {
    nonce: String,
    sealed: String,
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

fn unhex(s: &str) -> Option<Vec<u8>> {
    if !s.len().is_multiple_of(2) || !s.is_ascii() {
        return None;
    }
    (0..s.len() / 2)
        .map(|i| u8::from_str_radix(&s[2 * i..2 * i + 2], 16).ok())
        .collect()
}

fn cipher(host_key: &Key) -> ChaCha20Poly1305 {
    ChaCha20Poly1305::new((&host_key.host_seal().0).into())
}

/// Seals `value` under the host key as a box of `kind`.
pub fn seal<T: Serialize>(host_key: &Key, kind: Sealed, value: &T) -> Vec<u8> {
    let body = serde_json::to_vec(value).unwrap_or_default();
    let nonce: [u8; 12] = messages::auth::random_bytes();
    let sealed = cipher(host_key)
        .encrypt(
            Nonce::from_slice(&nonce),
            Payload {
                msg: &body,
                aad: kind.label(),
            },
        )
        .unwrap_or_default();
    serde_json::to_vec(&Boxed {
        nonce: hex(&nonce),
        sealed: hex(&sealed),
    })
    .unwrap_or_default()
}

/// Why a box was not opened.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum OpenError {
    #[error("not a message of this protocol")]
    Malformed,
    #[error("the message does not carry this worker's secret")]
    BadSecret,
}

/// The value in `bytes`, if they are a box of `kind` sealed under `host_key`.
pub fn open<T: DeserializeOwned>(
    host_key: &Key,
    kind: Sealed,
    bytes: &[u8],
) -> Result<T, OpenError> {
    let b: Boxed = serde_json::from_slice(bytes).map_err(|_| OpenError::Malformed)?;
    let nonce = unhex(&b.nonce)
        .filter(|n| n.len() == 12)
        .ok_or(OpenError::Malformed)?;
    let sealed = unhex(&b.sealed).ok_or(OpenError::Malformed)?;
    let body = cipher(host_key)
        .decrypt(
            Nonce::from_slice(&nonce),
            Payload {
                msg: &sealed,
                aad: kind.label(),
            },
        )
        .map_err(|_| OpenError::BadSecret)?;
    serde_json::from_slice(&body).map_err(|_| OpenError::Malformed)
}

/// A value's JSON bytes (a refusal sent in clear to a sender without the secret).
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
            worker: "a1b2".into(),
            challenge: String::new(),
            counter: 3,
            order: Order::Restart {
                slot: 5,
                key: "secret-slot-key-hex".into(),
            },
        }
    }

    #[test]
    fn a_sealed_order_opens_with_its_key_only_and_hides_what_it_carries() {
        let key = messages::auth::host_key(b"shared secret");
        let sealed = seal(&key, Sealed::Order, &envelope());
        assert_eq!(open(&key, Sealed::Order, &sealed), Ok(envelope()));
        let text = String::from_utf8_lossy(&sealed);
        assert!(
            !text.contains("secret-slot-key-hex") && !text.contains("12x34"),
            "{text}"
        );
        let other = messages::auth::host_key(b"another secret");
        assert_eq!(
            open::<Envelope>(&other, Sealed::Order, &sealed),
            Err(OpenError::BadSecret)
        );
        // A box of one kind never opens as another (an order is no answer).
        assert_eq!(
            open::<Envelope>(&key, Sealed::Answer, &sealed),
            Err(OpenError::BadSecret)
        );
        // Two seals of one order differ (a fresh nonce each).
        assert_ne!(sealed, seal(&key, Sealed::Order, &envelope()));
    }

    #[test]
    fn a_changed_box_does_not_open() {
        let key = messages::auth::host_key(b"s");
        let sealed = seal(&key, Sealed::Order, &envelope());
        let mut v: serde_json::Value = serde_json::from_slice(&sealed).unwrap();
        let mut hexed = v["sealed"].as_str().unwrap().to_string();
        let flipped = if hexed.starts_with('0') { "1" } else { "0" };
        hexed.replace_range(0..1, flipped);
        v["sealed"] = hexed.into();
        let changed = serde_json::to_vec(&v).unwrap();
        assert_eq!(
            open::<Envelope>(&key, Sealed::Order, &changed),
            Err(OpenError::BadSecret)
        );
    }

    proptest! {
        #[test]
        fn any_bytes_open_to_an_error_or_an_order_never_a_panic(
            bytes in proptest::collection::vec(any::<u8>(), 0..300)
        ) {
            let key = messages::auth::host_key(b"s");
            prop_assert!(open::<Envelope>(&key, Sealed::Order, &bytes).is_err());
        }
    }
}
