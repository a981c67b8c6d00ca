//! Test networks made of network namespaces: each host a namespace joined by a veth pair to a
//! bridge in a switch namespace of its own, with addresses that exist only inside them, so no
//! test traffic can leave. Everything made is removed when the network is dropped.

use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};

/// The hosts' subnet: host `h` is `10.77.0.(h + 1)/24`, inside these namespaces only.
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

pub struct NamespaceNet {
    /// Each host's namespace.
    pub hosts: Vec<String>,
    switch: String,
    /// Every namespace this network made (removed in reverse on drop).
    made: Vec<String>,
}

impl NamespaceNet {
    /// `hosts` namespaces on one bridge (root, or CAP_SYS_ADMIN and CAP_NET_ADMIN, needed).
    pub fn make(hosts: usize) -> Result<NamespaceNet, String> {
        let tag = format!(
            "rbt{}n{}",
            std::process::id(),
            NEXT.fetch_add(1, Ordering::Relaxed)
        );
        let mut net = NamespaceNet {
            hosts: Vec::new(),
            switch: format!("{tag}s"),
            made: Vec::new(),
        };
        ip(&["netns", "add", &net.switch])?;
        net.made.push(net.switch.clone());
        // From here a failure drops `net`, which removes what was made.
        // From here a failure drops `net`, which removes what was made.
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

    /// The namespaces this network made.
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

impl Drop for NamespaceNet {
    fn drop(&mut self) {
        // Deleting a namespace deletes the veth ends inside it, and with them their peers.
        for ns in self.made.iter().rev() {
            let _ = ip(&["netns", "del", ns]);
        }
    }
}

/// How long a worker may take to listen.
pub const WORKER_START_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(20);

/// A `launch worker` inside a host of a namespace network; killed when dropped.
pub struct WorkerInNamespace {
    pub child: Child,
    pub endpoint: String,
    /// Its standard error (a file this creates, in `folder`).
    log: std::path::PathBuf,
}

impl WorkerInNamespace {
    /// Starts `launch_exe worker` in host `h` on `port` with the secret in `secret_file`,
    /// logging to a new file in `folder`, and waits until it listens.
    pub fn start(
        net: &NamespaceNet,
        h: usize,
        port: u16,
        launch_exe: &std::path::Path,
        secret_file: &std::path::Path,
        folder: &std::path::Path,
    ) -> Result<WorkerInNamespace, String> {
        let endpoint = format!("tcp/{}:{port}", net.address(h));
        let log = folder.join(format!(
            "worker-{}-{}-{h}.log",
            std::process::id(),
            NEXT.fetch_add(1, Ordering::Relaxed)
        ));
        let file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&log)
            .map_err(|e| format!("{}: {e}", log.display()))?;
        let child = net
            .command(h, launch_exe)
            .args(["worker", "--listen", &endpoint, "--secret-file"])
            .arg(secret_file)
            .env("RUST_LOG", "info")
            .stdout(Stdio::null())
            .stderr(file)
            .spawn()
            .map_err(|e| format!("starting a worker: {e}"))?;
        let mut w = WorkerInNamespace {
            child,
            endpoint,
            log,
        };
        let deadline = std::time::Instant::now() + WORKER_START_TIMEOUT;
        while !w.log().contains("listening on") {
            if let Ok(Some(status)) = w.child.try_wait() {
                return Err(format!("the worker ended ({status}): {}", w.log()));
            }
            if std::time::Instant::now() > deadline {
                return Err(format!(
                    "the worker did not listen within {WORKER_START_TIMEOUT:?}"
                ));
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        Ok(w)
    }

    pub fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }
}

impl Drop for WorkerInNamespace {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = std::fs::remove_file(&self.log);
    }
}
