//! The run's OS processes: spawning the world-server, the scheduler and one robot-agent per
//! robot (each with the parent-death signal, agents at a lower priority, owner-only files),
//! killing, pausing and restarting them for faults, and what /proc says of them. It decides no
//! fault and no outcome.

use crate::supervisor::injector::{ProcessEnd, Processes};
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
    /// Each robot's agent command, `None` for the Rust agent (forked by the hatchery).
    pub commands: Vec<Option<Vec<String>>>,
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
    /// The process that forked the agents (`robot_agent::hatchery`), until it ends.
    hatchery: Option<Child>,
    pub agents: Vec<AgentProc>,
    pub agent_pids: Vec<u32>,
    world_restarts: u32,
    /// The worker hosts that run the agents (`--hosts`), none when all run here.
    remote: Option<crate::hosts::remote::Workers>,
    /// Each worker host's figures, once stopped.
    pub host_reports: Vec<crate::hosts::remote::HostReport>,
}

/// An agent process: forked by the hatchery, or started by the launcher (a restart).
pub enum AgentProc {
    Own(Child),
    /// Not our child: watched through a pidfd, which becomes readable when it ends.
    Hatched {
        pid: u32,
        pidfd: std::os::fd::OwnedFd,
        ended: bool,
        /// How it ended, once reaped (asked again, it is not reaped twice).
        end: Option<ProcessEnd>,
    },
    /// On a worker host, which kills, restarts and watches it (`Children::remote`).
    Remote {
        pid: u32,
    },
}

/// Whether a pidfd is readable (its process ended) within `timeout_ms` (-1: wait).
fn pidfd_ended(fd: &std::os::fd::OwnedFd, timeout_ms: i32) -> bool {
    use std::os::fd::AsRawFd;
    let mut p = libc::pollfd {
        fd: fd.as_raw_fd(),
        events: libc::POLLIN,
        revents: 0,
    };
    // SAFETY: one valid pollfd.
    let r = unsafe { libc::poll(&mut p, 1, timeout_ms) };
    r != 0
}

fn pidfd_open(pid: u32) -> std::io::Result<std::os::fd::OwnedFd> {
    use std::os::fd::FromRawFd;
    // SAFETY: pidfd_open with a pid and no flags; a non-negative result is a new descriptor.
    let fd = unsafe { libc::syscall(libc::SYS_pidfd_open, pid as libc::c_int, 0) };
    if fd < 0 {
        return Err(std::io::Error::last_os_error());
    }
    // SAFETY: the descriptor was just created and is owned by nobody else.
    Ok(unsafe { std::os::fd::OwnedFd::from_raw_fd(fd as i32) })
}

impl AgentProc {
    pub fn id(&self) -> u32 {
        match self {
            AgentProc::Own(c) => c.id(),
            AgentProc::Hatched { pid, .. } => *pid,
            AgentProc::Remote { pid } => *pid,
        }
    }

    fn kill(&mut self) {
        match self {
            AgentProc::Own(c) => {
                let _ = c.kill();
            }
            AgentProc::Hatched { pid, ended, .. } if !*ended => signal(*pid, libc::SIGKILL),
            AgentProc::Hatched { .. } | AgentProc::Remote { .. } => {}
        }
    }

    fn wait(&mut self) {
        match self {
            AgentProc::Own(c) => {
                let _ = c.wait();
            }
            AgentProc::Hatched {
                pid,
                pidfd,
                ended,
                end,
            } => {
                if end.is_some() {
                    return;
                }
                if !*ended {
                    *ended = pidfd_ended(pidfd, -1);
                }
                *end = Some(reap(*pid, 0));
            }
            AgentProc::Remote { .. } => {}
        }
    }

    fn exited(&mut self) -> Option<ProcessEnd> {
        match self {
            AgentProc::Own(c) => exited_how(c),
            AgentProc::Hatched {
                pid,
                pidfd,
                ended,
                end,
            } => {
                if end.is_none() && !*ended {
                    *ended = pidfd_ended(pidfd, 0);
                }
                if end.is_none() && *ended {
                    *end = Some(reap(*pid, libc::WNOHANG));
                }
                end.clone()
            }
            // Its worker stops it at the end; nothing here waits for it.
            AgentProc::Remote { .. } => Some(ProcessEnd {
                status: "on a worker host".into(),
                clean: false,
            }),
        }
    }
}

/// Reads the hatchery's `slot pid` lines, one per forked agent. On failure (an interruption
/// too) it also says whether the hatchery was seen leading a process group of its own (so
/// that the group may be killed as a whole).
fn read_forked(
    lines: &mut impl Iterator<Item = std::io::Result<String>>,
    n: usize,
    count: usize,
    hatchery: libc::pid_t,
    forked: &mut dyn FnMut(usize),
) -> Result<Vec<Option<u32>>, (anyhow::Error, bool)> {
    let mut by_slot: Vec<Option<u32>> = vec![None; n];
    let mut group = false;
    for k in 0..count {
        if k % 64 == 0 {
            forked(k);
        }
        if crate::signals::stop_requested() {
            return Err((anyhow::anyhow!("interrupted (SIGINT or SIGTERM) while starting the agents; every process was stopped and the run's shared memory removed"), group));
        }
        let line = match lines.next().transpose() {
            Ok(Some(line)) => line,
            Ok(None) => {
                let e = anyhow::anyhow!("the hatchery ended before forking every agent");
                return Err((e, group));
            }
            Err(e) => return Err((e.into(), group)),
        };
        // The hatchery makes its process group before it forks anyone.
        // SAFETY: getpgid only reads the process group of a pid.
        group = group || unsafe { libc::getpgid(hatchery) } == hatchery;
        let mut it = line.split_whitespace().map(str::parse::<u32>);
        let (Some(Ok(slot)), Some(Ok(pid))) = (it.next(), it.next()) else {
            return Err((
                anyhow::anyhow!("the hatchery said {line:?}, not `slot pid`"),
                group,
            ));
        };
        if let Some(s) = by_slot.get_mut(slot as usize) {
            *s = Some(pid);
        }
    }
    Ok(by_slot)
}

/// Leaves SIGPIPE pending in the calling thread instead of delivering it: a write to a closed
/// pipe then fails with EPIPE (the launcher otherwise ends on SIGPIPE, as a Unix tool should
/// when its reader goes away).
fn block_sigpipe_in_this_thread() {
    // SAFETY: a signal set built on the stack and a mask change for this thread only.
    unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        libc::sigaddset(&mut set, libc::SIGPIPE);
        libc::pthread_sigmask(libc::SIG_BLOCK, &set, std::ptr::null_mut());
    }
}

fn signal_group(group: libc::pid_t, sig: libc::c_int) {
    // SAFETY: signalling a process group whose leader is our unreaped child.
    unsafe { libc::kill(-group, sig) };
}

/// Reaps a hatched agent (our child once its hatchery has ended) and says how it ended.
fn reap(pid: u32, flags: libc::c_int) -> ProcessEnd {
    let mut status = 0;
    // SAFETY: waitpid on one pid with a valid status pointer.
    let r = unsafe { libc::waitpid(pid as libc::pid_t, &mut status, flags) };
    let (status, clean) = if r != pid as libc::pid_t {
        ("ended".into(), false)
    } else if libc::WIFEXITED(status) {
        let code = libc::WEXITSTATUS(status);
        (format!("exit status: {code}"), code == 0)
    } else if libc::WIFSIGNALED(status) {
        (format!("signal: {}", libc::WTERMSIG(status)), false)
    } else {
        ("ended".into(), false)
    };
    ProcessEnd { status, clean }
}

/// Makes this process the reaper of its orphaned descendants: the agents the hatchery forked
/// become our children when it ends (so that we can wait for them and they die with us), and so
/// do agents whose hatchery died before it reported them.
pub fn adopt_orphans() {
    // SAFETY: prctl with integer arguments; it only changes who reaps our orphans.
    unsafe { libc::prctl(libc::PR_SET_CHILD_SUBREAPER, 1) };
}

/// How long the end of a run waits for orphaned agents (killed with their hatchery) to be
/// reaped; a child of the launcher that is not the run's (a benchmark's peer) is not waited for.
const ORPHAN_REAP_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(2);

/// Reaps the orphaned agents left: every child that has ended; with `unreported` (agents
/// the hatchery forked but never named), until none is left or the timeout passes. Without,
/// nothing is waited for: a child that is not the run's (a bench's worker) may live on.
fn reap_orphans(unreported: bool) {
    let deadline = std::time::Instant::now() + ORPHAN_REAP_TIMEOUT;
    loop {
        let mut status = 0;
        // SAFETY: reaps any ended child without blocking; -1 (ECHILD) when none is left.
        let r = unsafe { libc::waitpid(-1, &mut status, libc::WNOHANG) };
        if r < 0 || (r == 0 && (!unreported || std::time::Instant::now() >= deadline)) {
            break;
        }
        if r == 0 {
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
    }
}

fn kill_and_wait_agent(a: &mut AgentProc) {
    a.kill();
    a.wait();
}

/// Starts a process of the run. No code runs in the child before exec, so std uses
/// `posix_spawn` (a vfork), whose cost does not grow with the launcher's mappings: forking the
/// launcher, which maps every service of the run, took 4.8 ms per agent at N = 1000. What used
/// to run in the child before exec (the parent-death signal, the umask, the niceness) the child
/// does first (`messages::lifecycle::adopt_launcher`).
/// Where `program` runs from: itself when it names a path, else the first executable file of
/// that name in `PATH`.
pub fn find_program(program: &str) -> Option<PathBuf> {
    use std::os::unix::fs::PermissionsExt;
    let runnable = |p: &Path| {
        std::fs::metadata(p).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
    };
    if program.contains('/') {
        let p = PathBuf::from(program);
        return runnable(&p).then_some(p);
    }
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join(program))
        .find(|p| runnable(p))
}

fn spawn(cmd: &mut Command, role: &str, nice: i32) -> anyhow::Result<Child> {
    spawn_with(cmd, role, nice, Stdio::null(), Stdio::inherit())
}

fn spawn_with(
    cmd: &mut Command,
    role: &str,
    nice: i32,
    stdin: Stdio,
    stdout: Stdio,
) -> anyhow::Result<Child> {
    messages::lifecycle::keep_descriptors_from_children();
    cmd.stdin(stdin)
        .stdout(stdout)
        .env(
            messages::lifecycle::LAUNCHER_PID_ENV,
            std::process::id().to_string(),
        )
        .env(messages::lifecycle::NICE_ENV, nice.max(0).to_string())
        // A worker or launcher given its host secret in the environment keeps it to itself.
        .env_remove(crate::hosts::HOST_SECRET_ENV);
    cmd.spawn()
        .with_context(|| format!("starting the {role} process"))
}

fn kill_and_wait(child: &mut Child) {
    let _ = child.kill();
    let _ = child.wait();
}

fn exited(child: &mut Child) -> Option<String> {
    exited_how(child).map(|e| e.status)
}

fn exited_how(child: &mut Child) -> Option<ProcessEnd> {
    match child.try_wait() {
        Ok(Some(status)) => Some(ProcessEnd {
            status: status.to_string(),
            clean: status.success(),
        }),
        _ => None,
    }
}

impl Launch {
    /// Where the run's processes leave what the report is made of: the world-server's summary,
    /// the schedule, the journal and the cycle trace (when traced).
    pub fn output_paths(&self) -> (PathBuf, PathBuf, PathBuf, Option<PathBuf>) {
        (
            self.world_out.clone(),
            self.scheduler_out.clone(),
            self.world_setup.journal.clone(),
            self.world_setup.trace.clone(),
        )
    }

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
        let incarnation = self.incarnations.get(slot).copied().unwrap_or(0);
        spawn_agent_process(&AgentCommand {
            bin_dir: &self.bin_dir,
            agent_json: &self.agent_json,
            slot: slot as u32,
            input: self.inputs.get(slot).copied().unwrap_or_default(),
            key: &self.run_key.agent(slot as u32, incarnation),
            command: self.commands.get(slot).and_then(|c| c.as_deref()),
            nice: self.agent_nice,
            own_group: false,
        })
    }
}

/// How to start one agent process: on the launcher's host, or on a worker host.
pub struct AgentCommand<'a> {
    pub bin_dir: &'a Path,
    pub agent_json: &'a Path,
    pub slot: u32,
    pub input: algorithm::Input,
    /// The slot's key (through the environment, never the command line).
    pub key: &'a messages::auth::Key,
    /// The researcher's own agent program, or `None` for `robot-agent`.
    pub command: Option<&'a [String]>,
    pub nice: i32,
    /// Leads a process group of its own, so that a signal to the group reaches the agent
    /// program's own children too (a worker's agents).
    pub own_group: bool,
}

pub fn spawn_agent_process(a: &AgentCommand) -> anyhow::Result<Child> {
    let mut cmd = match a.command {
        Some([program, args @ ..]) => {
            let mut c = Command::new(program);
            c.args(args);
            c
        }
        _ => Command::new(a.bin_dir.join("robot-agent")),
    };
    if a.own_group {
        use std::os::unix::process::CommandExt;
        cmd.process_group(0);
    }
    spawn(
        cmd.env(messages::auth::AGENT_KEY_ENV, a.key.to_hex())
            .arg("--setup")
            .arg(a.agent_json)
            .arg("--slot")
            .arg(a.slot.to_string())
            .arg("--input")
            .arg(a.input.0.to_string()),
        "robot-agent",
        a.nice,
    )
}

impl Launch {
    /// The hatchery (`robot-agent --hatch`): its standard input and output are pipes.
    pub fn spawn_hatchery(&self) -> anyhow::Result<Child> {
        let mut cmd = Command::new(self.bin("robot-agent"));
        cmd.arg("--setup").arg(&self.agent_json).arg("--hatch");
        spawn_with(
            &mut cmd,
            "hatchery",
            self.agent_nice,
            Stdio::piped(),
            Stdio::piped(),
        )
    }
}

impl Children {
    /// Starts the world-server, then the scheduler, then every agent (forked by the hatchery).
    /// `forked` hears how many agents the hatchery has forked so far.
    /// With `remote`, the agents are started on its worker hosts instead.
    pub fn start(
        launch: Launch,
        forked: &mut dyn FnMut(usize),
        remote: Option<crate::hosts::remote::Workers>,
    ) -> anyhow::Result<Children> {
        if crate::signals::stop_requested() {
            anyhow::bail!("interrupted (SIGINT or SIGTERM) before the processes started");
        }
        let world = launch.spawn_world(&launch.world_json)?;
        let scheduler = launch.spawn_scheduler(&launch.scheduler_json)?;
        let mut children = Children {
            world,
            scheduler,
            hatchery: None,
            agents: Vec::with_capacity(launch.inputs.len()),
            agent_pids: Vec::with_capacity(launch.inputs.len()),
            world_restarts: 0,
            remote: None,
            host_reports: Vec::new(),
            launch,
        };
        match remote {
            Some(workers) => children.start_remote(workers)?,
            None => children.hatch_agents(forked)?,
        }
        Ok(children)
    }

    /// Has every worker host start its share of the agents.
    fn start_remote(&mut self, mut workers: crate::hosts::remote::Workers) -> anyhow::Result<()> {
        let setup = std::fs::read_to_string(&self.launch.agent_json)
            .with_context(|| format!("reading {}", self.launch.agent_json.display()))?;
        let l = &self.launch;
        let pids = workers.start(
            &setup,
            |slot| crate::hosts::orders::AgentOrder {
                slot,
                input: l.inputs.get(slot as usize).map_or(0, |i| i.0),
                key: l.run_key.agent(slot, 0).to_hex(),
                command: l.commands.get(slot as usize).cloned().flatten(),
            },
            l.agent_nice,
        );
        // Held from here, so that a failed start still stops the agents that did start.
        self.remote = Some(workers);
        for pid in pids? {
            self.agent_pids.push(pid);
            self.agents.push(AgentProc::Remote { pid });
        }
        Ok(())
    }

    /// The pids of the agents on this host (those /proc can say something of).
    pub fn local_agent_pids(&self) -> &[u32] {
        if self.is_remote() {
            &[]
        } else {
            &self.agent_pids
        }
    }

    /// Whether the agents run on worker hosts.
    pub fn is_remote(&self) -> bool {
        self.remote.is_some()
    }

    /// Starts the hatchery and has it fork every agent: orders (slot, input, key) go to its
    /// standard input from a thread, pids come back on its standard output.
    fn hatch_agents(&mut self, forked: &mut dyn FnMut(usize)) -> anyhow::Result<()> {
        use std::io::{BufRead, Write};
        let n = self.launch.inputs.len();
        // Robots with an agent command of their own are started one by one; the hatchery
        // forks the Rust agents.
        let hatched: Vec<usize> = (0..n)
            .filter(|&s| self.launch.commands.get(s).is_none_or(|c| c.is_none()))
            .collect();
        let mut own: Vec<Option<Child>> = (0..n).map(|_| None).collect();
        for slot in (0..n).filter(|s| !hatched.contains(s)) {
            own[slot] = Some(self.launch.spawn_agent(slot)?);
        }
        let mut hatchery = self.launch.spawn_hatchery()?;
        let (Some(mut orders), Some(pids)) = (hatchery.stdin.take(), hatchery.stdout.take()) else {
            anyhow::bail!("the hatchery has no pipes");
        };
        let records: Vec<[u8; robot_agent::hatchery::ORDER_BYTES]> = hatched
            .iter()
            .map(|&slot| {
                let input = self.launch.inputs[slot];
                let key = self.launch.run_key.agent(slot as u32, 0);
                robot_agent::hatchery::order(slot as u32, input, &key)
            })
            .collect();
        let hatchery_pid = hatchery.id() as libc::pid_t;
        self.hatchery = Some(hatchery);
        let writer = std::thread::spawn(move || -> std::io::Result<()> {
            // A hatchery killed mid-way (an interrupted start-up) must make this write fail,
            // not end the launcher before it has cleaned up: SIGPIPE is left pending in this
            // thread and the write returns EPIPE.
            block_sigpipe_in_this_thread();
            for r in &records {
                orders.write_all(r)?;
            }
            orders.flush()
            // Dropping `orders` closes the pipe: the hatchery then only reaps.
        });
        // Kept open until the hatchery is gone, so that it never writes into a closed pipe.
        let mut lines = std::io::BufReader::new(pids).lines();
        let by_slot = match read_forked(&mut lines, n, hatched.len(), hatchery_pid, forked) {
            Ok(by_slot) => by_slot,
            Err((e, group)) => {
                // Every agent forked so far is in the hatchery's process group, reported or
                // not; the hatchery is not reaped yet, so the group's id is still its own.
                // Agents with commands of their own are killed one by one.
                if group {
                    signal_group(hatchery_pid, libc::SIGKILL);
                }
                for c in own.iter_mut().flatten() {
                    kill_and_wait(c);
                }
                return Err(e);
            }
        };
        writer
            .join()
            .map_err(|_| anyhow::anyhow!("the hatchery's order thread panicked"))?
            .context("sending the hatchery its orders")?;
        // With its orders done the hatchery ends, and the agents become our children.
        if let Some(mut h) = self.hatchery.take() {
            let status = h.wait().context("waiting for the hatchery")?;
            if !status.success() {
                anyhow::bail!("the hatchery failed ({status})");
            }
        }
        for (slot, pid) in by_slot.into_iter().enumerate() {
            if let Some(child) = own[slot].take() {
                self.agent_pids.push(child.id());
                self.agents.push(AgentProc::Own(child));
                continue;
            }
            let pid = pid.ok_or_else(|| anyhow::anyhow!("no agent was forked for slot {slot}"))?;
            let pidfd = pidfd_open(pid).with_context(|| format!("watching agent {slot}"))?;
            self.agent_pids.push(pid);
            self.agents.push(AgentProc::Hatched {
                pid,
                pidfd,
                ended: false,
                end: None,
            });
        }
        Ok(())
    }

    /// Every pid of the run's own processes now here: the launcher, world-server, scheduler,
    /// hatchery and agents.
    pub fn own_pids(&self) -> Vec<u32> {
        let mut pids = vec![std::process::id(), self.world_pid(), self.scheduler_pid()];
        pids.extend(self.hatchery.as_ref().map(Child::id));
        pids.extend(self.agent_pids.iter().copied());
        pids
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
    /// final snapshot; whoever has not after `grace` is killed (all at once, then waited for).
    pub fn stop(&mut self, grace: std::time::Duration) {
        let deadline = std::time::Instant::now() + grace;
        while std::time::Instant::now() < deadline
            && (exited(&mut self.scheduler).is_none()
                || self.agents.iter_mut().any(|a| a.exited().is_none()))
        {
            std::thread::sleep(std::time::Duration::from_millis(2));
        }
        self.kill_all();
    }

    /// Kills every live process of the run: SIGKILL to all first, then waits for each, so that
    /// thousands of agents end side by side.
    pub fn kill_all(&mut self) {
        for a in self.agents.iter_mut() {
            a.kill();
        }
        let _ = self.scheduler.kill();
        let _ = self.world.kill();
        for a in self.agents.iter_mut() {
            a.wait();
        }
        if let Some(h) = self.hatchery.as_mut() {
            kill_and_wait(h);
        }
        self.hatchery = None;
        let _ = self.scheduler.wait();
        let _ = self.world.wait();
        if let Some(w) = self.remote.as_mut() {
            self.host_reports = w.stop();
        }
        let unreported = self.remote.is_none() && self.agents.len() < self.launch.inputs.len();
        reap_orphans(unreported);
    }
}

impl Children {
    /// One `poll` over the pidfds of the hatched agents not known to have ended.
    fn a_hatched_agent_ended(&self) -> bool {
        use std::os::fd::AsRawFd;
        let mut fds: Vec<libc::pollfd> = self
            .agents
            .iter()
            .filter_map(|a| match a {
                AgentProc::Hatched {
                    pidfd,
                    ended: false,
                    ..
                } => Some(libc::pollfd {
                    fd: pidfd.as_raw_fd(),
                    events: libc::POLLIN,
                    revents: 0,
                }),
                _ => None,
            })
            .collect();
        if fds.is_empty() {
            return false;
        }
        // SAFETY: a valid array of pollfds of that length; no waiting.
        unsafe { libc::poll(fds.as_mut_ptr(), fds.len() as libc::nfds_t, 0) > 0 }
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
        if let Some(w) = self.remote.as_mut() {
            return w.kill(slot as u32);
        }
        let pid = self.agent_pid(slot);
        if let Some(a) = self.agents.get_mut(slot) {
            kill_and_wait_agent(a);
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
        if let Some(w) = self.remote.as_mut() {
            let key = self
                .launch
                .run_key
                .agent(slot as u32, self.launch.incarnations[slot]);
            let pid = w.restart(slot as u32, &key)?;
            if let Some(p) = self.agent_pids.get_mut(slot) {
                *p = pid;
                self.agents[slot] = AgentProc::Remote { pid };
            }
            return Ok(pid);
        }
        // The slot's last process is never left running behind its successor.
        if let Some(old) = self.agents.get_mut(slot) {
            kill_and_wait_agent(old);
        }
        let a = self.launch.spawn_agent(slot)?;
        let pid = a.id();
        if let Some(old) = self.agents.get_mut(slot) {
            *old = AgentProc::Own(a);
            self.agent_pids[slot] = pid;
        }
        Ok(pid)
    }

    fn pause_agent(&mut self, slot: usize) {
        match self.remote.as_mut() {
            Some(w) => w.pause(slot as u32, true),
            None => signal(self.agent_pid(slot), libc::SIGSTOP),
        }
    }

    fn resume_agent(&mut self, slot: usize) {
        match self.remote.as_mut() {
            Some(w) => w.pause(slot as u32, false),
            None => signal(self.agent_pid(slot), libc::SIGCONT),
        }
    }

    fn agent_exited(&mut self, slot: usize) -> Option<ProcessEnd> {
        if let Some(w) = self.remote.as_ref() {
            return w.ended(slot as u32).map(|status| ProcessEnd {
                status,
                clean: false,
            });
        }
        self.agents.get_mut(slot).and_then(AgentProc::exited)
    }

    fn network_fault(
        &mut self,
        host: u32,
        net: scenario::faults::NetFault,
        lasts_ms: u64,
    ) -> anyhow::Result<String> {
        match self.remote.as_mut() {
            Some(w) => w.network(host, net, lasts_ms),
            None => anyhow::bail!("network faults need a run across hosts (--hosts)"),
        }
    }

    fn some_process_ended(&mut self) -> bool {
        let remote_ended = self.remote.as_mut().is_some_and(|w| w.poll());
        // Every process of the run is our child by now (the hatchery has ended, and we reap its
        // orphans): with SIGCHLD watched, none ended unless it arrived. Looking at every child
        // at every tick cost 15 % of a CPU at N = 4096.
        if !crate::signals::child_may_have_ended() {
            return remote_ended;
        }
        // SAFETY: an all-zero siginfo is a valid value to write into.
        let mut info: libc::siginfo_t = unsafe { std::mem::zeroed() };
        // SAFETY: waitid with WNOWAIT only looks: it reaps nothing, so each child's own
        // `try_wait` still sees its status.
        let r = unsafe {
            libc::waitid(
                libc::P_ALL,
                0,
                &mut info,
                libc::WEXITED | libc::WNOHANG | libc::WNOWAIT,
            )
        };
        // SAFETY: si_pid is valid to read for a waitid result (0 when nothing ended).
        let child_ended = r == 0 && unsafe { info.si_pid() } != 0;
        child_ended || remote_ended || self.a_hatched_agent_ended()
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

    fn scheduler_exited(&mut self) -> Option<ProcessEnd> {
        exited_how(&mut self.scheduler)
    }

    fn kill_world(&mut self) -> u32 {
        let pid = self.world.id();
        kill_and_wait(&mut self.world);
        pid
    }

    fn restart_world(&mut self, control_floor: u64, incarnation: u32) -> anyhow::Result<u32> {
        self.world_restarts += 1;
        let again = world_server::setup::WorldSetup {
            recover: true,
            incarnation,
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
    /// Every agent's descriptor count, read once all agents had connected.
    census: Option<Vec<u64>>,
    /// How many times the census was read.
    census_reads: usize,
}

/// The census is read again (at the supervisor's next ticks) while agents still differ, this
/// many times at most: an agent that has said hello may still be opening its ports, and one
/// under load may be between two files; the figure wanted is the settled count.
pub const CENSUS_READS: usize = 20;

impl AgentSampler {
    pub fn new(n: usize) -> AgentSampler {
        AgentSampler {
            rss: vec![0; n],
            pss: vec![0; n],
            fds: vec![0; n],
            shared_kib: 0,
            cursor: 0,
            census: None,
            census_reads: 0,
        }
    }

    /// Counts the descriptors of every agent, or above `CENSUS_EVERY_AGENT_UP_TO` agents of a
    /// sample spread evenly over the slots (a directory listing each: 0.1 ms under load, so
    /// 0.4 s of CPU at N = 4096, taken from the run's first wave of Looks). A later read counts
    /// again only the agents whose count was not the most common one (re-reading all of them at
    /// every tick took a fifth of the CPU of the run's first seconds at N = 4096).
    pub fn census(&mut self, pids: &[u32]) {
        self.census_reads += 1;
        let Some(counts) = self.census.as_mut().filter(|c| c.len() == pids.len()) else {
            let mut counts = vec![0; pids.len()];
            for i in census_sample(pids.len()) {
                counts[i] = proc_fds(pids[i]);
            }
            self.census = Some(counts);
            return;
        };
        let usual = most_common(counts);
        for i in census_sample(pids.len()) {
            if counts[i] != usual {
                counts[i] = proc_fds(pids[i]);
            }
        }
    }

    /// A census was read and every live agent had the same count, or it was read
    /// `CENSUS_READS` times.
    pub fn census_settled(&self) -> bool {
        let (min, max) = self.census_fds_range();
        self.census.is_some() && (min == max || self.census_reads >= CENSUS_READS)
    }

    /// The smallest and the largest count of the census over the agents it found alive (an
    /// agent that had already ended has no descriptors to count), (0, 0) without one.
    pub fn census_fds_range(&self) -> (u64, u64) {
        let alive = || self.census.iter().flatten().copied().filter(|&n| n > 0);
        (alive().min().unwrap_or(0), alive().max().unwrap_or(0))
    }

    pub fn sample(&mut self, pids: &[u32], domain_bytes: u64) {
        self.shared_kib = self.shared_kib.max(domain_bytes / 1024);
        let n = pids.len();
        if n == 0 {
            return;
        }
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

/// Up to this many agents, the census counts every agent's descriptors; above, as many agents
/// spread evenly over the slots (the test at N = 512 counts every agent).
pub const CENSUS_EVERY_AGENT_UP_TO: usize = 1024;

/// The slots the census reads among `n`.
fn census_sample(n: usize) -> impl Iterator<Item = usize> {
    let k = n.min(CENSUS_EVERY_AGENT_UP_TO);
    (0..k).map(move |j| j * n / k)
}

/// The value that occurs most often among the non-zero ones (0 if none).
fn most_common(v: &[u64]) -> u64 {
    let mut counts: std::collections::HashMap<u64, usize> = std::collections::HashMap::new();
    for &x in v.iter().filter(|&&x| x > 0) {
        *counts.entry(x).or_default() += 1;
    }
    counts
        .into_iter()
        .max_by_key(|&(x, c)| (c, std::cmp::Reverse(x)))
        .map_or(0, |(x, _)| x)
}

/// The median of the values sampled (0 = never sampled).
pub fn median_u64(v: &[u64]) -> u64 {
    let mut v: Vec<u64> = v.iter().copied().filter(|&x| x > 0).collect();
    v.sort_unstable();
    v.get(v.len() / 2).copied().unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_most_common_count_ignores_agents_never_counted() {
        assert_eq!(most_common(&[22, 0, 0, 0, 22, 19]), 22);
        assert_eq!(
            most_common(&[19, 22]),
            19,
            "a tie goes to the smaller count"
        );
        assert_eq!(most_common(&[0, 0]), 0);
    }

    #[test]
    fn a_census_counts_again_only_the_agents_off_the_usual_count() {
        let me = std::process::id();
        let mut s = AgentSampler::new(4);
        s.census(&[me; 4]);
        let mine = s.census.as_ref().unwrap()[0];
        assert!(mine > 0);
        assert_eq!(s.census.as_deref(), Some(&[mine; 4][..]));
        // Three agents at a usual count (7, made up) and one off it: only that one is read.
        s.census = Some(vec![7, 7, 7, 1]);
        s.census(&[me; 4]);
        assert_eq!(s.census.as_deref(), Some(&[7, 7, 7, mine][..]));
        assert_eq!(s.census_reads, 2);
    }

    #[test]
    fn a_large_census_reads_an_even_sample_of_every_part_of_the_slots() {
        let all: Vec<usize> = census_sample(CENSUS_EVERY_AGENT_UP_TO).collect();
        assert_eq!(all, (0..CENSUS_EVERY_AGENT_UP_TO).collect::<Vec<_>>());
        let some: Vec<usize> = census_sample(4096).collect();
        assert_eq!(some.len(), CENSUS_EVERY_AGENT_UP_TO);
        assert_eq!((some[0], some[1], some[some.len() - 1]), (0, 4, 4092));
    }
}
