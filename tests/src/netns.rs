//! Test networks made of network namespaces: each host a namespace joined by a veth pair to a
//! bridge in a switch namespace of its own, with addresses that exist only inside them, so no
//! test traffic can leave. Everything made is removed when the network is dropped.

use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};

/// The hosts' subnet: host `h` is `10.77.0.(h + 1)/24`, inside the test's namespaces only.
pub const SUBNET: &str = "10.77.0";

static NEXT: AtomicU32 = AtomicU32::new(0);

fn ip(args: &[&str]) -> Result<(), String> {
    let out = Command::new("ip")
        .args(args)
        .output()
        .map_err(|e| format!("ip {}: {e}", args.join(" ")))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "ip {}: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

pub struct TestNet {
    /// Each host's namespace.
    pub hosts: Vec<String>,
    switch: String,
    /// Every namespace this network made (removed in reverse on drop).
    made: Vec<String>,
}

impl TestNet {
    /// `hosts` namespaces on one bridge, or `None` where this machine does not let us make
    /// them (a developer's machine without the privilege, said on standard error). In CI
    /// (`CI=true`) that is a failure, never a skip.
    pub fn new(hosts: usize) -> Option<TestNet> {
        match TestNet::make(hosts) {
            Ok(net) => Some(net),
            Err(e) => {
                assert!(!crate::in_ci(), "cannot make the test network in CI: {e}");
                eprintln!("SKIPPED: cannot make network namespaces here ({e}); run as root");
                None
            }
        }
    }

    fn make(hosts: usize) -> Result<TestNet, String> {
        let tag = format!(
            "rbt{}n{}",
            std::process::id(),
            NEXT.fetch_add(1, Ordering::Relaxed)
        );
        let mut net = TestNet {
            hosts: Vec::new(),
            switch: format!("{tag}s"),
            made: Vec::new(),
        };
        ip(&["netns", "add", &net.switch])?;
        net.made.push(net.switch.clone());
        let s = net.switch.clone();
        ip(&["-n", &s, "link", "add", "br0", "type", "bridge"])?;
        ip(&["-n", &s, "link", "set", "br0", "up"])?;
        for h in 0..hosts {
            let ns = format!("{tag}h{h}");
            ip(&["netns", "add", &ns])?;
            net.made.push(ns.clone());
            let port = format!("p{h}");
            ip(&[
                "link", "add", "eth0", "netns", &ns, "type", "veth", "peer", "name", &port,
                "netns", &s,
            ])?;
            ip(&["-n", &s, "link", "set", &port, "master", "br0"])?;
            ip(&["-n", &s, "link", "set", &port, "up"])?;
            let addr = format!("{}/24", net.address(h));
            ip(&["-n", &ns, "addr", "add", &addr, "dev", "eth0"])?;
            ip(&["-n", &ns, "link", "set", "eth0", "up"])?;
            ip(&["-n", &ns, "link", "set", "lo", "up"])?;
            net.hosts.push(ns);
        }
        Ok(net)
    }

    /// Host `h`'s address.
    pub fn address(&self, h: usize) -> String {
        format!("{SUBNET}.{}", h + 1)
    }

    /// A command run inside host `h`'s namespace.
    pub fn command(&self, h: usize, program: &std::path::Path) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", &self.hosts[h]]).arg(program);
        c
    }

    /// Whether every namespace this network made is gone.
    pub fn names(&self) -> Vec<String> {
        self.made.clone()
    }
}

/// The namespaces that exist now (`ip netns list`).
pub fn namespaces() -> Vec<String> {
    let out = Command::new("ip").args(["netns", "list"]).output();
    let text = out.map(|o| String::from_utf8_lossy(&o.stdout).into_owned());
    text.unwrap_or_default()
        .lines()
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .collect()
}

impl Drop for TestNet {
    fn drop(&mut self) {
        // Deleting a namespace deletes the veth ends inside it, and with them their peers.
        for ns in self.made.iter().rev() {
            let _ = ip(&["netns", "del", ns]);
        }
    }
}

/// A `launch worker` inside a host of a test network; killed when dropped.
pub struct WorkerProc {
    pub child: Child,
    pub endpoint: String,
    log: std::path::PathBuf,
}

impl WorkerProc {
    /// Starts a worker in host `h` on port `port` with the secret in `secret_file`, and waits
    /// until it listens.
    pub fn start(net: &TestNet, h: usize, port: u16, secret_file: &std::path::Path) -> WorkerProc {
        let endpoint = format!("tcp/{}:{port}", net.address(h));
        let log = std::env::temp_dir().join(format!(
            "worker-{}-{}-{h}.log",
            std::process::id(),
            NEXT.fetch_add(1, Ordering::Relaxed)
        ));
        let child = net
            .command(h, &crate::bin_dir().join("launch"))
            .args(["worker", "--listen", &endpoint, "--secret-file"])
            .arg(secret_file)
            .env("RUST_LOG", "info")
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&log).expect("a worker log file"))
            .spawn()
            .expect("starting a worker");
        let w = WorkerProc {
            child,
            endpoint,
            log,
        };
        crate::wait_until(|| w.log().contains("listening on"), "the worker to listen");
        w
    }

    pub fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }
}

impl Drop for WorkerProc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = std::fs::remove_file(&self.log);
    }
}
