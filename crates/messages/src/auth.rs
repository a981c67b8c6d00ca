//! Authentication of a run's messages with a per-run key: HMAC-SHA256 tags (truncated to 128
//! bits) on control messages and landing orders (with strictly increasing counters, so that a
//! copy is refused), and on each agent's proof of its slot when the world binds it to a port.
//! It decides nothing; the receivers refuse what does not verify.
//!
//! Keys: the launcher draws a 32-byte run key and hands it to the world-server and the
//! scheduler through the environment (`RUN_KEY_ENV`); each agent gets only its own slot key
//! (`AGENT_KEY_ENV`), derived from the run key, its slot and its incarnation (restarts count up),
//! so that an agent cannot forge control messages or another slot's binding.

use crate::types::{ControlMsg, LandEntry, LandHeader};
use hmac::{Hmac, Mac};
use sha2::Sha256;

/// The environment variable that carries the run key to the world-server and the scheduler.
pub const RUN_KEY_ENV: &str = "ROBOTS_RUN_KEY";
/// The environment variable that carries an agent's slot key.
pub const AGENT_KEY_ENV: &str = "ROBOTS_AGENT_KEY";
/// Bytes of a key.
pub const KEY_BYTES: usize = 32;

type HmacSha256 = Hmac<Sha256>;

/// A 32-byte key (the run's, or one derived from it).
#[derive(Clone, PartialEq, Eq)]
pub struct Key(pub [u8; KEY_BYTES]);

impl std::fmt::Debug for Key {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // Never print a key.
        f.write_str("Key(..)")
    }
}

fn mac(key: &Key, parts: &[&[u8]]) -> [u8; 32] {
    // HMAC accepts keys of any length: `new_from_slice` cannot fail for 32 bytes.
    let mut m = match HmacSha256::new_from_slice(&key.0) {
        Ok(m) => m,
        Err(_) => return [0; 32],
    };
    for p in parts {
        m.update(p);
    }
    m.finalize().into_bytes().into()
}

fn tag16(full: [u8; 32]) -> [u8; 16] {
    let mut t = [0u8; 16];
    t.copy_from_slice(&full[..16]);
    t
}

/// Constant-time comparison of two tags.
fn same(a: &[u8; 16], b: &[u8; 16]) -> bool {
    a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

impl Key {
    /// A fresh random key (the launcher's, once per run).
    pub fn random() -> Key {
        let mut k = [0u8; KEY_BYTES];
        for chunk in k.chunks_mut(8) {
            let v: u64 = rand_u64();
            chunk.copy_from_slice(&v.to_le_bytes()[..chunk.len()]);
        }
        Key(k)
    }

    pub fn to_hex(&self) -> String {
        self.0.iter().map(|b| format!("{b:02x}")).collect()
    }

    pub fn from_hex(s: &str) -> Option<Key> {
        let s = s.trim();
        if s.len() != 2 * KEY_BYTES || !s.is_ascii() {
            return None;
        }
        let mut k = [0u8; KEY_BYTES];
        for (i, b) in k.iter_mut().enumerate() {
            *b = u8::from_str_radix(&s[2 * i..2 * i + 2], 16).ok()?;
        }
        Some(Key(k))
    }

    /// The key in the environment variable `var`, if there is a valid one.
    pub fn from_env(var: &str) -> Option<Key> {
        std::env::var(var).ok().and_then(|v| Key::from_hex(&v))
    }

    /// The key of control messages (launcher → world-server, scheduler).
    pub fn control(&self) -> Key {
        Key(mac(self, &[b"robots control"]))
    }

    /// The key of landing orders (scheduler → world-server).
    pub fn land(&self) -> Key {
        Key(mac(self, &[b"robots land"]))
    }

    /// The key of the run's zenoh messages (every role's, agents' included): a peer of the
    /// run's zenoh routers without it can publish nothing the run takes (`bus_tag`).
    pub fn bus(&self) -> Key {
        Key(mac(self, &[b"robots zenoh bus"]))
    }

    /// A host key's keys: one seals orders, answers and events (`Key::host_seal`).
    pub fn host_seal(&self) -> Key {
        Key(mac(self, &[b"robots host seal"]))
    }

    /// The key of the agent of `slot` in its `incarnation`-th process (0 at the start, one more
    /// at each restart).
    pub fn agent(&self, slot: u32, incarnation: u32) -> Key {
        Key(mac(
            self,
            &[
                b"robots agent",
                &slot.to_le_bytes(),
                &incarnation.to_le_bytes(),
            ],
        ))
    }
}

/// A random `u64` from the operating system's generator (`getrandom`), or failing that from the
/// clock and the pid (no key of a run is ever all zeros).
fn rand_u64() -> u64 {
    let mut v = [0u8; 8];
    // SAFETY: `getrandom` writes at most `v.len()` bytes into `v`.
    let n = unsafe { libc::getrandom(v.as_mut_ptr().cast(), v.len(), 0) };
    if n == 8 {
        return u64::from_le_bytes(v);
    }
    crate::monotonic_ns() ^ ((std::process::id() as u64) << 32)
}

/// The tag a zenoh message of the run carries after its bytes: over the key expression it is
/// published on (so that a message cannot be moved to another stream) and its bytes.
pub fn bus_tag(bus_key: &Key, key_expr: &str, payload: &[u8]) -> [u8; 16] {
    tag16(mac(
        bus_key,
        &[b"robots bus", key_expr.as_bytes(), &[0], payload],
    ))
}

pub fn verify_bus(bus_key: &Key, key_expr: &str, payload: &[u8], tag: &[u8; 16]) -> bool {
    same(&bus_tag(bus_key, key_expr, payload), tag)
}

/// A fresh random nonce of `N` bytes from the operating system (a worker's challenge, an
/// order's sealing nonce).
pub fn random_bytes<const N: usize>() -> [u8; N] {
    let mut out = [0u8; N];
    for chunk in out.chunks_mut(8) {
        let r = rand_u64().to_le_bytes();
        chunk.copy_from_slice(&r[..chunk.len()]);
    }
    out
}

/// An agent's proof of its slot, bound to the port it sends from (`binding` is the port's
/// identity where the world sees one, 0 where the connection itself is private).
pub fn binding_tag(agent_key: &Key, slot: u32, binding: u128) -> [u8; 16] {
    tag16(mac(
        agent_key,
        &[b"robots bind", &slot.to_le_bytes(), &binding.to_le_bytes()],
    ))
}

pub fn verify_binding(agent_key: &Key, slot: u32, binding: u128, tag: &[u8; 16]) -> bool {
    same(&binding_tag(agent_key, slot, binding), tag)
}

/// The key a worker host and its launchers share, from the secret they were both given (any
/// length; a file's contents or an environment variable's value).
pub fn host_key(secret: &[u8]) -> Key {
    use sha2::Digest;
    let mut h = Sha256::new();
    h.update(b"robots host secret");
    h.update(secret);
    Key(h.finalize().into())
}

/// The tag of a control message (its bytes with the tag zeroed).
pub fn control_tag(control_key: &Key, c: &ControlMsg) -> [u8; 16] {
    let mut c = *c;
    c.tag = [0; 16];
    tag16(mac(control_key, &[bytemuck::bytes_of(&c)]))
}

/// Signs a control message: sets its counter and tag.
pub fn sign_control(control_key: &Key, mut c: ControlMsg, counter: u64) -> ControlMsg {
    c.counter = counter;
    c.tag = control_tag(control_key, &c);
    c
}

/// The tag of a landing order (the header with the tag zeroed, then the entries).
pub fn land_tag(land_key: &Key, h: &LandHeader, entries: &[LandEntry]) -> [u8; 16] {
    let mut h = *h;
    h.tag = [0; 16];
    tag16(mac(
        land_key,
        &[bytemuck::bytes_of(&h), bytemuck::cast_slice(entries)],
    ))
}

/// Accepts signed messages whose tag verifies and whose counter is above every one seen.
#[derive(Clone, Debug)]
pub struct Verifier {
    key: Key,
    last: u64,
    pub refused: u64,
}

impl Verifier {
    /// `floor`: counters at or below it were seen before (a restarted receiver is told).
    pub fn new(key: Key, floor: u64) -> Verifier {
        Verifier {
            key,
            last: floor,
            refused: 0,
        }
    }

    pub fn control(&mut self, c: &ControlMsg) -> bool {
        let ok = c.counter > self.last && same(&control_tag(&self.key, c), &c.tag);
        self.count(ok, c.counter)
    }

    pub fn land(&mut self, h: &LandHeader, entries: &[LandEntry]) -> bool {
        let ok = h.counter > self.last && same(&land_tag(&self.key, h, entries), &h.tag);
        self.count(ok, h.counter)
    }

    fn count(&mut self, ok: bool, counter: u64) -> bool {
        if ok {
            self.last = counter;
        } else {
            self.refused += 1;
        }
        ok
    }

    /// The highest counter accepted so far.
    pub fn last(&self) -> u64 {
        self.last
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tags_verify_only_with_the_key_the_counter_and_the_bytes() {
        let run = Key::random();
        assert_ne!(run, Key::random());
        assert_eq!(Key::from_hex(&run.to_hex()), Some(run.clone()));
        assert!(Key::from_hex("zz").is_none());
        let c = sign_control(
            &run.control(),
            ControlMsg {
                kind: 2,
                slot: 3,
                ..Default::default()
            },
            7,
        );
        let mut v = Verifier::new(run.control(), 0);
        assert!(v.control(&c));
        assert!(
            !v.control(&c),
            "a copy is refused: its counter is not above 7"
        );
        let mut forged = c;
        forged.counter = 8;
        assert!(!v.control(&forged), "a new counter needs a new tag");
        let mut other = Verifier::new(Key::random().control(), 0);
        assert!(!other.control(&c), "another run's key");
        assert_eq!(v.refused, 2);
        // Landings: the entries are covered too.
        let entries = [LandEntry {
            slot: 1,
            flags: 0,
            seq: 4,
            note_seen_ns: 0,
        }];
        let mut h = LandHeader {
            counter: 1,
            ..Default::default()
        };
        h.tag = land_tag(&run.land(), &h, &entries);
        let mut lv = Verifier::new(run.land(), 0);
        let mut changed = entries;
        changed[0].slot = 2;
        assert!(!lv.land(&h, &changed));
        assert!(lv.land(&h, &entries));
        // A slot's binding proof names the slot, the port and the incarnation.
        let k = run.agent(3, 0);
        let t = binding_tag(&k, 3, 99);
        assert!(verify_binding(&run.agent(3, 0), 3, 99, &t));
        assert!(
            !verify_binding(&run.agent(3, 0), 3, 100, &t),
            "another port"
        );
        assert!(
            !verify_binding(&run.agent(3, 1), 3, 99, &t),
            "another incarnation"
        );
        assert!(!verify_binding(&run.agent(4, 0), 4, 99, &t), "another slot");
    }
}
