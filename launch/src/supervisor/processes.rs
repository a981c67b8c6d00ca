//! The run's OS processes: spawning the world-server, the scheduler and one robot-agent per
//! robot (each with the parent-death signal, agents at a lower priority, owner-only files),
//! killing, pausing and restarting them for faults, and what /proc says of them. It decides no
//! fault and no outcome.

use crate::supervisor::injector::Processes;
use anyhow::Context;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

/// How to start each role again (the injector restarts processes for faults).
pub struct Launch {
    pub bin_dir: PathBuf,
    pub work: PathBuf,
    /// The world-server's setup (a restart gets a copy with `recover` set).
    pub world_setup: world_server::setup::WorldSetup,
    pub world_json: PathBuf,
    pub world_out: PathBuf,
    pub scheduler_setup: scheduler::setup::SchedulerSetup,
    pub scheduler_json: PathBuf,
    pub scheduler_out: PathBuf,
    pub agent_json: PathBuf,
    /// Each robot's private input.
    pub inputs: Vec<algorithm::Input>,
    /// How many times each slot's agent was restarted (its key depends on it).
    pub incarnations: Vec<u32>,
    /// The run's key: the world-server and the scheduler get it, each agent its own slot key,
    /// all through the environment (never on a command line).
    pub run_key: messages::auth::Key,
    pub agent_nice: i32,
}

/// The live processes of a run. Every child is killed when this is dropped.
pub struct Children {
    pub launch: Launch,
    pub world: Child,
    pub scheduler: Child,
    pub agents: Vec<Child>,
    pub agent_pids: Vec<u32>,
    world_restarts: u32,
}

fn spawn(cmd: &mut Command, role: &str, nice: i32) -> anyhow::Result<Child> {
    use std::os::unix::process::CommandExt;
    cmd.stdin(Stdio::null());
    // SAFETY: prctl, umask and setpriority in the child before exec: the first asks the kernel
    // to kill the child when the launcher dies (no process of a run outlives a launcher killed
    // with SIGKILL), the second keeps the run's files the owner's only, the third only lowers
    // the child's own priority (always permitted).
    unsafe {
        cmd.pre_exec(move || {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
            libc::umask(0o077);
            if nice > 0 {
                libc::setpriority(libc::PRIO_PROCESS, 0, nice);
            }
            Ok(())
        });
    }
    cmd.spawn()
        .with_context(|| format!("starting the {role} process"))
}

fn kill_and_wait(child: &mut Child) {
    let _ = child.kill();
    let _ = child.wait();
}

fn exited(child: &mut Child) -> Option<String> {
    match child.try_wait() {
        Ok(Some(status)) => Some(status.to_string()),
        _ => None,
    }
}

impl Launch {
    fn bin(&self, name: &str) -> PathBuf {
        self.bin_dir.join(name)
    }

    pub fn spawn_world(&self, setup: &Path) -> anyhow::Result<Child> {
        spawn(
            Command::new(self.bin("world-server"))
                .env(messages::auth::RUN_KEY_ENV, self.run_key.to_hex())
                .arg("--setup")
                .arg(setup)
                .arg("--summary")
                .arg(&self.world_out),
            "world-server",
            0,
        )
    }

    pub fn spawn_scheduler(&self, setup: &Path) -> anyhow::Result<Child> {
        spawn(
            Command::new(self.bin("scheduler"))
                .env(messages::auth::RUN_KEY_ENV, self.run_key.to_hex())
                .arg("--setup")
                .arg(setup)
                .arg("--summary")
                .arg(&self.scheduler_out),
            "scheduler",
            0,
        )
    }

    pub fn spawn_agent(&self, slot: usize) -> anyhow::Result<Child> {
        let input = self.inputs.get(slot).copied().unwrap_or_default();
        let incarnation = self.incarnations.get(slot).copied().unwrap_or(0);
        let key = self.run_key.agent(slot as u32, incarnation);
        spawn(
            Command::new(self.bin("robot-agent"))
                .env(messages::auth::AGENT_KEY_ENV, key.to_hex())
                .arg("--setup")
                .arg(&self.agent_json)
                .arg("--slot")
                .arg(slot.to_string())
                .arg("--input")
                .arg(input.0.to_string()),
            "robot-agent",
            self.agent_nice,
        )
    }
}

impl Children {
    /// Starts the world-server, then the scheduler, then every agent.
    pub fn start(launch: Launch) -> anyhow::Result<Children> {
        let world = launch.spawn_world(&launch.world_json)?;
        let scheduler = launch.spawn_scheduler(&launch.scheduler_json)?;
        let mut children = Children {
            world,
            scheduler,
            agents: Vec::with_capacity(launch.inputs.len()),
            agent_pids: Vec::with_capacity(launch.inputs.len()),
            world_restarts: 0,
            launch,
        };
        for slot in 0..children.launch.inputs.len() {
            let a = children.launch.spawn_agent(slot)?;
            children.agent_pids.push(a.id());
            children.agents.push(a);
        }
        Ok(children)
    }

    pub fn world_pid(&self) -> u32 {
        self.world.id()
    }

    pub fn scheduler_pid(&self) -> u32 {
        self.scheduler.id()
    }

    /// Whether the world-server has ended (its status, once).
    pub fn world_exited(&mut self) -> Option<String> {
        exited(&mut self.world)
    }

    /// Waits for every process to end: the scheduler and the agents leave by themselves on the
    /// final snapshot; whoever has not after `grace` is killed.
    pub fn stop(&mut self, grace: std::time::Duration) {
        let deadline = std::time::Instant::now() + grace;
        let mut all = vec![&mut self.scheduler];
        all.extend(self.agents.iter_mut());
        for c in all {
            while std::time::Instant::now() < deadline && exited(c).is_none() {
                std::thread::sleep(std::time::Duration::from_millis(2));
            }
            kill_and_wait(c);
        }
        kill_and_wait(&mut self.world);
    }

    /// Sends `signal` to every live process of the run (an interrupted run).
    pub fn kill_all(&mut self) {
        for c in self.agents.iter_mut() {
            kill_and_wait(c);
        }
        kill_and_wait(&mut self.scheduler);
        kill_and_wait(&mut self.world);
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        self.kill_all();
    }
}

fn signal(pid: u32, sig: libc::c_int) {
    // SAFETY: signalling a child process of ours.
    unsafe { libc::kill(pid as i32, sig) };
}

impl Processes for Children {
    fn agent_pid(&self, slot: usize) -> u32 {
        self.agent_pids.get(slot).copied().unwrap_or(0)
    }

    fn kill_agent(&mut self, slot: usize) -> u32 {
        let pid = self.agent_pid(slot);
        if let Some(a) = self.agents.get_mut(slot) {
            kill_and_wait(a);
        }
        pid
    }

    fn incarnation(&self, slot: usize) -> u32 {
        self.launch.incarnations.get(slot).copied().unwrap_or(0)
    }

    fn restart_agent(&mut self, slot: usize) -> anyhow::Result<u32> {
        if let Some(i) = self.launch.incarnations.get_mut(slot) {
            *i += 1;
        }
        let a = self.launch.spawn_agent(slot)?;
        let pid = a.id();
        if let Some(old) = self.agents.get_mut(slot) {
            *old = a;
            self.agent_pids[slot] = pid;
        }
        Ok(pid)
    }

    fn pause_agent(&mut self, slot: usize) {
        signal(self.agent_pid(slot), libc::SIGSTOP);
    }

    fn resume_agent(&mut self, slot: usize) {
        signal(self.agent_pid(slot), libc::SIGCONT);
    }

    fn agent_exited(&mut self, slot: usize) -> Option<String> {
        self.agents.get_mut(slot).and_then(exited)
    }

    fn kill_scheduler(&mut self) -> u32 {
        let pid = self.scheduler.id();
        kill_and_wait(&mut self.scheduler);
        pid
    }

    fn restart_scheduler(&mut self, restart: u64, control_floor: u64) -> anyhow::Result<u32> {
        let resumed = scheduler::setup::SchedulerSetup {
            resume: true,
            seq_base: restart << 40,
            control_floor,
            ..self.launch.scheduler_setup.clone()
        };
        let p = self
            .launch
            .work
            .join(format!("scheduler-setup-{restart}.json"));
        crate::supervisor::run_files::write_private_file(&p, &serde_json::to_vec(&resumed)?)?;
        self.scheduler = self.launch.spawn_scheduler(&p)?;
        Ok(self.scheduler.id())
    }

    fn scheduler_exited(&mut self) -> Option<String> {
        exited(&mut self.scheduler)
    }

    fn kill_world(&mut self) -> u32 {
        let pid = self.world.id();
        kill_and_wait(&mut self.world);
        pid
    }

    fn restart_world(&mut self, control_floor: u64) -> anyhow::Result<u32> {
        self.world_restarts += 1;
        let again = world_server::setup::WorldSetup {
            recover: true,
            incarnations: self.launch.incarnations.clone(),
            control_floor,
            ..self.launch.world_setup.clone()
        };
        let p = self
            .launch
            .work
            .join(format!("world-setup-recover-{}.json", self.world_restarts));
        crate::supervisor::run_files::write_private_file(&p, &serde_json::to_vec(&again)?)?;
        self.world = self.launch.spawn_world(&p)?;
        Ok(self.world.id())
    }
}

/// Resident and proportional set size of a process, KiB (from `smaps_rollup`).
pub fn proc_mem_kib(pid: u32) -> (u64, u64) {
    let Ok(s) = std::fs::read_to_string(format!("/proc/{pid}/smaps_rollup")) else {
        return (0, 0);
    };
    let field = |name: &str| {
        s.lines()
            .find(|l| l.starts_with(name))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|v| v.parse().ok())
            .unwrap_or(0)
    };
    (field("Rss:"), field("Pss:"))
}

/// Open file descriptors of a process.
pub fn proc_fds(pid: u32) -> u64 {
    std::fs::read_dir(format!("/proc/{pid}/fd"))
        .map(|d| d.count() as u64)
        .unwrap_or(0)
}

/// CPU milliseconds of every child process this launcher has waited for so far.
pub fn children_cpu_ms() -> f64 {
    // SAFETY: an all-zero rusage is a valid value to write into.
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: `ru` is a valid rusage to write into.
    unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut ru) };
    let t = |tv: libc::timeval| tv.tv_sec as f64 * 1e3 + tv.tv_usec as f64 / 1e3;
    t(ru.ru_utime) + t(ru.ru_stime)
}

/// Raises the soft file-descriptor limit to the hard one: the world and scheduler hold a few
/// descriptors per agent.
pub fn raise_fd_limit() {
    let mut lim = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: plain syscalls on a valid rlimit struct.
    unsafe {
        if libc::getrlimit(libc::RLIMIT_NOFILE, &mut lim) == 0 && lim.rlim_cur < lim.rlim_max {
            lim.rlim_cur = lim.rlim_max;
            libc::setrlimit(libc::RLIMIT_NOFILE, &lim);
        }
    }
}

/// Agents read per sample: reading /proc for all of 256 agents every half second took a fifth
/// of this machine's CPU (perf), so a rotating few are read and the medians come from them.
pub const AGENTS_PER_SAMPLE: usize = 8;

/// Per-agent figures from /proc, refreshed while the agents live.
pub struct AgentSampler {
    pub rss: Vec<u64>,
    pub pss: Vec<u64>,
    pub fds: Vec<u64>,
    pub shared_kib: u64,
    /// Which agents the next sample reads (a few per tick, in turn).
    cursor: usize,
}

impl AgentSampler {
    pub fn new(n: usize) -> AgentSampler {
        AgentSampler {
            rss: vec![0; n],
            pss: vec![0; n],
            fds: vec![0; n],
            shared_kib: 0,
            cursor: 0,
        }
    }

    pub fn sample(&mut self, pids: &[u32], domain_bytes: u64) {
        self.shared_kib = self.shared_kib.max(domain_bytes / 1024);
        let n = pids.len();
        let k = n.min(AGENTS_PER_SAMPLE);
        for j in 0..k {
            let i = (self.cursor + j * n / k.max(1)) % n.max(1);
            let (r, p) = proc_mem_kib(pids[i]);
            if r > 0 {
                self.rss[i] = r;
                self.pss[i] = p;
                self.fds[i] = proc_fds(pids[i]);
            }
        }
        self.cursor += 1;
    }
}

/// The median of the values sampled (0 = never sampled).
pub fn median_u64(v: &[u64]) -> u64 {
    let mut v: Vec<u64> = v.iter().copied().filter(|&x| x > 0).collect();
    v.sort_unstable();
    v.get(v.len() / 2).copied().unwrap_or(0)
}
