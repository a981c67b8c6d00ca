//! The multi-process runtime's supervisor: creates the run's files and iceoryx2 services, starts
//! the world-server, the scheduler and one robot-agent per robot as OS processes, runs the
//! fault injector until the world-server ends the run, stops everything, removes the run's
//! shared memory and builds the report. It decides no rule and no outcome of the model.

pub mod injector;
pub mod limits;
pub mod processes;
pub mod run_files;

use anyhow::{bail, Context};
use injector::{FaultRecord, Injector};
use messages::{Domain, InjectorLink, Transport};
use model::{Delay, FinalRobot, Outcome, Report, RunLog};
use processes::{children_cpu_ms, median_u64, AgentSampler, Children, Launch};
use run_files::{clean_stale_runs, write_private_file, RunFiles};
use scenario::Scenario;
use scheduler::setup::{SchedulerSetup, SchedulerSummary};
use serde::Serialize;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use tracing::{info, warn};
use world_server::setup::{WorldSetup, WorldSummary};

/// The agents' niceness unless told otherwise (see `RunOptions::agent_nice`).
pub const DEFAULT_AGENT_NICE: i32 = 10;
/// The supervisor gives up this long after the wall limit (the world-server ends the run at
/// the limit itself; this is the last resort).
pub const WALL_LIMIT_GRACE: Duration = Duration::from_secs(30);
/// Agents leave by themselves on the final snapshot; whoever has not after this is killed.
pub const AGENT_EXIT_GRACE: Duration = Duration::from_secs(2);
/// The scheduler is given this long to see the end.
pub const SCHEDULER_EXIT_GRACE: Duration = Duration::from_secs(10);
/// How often /proc is sampled for agent memory and descriptors.
pub const SAMPLE_EVERY: Duration = Duration::from_millis(500);
/// How often the run's shared memory is summed (a listing of /dev/shm, thousands of files at
/// large N: a fifth of the launcher's CPU when done every sample).
pub const SHM_SAMPLE_EVERY: Duration = Duration::from_secs(2);
/// How often the injector looks at the notes with faults (and without).
pub const FAULT_TICK: Duration = Duration::from_millis(1);
pub const IDLE_TICK: Duration = Duration::from_millis(10);

#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Folder holding the `world-server`, `scheduler` and `robot-agent` executables.
    pub bin_dir: PathBuf,
    pub look_delay: Delay,
    pub land_delay: Delay,
    /// Give up (and report a timeout) after this long.
    pub wall_limit: Duration,
    /// Report a run as stuck after this long without any accepted message.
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
    /// An agent command for every robot (`launch run --agent`), over the scenario's.
    pub agent_command: Option<Vec<String>>,
    /// Run the agents on these worker hosts (`launch run --hosts`; zenoh only).
    pub hosts: Option<crate::hosts::HostsPlan>,
}

impl RunOptions {
    /// The options a scenario's own delays give, with the defaults for everything else.
    pub fn for_scenario(scn: &Scenario, bin_dir: PathBuf) -> RunOptions {
        RunOptions {
            bin_dir,
            look_delay: scn.look_delay,
            land_delay: scn.land_delay,
            wall_limit: Duration::from_secs(300),
            stall: Duration::from_secs(3),
            transport: Transport::Iceoryx2,
            trace_cycles: false,
            watch: false,
            progress: false,
            agent_nice: DEFAULT_AGENT_NICE,
            agent_command: None,
            hosts: None,
        }
    }
}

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
    /// The fewest and the most descriptors any agent held, counted once all had connected for
    /// every agent, or above `processes::CENSUS_EVERY_AGENT_UP_TO` agents for that many spread
    /// over the slots (0 when the run ended before that).
    pub agent_fds_min: u64,
    pub agent_fds_max: u64,
    pub shared_memory_kib: u64,
    pub all_connected_ms: f64,
    /// From all agents connected to the end of the run: the time the swarm was scheduled.
    pub scheduling_ms: f64,
}

impl ProcessFigures {
    /// The run's id and its processes' pids once they are started.
    fn of_start(run_id: &str, children: &Children) -> ProcessFigures {
        ProcessFigures {
            run_id: run_id.to_string(),
            world_server_pid: children.world_pid(),
            scheduler_pid: children.scheduler_pid(),
            agent_pids: children.agent_pids.clone(),
            ..Default::default()
        }
    }

    /// The agents' figures from the run's samples, and their pids at the end.
    fn take_agents(&mut self, sampler: &AgentSampler, agent_pids: &[u32]) {
        self.agent_rss_kib_median = median_u64(&sampler.rss);
        self.agent_pss_kib_median = median_u64(&sampler.pss);
        self.agent_fds_median = median_u64(&sampler.fds);
        (self.agent_fds_min, self.agent_fds_max) = sampler.census_fds_range();
        self.shared_memory_kib = sampler.shared_kib;
        self.agent_pids = agent_pids.to_vec();
    }
}

/// What the world-server refused or was made to do by faults.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Integrity {
    /// Moves refused: repeated cycles, unknown slots, not a single step, or forged.
    pub refused_moves: u64,
    /// Moves or hellos from a process that does not own the slot it names.
    pub forged_moves: u64,
    /// Control messages and landing orders that did not verify (not from the launcher or the
    /// scheduler, or copies), refused by the world-server.
    pub forged_control: u64,
    pub forged_landings: u64,
    /// Processes outside the run that opened its iceoryx2 services (their pids): a process of
    /// the run's user can take a service's free port slots (`docs/security.md`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub foreign_processes: Vec<u32>,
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
    pub cycles: Vec<model::cycle_trace::CycleRecord>,
    /// Each worker host's share and figures (`--hosts` runs; empty otherwise).
    pub hosts: Vec<crate::hosts::remote::HostReport>,
}

/// Bytes of the run's shared memory in `/dev/shm`.
fn domain_bytes(domain: &Domain) -> u64 {
    let Ok(dir) = std::fs::read_dir(run_files::SHM_DIR) else {
        return 0;
    };
    dir.flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(&domain.prefix))
        .map(|e| e.metadata().map(|m| m.len()).unwrap_or(0))
        .sum()
}

/// Why this run cannot carry out these faults, if it cannot: iceoryx2 and zenoh re-admit
/// restarted processes (the Unix-socket peer exists for comparison and does not); network
/// faults need worker hosts (`hosts` of them) and name one of them.
pub fn faults_refused_by(
    transport: Transport,
    faults: &[scenario::faults::FaultSpec],
    hosts: usize,
) -> Option<String> {
    if faults.is_empty() {
        return None;
    }
    if transport == Transport::Uds {
        return Some(
            "fault injection needs the iceoryx2 or zenoh transport: the Unix-socket peer exists \
             for comparison and does not reconnect restarted processes (drop --transport uds or \
             the faults)"
                .into(),
        );
    }
    let net = faults.iter().find(|f| f.kind.is_network())?;
    if hosts == 0 {
        return Some(format!(
            "{} is a network fault between hosts: it needs a run across hosts (--hosts)",
            net.kind.name()
        ));
    }
    faults
        .iter()
        .find(|f| f.kind.is_network() && f.host as usize >= hosts)
        .map(|f| {
            format!(
                "{}: host {} does not exist (the hosts file names {hosts} workers, 0 first)",
                f.kind.name(),
                f.host
            )
        })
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
    let hosts = opts.hosts.as_ref().map_or(0, |h| h.workers.len());
    if let Some(why) = faults_refused_by(opts.transport, &scn.faults, hosts) {
        bail!("{why}");
    }
    // From here on SIGINT and SIGTERM only set a flag, which every step of start-up and the
    // supervision loop poll: whenever it comes, every process is stopped and the run's shared
    // memory removed.
    crate::signals::stop_flag();
    processes::adopt_orphans();
    crate::signals::watch_children();
    let started = Instant::now();
    let start_ns = messages::monotonic_ns();
    let granted = limits::check_and_raise(scn.robots())?;
    info!(
        descriptors = granted.descriptors,
        raised_hard_limit = granted.raised_hard_limit,
        "limits checked"
    );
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

/// Writes every process's setup file into the work folder.
fn write_setups(scn: &Scenario, opts: &RunOptions, files: &RunFiles) -> anyhow::Result<Launch> {
    let work = files.work.clone();
    let id = files.id.clone();
    let selection = algorithms::Selection::new(&scn.algorithm, &scn.params, scn.model);
    let world_setup = WorldSetup {
        run_id: id.clone(),
        algorithm: selection.clone(),
        positions: scn.positions.clone(),
        inputs: scn.inputs.clone(),
        max_activations: scn.activation_budget(),
        stall_ms: opts.stall.as_millis() as u64,
        wall_limit_ms: opts.wall_limit.as_millis() as u64,
        journal: work.join("journal.bin"),
        recover: false,
        transport: opts.transport,
        trace: opts.trace_cycles.then(|| work.join("cycles.bin")),
        incarnations: Vec::new(),
        incarnation: 0,
        control_floor: 0,
        light_shows: scn.light_shows(),
        byzantine: scn.byzantine.clone(),
    };
    let scheduler_setup = SchedulerSetup {
        run_id: id.clone(),
        robots: scn.robots(),
        policy: scn.policy,
        seed: scn.seed,
        ssync_probability: scn.ssync_probability,
        k: scn.k,
        order: scn.order.clone(),
        script: scn.script.clone(),
        crash: scn.crash,
        events: scn.events,
        look_delay: opts.look_delay,
        land_delay: opts.land_delay,
        model: scn.model,
        resume: false,
        seq_base: 0,
        control_floor: 0,
        transport: opts.transport,
    };
    let run_key = messages::auth::Key::random();
    let agent_setup = robot_agent::AgentSetup {
        run_id: id,
        robots: scn.robots(),
        algorithm: selection,
        transport: opts.transport,
        zenoh_router: None,
        bus_key: (opts.transport == Transport::Zenoh).then(|| run_key.bus().to_hex()),
        byzantine: scn.byzantine.clone(),
        byzantine_strategy: scn.byzantine_strategy,
        seed: scn.seed,
    };
    let launch = Launch {
        bin_dir: opts.bin_dir.clone(),
        world_json: work.join("world-setup.json"),
        world_out: work.join("world-summary.json"),
        scheduler_json: work.join("scheduler-setup.json"),
        scheduler_out: work.join("schedule.bin"),
        agent_json: work.join("agent-setup.json"),
        inputs: scn.inputs.clone(),
        commands: (0..scn.robots())
            .map(|k| {
                opts.agent_command
                    .clone()
                    .or_else(|| scn.agent_command(k).map(<[String]>::to_vec))
            })
            .collect(),
        incarnations: vec![0; scn.robots()],
        run_key,
        agent_nice: opts.agent_nice,
        work,
        world_setup,
        scheduler_setup,
    };
    write_private_file(
        &launch.world_json,
        &serde_json::to_vec(&launch.world_setup)?,
    )?;
    write_private_file(
        &launch.scheduler_json,
        &serde_json::to_vec(&launch.scheduler_setup)?,
    )?;
    write_private_file(&launch.agent_json, &serde_json::to_vec(&agent_setup)?)?;
    Ok(launch)
}

/// How the supervision loop ended.
enum Ended {
    World,
    Interrupted,
    TimedOut,
}

/// The start-up and run progress line on a terminal (hidden with `--watch` or without
/// `--progress`).
fn progress_bar(opts: &RunOptions) -> indicatif::ProgressBar {
    if opts.progress && !opts.watch {
        let b = indicatif::ProgressBar::new_spinner();
        b.enable_steady_tick(Duration::from_millis(200));
        b
    } else {
        indicatif::ProgressBar::hidden()
    }
}

/// Ends the run's processes: a run the world ended gives the agents a grace to leave.
fn stop_processes(children: &mut Children, ended: &Ended) {
    let stopping = Instant::now();
    if matches!(ended, Ended::World) {
        children.stop(AGENT_EXIT_GRACE);
    } else {
        children.kill_all();
    }
    info!(
        ms = stopping.elapsed().as_millis() as u64,
        "processes stopped"
    );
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
    let domain = files.domain().clone();
    // Across hosts every worker is claimed first (its answer says where the run's router
    // connects to it); then the transport's services (iceoryx2: all, sized for N).
    let workers = opts
        .hosts
        .as_ref()
        .map(|plan| crate::hosts::remote::Workers::claim(plan, &files.id, &scn.faults))
        .transpose()?;
    let peers = workers
        .as_ref()
        .map(|w| w.router_peers())
        .unwrap_or_default();
    let node = messages::endpoint::open_launcher(opts.transport, &domain, n, &peers)?;
    let services = node.create_services()?;
    let ms = || started.elapsed().as_millis() as u64;
    info!(ms = ms(), "services created");
    files.restrict_shared_memory();
    let launch = write_setups(scn, opts, files)?;
    // The injector subscribes before any process starts, so that it cannot miss the world's
    // "all connected" note (with fast start-ups it could, and then no fault ever fired).
    let follow_notes = !scn.faults.is_empty() || opts.watch || opts.progress;
    let keyed = Domain {
        bus_key: Some(launch.run_key.bus()),
        ..domain.clone()
    };
    let mut link = node.open_injector(&keyed, follow_notes)?;
    let bar = progress_bar(opts);
    let mut children = Children::start(
        launch,
        &mut |forked| {
            bar.set_message(format!("starting: {forked} of {n} agents forked"));
        },
        workers,
    )?;
    let mut figures = ProcessFigures::of_start(&files.id, &children);
    info!(robots = n, run = %files.id, ms = ms(), "processes started");
    let mut injector = Injector::new(
        scenario::faults::FaultPlan::new(scn.faults.clone(), scn.seed),
        scn.positions.clone(),
        follow_notes,
        &children.launch.run_key,
    );
    let mut sampler = AgentSampler::new(n);
    let mut census = NodeCensus::new(node.bus());
    let ended = watch_run(
        scn,
        opts,
        &mut *link,
        &mut children,
        &mut injector,
        &mut sampler,
        &mut census,
        &domain,
        &bar,
    )
    .await?;
    census.take(&children);
    let foreign: Vec<u32> = census.foreign.into_iter().collect();
    sampler.sample(children.local_agent_pids(), domain_bytes(&domain));
    figures.take_agents(&sampler, &children.agent_pids);
    stop_processes(&mut children, &ended);
    // Every process of the run has been waited for: their CPU is in our children's rusage.
    let children_ms = children_cpu_ms() - children_before_ms;
    let launch_paths = children.launch.output_paths();
    let hosts = std::mem::take(&mut children.host_reports);
    let faults = std::mem::take(&mut injector.records);
    // In this order: the processes, then the ports, the services and the node they belong to.
    drop((children, link, services));
    drop(node);
    if matches!(ended, Ended::Interrupted) {
        bail!(
            "interrupted (SIGINT or SIGTERM); every process was stopped and the run's shared memory removed"
        );
    }
    collect(
        scn,
        opts,
        files,
        ended,
        started,
        start_ns,
        children_ms,
        figures,
        faults,
        launch_paths,
    )
    .map(|mut r| {
        r.integrity.foreign_processes = foreign;
        MultiResult { hosts, ..r }
    })
}

/// How many robots a run may have for its iceoryx2 nodes to be listed every
/// `SHM_SAMPLE_EVERY` (above it, once at the end: a listing reads every node's files).
pub const NODE_CENSUS_EVERY_TICK_UP_TO: usize = 1024;

/// The run's iceoryx2 nodes that belong to none of its processes: a process of the run's user
/// that opened its services, found by listing the domain's live nodes (iceoryx2 only).
struct NodeCensus<'a> {
    bus: Option<&'a messages::Bus>,
    /// Every pid the run's processes have had (restarts included).
    own: std::collections::HashSet<u32>,
    foreign: std::collections::BTreeSet<u32>,
}

impl<'a> NodeCensus<'a> {
    fn new(bus: Option<&'a messages::Bus>) -> NodeCensus<'a> {
        NodeCensus {
            bus,
            own: Default::default(),
            foreign: Default::default(),
        }
    }

    fn take(&mut self, children: &Children) {
        let Some(bus) = self.bus else {
            return;
        };
        self.own.extend(children.own_pids());
        match bus.node_pids() {
            Ok(pids) => {
                for pid in pids.into_iter().filter(|p| !self.own.contains(p)) {
                    if self.foreign.insert(pid) {
                        warn!(
                            pid,
                            "a process outside the run opened the run's iceoryx2 services"
                        );
                    }
                }
            }
            Err(e) => tracing::debug!("listing the run's nodes: {e}"),
        }
    }
}

/// Follows the run until the world-server ends it (or a signal or the last-resort deadline):
/// the injector's ticks, /proc samples, the live view and the progress line.
#[allow(clippy::too_many_arguments)]
async fn watch_run(
    scn: &Scenario,
    opts: &RunOptions,
    link: &mut dyn InjectorLink,
    children: &mut Children,
    injector: &mut Injector,
    sampler: &mut AgentSampler,
    census: &mut NodeCensus<'_>,
    domain: &Domain,
    bar: &indicatif::ProgressBar,
) -> anyhow::Result<Ended> {
    let deadline = tokio::time::sleep(opts.wall_limit + WALL_LIMIT_GRACE);
    tokio::pin!(deadline);
    let mut sample = tokio::time::interval(SAMPLE_EVERY);
    let mut shm_sample = tokio::time::interval(SHM_SAMPLE_EVERY);
    let mut tick = tokio::time::interval(if scn.faults.is_empty() {
        IDLE_TICK
    } else {
        FAULT_TICK
    });
    let styles: Vec<algorithm::Style> = match scn.prepare() {
        Ok(p) => scn
            .inputs
            .iter()
            .map(|i| p.configured.problem.style(*i))
            .collect(),
        Err(_) => Vec::new(),
    };
    let mut view = opts.watch.then(|| viz::watch::TerminalView::new(10));
    let title = format!(
        "{} robots, multi-process over {}",
        scn.robots(),
        opts.transport.name()
    );
    let ended = loop {
        tokio::select! {
            _ = &mut deadline => break Ended::TimedOut,
            _ = sample.tick() => sampler.sample(children.local_agent_pids(), 0),
            _ = shm_sample.tick() => {
                sampler.sample(&[], domain_bytes(domain));
                if injector.all_connected && scn.robots() <= NODE_CENSUS_EVERY_TICK_UP_TO {
                    census.take(children);
                }
            }
            _ = tick.tick() => {
                if injector.all_connected && !sampler.census_settled() && !children.is_remote() {
                    sampler.census(&children.agent_pids);
                }
                if crate::signals::stop_requested() {
                    break Ended::Interrupted;
                }
                if !injector.world_down && children.world_exited().is_some() {
                    break Ended::World;
                }
                injector.step(link, children)?;
                if let Some(v) = view.as_mut() {
                    v.draw(
                        &viz::watch::ViewState {
                            positions: &injector.positions,
                            styles: &styles,
                            moves: injector.moves,
                            activations: injector.activations,
                            epochs: injector.epochs.count(),
                            label: None,
                            collisions: None,
                            title: &title,
                        },
                        false,
                    );
                }
                bar.set_message(if !injector.all_connected && injector.follows_notes() {
                    format!("starting: {} of {} agents connected", injector.connected, scn.robots())
                } else if !injector.all_connected {
                    format!("starting: {} agents connecting", scn.robots())
                } else {
                    format!(
                        "{} moves, {} activations, {} epochs",
                        injector.moves,
                        injector.activations,
                        injector.epochs.count()
                    )
                });
            }
        }
    };
    bar.finish_and_clear();
    Ok(ended)
}

/// Reads the summaries and the journal the processes left, and builds the report.
#[allow(clippy::too_many_arguments)]
fn collect(
    scn: &Scenario,
    opts: &RunOptions,
    files: &mut RunFiles,
    ended: Ended,
    started: Instant,
    start_ns: u64,
    children_ms: f64,
    mut figures: ProcessFigures,
    faults: Vec<FaultRecord>,
    (world_out, sched_out, journal_path, trace_path): (PathBuf, PathBuf, PathBuf, Option<PathBuf>),
) -> anyhow::Result<MultiResult> {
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
    let journal = model::journal::read_journal(&journal_path);
    if let Err(e @ model::journal::JournalError::Corrupt { .. }) = &journal {
        files.keep_work_folder();
        bail!("{e}; the run's files are kept in {}", files.work.display());
    }
    let Some(summary) = summary else {
        if matches!(ended, Ended::TimedOut) {
            bail!("the run did not finish within {:?}", opts.wall_limit);
        }
        bail!("the world-server ended without a summary");
    };
    let journal =
        journal.with_context(|| format!("reading the journal {}", journal_path.display()))?;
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
    let mut report = report_of(scn, &summary, wall_ms)?;
    report.crashed = model::journal::crashed_robots(&journal.events);
    if summary.refused_moves > 0 {
        warn!(
            refused = summary.refused_moves,
            "the world-server refused moves"
        );
    }
    let cycles = match (opts.trace_cycles, trace_path) {
        (true, Some(p)) => model::cycle_trace::read_trace(&p)
            .with_context(|| format!("reading the cycle trace {}", p.display()))?,
        _ => Vec::new(),
    };
    Ok(MultiResult {
        hosts: Vec::new(),
        cycles,
        report,
        processes: figures,
        faults,
        integrity: Integrity {
            refused_moves: summary.refused_moves,
            forged_moves: summary.forged_moves,
            forged_control: summary.forged_control,
            forged_landings: summary.forged_landings,
            foreign_processes: Vec::new(),
            dropped_moves: summary.dropped_moves,
            teleports: summary.teleports,
        },
        log: RunLog {
            scenario: scn.to_toml(),
            runtime: "multi-process".into(),
            events: journal.events,
        },
    })
}

/// The run's report from the world-server's summary.
fn report_of(scn: &Scenario, s: &WorldSummary, wall_ms: f64) -> anyhow::Result<Report> {
    let prepared = scn.prepare()?;
    let problem = &*prepared.configured.problem;
    let outcome = Outcome::from_name(&s.outcome).unwrap_or(Outcome::Stuck);
    let (outcome, reason) = model::with_collisions(outcome, s.reason.clone(), s.collisions);
    let lights = scn.model.colors > 0;
    Ok(Report {
        success: outcome == Outcome::Success,
        outcome,
        reason,
        algorithm: scn.algorithm.clone(),
        runtime: "multi-process".into(),
        scheduler: scn.policy.name().to_string(),
        seed: scn.seed,
        robots: scn.robots(),
        collisions: s.collisions,
        max_multiplicity_points: s.max_multiplicity_points,
        moves: s.moves,
        activations: s.activations,
        epochs: s.epochs,
        move_lower_bound: problem.move_lower_bound(&scn.start()),
        irregular_decisions: s.irregular_decisions,
        stale_landings: s.stale_landings,
        max_enabled: None,
        moves_by_label: s.moves_by_label.clone(),
        landmarks: s.landmarks.clone(),
        crashed: Vec::new(),
        byzantine: scn.byzantine.clone(),
        wall_ms,
        final_positions: s
            .positions
            .iter()
            .zip(&scn.inputs)
            .zip(s.lights.iter().chain(std::iter::repeat(&0)))
            .map(|((p, i), l)| FinalRobot {
                at: [p.x, p.y],
                role: problem.style(*i).role.to_string(),
                light: lights.then_some(*l),
            })
            .collect(),
    })
}
