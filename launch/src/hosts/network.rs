//! A worker host's network faults on its own traffic: packet loss and partitions as nftables
//! rules in one table of this worker's own (loopback untouched), and added latency by a relay
//! the worker puts in front of its endpoint. It touches no rule, link or table it did not make.

use messages::relay::Relay;
use scenario::faults::NetFault;
use std::io::Write;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use tracing::{info, warn};

/// `tcp/HOST:PORT` → (HOST, PORT).
pub fn tcp_address(endpoint: &str) -> Option<(String, u16)> {
    let rest = endpoint.strip_prefix("tcp/")?;
    let (host, port) = rest.rsplit_once(':')?;
    let host = host.trim_start_matches('[').trim_end_matches(']');
    Some((host.to_string(), port.parse().ok()?))
}

/// Where a process on this host reaches an endpoint that listens on every address.
pub fn local_endpoint(endpoint: &str) -> String {
    match tcp_address(endpoint) {
        Some((h, p)) if h == "0.0.0.0" => format!("tcp/127.0.0.1:{p}"),
        Some((h, p)) if h == "::" => format!("tcp/[::1]:{p}"),
        _ => endpoint.to_string(),
    }
}

/// Runs `nft -f -` with `script` on standard input.
fn nft(script: &str) -> Result<(), String> {
    let mut child = Command::new("nft")
        .args(["-f", "-"])
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("nft cannot be run here ({e}): install nftables"))?;
    if let Some(mut stdin) = child.stdin.take() {
        stdin
            .write_all(script.as_bytes())
            .map_err(|e| format!("writing to nft: {e}"))?;
    }
    let out = child
        .wait_with_output()
        .map_err(|e| format!("waiting for nft: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "nft refused ({}): {}",
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

/// How long a fault's rules match without being renewed: the kernel stops applying them by
/// itself this long after the worker that made them is gone (nftables set timeouts).
pub const FAULT_LEASE: Duration = Duration::from_secs(5);
/// How often a live worker renews the lease of the faults in force.
pub const FAULT_LEASE_RENEW: Duration = Duration::from_secs(1);
/// How much of an endpoint's text names its table (a hash of the whole keeps names unique).
const TABLE_NAME_TEXT: usize = 40;

/// This worker's own nftables table: named after its endpoint (text and hash), so that two
/// workers never share one and a worker restarted on the endpoint finds its predecessor's.
pub fn table_name(endpoint: &str) -> String {
    let text: String = endpoint
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .take(TABLE_NAME_TEXT)
        .collect();
    let hash = scenario::results::stable_identity(&[endpoint.as_bytes()]);
    format!("robots_worker_{text}_{hash}")
}

/// The faults in force on this worker's traffic, and how to undo them. Rules match only the
/// worker's own TCP ports (its endpoint and its relay), never loopback, and only while the
/// ports' set elements live: each lasts `FAULT_LEASE` unless renewed.
pub struct HostNetwork {
    table: String,
    /// The worker's endpoint port; a relay's port joins it while there is one.
    port: Option<u16>,
    loss: Option<u32>,
    cut: bool,
    /// When each fault in force ends by itself.
    ends: Vec<(Instant, NetFault)>,
    relay: Option<Relay>,
    renewed: Instant,
}

impl HostNetwork {
    pub fn new(endpoint: &str) -> HostNetwork {
        HostNetwork {
            table: table_name(endpoint),
            port: tcp_address(endpoint).map(|(_, p)| p),
            loss: None,
            cut: false,
            ends: Vec::new(),
            relay: None,
            renewed: Instant::now(),
        }
    }

    /// Removes the table a dead worker of this endpoint left (its rules may still match).
    /// Quiet where nftables is missing: then no worker could have made one.
    pub fn remove_leftovers(&self) {
        match nft(&remove_table(&self.table)) {
            Ok(()) => info!(table = %self.table, "no network fault of an earlier worker is left"),
            Err(e) => tracing::debug!("nftables not usable here: {e}"),
        }
    }

    /// Whether these fault kinds can be applied here; the reason if not.
    pub fn probe(&self, kinds: &[String]) -> Result<(), String> {
        if kinds.iter().any(|k| k == "net-loss" || k == "partition") {
            if self.port.is_none() {
                return Err("net-loss and partition need a tcp/HOST:PORT endpoint".into());
            }
            // Creating and deleting the table is what the faults will need.
            nft(&remove_table(&self.table)).map_err(|e| {
                format!("net-loss and partition need nftables and CAP_NET_ADMIN: {e}")
            })?;
        }
        Ok(())
    }

    /// Puts a delaying relay in front of `endpoint` (a TCP endpoint of this worker), on a port
    /// of its own on the same address; the relay's endpoint.
    pub fn start_relay(&mut self, endpoint: &str) -> Result<String, String> {
        let (host, _) = tcp_address(endpoint)
            .ok_or_else(|| format!("net-delay needs a tcp/HOST:PORT endpoint, not {endpoint}"))?;
        let target = tcp_address(&local_endpoint(endpoint))
            .ok_or("the relay's target is not tcp/HOST:PORT")?;
        let relay = Relay::start(&host, target)?;
        let at = relay.endpoint.clone();
        self.relay = Some(relay);
        Ok(at)
    }

    /// Applies a fault for `lasts_ms` (0: until cleared); what was done.
    pub fn apply(&mut self, fault: NetFault, lasts_ms: u64) -> Result<String, String> {
        let effect = match fault {
            NetFault::Delay { ms, jitter_ms } => {
                let relay = self
                    .relay
                    .as_ref()
                    .ok_or("no relay was put in front of this worker")?;
                relay.set(ms, jitter_ms);
                format!("{ms} ms added each way (jitter up to {jitter_ms} ms) by the relay")
            }
            NetFault::Loss { percent } => {
                self.loss = Some(percent);
                self.write_rules()?;
                format!(
                    "{percent} % of this worker's packets dropped each way (nftables, ports {})",
                    self.ports_text()
                )
            }
            NetFault::Partition => {
                self.cut = true;
                self.write_rules()?;
                format!(
                    "every packet of this worker to or from other hosts dropped (nftables, ports {})",
                    self.ports_text()
                )
            }
        };
        if lasts_ms > 0 {
            self.ends
                .push((Instant::now() + Duration::from_millis(lasts_ms), fault));
        }
        info!(%effect, lasts_ms, "network fault applied");
        Ok(effect)
    }

    /// Undoes the faults whose time is up, and renews the lease of those in force.
    pub fn tick(&mut self) {
        let now = Instant::now();
        let (due, rest): (Vec<_>, Vec<_>) = std::mem::take(&mut self.ends)
            .into_iter()
            .partition(|(t, _)| *t <= now);
        self.ends = rest;
        for (_, f) in due {
            self.undo(f);
        }
        if self.has_rules() && self.renewed.elapsed() >= FAULT_LEASE_RENEW {
            self.renewed = now;
            let script = format!(
                "flush set inet {t} ports\nadd element inet {t} ports {{ {e} }}\n",
                t = self.table,
                e = self.elements()
            );
            if let Err(e) = nft(&script) {
                warn!("renewing the lease of this worker's network faults: {e}");
            }
        }
    }

    fn undo(&mut self, f: NetFault) {
        match f {
            NetFault::Delay { .. } => {
                if let Some(r) = &self.relay {
                    r.set(0, 0);
                }
            }
            NetFault::Loss { .. } => self.loss = None,
            NetFault::Partition => self.cut = false,
        }
        if let Err(e) = self.write_rules() {
            warn!("undoing a network fault: {e}");
        }
        info!(?f, "network fault ended");
    }

    fn has_rules(&self) -> bool {
        self.cut || self.loss.is_some()
    }

    /// The worker's own ports: its endpoint's, and its relay's.
    fn ports(&self) -> Vec<u16> {
        let relay = self
            .relay
            .as_ref()
            .and_then(|r| tcp_address(&r.endpoint).map(|(_, p)| p));
        self.port.into_iter().chain(relay).collect()
    }

    fn ports_text(&self) -> String {
        let p: Vec<String> = self.ports().iter().map(u16::to_string).collect();
        p.join(", ")
    }

    /// The ports' set elements, each for one lease.
    fn elements(&self) -> String {
        let lease = FAULT_LEASE.as_secs();
        let e: Vec<String> = self
            .ports()
            .iter()
            .map(|p| format!("{p} timeout {lease}s"))
            .collect();
        e.join(", ")
    }

    /// The table as the faults in force want it (none: no table).
    fn write_rules(&mut self) -> Result<(), String> {
        let mut s = remove_table(&self.table);
        let rule = if self.cut {
            Some("drop".to_string())
        } else {
            self.loss
                .map(|p| format!("numgen random mod 100 < {p} drop"))
        };
        if let Some(rule) = rule {
            s.push_str(&format!(
                "table inet {t} {{\n\
                 set ports {{ type inet_service; flags timeout; elements = {{ {e} }}; }}\n\
                 chain input {{ type filter hook input priority 0; policy accept; iifname \"lo\" accept; tcp dport @ports {rule}; }}\n\
                 chain output {{ type filter hook output priority 0; policy accept; oifname \"lo\" accept; tcp sport @ports {rule}; }}\n\
                 }}\n",
                t = self.table,
                e = self.elements()
            ));
        }
        self.renewed = Instant::now();
        nft(&s)
    }

    /// Undoes every fault and stops the relay (the end of a run).
    pub fn clear(&mut self) {
        let had_rules = self.has_rules();
        self.loss = None;
        self.cut = false;
        self.ends.clear();
        if had_rules {
            if let Err(e) = self.write_rules() {
                warn!("removing this worker's nftables table: {e}");
            }
        }
        self.relay = None;
    }
}

/// `add` then `delete` removes a table whether or not it exists, in one transaction.
fn remove_table(table: &str) -> String {
    format!("add table inet {table}\ndelete table inet {table}\n")
}

impl Drop for HostNetwork {
    fn drop(&mut self) {
        self.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_parse_and_wildcards_become_loopback() {
        assert_eq!(
            tcp_address("tcp/127.0.0.2:7447"),
            Some(("127.0.0.2".into(), 7447))
        );
        assert_eq!(tcp_address("unixsock-stream/x"), None);
        assert_eq!(local_endpoint("tcp/0.0.0.0:9"), "tcp/127.0.0.1:9");
        assert_eq!(local_endpoint("tcp/127.0.0.2:9"), "tcp/127.0.0.2:9");
    }

    #[test]
    fn table_names_are_unique_per_endpoint_even_past_the_text_kept() {
        let long = "tcp/worker-with-a-very-long-host-name.lab.example:7447";
        let other = "tcp/worker-with-a-very-long-host-name.lab.example:7448";
        assert_eq!(long[..TABLE_NAME_TEXT], other[..TABLE_NAME_TEXT]);
        assert_ne!(table_name(long), table_name(other));
        assert_ne!(table_name("tcp/[::1]:7"), table_name("tcp/___1__7"));
        assert_eq!(table_name(long), table_name(long));
        assert!(table_name(long).len() < 100);
    }

    #[test]
    fn the_rules_match_only_the_workers_ports_and_expire_by_themselves() {
        let mut n = HostNetwork::new("tcp/127.0.0.9:7447");
        n.cut = true;
        assert_eq!(n.ports(), [7447]);
        let lease = FAULT_LEASE.as_secs();
        assert_eq!(n.elements(), format!("7447 timeout {lease}s"));
        n.cut = false;
    }
}
