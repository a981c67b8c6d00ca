//! `launch worker`: a worker host's loop. It listens on its zenoh endpoint, opens each order
//! with the host key (refusing any that does not verify, or repeats a counter), starts and
//! supervises its share of a run's agents, carries out faults on them and on its own network,
//! reports their pids, CPU and memory, and stops them when the run ends or its launcher goes.
//! It decides nothing of the run: every order comes from the launcher.

use crate::hosts::network::{local_endpoint, HostNetwork};
use crate::hosts::orders::{
    encode, open, seal, AgentEnded, AgentOrder, Answer, AnswerEnvelope, Envelope, EventEnvelope,
    HostFigures, Order, Sealed,
};
use crate::supervisor::processes::{
    children_cpu_ms, median_u64, proc_mem_kib, spawn_agent_process, AgentCommand,
};
use crate::supervisor::run_files::{write_private_file, RunFiles};
use anyhow::Context;
use messages::auth::Key;
use messages::zenoh_hosts::HostServer;
use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::PathBuf;
use std::process::Child;
use std::time::Duration;
use std::time::Instant;
use tracing::{info, warn};

/// How long the loop waits for an order before it looks at its agents and faults again.
pub const WORKER_TICK: Duration = Duration::from_millis(10);
/// How often the agents' memory is read.
pub const WORKER_SAMPLE_EVERY: Duration = Duration::from_millis(200);
/// How long a challenge this worker issued may wait for its Probe.
pub const CHALLENGE_TTL: Duration = Duration::from_secs(30);
/// The most challenges open at once (the oldest goes first).
pub const MAX_OPEN_CHALLENGES: usize = 64;
/// How long a claimed run may wait for its Start before the worker is free again.
pub const CLAIM_TIMEOUT: Duration = Duration::from_secs(30);
/// The environment variable that may carry the host secret (never the command line).
pub const HOST_SECRET_ENV: &str = "ROBOTS_HOST_SECRET";

/// One run's share on this worker.
struct WorkerRun {
    id: String,
    /// The last order's counter: a later order must carry a larger one.
    counter: u64,
    files: RunFiles,
    agent_json: PathBuf,
    nice: i32,
    inputs: BTreeMap<u32, u32>,
    commands: BTreeMap<u32, Option<Vec<String>>>,
    agents: BTreeMap<u32, Child>,
    /// Slots whose end was caused by an order or already reported.
    quiet: HashSet<u32>,
    pids: Vec<(u32, u32)>,
    cpu_before_ms: f64,
    network: Vec<String>,
    /// Each agent's resident set when last read (KiB), and when the agents were last read.
    rss_kib: BTreeMap<u32, u64>,
    sampled: std::time::Instant,
    /// When the run claimed this worker (a run that never starts lets it go).
    claimed: Instant,
    started: bool,
}

pub struct Worker {
    server: HostServer,
    key: Key,
    bin_dir: PathBuf,
    listen: String,
    run: Option<WorkerRun>,
    /// Runs this worker has served: a start for one of them again is a copy.
    served: HashSet<String>,
    net: HostNetwork,
    /// The challenges issued and not yet used, with when each was issued.
    challenges: HashMap<String, Instant>,
    /// The number of this worker's last event (each event carries the next).
    event_seq: u64,
}

impl Worker {
    /// Listens on `listen`; `secret` is the host secret shared with its launchers.
    pub fn listen(listen: &str, secret: &[u8], bin_dir: PathBuf) -> anyhow::Result<Worker> {
        // What an agent program forks outlives it as our child, so that Stop can end it.
        crate::supervisor::processes::adopt_orphans();
        let net = HostNetwork::new(listen);
        net.remove_leftovers();
        let server =
            HostServer::listen(listen).with_context(|| format!("listening on {listen}"))?;
        Ok(Worker {
            server,
            key: messages::auth::host_key(secret),
            bin_dir,
            listen: listen.to_string(),
            run: None,
            served: HashSet::new(),
            net,
            challenges: HashMap::new(),
            event_seq: 0,
        })
    }

    pub fn id(&self) -> &str {
        self.server.id()
    }

    /// Serves orders until SIGINT or SIGTERM.
    pub fn serve(&mut self) -> anyhow::Result<()> {
        while !crate::signals::stop_requested() {
            if let Some(request) = self.server.next_order(WORKER_TICK) {
                let reply = self.on_request(&request.body);
                if let Err(e) = self.server.answer(request, reply) {
                    warn!("answering an order: {e}");
                }
            }
            self.tick();
        }
        self.end_run();
        Ok(())
    }

    /// Faults whose time is up, agents that ended, a launcher that went away.
    fn tick(&mut self) {
        self.net.tick();
        let gone = self.server.launchers_gone();
        if self.run.as_ref().is_some_and(|r| gone.contains(&r.id)) {
            warn!("the run's launcher went away: stopping its agents");
            self.end_run();
        }
        if self
            .run
            .as_ref()
            .is_some_and(|r| !r.started && r.claimed.elapsed() > CLAIM_TIMEOUT)
        {
            warn!("the run that claimed this worker never started its agents: free again");
            self.end_run();
        }
        let Some(run) = self.run.as_mut() else {
            return;
        };
        if run.sampled.elapsed() >= WORKER_SAMPLE_EVERY {
            run.sampled = std::time::Instant::now();
            for (slot, child) in &run.agents {
                let (rss, _) = proc_mem_kib(child.id());
                if rss > 0 {
                    run.rss_kib.insert(*slot, rss);
                }
            }
        }
        let mut ended = Vec::new();
        for (slot, child) in run.agents.iter_mut() {
            if run.quiet.contains(slot) {
                continue;
            }
            if let Ok(Some(status)) = child.try_wait() {
                ended.push((*slot, status.to_string()));
            }
        }
        reap_strays(|pid| run.agents.values().any(|c| c.id() == pid));
        for (slot, status) in ended {
            run.quiet.insert(slot);
            self.event_seq += 1;
            let event = EventEnvelope {
                worker: self.server.id().to_string(),
                seq: self.event_seq,
                event: AgentEnded {
                    run: run.id.clone(),
                    slot,
                    status,
                },
            };
            let sealed = seal(&self.key, Sealed::Event, &event);
            if let Err(e) = self.server.publish_event(sealed) {
                warn!("reporting an agent's end: {e}");
            }
        }
    }

    /// The reply to an order's bytes: its answer sealed and bound to the order; an order that
    /// does not open under the host key is refused in clear (the sender cannot open a seal).
    fn on_request(&mut self, body: &[u8]) -> Vec<u8> {
        let envelope: Envelope = match open(&self.key, Sealed::Order, body) {
            Ok(e) => e,
            Err(e) => {
                warn!(why = %e, "an order was refused");
                return encode(&Answer::Refused(e.to_string()));
            }
        };
        let (run, counter) = (envelope.run.clone(), envelope.counter);
        let answer = match self.admit(&envelope) {
            Err(why) => Answer::Refused(why),
            Ok(()) => {
                info!(order = envelope.order.name(), run = %envelope.run, "order");
                self.carry_out(envelope)
                    .unwrap_or_else(|e| Answer::Refused(format!("{e:#}")))
            }
        };
        if let Answer::Refused(why) = &answer {
            warn!(%why, "an order was refused");
        }
        let sealed = AnswerEnvelope {
            worker: self.server.id().to_string(),
            run,
            counter,
            answer,
        };
        seal(&self.key, Sealed::Answer, &sealed)
    }

    /// Whether an order that verified belongs here now: the first order of a run this worker
    /// has not served while it is free, or a later order of its run with a larger counter.
    fn admit(&mut self, e: &Envelope) -> Result<(), String> {
        if e.worker != self.server.id() {
            return Err(format!(
                "the order is for worker {}, not this one (a copy)",
                e.worker
            ));
        }
        match &mut self.run {
            Some(r) if r.id == e.run => {
                if e.counter <= r.counter {
                    return Err(format!(
                        "order {} repeats or precedes order {} (a copy)",
                        e.counter, r.counter
                    ));
                }
                r.counter = e.counter;
                Ok(())
            }
            Some(r) => Err(format!("this worker is busy with run {}", r.id)),
            None if self.served.contains(&e.run) => {
                Err(format!("run {} was already served here (a copy)", e.run))
            }
            None => match e.order {
                Order::Challenge => Ok(()),
                Order::Probe { .. } => self.take_challenge(&e.challenge),
                _ => Err(format!("run {} has not claimed this worker", e.run)),
            },
        }
    }

    /// A new challenge, kept until its Probe uses it or it is too old.
    fn issue_challenge(&mut self) -> String {
        self.challenges.retain(|_, at| at.elapsed() < CHALLENGE_TTL);
        while self.challenges.len() >= MAX_OPEN_CHALLENGES {
            let oldest = self
                .challenges
                .iter()
                .min_by_key(|(_, at)| **at)
                .map(|(c, _)| c.clone());
            match oldest {
                Some(c) => self.challenges.remove(&c),
                None => break,
            };
        }
        let bytes: [u8; 16] = messages::auth::random_bytes();
        let challenge: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
        self.challenges.insert(challenge.clone(), Instant::now());
        challenge
    }

    /// A Probe's challenge: one this worker issued, not used before, not too old.
    fn take_challenge(&mut self, challenge: &str) -> Result<(), String> {
        match self.challenges.remove(challenge) {
            Some(at) if at.elapsed() < CHALLENGE_TTL => Ok(()),
            Some(_) => Err("the probe's challenge is too old".into()),
            None => Err("the probe carries no challenge this worker issued (a copy)".into()),
        }
    }

    fn carry_out(&mut self, e: Envelope) -> anyhow::Result<Answer> {
        Ok(match e.order {
            Order::Challenge => Answer::Challenge {
                challenge: self.issue_challenge(),
            },
            Order::Probe { network_faults } => self.claim(&e.run, e.counter, &network_faults)?,
            Order::Start {
                setup,
                agents,
                nice,
            } => self.start(&setup, agents, nice)?,
            Order::Kill { slot } => Answer::Pid(self.kill(slot)),
            Order::Restart { slot, key } => Answer::Pid(self.restart(slot, &key)?),
            Order::Pause { slot } => Answer::Done(self.signal(slot, libc::SIGSTOP)),
            Order::Resume { slot } => Answer::Done(self.signal(slot, libc::SIGCONT)),
            Order::Network { fault, lasts_ms } => {
                let effect = self
                    .net
                    .apply(fault, lasts_ms)
                    .map_err(anyhow::Error::msg)?;
                if let Some(r) = self.run.as_mut() {
                    r.network.push(effect.clone());
                }
                Answer::Done(effect)
            }
            Order::Figures => Answer::Figures(self.figures(false)),
            Order::Stop => {
                let f = self.figures(true);
                self.end_run();
                Answer::Figures(f)
            }
        })
    }

    /// The first order of a run: checks it can apply the network faults it will be asked
    /// for, puts the relay in front of its endpoint if one is needed, and is the run's.
    fn claim(&mut self, run: &str, counter: u64, faults: &[String]) -> anyhow::Result<Answer> {
        self.net.probe(faults).map_err(anyhow::Error::msg)?;
        let connect = if faults.iter().any(|f| f == "net-delay") {
            Some(
                self.net
                    .start_relay(&self.listen)
                    .map_err(anyhow::Error::msg)?,
            )
        } else {
            None
        };
        let files = RunFiles::create(&std::env::temp_dir())?;
        self.served.insert(run.to_string());
        self.run = Some(WorkerRun {
            id: run.to_string(),
            counter,
            agent_json: files.work.join("agent-setup.json"),
            files,
            nice: 0,
            inputs: BTreeMap::new(),
            commands: BTreeMap::new(),
            agents: BTreeMap::new(),
            quiet: HashSet::new(),
            pids: Vec::new(),
            cpu_before_ms: children_cpu_ms(),
            network: Vec::new(),
            rss_kib: BTreeMap::new(),
            sampled: std::time::Instant::now(),
            claimed: Instant::now(),
            started: false,
        });
        Ok(Answer::Claimed { connect })
    }

    fn start(&mut self, setup: &str, agents: Vec<AgentOrder>, nice: i32) -> anyhow::Result<Answer> {
        let mut setup: robot_agent::AgentSetup =
            serde_json::from_str(setup).context("the run's agent setup")?;
        setup.zenoh_router = Some(local_endpoint(&self.listen));
        let bin_dir = self.bin_dir.clone();
        let run = self.run.as_mut().context("no run")?;
        check_new_slots(&agents, &run.agents)?;
        run.started = true;
        write_private_file(&run.agent_json, &serde_json::to_vec(&setup)?)?;
        run.nice = nice;
        for a in agents {
            let key = Key::from_hex(&a.key).context("an agent's key is not 64 hex digits")?;
            run.inputs.insert(a.slot, a.input);
            run.commands.insert(a.slot, a.command.clone());
            let child = spawn_agent_process(&AgentCommand {
                bin_dir: &bin_dir,
                agent_json: &run.agent_json,
                slot: a.slot,
                input: algorithm::Input(a.input),
                key: &key,
                command: a.command.as_deref(),
                nice,
                own_group: true,
            })?;
            run.pids.push((a.slot, child.id()));
            run.agents.insert(a.slot, child);
        }
        info!(agents = run.agents.len(), "agents started");
        Ok(Answer::Started {
            pids: run.pids.clone(),
        })
    }

    fn kill(&mut self, slot: u32) -> u32 {
        let Some(run) = self.run.as_mut() else {
            return 0;
        };
        run.quiet.insert(slot);
        match run.agents.get_mut(&slot) {
            Some(c) => {
                let pid = c.id();
                kill_group(c);
                let _ = c.wait();
                pid
            }
            None => 0,
        }
    }

    fn restart(&mut self, slot: u32, key: &str) -> anyhow::Result<u32> {
        let bin_dir = self.bin_dir.clone();
        let run = self.run.as_mut().context("no run")?;
        let key = Key::from_hex(key).context("the agent's key is not 64 hex digits")?;
        let command = run.commands.get(&slot).cloned().flatten();
        let child = spawn_agent_process(&AgentCommand {
            bin_dir: &bin_dir,
            agent_json: &run.agent_json,
            slot,
            input: algorithm::Input(run.inputs.get(&slot).copied().unwrap_or(0)),
            key: &key,
            command: command.as_deref(),
            nice: run.nice,
            own_group: true,
        })?;
        let pid = child.id();
        run.pids.push((slot, pid));
        run.quiet.remove(&slot);
        if let Some(mut old) = run.agents.insert(slot, child) {
            kill_group(&mut old);
            let _ = old.wait();
        }
        Ok(pid)
    }

    fn signal(&mut self, slot: u32, sig: libc::c_int) -> String {
        let pid = self
            .run
            .as_ref()
            .and_then(|r| r.agents.get(&slot))
            .map_or(0, |c| c.id());
        if pid != 0 {
            // SAFETY: signalling the process group our child leads (it and what it forked).
            unsafe { libc::kill(-(pid as i32), sig) };
        }
        format!("signal {sig} to pid {pid}")
    }

    fn figures(&mut self, stopping: bool) -> HostFigures {
        let Some(run) = self.run.as_mut() else {
            return HostFigures::default();
        };
        let rss: Vec<u64> = run.rss_kib.values().copied().collect();
        if stopping {
            stop_agents(&mut run.agents);
        }
        HostFigures {
            agent_pids: run.pids.clone(),
            cpu_ms_agents: children_cpu_ms() - run.cpu_before_ms,
            agent_rss_kib_median: median_u64(&rss),
            network: run.network.clone(),
        }
    }

    /// Stops the run's agents, undoes its network faults and removes its files.
    fn end_run(&mut self) {
        self.net.clear();
        if let Some(mut run) = self.run.take() {
            stop_agents(&mut run.agents);
            end_orphans();
            run.files.remove();
            info!(run = %run.id, "run ended on this worker");
        }
    }
}

/// A Start's agents, refused whole if one names a slot twice or a slot already running.
fn check_new_slots(agents: &[AgentOrder], running: &BTreeMap<u32, Child>) -> anyhow::Result<()> {
    let mut seen = HashSet::new();
    for a in agents {
        if !seen.insert(a.slot) {
            anyhow::bail!("the start order names slot {} twice", a.slot);
        }
        if running.contains_key(&a.slot) {
            anyhow::bail!("slot {} already runs an agent here", a.slot);
        }
    }
    Ok(())
}

/// SIGKILL to the process group an agent leads: the agent and whatever it forked.
fn kill_group(child: &mut Child) {
    // SAFETY: signalling the group of our own unreaped child, whose pid is its group's id.
    if unsafe { libc::kill(-(child.id() as libc::pid_t), libc::SIGKILL) } != 0 {
        let _ = child.kill();
    }
}

/// The most ended orphans reaped in one tick.
const MAX_STRAYS_PER_TICK: usize = 64;

/// Reaps what the agents forked and left to this subreaper once it has ended (each would stay a
/// zombie until the run's end); a child that is one of the run's agents is left to its own
/// handle (peeked at with WNOWAIT, never reaped here).
fn reap_strays(is_agent: impl Fn(u32) -> bool) {
    for _ in 0..MAX_STRAYS_PER_TICK {
        // SAFETY: a zeroed siginfo for waitid to fill; WNOWAIT leaves the child waitable.
        let mut info: libc::siginfo_t = unsafe { std::mem::zeroed() };
        let flags = libc::WEXITED | libc::WNOHANG | libc::WNOWAIT;
        // SAFETY: waitid on any child of ours, with a valid siginfo pointer.
        let r = unsafe { libc::waitid(libc::P_ALL, 0, &mut info, flags) };
        // SAFETY: waitid filled `info` (a pid of 0 when no child has ended).
        let pid = unsafe { info.si_pid() };
        if r != 0 || pid <= 0 || is_agent(pid as u32) {
            return;
        }
        // SAFETY: reaping the ended child just seen, which is no agent's handle.
        unsafe { libc::waitpid(pid, std::ptr::null_mut(), libc::WNOHANG) };
    }
}

/// The pids whose parent is this process (from /proc).
fn own_children() -> Vec<libc::pid_t> {
    let me = std::process::id() as libc::pid_t;
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    dir.flatten()
        .filter_map(|e| e.file_name().to_str()?.parse::<libc::pid_t>().ok())
        .filter(|p| {
            std::fs::read_to_string(format!("/proc/{p}/stat"))
                .ok()
                .and_then(|s| {
                    s.rsplit(')')
                        .next()?
                        .split_whitespace()
                        .nth(1)?
                        .parse()
                        .ok()
                })
                == Some(me)
        })
        .collect()
}

/// Ends what the agents forked and left behind (orphans reparented to this subreaper, a
/// process that left its agent's group included), and reaps them.
fn end_orphans() {
    for pid in own_children() {
        // SAFETY: signalling and reaping a child of ours (the run's agents are reaped already).
        unsafe {
            libc::kill(pid, libc::SIGKILL);
            libc::waitpid(pid, std::ptr::null_mut(), 0);
        }
    }
}

/// SIGKILL to every agent's group first, then waits for each, so that they end side by side.
fn stop_agents(agents: &mut BTreeMap<u32, Child>) {
    for c in agents.values_mut() {
        kill_group(c);
    }
    for c in agents.values_mut() {
        let _ = c.wait();
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        self.end_run();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn order(slot: u32) -> AgentOrder {
        AgentOrder {
            slot,
            input: 0,
            key: String::new(),
            command: None,
        }
    }

    #[test]
    fn a_start_naming_a_slot_twice_or_a_running_slot_is_refused_whole() {
        let none = BTreeMap::new();
        assert!(check_new_slots(&[order(0), order(1)], &none).is_ok());
        let e = check_new_slots(&[order(0), order(1), order(0)], &none).unwrap_err();
        assert!(e.to_string().contains("slot 0 twice"), "{e}");
        let mut running = BTreeMap::new();
        running.insert(1, std::process::Command::new("true").spawn().unwrap());
        let e = check_new_slots(&[order(1)], &running).unwrap_err();
        assert!(e.to_string().contains("already runs"), "{e}");
        for c in running.values_mut() {
            let _ = c.wait();
        }
    }
}
