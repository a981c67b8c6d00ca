//! The multi-process runtime's supervisor: creates the run's iceoryx2 domain and services,
//! starts the world-server, the scheduler and one robot-agent per robot as OS processes (tokio),
//! waits for the outcome, stops everything, removes the run's shared memory, builds the report.

use crate::faults::{FaultKind, FaultPlan, Firing};
use crate::inprocess::RunLog;
use crate::report::{FinalRobot, Outcome, Report};
use crate::run_files::{clean_stale_runs, write_private_file, RunFiles};
use crate::scenario::Scenario;
use anyhow::{bail, Context};
use messages::link::IceoryxInjector;
use messages::uds::UdsInjector;
use messages::{Bus, Domain, Role};
use messages::{ControlMsg, InjectorLink, Transport};
use scheduler::process::{SchedulerSetup, SchedulerSummary};
use scheduler::Delay;
use serde::Serialize;
use std::path::PathBuf;
use std::process::Stdio;
use std::time::{Duration, Instant};
use tokio::process::{Child, Command};
use tracing::{debug, info, warn};
use world_server::process::{WorldSetup, WorldSummary};

#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Folder holding the `world-server`, `scheduler` and `robot-agent` executables.
    pub bin_dir: PathBuf,
    pub look_delay: Delay,
    pub land_delay: Delay,
    /// Give up (and report a timeout) after this long.
    pub wall_limit: Duration,
    /// Report a run as stuck after this long without any message.
    pub stall: Duration,
    pub transport: Transport,
    /// Record a `CycleRecord` for every cycle (for `--trace` and `--latency`).
    pub trace_cycles: bool,
    /// Draw the grid live in the terminal (standard error).
    pub watch: bool,
    /// Show a progress line on standard error (only when it is a terminal).
    pub progress: bool,
    /// Niceness added to the agent processes (0: none). The world-server and the scheduler are
    /// the pipeline's serial stages; on a busy machine they should not queue behind runnable
    /// agents (on 2 cores, 10 gave +20 % cycles/s at N = 256 and a lower median at N = 8).
    pub agent_nice: i32,
}

/// The agents' niceness unless told otherwise (see `RunOptions::agent_nice`).
pub const DEFAULT_AGENT_NICE: i32 = 10;

/// Per-role process figures.
#[derive(Clone, Debug, Default, Serialize)]
pub struct ProcessFigures {
    /// The run's id: its shared memory is `/dev/shm/r<id>_*` and `/dev/shm/robots-run-<id>*`.
    pub run_id: String,
    pub world_server_pid: u32,
    pub scheduler_pid: u32,
    pub agent_pids: Vec<u32>,
    pub cpu_ms_world_server: f64,
    pub cpu_ms_scheduler: f64,
    pub cpu_ms_agents_total: f64,
    pub agent_rss_kib_median: u64,
    pub agent_pss_kib_median: u64,
    pub agent_fds_median: u64,
    pub shared_memory_kib: u64,
    pub all_connected_ms: f64,
    /// From all agents connected to the end of the run: the time the swarm was scheduled.
    pub scheduling_ms: f64,
}

/// What the world-server refused or was made to do by faults.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Integrity {
    /// Moves refused: repeated cycles, unknown slots, not a single step, or forged.
    pub refused_moves: u64,
    /// Moves or hellos from a process that does not own the slot it names.
    pub forged_moves: u64,
    /// Moves lost by fault injection (the robot did a null move).
    pub dropped_moves: u64,
    /// Transient faults applied (teleports and swaps).
    pub teleports: u64,
}

pub struct MultiResult {
    pub report: Report,
    pub integrity: Integrity,
    /// Every fault injected, in order.
    pub faults: Vec<FaultRecord>,
    pub processes: ProcessFigures,
    pub log: RunLog,
    /// Every cycle that reached the world-server, when `trace_cycles` was asked for.
    pub cycles: Vec<world_server::cycle_trace::CycleRecord>,
}

/// One injected fault, as the report lists it.
#[derive(Clone, Debug, Serialize)]
pub struct FaultRecord {
    pub kind: String,
    /// The robot hit, or none for a fault of a role (the scheduler).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub robot: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub other: Option<u32>,
    /// Milliseconds after all agents connected.
    pub at_ms: f64,
    pub trigger: String,
    pub effect: String,
    /// Transient faults: every robot's position (by slot) right after the fault, the
    /// configuration the swarm had to recover from.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub configuration_after: Option<Vec<[i64; 2]>>,
}

/// The run's processes and how to start each again, lent to the injector for one step.
struct RunProcesses<'a> {
    agents: &'a mut [Child],
    pids: &'a mut [u32],
    sched: &'a mut Child,
    world: &'a mut Child,
    spawn_agent: &'a dyn Fn(usize) -> anyhow::Result<Child>,
    spawn_scheduler: &'a dyn Fn(u64) -> anyhow::Result<Child>,
    spawn_world: &'a dyn Fn(bool) -> anyhow::Result<Child>,
}

enum Later {
    Restart { slot: usize, record: usize },
    RestartScheduler { record: usize },
    RestartWorld { record: usize },
    Resume { slot: usize, record: usize },
}

/// Executes the fault plan: follows the world's notes, fires faults, restarts and resumes.
struct Injector<'a> {
    ports: Box<dyn InjectorLink + 'a>,
    plan: FaultPlan,
    alive: Vec<bool>,
    connected_at: Option<Instant>,
    moves: u64,
    later: Vec<(Instant, Later)>,
    records: Vec<FaultRecord>,
    /// Every robot's position, followed from the world's notes.
    positions: Vec<grid::Point>,
    /// The world has ended the run: agents leaving now is expected.
    finished: bool,
    scratch: Vec<messages::Cell>,
    scheduler_restarts: u64,
    /// The world-server is down between a crash and its restart.
    world_down: bool,
    /// Followed from the notes, for the live view and the progress line.
    activations: u64,
    epochs: world_server::Epochs,
}

impl<'a> Injector<'a> {
    fn new(
        ports: Box<dyn InjectorLink + 'a>,
        plan: FaultPlan,
        positions: Vec<grid::Point>,
    ) -> Injector<'a> {
        let n = positions.len();
        Injector {
            activations: 0,
            epochs: world_server::Epochs::new(n),
            finished: false,
            scratch: Vec::new(),
            scheduler_restarts: 0,
            world_down: false,
            positions,
            ports,
            plan,
            alive: vec![true; n],
            connected_at: None,
            moves: 0,
            later: Vec::new(),
            records: Vec::new(),
        }
    }

    fn control(&mut self, c: ControlMsg) -> anyhow::Result<()> {
        self.ports.control(c)?;
        Ok(())
    }

    fn elapsed_ms(&self) -> f64 {
        self.connected_at
            .map_or(0.0, |t| t.elapsed().as_secs_f64() * 1e3)
    }

    async fn step(&mut self, procs: RunProcesses<'_>) -> anyhow::Result<()> {
        let RunProcesses {
            agents,
            pids,
            sched,
            world,
            spawn_agent,
            spawn_scheduler,
            spawn_world,
        } = procs;
        let mut firings = Vec::new();
        if let Some(h) = self.ports.latest_snapshot(&mut self.scratch)? {
            if h.finished == 1 {
                self.finished = true;
            }
        }
        if !self.ports.follows_notes() && self.connected_at.is_none() {
            // No fault needs the notes: count time from the first step.
            self.connected_at = Some(Instant::now());
        }
        while let Some(note) = self.ports.next_note()? {
            // Cycles going on mean the agents are connected, even if that note was missed.
            if self.connected_at.is_none()
                && matches!(note.kind, messages::NOTE_RECEIVED | messages::NOTE_APPLIED)
            {
                self.connected_at = Some(Instant::now());
            }
            if matches!(note.kind, messages::NOTE_APPLIED | messages::NOTE_DROPPED) {
                self.epochs.completed(note.slot as usize);
            }
            if note.kind == messages::NOTE_RECEIVED {
                self.activations += 1;
            }
            match note.kind {
                messages::NOTE_ALL_CONNECTED => self.connected_at = Some(Instant::now()),
                messages::NOTE_FINISHED => self.finished = true,
                messages::NOTE_APPLIED if note.dir != 0 => {
                    self.moves += 1;
                    if let (Some(p), Some(mv)) = (
                        self.positions.get_mut(note.slot as usize),
                        grid::Move::from_code(note.dir),
                    ) {
                        *p = p.step(mv);
                    }
                }
                messages::NOTE_TELEPORTED => {
                    if let Some(p) = self.positions.get_mut(note.slot as usize) {
                        *p = grid::Point::new(note.x, note.y);
                    }
                    if note.last_of_batch == 1 {
                        let config: Vec<[i64; 2]> =
                            self.positions.iter().map(|p| [p.x, p.y]).collect();
                        if let Some(r) = self.records.iter_mut().rev().find(|r| {
                            (r.kind == "teleport" || r.kind == "swap")
                                && r.configuration_after.is_none()
                        }) {
                            r.configuration_after = Some(config);
                        }
                    }
                }
                messages::NOTE_RECEIVED if self.connected_at.is_some() => {
                    firings.extend(self.plan.on_activation(note.slot, &self.alive));
                }
                _ => {}
            }
        }
        if self.connected_at.is_none() || self.finished {
            return Ok(());
        }
        let restarting: Vec<usize> = self
            .later
            .iter()
            .filter_map(|(_, l)| match l {
                Later::Restart { slot, .. } => Some(*slot),
                Later::Resume { .. }
                | Later::RestartScheduler { .. }
                | Later::RestartWorld { .. } => None,
            })
            .collect();
        for slot in 0..agents.len() {
            if !self.alive[slot] || restarting.contains(&slot) {
                continue;
            }
            if let Ok(Some(status)) = agents[slot].try_wait() {
                warn!(slot, %status, "an agent exited by itself; treating it as crash-stopped");
                self.alive[slot] = false;
                self.control(ControlMsg {
                    kind: messages::CONTROL_CRASHED,
                    slot: slot as u32,
                    ..Default::default()
                })?;
                self.records.push(FaultRecord {
                    kind: "unexpected-exit".into(),
                    robot: Some(slot as u32),
                    other: None,
                    at_ms: self.elapsed_ms(),
                    trigger: "the agent process exited by itself".into(),
                    effect: format!(
                        "pid {} ended ({status}); the robot stays as an obstacle",
                        pids[slot]
                    ),
                    configuration_after: None,
                });
            }
        }
        // A scheduler that dies on its own (not by a fault of ours) is restarted at once: the
        // run carries on, and the report says so.
        let scheduler_restart_pending = self
            .later
            .iter()
            .any(|(_, l)| matches!(l, Later::RestartScheduler { .. }));
        if !scheduler_restart_pending {
            let pid = sched.id().unwrap_or(0);
            if let Ok(Some(status)) = sched.try_wait() {
                warn!(%status, "the scheduler exited by itself; restarting it");
                self.ports.remove_dead()?;
                self.scheduler_restarts += 1;
                *sched = spawn_scheduler(self.scheduler_restarts)?;
                self.records.push(FaultRecord {
                    kind: "unexpected-exit".into(),
                    robot: None,
                    other: None,
                    at_ms: self.elapsed_ms(),
                    trigger: "the scheduler process exited by itself".into(),
                    effect: format!(
                        "pid {pid} ended ({status}); restarted as pid {}",
                        sched.id().unwrap_or(0)
                    ),
                    configuration_after: None,
                });
            }
        }
        firings.extend(
            self.plan
                .due(self.elapsed_ms() as u64, self.moves, &self.alive),
        );
        for f in firings {
            if f.spec.kind == FaultKind::CrashWorldServer {
                let pid = world.id().unwrap_or(0);
                let _ = world.start_kill();
                let _ = world.wait().await;
                self.world_down = true;
                let record = self.records.len();
                self.later.push((
                    Instant::now() + Duration::from_millis(f.spec.delay_ms),
                    Later::RestartWorld { record },
                ));
                self.records.push(FaultRecord {
                    kind: f.spec.kind.name().to_string(),
                    robot: None,
                    other: None,
                    at_ms: self.elapsed_ms(),
                    trigger: f.trigger,
                    effect: format!("SIGKILL to the world-server (pid {pid}); restart from its journal after {} ms", f.spec.delay_ms),
                    configuration_after: None,
                });
                continue;
            }
            if f.spec.kind == FaultKind::CrashScheduler {
                let pid = sched.id().unwrap_or(0);
                let _ = sched.start_kill();
                let _ = sched.wait().await;
                let record = self.records.len();
                self.later.push((
                    Instant::now() + Duration::from_millis(f.spec.delay_ms),
                    Later::RestartScheduler { record },
                ));
                self.records.push(FaultRecord {
                    kind: f.spec.kind.name().to_string(),
                    robot: None,
                    other: None,
                    at_ms: self.elapsed_ms(),
                    trigger: f.trigger,
                    effect: format!(
                        "SIGKILL to the scheduler (pid {pid}); restart after {} ms",
                        f.spec.delay_ms
                    ),
                    configuration_after: None,
                });
                continue;
            }
            self.fire(f, agents, pids).await?;
        }
        let now = Instant::now();
        let (due, rest): (Vec<_>, Vec<_>) = std::mem::take(&mut self.later)
            .into_iter()
            .partition(|(t, _)| *t <= now);
        self.later = rest;
        for (_, l) in due {
            match l {
                Later::Restart { slot, record } => {
                    // The killed agent's node still holds its ports: free them first.
                    let cleaned = self.ports.remove_dead()?;
                    debug!(cleaned, "removed dead nodes before a restart");
                    // Tell the world to expect a new process for this slot, then start it.
                    self.control(ControlMsg {
                        kind: messages::CONTROL_RESTARTED,
                        slot: slot as u32,
                        ..Default::default()
                    })?;
                    agents[slot] = spawn_agent(slot)?;
                    pids[slot] = agents[slot].id().unwrap_or(0);
                    let at = self.elapsed_ms();
                    self.records[record].effect.push_str(&format!(
                        "; restarted as pid {} at {:.0} ms",
                        pids[slot], at
                    ));
                }
                Later::RestartWorld { record } => {
                    let cleaned = self.ports.remove_dead()?;
                    debug!(
                        cleaned,
                        "removed dead nodes before restarting the world-server"
                    );
                    *world = spawn_world(true)?;
                    self.world_down = false;
                    let at = self.elapsed_ms();
                    let pid = world.id().unwrap_or(0);
                    self.records[record]
                        .effect
                        .push_str(&format!("; restarted as pid {pid} at {at:.0} ms"));
                }
                Later::RestartScheduler { record } => {
                    let cleaned = self.ports.remove_dead()?;
                    debug!(
                        cleaned,
                        "removed dead nodes before restarting the scheduler"
                    );
                    self.scheduler_restarts += 1;
                    *sched = spawn_scheduler(self.scheduler_restarts)?;
                    let at = self.elapsed_ms();
                    let pid = sched.id().unwrap_or(0);
                    self.records[record]
                        .effect
                        .push_str(&format!("; restarted as pid {pid} at {at:.0} ms"));
                }
                Later::Resume { slot, record } => {
                    // SAFETY: signalling a child process of ours.
                    unsafe { libc::kill(pids[slot] as i32, libc::SIGCONT) };
                    let at = self.elapsed_ms();
                    self.records[record]
                        .effect
                        .push_str(&format!("; resumed at {at:.0} ms"));
                }
            }
        }
        Ok(())
    }

    async fn fire(
        &mut self,
        f: Firing,
        agents: &mut [Child],
        pids: &mut [u32],
    ) -> anyhow::Result<()> {
        let slot = f.slot as usize;
        let record = self.records.len();
        let after = Instant::now() + Duration::from_millis(f.spec.delay_ms);
        let effect = match f.spec.kind {
            FaultKind::CrashStop | FaultKind::CrashRestart => {
                let pid = pids[slot];
                let _ = agents[slot].start_kill();
                let _ = agents[slot].wait().await;
                if f.spec.kind == FaultKind::CrashStop {
                    self.alive[slot] = false;
                    self.control(ControlMsg {
                        kind: messages::CONTROL_CRASHED,
                        slot: f.slot,
                        ..Default::default()
                    })?;
                    format!("SIGKILL to pid {pid}; the robot stays on its vertex as an obstacle")
                } else {
                    self.later.push((after, Later::Restart { slot, record }));
                    format!("SIGKILL to pid {pid}; restart after {} ms", f.spec.delay_ms)
                }
            }
            FaultKind::Pause => {
                // SAFETY: signalling a child process of ours.
                unsafe { libc::kill(pids[slot] as i32, libc::SIGSTOP) };
                self.later.push((after, Later::Resume { slot, record }));
                format!("SIGSTOP to pid {} for {} ms", pids[slot], f.spec.delay_ms)
            }
            FaultKind::Teleport => {
                let to = f.spec.to.unwrap_or_default();
                self.control(ControlMsg {
                    kind: messages::CONTROL_TELEPORT,
                    slot: f.slot,
                    x: to.x,
                    y: to.y,
                    ..Default::default()
                })?;
                format!("robot moved to {to} without a step")
            }
            FaultKind::Swap => {
                let Some(other) = f.other else { return Ok(()) };
                self.control(ControlMsg {
                    kind: messages::CONTROL_SWAP,
                    slot: f.slot,
                    other,
                    ..Default::default()
                })?;
                format!("positions of robots {} and {other} swapped", f.slot)
            }
            FaultKind::DropMove => {
                self.control(ControlMsg {
                    kind: messages::CONTROL_DROP_NEXT,
                    slot: f.slot,
                    ..Default::default()
                })?;
                "its next computed move is lost (a null move)".to_string()
            }
            // Executed by `step`, which holds the scheduler process.
            FaultKind::CrashScheduler | FaultKind::CrashWorldServer => return Ok(()),
            FaultKind::DuplicateMove => {
                self.control(ControlMsg {
                    kind: messages::CONTROL_DUPLICATE_NEXT,
                    slot: f.slot,
                    ..Default::default()
                })?;
                "its next move is delivered twice".to_string()
            }
        };
        info!(kind = f.spec.kind.name(), robot = f.slot, %effect, "fault injected");
        self.records.push(FaultRecord {
            kind: f.spec.kind.name().to_string(),
            robot: Some(f.slot),
            other: f.other,
            at_ms: self.elapsed_ms(),
            trigger: f.trigger,
            effect,
            configuration_after: None,
        });
        Ok(())
    }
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

fn domain_bytes(id: &str) -> u64 {
    let d = Domain::for_run(id);
    let mut total = 0;
    if let Ok(dir) = std::fs::read_dir("/dev/shm") {
        for e in dir.flatten() {
            if e.file_name().to_string_lossy().starts_with(&d.prefix) {
                total += e.metadata().map(|m| m.len()).unwrap_or(0);
            }
        }
    }
    total
}

fn spawn(cmd: &mut Command, role: &str, nice: i32) -> anyhow::Result<Child> {
    cmd.stdin(Stdio::null()).kill_on_drop(true);
    // SAFETY: prctl and setpriority in the child before exec; the first asks the kernel to
    // kill the child when the launcher dies (no process of a run outlives a launcher killed
    // with SIGKILL), the second only lowers the child's own priority (always permitted).
    unsafe {
        cmd.pre_exec(move || {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
            // The run's files (journal, summaries, traces) are the owner's only.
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

fn proc_mem_kib(pid: u32) -> (u64, u64) {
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

fn proc_fds(pid: u32) -> u64 {
    std::fs::read_dir(format!("/proc/{pid}/fd"))
        .map(|d| d.count() as u64)
        .unwrap_or(0)
}

/// Per-agent figures from /proc, refreshed while the agents live.
struct AgentSampler {
    rss: Vec<u64>,
    pss: Vec<u64>,
    fds: Vec<u64>,
    shared_kib: u64,
    /// Which agents the next sample reads (a few per tick, in turn).
    cursor: usize,
}

/// Agents read per sample: reading /proc for all of 256 agents every half second took a fifth
/// of this machine's CPU (perf), so a rotating few are read and the medians come from them.
const AGENTS_PER_SAMPLE: usize = 8;

impl AgentSampler {
    fn new(n: usize) -> AgentSampler {
        AgentSampler {
            rss: vec![0; n],
            pss: vec![0; n],
            fds: vec![0; n],
            shared_kib: 0,
            cursor: 0,
        }
    }

    fn sample(&mut self, pids: &[u32], run_id: &str) {
        self.shared_kib = self.shared_kib.max(domain_bytes(run_id) / 1024);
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

/// CPU milliseconds of every child process this launcher has waited for so far.
fn children_cpu_ms() -> f64 {
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: `ru` is a valid rusage to write into.
    unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut ru) };
    let t = |tv: libc::timeval| tv.tv_sec as f64 * 1e3 + tv.tv_usec as f64 / 1e3;
    t(ru.ru_utime) + t(ru.ru_stime)
}

/// The median of the values sampled (0 = never sampled).
fn median_u64(v: Vec<u64>) -> u64 {
    let mut v: Vec<u64> = v.into_iter().filter(|&x| x > 0).collect();
    v.sort_unstable();
    v.get(v.len() / 2).copied().unwrap_or(0)
}

fn pattern_arg(s: &Scenario) -> String {
    s.pattern
        .iter()
        .map(|p| format!("{},{}", p.x, p.y))
        .collect::<Vec<_>>()
        .join(";")
}

/// Runs a scenario as separate processes. The run's files (setup, journal, summaries) live in
/// a private work folder of its own, removed at the end with the run's shared memory.
pub async fn run_multiprocess(scn: &Scenario, opts: &RunOptions) -> anyhow::Result<MultiResult> {
    for name in ["world-server", "scheduler", "robot-agent"] {
        let p = opts.bin_dir.join(name);
        if !p.is_file() {
            bail!(
                "{} is missing: the process binaries live beside `launch`; build them all with \
                 `cargo build --release --workspace`",
                p.display()
            );
        }
    }
    if opts.transport == Transport::Uds && !scn.faults.is_empty() {
        bail!(
            "fault injection needs the iceoryx2 transport: the Unix-socket peer exists for \
             comparison and does not reconnect restarted processes (drop --transport uds or \
             the faults)"
        );
    }
    let started = Instant::now();
    let start_ns = messages::monotonic_ns();
    raise_fd_limit();
    let temp = std::env::temp_dir();
    let cleaned = clean_stale_runs(&temp);
    if cleaned > 0 {
        info!(
            cleaned,
            "removed shared memory of earlier runs whose launcher died"
        );
    }
    let mut files = RunFiles::create(&temp)?;
    let result = supervise(scn, opts, &mut files, started, start_ns).await;
    files.remove();
    result
}

async fn supervise(
    scn: &Scenario,
    opts: &RunOptions,
    files: &mut RunFiles,
    started: Instant,
    start_ns: u64,
) -> anyhow::Result<MultiResult> {
    let n = scn.robots();
    let children_before_ms = children_cpu_ms();
    let work = files.work.clone();
    let work = work.as_path();
    let id = files.id.clone();
    let id = id.as_str();
    let domain = files.domain().clone();
    // Under iceoryx2 the launcher creates every service with limits sized for N and holds them
    // for the run; the Unix-socket servers create their own sockets in the run's folder.
    let bus = match opts.transport {
        Transport::Iceoryx2 => Some(Bus::new(&domain, Role::Launcher, n)?),
        Transport::Uds => None,
    };
    let services = match &bus {
        Some(b) => Some(b.create_services()?),
        None => None,
    };
    files.restrict_shared_memory();
    let trace_path = work.join("cycles.bin");

    let world_setup = WorldSetup {
        run_id: id.to_string(),
        positions: scn.positions.clone(),
        teams: scn.teams.clone(),
        pattern: scn.pattern.clone(),
        max_activations: scn.activation_budget(),
        stall_ms: opts.stall.as_millis() as u64,
        wall_limit_ms: opts.wall_limit.as_millis() as u64,
        journal: work.join("journal.bin"),
        recover: false,
        transport: opts.transport,
        trace: opts.trace_cycles.then(|| trace_path.clone()),
    };
    let sched_setup = SchedulerSetup {
        run_id: id.to_string(),
        robots: n,
        policy: scn.policy,
        seed: scn.seed,
        ssync_probability: scn.ssync_probability,
        look_delay: opts.look_delay,
        land_delay: opts.land_delay,
        resume: false,
        seq_base: 0,
        transport: opts.transport,
    };
    let world_json = work.join("world-setup.json");
    let sched_json = work.join("scheduler-setup.json");
    let world_out = work.join("world-summary.json");
    let sched_out = work.join("schedule.bin");
    write_private_file(&world_json, &serde_json::to_vec(&world_setup)?)?;
    write_private_file(&sched_json, &serde_json::to_vec(&sched_setup)?)?;
    let world_restarts = std::cell::Cell::new(0u32);

    let bin = |name: &str| opts.bin_dir.join(name);
    // A restarted world-server recovers from its journal.
    let spawn_world = |recover: bool| -> anyhow::Result<Child> {
        let setup_path = if recover {
            world_restarts.set(world_restarts.get() + 1);
            let p = work.join(format!("world-setup-recover-{}.json", world_restarts.get()));
            let again = WorldSetup {
                recover: true,
                ..world_setup.clone()
            };
            write_private_file(&p, &serde_json::to_vec(&again)?)?;
            p
        } else {
            world_json.clone()
        };
        spawn(
            Command::new(bin("world-server"))
                .arg("--setup")
                .arg(setup_path)
                .arg("--summary")
                .arg(&world_out),
            "world-server",
            0,
        )
    };
    // The injector subscribes before any process starts, so that it cannot miss the world's
    // "all connected" note (with fast start-ups it could, and then no fault ever fired).
    let follow_notes = !scn.faults.is_empty() || opts.watch || opts.progress;
    let links: Box<dyn InjectorLink + '_> = match &bus {
        Some(bus) => Box::new(IceoryxInjector {
            ports: bus.injector_ports(follow_notes)?,
            bus,
        }),
        None => Box::new(UdsInjector::new(domain.root(), follow_notes)),
    };
    let mut world = spawn_world(false)?;
    // A restarted scheduler resumes: agents are connected, and its cycle ids start above
    // every earlier one.
    let spawn_scheduler = |restart: u64| -> anyhow::Result<Child> {
        let setup_path = if restart == 0 {
            sched_json.clone()
        } else {
            let resumed = SchedulerSetup {
                resume: true,
                seq_base: restart << 40,
                ..sched_setup.clone()
            };
            let p = work.join(format!("scheduler-setup-{restart}.json"));
            write_private_file(&p, &serde_json::to_vec(&resumed)?)?;
            p
        };
        spawn(
            Command::new(bin("scheduler"))
                .arg("--setup")
                .arg(setup_path)
                .arg("--summary")
                .arg(&sched_out),
            "scheduler",
            0,
        )
    };
    let mut sched = spawn_scheduler(0)?;
    let pattern = pattern_arg(scn);
    let spawn_agent = |slot: usize| {
        let mut cmd = Command::new(bin("robot-agent"));
        cmd.arg("--run-id")
            .arg(id)
            .arg("--slot")
            .arg(slot.to_string())
            .arg("--robots")
            .arg(n.to_string());
        cmd.arg("--team")
            .arg(scn.teams[slot].to_string())
            .arg("--pattern")
            .arg(&pattern)
            .arg("--transport")
            .arg(opts.transport.name());
        spawn(&mut cmd, "robot-agent", opts.agent_nice)
    };
    let mut agents = Vec::with_capacity(n);
    for slot in 0..n {
        agents.push(spawn_agent(slot)?);
    }
    let mut figures = ProcessFigures {
        run_id: id.to_string(),
        world_server_pid: world.id().unwrap_or(0),
        scheduler_pid: sched.id().unwrap_or(0),
        agent_pids: agents.iter().map(|a| a.id().unwrap_or(0)).collect(),
        ..Default::default()
    };
    info!(robots = n, run = id, "processes started");

    // The world-server ends the run itself at the wall limit; this is the last resort.
    let deadline = tokio::time::sleep(opts.wall_limit + Duration::from_secs(30));
    // Both streams exist for the whole run, so a signal that arrives while the loop is busy
    // elsewhere is still seen.
    let mut terminate = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
        .context("installing the SIGTERM handler")?;
    let mut interrupt = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::interrupt())
        .context("installing the SIGINT handler")?;
    tokio::pin!(deadline);
    let mut interrupted = false;
    let mut timed_out = false;
    // Sample the agents every half second while the run goes (they leave as soon as it ends):
    // memory and descriptors from the latest sample, CPU as the most each agent had used.
    let mut sampler = AgentSampler::new(figures.agent_pids.len());
    let mut tick = tokio::time::interval(Duration::from_millis(500));
    // The injector also watches for agents that die on their own: they are reported and
    // treated as crash-stopped, so the run ends as stuck instead of waiting for them.
    let mut injector = Injector::new(
        links,
        FaultPlan::new(scn.faults.clone(), scn.seed),
        scn.positions.clone(),
    );
    let fault_period = if scn.faults.is_empty() { 10 } else { 1 };
    let mut view = opts.watch.then(|| crate::watch::TerminalView::new(10));
    let title = format!("{n} robots, multi-process over {}", opts.transport.name());
    let bar = if opts.progress && !opts.watch {
        let b = indicatif::ProgressBar::new_spinner();
        b.enable_steady_tick(Duration::from_millis(200));
        b
    } else {
        indicatif::ProgressBar::hidden()
    };
    let mut fault_tick = tokio::time::interval(Duration::from_millis(fault_period));
    let world_status = loop {
        let mut inject = false;
        tokio::select! {
            s = world.wait(), if !injector.world_down => break Some(s),
            _ = interrupt.recv() => { interrupted = true; break None }
            _ = terminate.recv() => { interrupted = true; break None }
            _ = &mut deadline => { timed_out = true; break None }
            _ = tick.tick() => sampler.sample(&figures.agent_pids, id),
            _ = fault_tick.tick() => inject = true,
        }
        if inject {
            injector
                .step(RunProcesses {
                    agents: &mut agents,
                    pids: &mut figures.agent_pids,
                    sched: &mut sched,
                    world: &mut world,
                    spawn_agent: &spawn_agent,
                    spawn_scheduler: &spawn_scheduler,
                    spawn_world: &spawn_world,
                })
                .await?;
            if let Some(v) = view.as_mut() {
                v.draw(
                    &crate::watch::ViewState {
                        positions: &injector.positions,
                        teams: &scn.teams,
                        moves: injector.moves,
                        activations: injector.activations,
                        epochs: injector.epochs.count(),
                        stage: None,
                        collisions: None,
                        title: &title,
                    },
                    false,
                );
            }
            bar.set_message(format!(
                "{} moves, {} activations, {} epochs",
                injector.moves,
                injector.activations,
                injector.epochs.count()
            ));
        }
    };
    bar.finish_and_clear();
    let fault_records = std::mem::take(&mut injector.records);
    sampler.sample(&figures.agent_pids, id);
    figures.agent_rss_kib_median = median_u64(sampler.rss.clone());
    figures.agent_pss_kib_median = median_u64(sampler.pss.clone());
    figures.agent_fds_median = median_u64(sampler.fds.clone());

    figures.shared_memory_kib = sampler.shared_kib;

    if world_status.is_some() {
        let _ = tokio::time::timeout(Duration::from_secs(10), sched.wait()).await;
    }
    // Agents leave by themselves on the final snapshot; whoever has not after a grace period
    // is killed.
    let grace = Instant::now() + Duration::from_secs(2);
    for a in &mut agents {
        let left = grace.saturating_duration_since(Instant::now());
        if tokio::time::timeout(left, a.wait()).await.is_err() {
            let _ = a.start_kill();
            let _ = a.wait().await;
        }
    }
    for p in [&mut world, &mut sched] {
        if p.try_wait().ok().flatten().is_none() {
            let _ = p.start_kill();
            let _ = p.wait().await;
        }
    }
    // Every process of the run has been waited for: their CPU is in our children's rusage.
    let children_ms = children_cpu_ms() - children_before_ms;
    drop(injector);
    drop(services);
    drop(bus);
    if interrupted {
        bail!(
            "interrupted (SIGINT or SIGTERM); every process was stopped and the run's shared memory removed"
        );
    }
    let wall_ms = started.elapsed().as_secs_f64() * 1e3;
    let summary: Option<WorldSummary> = std::fs::read(&world_out)
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok());
    let sched_summary: Option<SchedulerSummary> = std::fs::read(&sched_out).ok().and_then(|b| {
        bincode::serde::decode_from_slice(&b, bincode::config::standard())
            .ok()
            .map(|(s, _)| s)
    });
    // A journal damaged in the middle is never cut: the run stops, and its folder (journal and
    // the world-server's copy) stays for the user.
    let journal = world_server::journal::read_journal(&world_setup.journal);
    if let Err(e @ world_server::journal::JournalError::Corrupt { .. }) = &journal {
        files.keep_work_folder();
        bail!("{e}; the run's files are kept in {}", work.display());
    }
    let Some(summary) = summary else {
        if timed_out {
            bail!("the run did not finish within {:?}", opts.wall_limit);
        }
        bail!(
            "the world-server ended without a summary ({:?})",
            world_status
        );
    };
    let journal = journal
        .with_context(|| format!("reading the journal {}", world_setup.journal.display()))?;
    let sched_summary = sched_summary.unwrap_or(SchedulerSummary {
        activations_sent: 0,
        injected_look_delay_us: 0,
        injected_land_delay_us: 0,
        cpu_ms: 0.0,
    });
    figures.cpu_ms_world_server = summary.cpu_ms;
    // The agents' CPU: all the run's children less the world-server and the scheduler (their
    // own accounts; processes restarted by faults count with the agents).
    figures.cpu_ms_agents_total = (children_ms - summary.cpu_ms - sched_summary.cpu_ms).max(0.0);
    figures.cpu_ms_scheduler = sched_summary.cpu_ms;
    figures.all_connected_ms = summary.all_connected_ns.saturating_sub(start_ns) as f64 / 1e6;
    figures.scheduling_ms =
        summary.finished_ns.saturating_sub(summary.all_connected_ns) as f64 / 1e6;

    let mut outcome = match summary.outcome.as_str() {
        "success" => Outcome::Success,
        "timeout" => Outcome::Timeout,
        _ => Outcome::Stuck,
    };
    if summary.collisions > 0 {
        outcome = Outcome::Collision;
    }
    let report = Report {
        success: outcome == Outcome::Success,
        outcome,
        reason: summary.reason.clone(),
        runtime: "multi-process".into(),
        scheduler: scn.policy.name().to_string(),
        seed: scn.seed,
        robots: n,
        collisions: summary.collisions,
        max_multiplicity_points: summary.max_multiplicity_points,
        moves: summary.moves,
        activations: summary.activations,
        epochs: summary.epochs,
        move_lower_bound: crate::bounds::move_lower_bound(&scn.positions, &scn.teams, &scn.pattern),
        irregular_decisions: summary.irregular_decisions,
        stale_landings: summary.stale_landings,
        max_enabled: None,
        moves_by_stage: summary.moves_by_stage.clone(),
        gathering_vertex: summary.gathering.map(|g| [g.x, g.y]),
        wall_ms,
        final_positions: summary
            .positions
            .iter()
            .zip(&summary.teams)
            .map(|(p, t)| FinalRobot {
                at: [p.x, p.y],
                team: *t,
            })
            .collect(),
    };
    if summary.refused_moves > 0 {
        warn!(
            refused = summary.refused_moves,
            "the world-server refused moves"
        );
    }
    let cycles = if opts.trace_cycles {
        world_server::cycle_trace::read_trace(&trace_path)
            .with_context(|| format!("reading the cycle trace {}", trace_path.display()))?
    } else {
        Vec::new()
    };
    Ok(MultiResult {
        cycles,
        report,
        processes: figures,
        faults: fault_records,
        integrity: Integrity {
            refused_moves: summary.refused_moves,
            forged_moves: summary.forged_moves,
            dropped_moves: summary.dropped_moves,
            teleports: summary.teleports,
        },
        log: RunLog {
            scenario: scn.clone(),
            runtime: "multi-process".into(),
            events: journal.events,
        },
    })
}
