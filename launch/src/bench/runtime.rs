//! `launch bench`: the runtime sweep. For each N, zero injected delay, it runs the multi-process
//! runtime over iceoryx2 and over Unix sockets, the floor (a raw iceoryx2 ping-pong, blocking
//! and busy-poll) and the in-process runtime, all in one sitting, and prints one table.

use crate::supervisor::run_files::RunFiles;
use crate::supervisor::{run_multiprocess, RunOptions};
use anyhow::Context;
use messages::floor::FloorMode;
use messages::Transport;
use model::Delay;
use scenario::{generate, GenSpec};
use serde::{Deserialize, Serialize};
use sim::{run_in_process, SimOptions};
use std::fmt::Write;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use viz::latency::{LatencyHistograms, NsHistogram, Percentiles};

pub struct BenchOptions {
    pub sizes: Vec<usize>,
    /// Scheduling time to accumulate per (N, transport); short runs are repeated with new seeds.
    pub seconds: f64,
    /// Round trips per floor mode.
    pub floor_rounds: usize,
    pub bin_dir: PathBuf,
    /// The `launch` executable (it runs the floor's pong side).
    pub launch_exe: PathBuf,
    /// Run the points' agents on these worker hosts (`launch bench-point --hosts`).
    pub hosts: Option<crate::hosts::HostsPlan>,
}

/// One (N, transport) point of the sweep.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RuntimeRow {
    pub robots: usize,
    pub transport: String,
    pub runs: usize,
    pub cycles: u64,
    pub moves: u64,
    pub scheduling_s: f64,
    pub cycles_per_s: f64,
    pub moves_per_s: f64,
    /// End-to-end cycle latency without injected delay (which is zero here anyway).
    pub latency: Percentiles,
    pub stages: Vec<Percentiles>,
    pub agent_rss_kib: u64,
    pub agent_pss_kib: u64,
    pub startup_ms: f64,
    /// The most descriptors an agent held (median over the runs of each run's census).
    pub agent_fds: u64,
    /// The run's shared memory (its peak, median over the runs) per agent, in bytes.
    pub shm_bytes_per_agent: u64,
    /// CPU used per second of run wall time (1.0 = one core), by role.
    pub cpu_world: f64,
    pub cpu_scheduler: f64,
    pub cpu_agents: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct InProcessRow {
    pub robots: usize,
    pub activations: u64,
    pub moves: u64,
    pub wall_s: f64,
    pub cycles_per_s: f64,
    pub moves_per_s: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct FloorRow {
    pub mode: String,
    pub round_trip: Percentiles,
}

#[derive(Clone, Debug, Serialize)]
pub struct BenchResult {
    /// Measured before the sweep and again after it (the VM's idle states make a blocking
    /// wake-up bimodal: both figures are shown).
    pub floor: Vec<FloorRow>,
    pub floor_after: Vec<FloorRow>,
    pub runtime: Vec<RuntimeRow>,
    /// iceoryx2 runs with cycle tracing off: cycles/s against the traced rows.
    pub untraced: Vec<RuntimeRow>,
    pub in_process: Vec<InProcessRow>,
    /// Why the zenoh rows across namespaces are missing, when they are.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub not_measured: Option<String>,
}

/// The sweep's scenario: the default algorithm with a quarter of the robots in its first
/// generator axis (the two-team APF team), as every earlier table was measured.
fn scenario(n: usize, seed: u64) -> anyhow::Result<scenario::Scenario> {
    let spec = GenSpec::new(algorithms::DEFAULT, n, seed).axis("apf", (n as i64 / 4).max(1));
    let mut scn = generate(&spec).with_context(|| format!("generating a {n}-robot scenario"))?;
    scn.look_delay = Delay::Zero;
    scn.land_delay = Delay::Zero;
    Ok(scn)
}

/// Runs one floor mode: the pong side as a child process, the ping side here.
async fn floor(opts: &BenchOptions, mode: FloorMode) -> anyhow::Result<FloorRow> {
    let mut files = RunFiles::create(&std::env::temp_dir())?;
    let id = files.id.clone();
    let mut pong = tokio::process::Command::new(&opts.launch_exe)
        .args(["floor-pong", "--run-id", &id, "--mode", mode.name()])
        .kill_on_drop(true)
        .spawn()
        .with_context(|| format!("starting {} floor-pong", opts.launch_exe.display()))?;
    let rtts = messages::floor::ping(&id, mode, opts.floor_rounds + 200);
    let _ = tokio::time::timeout(Duration::from_secs(5), pong.wait()).await;
    let _ = pong.start_kill();
    files.remove();
    let rtts = rtts.context("floor ping-pong")?;
    let mut h = NsHistogram::new();
    // The first 200 round trips warm caches and page in the segments.
    for &ns in rtts.iter().skip(200) {
        h.record(ns);
    }
    Ok(FloorRow {
        mode: mode.name().into(),
        round_trip: h.percentiles("round_trip", false),
    })
}

async fn runtime_point(
    opts: &BenchOptions,
    n: usize,
    transport: Transport,
    trace_cycles: bool,
) -> anyhow::Result<RuntimeRow> {
    runtime_point_of(opts, n, transport, trace_cycles, &scenario, None).await
}

/// Start-up time to allow per agent: a Rust agent is forked (about 3 ms of CPU), an agent
/// command is a fresh interpreter (at N = 64, Python robots took 3 s to connect on 2 cores).
fn start_allowance_s(agent_command: bool) -> f64 {
    if agent_command {
        0.15
    } else {
        0.01
    }
}

/// One point with scenarios from `make(n, seed)` and, when given, an agent command for every
/// robot.
async fn runtime_point_of(
    opts: &BenchOptions,
    n: usize,
    transport: Transport,
    trace_cycles: bool,
    make: &dyn Fn(usize, u64) -> anyhow::Result<scenario::Scenario>,
    agent_command: Option<&[String]>,
) -> anyhow::Result<RuntimeRow> {
    let mut hist = LatencyHistograms::new();
    let (mut runs, mut cycles, mut moves, mut sched_ms) = (0usize, 0u64, 0u64, 0.0f64);
    let (mut rss, mut pss, mut startup) = (Vec::new(), Vec::new(), Vec::new());
    let (mut fds, mut shm) = (Vec::new(), Vec::new());
    let (mut cpu_w, mut cpu_s, mut cpu_a, mut wall_ms) = (0.0, 0.0, 0.0, 0.0);
    let mut seed = 1;
    while sched_ms < opts.seconds * 1e3 && runs < 50 {
        let scn = make(n, seed)?;
        seed += 1;
        let left = (opts.seconds - sched_ms / 1e3).max(0.5);
        let run = RunOptions {
            // Start-up counts against the world's wall limit: allow for it.
            wall_limit: Duration::from_secs_f64(
                left + 1.0 + n as f64 * start_allowance_s(agent_command.is_some()),
            ),
            stall: Duration::from_secs(5),
            transport,
            trace_cycles,
            agent_command: agent_command.map(<[String]>::to_vec),
            hosts: opts.hosts.clone(),
            ..RunOptions::for_scenario(&scn, opts.bin_dir.clone())
        };
        let r = run_multiprocess(&scn, &run)
            .await
            .with_context(|| format!("N={n} over {}", transport.name()))?;
        runs += 1;
        cycles += r.report.activations;
        moves += r.report.moves;
        sched_ms += r.processes.scheduling_ms;
        hist.record_all(&r.cycles);
        rss.push(r.processes.agent_rss_kib_median);
        pss.push(r.processes.agent_pss_kib_median);
        startup.push(r.processes.all_connected_ms);
        fds.push(r.processes.agent_fds_max);
        shm.push(r.processes.shared_memory_kib * 1024 / n.max(1) as u64);
        cpu_w += r.processes.cpu_ms_world_server;
        cpu_s += r.processes.cpu_ms_scheduler;
        cpu_a += r.processes.cpu_ms_agents_total;
        wall_ms += r.report.wall_ms;
    }
    let wall_ms = f64::max(wall_ms, 1e-9);
    let mid = |mut v: Vec<u64>| {
        v.sort_unstable();
        v.get(v.len() / 2).copied().unwrap_or(0)
    };
    startup.sort_by(|a, b| a.total_cmp(b));
    let report = hist.report();
    let s = sched_ms / 1e3;
    Ok(RuntimeRow {
        robots: n,
        transport: transport.name().into(),
        runs,
        cycles,
        moves,
        scheduling_s: s,
        cycles_per_s: cycles as f64 / s.max(1e-9),
        moves_per_s: moves as f64 / s.max(1e-9),
        latency: report.cycle_latency,
        stages: report.stages,
        agent_rss_kib: mid(rss),
        agent_pss_kib: mid(pss),
        startup_ms: startup.get(startup.len() / 2).copied().unwrap_or(0.0),
        agent_fds: mid(fds),
        shm_bytes_per_agent: mid(shm),
        cpu_world: cpu_w / wall_ms,
        cpu_scheduler: cpu_s / wall_ms,
        cpu_agents: cpu_a / wall_ms,
    })
}

/// The in-process runtime on the same scenario as the first multi-process run of size `n`,
/// capped at `activations` Looks.
fn in_process_point(n: usize, activations: u64) -> anyhow::Result<InProcessRow> {
    let mut scn = scenario(n, 1)?;
    scn.max_activations = Some(activations.max(1000));
    let started = Instant::now();
    let r = run_in_process(&scn, &SimOptions::default())?;
    let wall_s = started.elapsed().as_secs_f64();
    Ok(InProcessRow {
        robots: n,
        activations: r.report.activations,
        moves: r.report.moves,
        wall_s,
        cycles_per_s: r.report.activations as f64 / wall_s.max(1e-9),
        moves_per_s: r.report.moves as f64 / wall_s.max(1e-9),
    })
}

/// zenoh rows only up to this many agents: at N = 4096 the run's router closed agents'
/// transports ("Unable to push non droppable network message") and the point had not finished
/// after 5 minutes (2026-12-18).
pub const ZENOH_ROWS_UP_TO: usize = 1024;

pub async fn runtime_sweep(opts: &BenchOptions) -> anyhow::Result<BenchResult> {
    let mut result = BenchResult {
        floor: Vec::new(),
        floor_after: Vec::new(),
        runtime: Vec::new(),
        untraced: Vec::new(),
        in_process: Vec::new(),
        not_measured: None,
    };
    // zenoh between two hosts made of network namespaces, where this machine allows it.
    let across = match AcrossNamespaces::make(opts) {
        Ok(a) => Some(a),
        Err(e) => {
            tracing::warn!("zenoh across namespaces not measured: {e}");
            result.not_measured = Some(e);
            None
        }
    };
    for mode in [FloorMode::Blocking, FloorMode::BusyPoll] {
        tracing::info!(mode = mode.name(), "floor ping-pong");
        result.floor.push(floor(opts, mode).await?);
    }
    for &n in &opts.sizes {
        for t in [Transport::Iceoryx2, Transport::Uds, Transport::Zenoh] {
            if t == Transport::Zenoh && n > ZENOH_ROWS_UP_TO {
                tracing::warn!(robots = n, "no zenoh rows above N = {ZENOH_ROWS_UP_TO}");
                continue;
            }
            tracing::info!(robots = n, transport = t.name(), "runtime point");
            result.runtime.push(runtime_point(opts, n, t, true).await?);
        }
        if let Some(a) = across.as_ref().filter(|_| n <= ZENOH_ROWS_UP_TO) {
            tracing::info!(robots = n, "runtime point, zenoh across two namespaces");
            result.runtime.push(a.point(opts, n)?);
        }
        tracing::info!(robots = n, "runtime point, tracing off");
        result
            .untraced
            .push(runtime_point(opts, n, Transport::Iceoryx2, false).await?);
        let budget = result
            .runtime
            .iter()
            .filter(|r| r.robots == n)
            .map(|r| r.cycles)
            .max()
            .unwrap_or(10_000);
        result.in_process.push(in_process_point(n, budget)?);
    }
    for mode in [FloorMode::Blocking, FloorMode::BusyPoll] {
        result.floor_after.push(floor(opts, mode).await?);
    }
    Ok(result)
}

/// The transport name of the rows across namespaces.
pub const ACROSS_NAMESPACES: &str = "zenoh-2ns";

/// Two hosts on this machine: the launcher's namespace and a worker's, on one bridge, with
/// the host secret and the hosts file in a private folder of the bench's own.
struct AcrossNamespaces {
    // Dropped in this order: the worker, then the network, then the folder.
    _worker: crate::hosts::netns::WorkerInNamespace,
    net: crate::hosts::netns::NamespaceNet,
    hosts_file: PathBuf,
    folder: RunFiles,
}

impl AcrossNamespaces {
    fn make(opts: &BenchOptions) -> Result<AcrossNamespaces, String> {
        use crate::supervisor::run_files::write_private_file;
        let folder = RunFiles::create(&std::env::temp_dir()).map_err(|e| e.to_string())?;
        let net = crate::hosts::netns::NamespaceNet::make(2)?;
        let secret = folder.work.join("host.secret");
        let key = messages::auth::Key::random().to_hex();
        write_private_file(&secret, key.as_bytes()).map_err(|e| e.to_string())?;
        let worker = crate::hosts::netns::WorkerInNamespace::start(
            &net,
            1,
            7447,
            &opts.launch_exe,
            &secret,
            &folder.work,
        )?;
        let hosts_file = folder.work.join("hosts.toml");
        let text = format!(
            "secret_file = {:?}\n[[workers]]\nendpoint = {:?}\n",
            secret.display().to_string(),
            worker.endpoint
        );
        write_private_file(&hosts_file, text.as_bytes()).map_err(|e| e.to_string())?;
        Ok(AcrossNamespaces {
            _worker: worker,
            net,
            hosts_file,
            folder,
        })
    }

    /// One point, measured by a `launch bench-point` in the launcher's namespace.
    fn point(&self, opts: &BenchOptions, n: usize) -> anyhow::Result<RuntimeRow> {
        let out = self
            .net
            .command(0, &opts.launch_exe)
            .args(["bench-point", "--robots", &n.to_string()])
            .args(["--seconds", &opts.seconds.to_string(), "--hosts"])
            .arg(&self.hosts_file)
            .output()
            .context("running bench-point in the launcher's namespace")?;
        if !out.status.success() {
            anyhow::bail!(
                "bench-point across namespaces failed: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        let mut row: RuntimeRow =
            serde_json::from_slice(&out.stdout).context("bench-point's row")?;
        row.transport = ACROSS_NAMESPACES.into();
        Ok(row)
    }
}

impl Drop for AcrossNamespaces {
    fn drop(&mut self) {
        self.folder.remove();
    }
}

/// One point over zenoh with the agents on `opts.hosts` (`launch bench-point`).
pub async fn hosts_point(opts: &BenchOptions, n: usize) -> anyhow::Result<RuntimeRow> {
    runtime_point(opts, n, Transport::Zenoh, true).await
}

/// The one table `launch bench` prints, with the ratios.
pub fn sweep_table(r: &BenchResult) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "floor: raw iceoryx2 ping-pong between two processes (round trip, µs)"
    );
    let _ = writeln!(
        out,
        "  {:<19} {:>9} {:>9} {:>9} {:>9} {:>9}",
        "mode", "p50", "p90", "p99", "p99.9", "max"
    );
    for (when, rows) in [("before", &r.floor), ("after", &r.floor_after)] {
        for f in rows {
            let p = &f.round_trip;
            let _ = writeln!(
                out,
                "  {:<19} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1}",
                format!("{} ({when})", f.mode),
                p.p50_us,
                p.p90_us,
                p.p99_us,
                p.p999_us,
                p.max_us
            );
        }
    }
    let _ = writeln!(
        out,
        "\nruntime, zero injected delay: end-to-end cycle latency (µs, choice to published snapshot)"
    );
    let _ = writeln!(
        out,
        "  {:>5} {:<9} {:>8} {:>8} {:>8} {:>8} {:>9} {:>10} {:>9} {:>9} {:>9} {:>10} {:>9} {:>11}",
        "N",
        "transport",
        "p50",
        "p90",
        "p99",
        "p99.9",
        "max",
        "cycles/s",
        "moves/s",
        "RSS KiB",
        "PSS KiB",
        "startup ms",
        "fds/agent",
        "shm B/agent"
    );
    for x in &r.runtime {
        let p = &x.latency;
        let _ = writeln!(
            out,
            "  {:>5} {:<9} {:>8.1} {:>8.1} {:>8.1} {:>8.1} {:>9.1} {:>10.0} {:>9.1} {:>9} {:>9} {:>10.1} {:>9} {:>11}",
            x.robots, x.transport, p.p50_us, p.p90_us, p.p99_us, p.p999_us, p.max_us,
            x.cycles_per_s, x.moves_per_s, x.agent_rss_kib, x.agent_pss_kib, x.startup_ms,
            x.agent_fds, x.shm_bytes_per_agent
        );
    }
    let _ = writeln!(out, "\nCPU per second of run (1.00 = one core of the two)");
    let _ = writeln!(
        out,
        "  {:>5} {:<9} {:>8} {:>10} {:>8}",
        "N", "transport", "world", "scheduler", "agents"
    );
    for x in &r.runtime {
        let _ = writeln!(
            out,
            "  {:>5} {:<9} {:>8.2} {:>10.2} {:>8.2}",
            x.robots, x.transport, x.cpu_world, x.cpu_scheduler, x.cpu_agents
        );
    }
    let _ = writeln!(
        out,
        "\nwhere the median cycle goes (p50 per stage, µs; iceoryx2)"
    );
    if let Some(first) = r.runtime.first() {
        let _ = write!(out, "  {:>5}", "N");
        for s in &first.stages {
            let _ = write!(out, " {:>11}", short(&s.name));
        }
        let _ = writeln!(out);
    }
    for x in r.runtime.iter().filter(|x| x.transport == "iceoryx2") {
        let _ = write!(out, "  {:>5}", x.robots);
        for s in &x.stages {
            let _ = write!(out, " {:>11.1}", s.p50_us);
        }
        let _ = writeln!(out);
    }
    let _ = writeln!(
        out,
        "\nin-process runtime, same scenarios (cycles capped at the multi-process count)"
    );
    let _ = writeln!(
        out,
        "  {:>5} {:>12} {:>12} {:>10}",
        "N", "cycles/s", "moves/s", "wall s"
    );
    for x in &r.in_process {
        let _ = writeln!(
            out,
            "  {:>5} {:>12.0} {:>12.1} {:>10.2}",
            x.robots, x.cycles_per_s, x.moves_per_s, x.wall_s
        );
    }
    let _ = writeln!(
        out,
        "\ntracing off (iceoryx2): cycles/s untraced against traced"
    );
    for u in &r.untraced {
        let traced = r
            .runtime
            .iter()
            .find(|x| x.robots == u.robots && x.transport == "iceoryx2");
        let _ = writeln!(
            out,
            "  N={:<5} untraced {:>8.0}  traced {:>8.0}  ratio {:>5.2}",
            u.robots,
            u.cycles_per_s,
            traced.map_or(f64::NAN, |t| t.cycles_per_s),
            traced.map_or(f64::NAN, |t| u.cycles_per_s / t.cycles_per_s)
        );
    }
    let _ = writeln!(out, "\nratios (same run)");
    // A blocking wake-up here is bimodal (an idle vCPU halts): ratios against the lower and
    // the higher of the before/after medians are both shown.
    let medians = |mode: &str| -> Vec<f64> {
        r.floor
            .iter()
            .chain(&r.floor_after)
            .filter(|f| f.mode == mode)
            .map(|f| f.round_trip.p50_us)
            .collect()
    };
    let lo_hi = |v: Vec<f64>| {
        (
            v.iter().copied().fold(f64::INFINITY, f64::min),
            v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        )
    };
    let (block_lo, block_hi) = lo_hi(medians("blocking"));
    let (busy_lo, _) = lo_hi(medians("busy-poll"));
    let _ = writeln!(
        out,
        "  blocking floor p50 {block_lo:.1}..{block_hi:.1} µs, busy-poll floor p50 {busy_lo:.1} µs"
    );
    for x in r.runtime.iter().filter(|x| x.transport == "iceoryx2") {
        let uds = r
            .runtime
            .iter()
            .find(|u| u.robots == x.robots && u.transport == "uds");
        let inproc = r.in_process.iter().find(|i| i.robots == x.robots);
        let _ = writeln!(
            out,
            "  N={:<5} runtime p50 / blocking floor p50 {:.2} (higher floor) .. {:.2} (lower)   / busy-poll floor {:.0}   uds / iceoryx2 p50 latency {:.2}   iceoryx2 / uds cycles/s {:.2}   in-process / iceoryx2 cycles/s {:.1}",
            x.robots,
            x.latency.p50_us / block_hi,
            x.latency.p50_us / block_lo,
            x.latency.p50_us / busy_lo,
            uds.map_or(f64::NAN, |u| u.latency.p50_us / x.latency.p50_us),
            uds.map_or(f64::NAN, |u| x.cycles_per_s / u.cycles_per_s),
            inproc.map_or(f64::NAN, |i| i.cycles_per_s / x.cycles_per_s),
        );
        for name in ["zenoh", ACROSS_NAMESPACES] {
            if let Some(z) = r
                .runtime
                .iter()
                .find(|z| z.robots == x.robots && z.transport == name)
            {
                let _ = writeln!(
                    out,
                    "  N={:<5} {name} / iceoryx2 p50 latency {:.2}   iceoryx2 / {name} cycles/s {:.2}",
                    x.robots,
                    z.latency.p50_us / x.latency.p50_us,
                    x.cycles_per_s / z.cycles_per_s
                );
            }
        }
    }
    if let Some(why) = &r.not_measured {
        let _ = writeln!(out, "  zenoh across namespaces not measured: {why}");
    }
    if r.runtime.iter().any(|x| x.robots > ZENOH_ROWS_UP_TO) {
        let _ = writeln!(out, "  zenoh rows only up to N = {ZENOH_ROWS_UP_TO}");
    }
    out
}

/// The Python rows: compass gathering (the example robot's algorithm) at each size, every
/// robot the Rust agent, then every robot the Python example, in one sitting.
#[derive(Clone, Debug, Serialize)]
pub struct PythonRow {
    pub robots: usize,
    pub agent: String,
    pub row: RuntimeRow,
}

fn compass_scenario(n: usize, seed: u64) -> anyhow::Result<scenario::Scenario> {
    let spec = GenSpec::new("compass-gathering", n, seed);
    let mut scn = generate(&spec).with_context(|| format!("generating a {n}-robot scenario"))?;
    scn.look_delay = Delay::Zero;
    scn.land_delay = Delay::Zero;
    Ok(scn)
}

/// `python`: the interpreter with the `robots_agent` package (`launch bench --python PY`).
pub async fn python_sweep(opts: &BenchOptions, python: &str) -> anyhow::Result<Vec<PythonRow>> {
    let cmd: Vec<String> = vec![
        python.into(),
        "-m".into(),
        "robots_agent.examples.compass_gathering".into(),
    ];
    let mut rows = Vec::new();
    for &n in &opts.sizes {
        for (agent, command) in [("rust", None), ("python", Some(cmd.as_slice()))] {
            tracing::info!(robots = n, agent, "python point");
            let row = runtime_point_of(
                opts,
                n,
                Transport::Iceoryx2,
                true,
                &compass_scenario,
                command,
            )
            .await?;
            rows.push(PythonRow {
                robots: n,
                agent: agent.into(),
                row,
            });
        }
    }
    Ok(rows)
}

pub fn python_table(rows: &[PythonRow]) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "compass gathering over iceoryx2, zero injected delay: Rust agents against Python agents"
    );
    let _ = writeln!(
        out,
        "  {:>5} {:<7} {:>9} {:>9} {:>10} {:>9} {:>9} {:>10}",
        "N", "agent", "p50 µs", "p99 µs", "cycles/s", "RSS KiB", "PSS KiB", "compute µs"
    );
    for r in rows {
        let compute = r
            .row
            .stages
            .iter()
            .find(|s| s.name == "compute")
            .map_or(f64::NAN, |s| s.p50_us);
        let _ = writeln!(
            out,
            "  {:>5} {:<7} {:>9.1} {:>9.1} {:>10.0} {:>9} {:>9} {:>10.1}",
            r.robots,
            r.agent,
            r.row.latency.p50_us,
            r.row.latency.p99_us,
            r.row.cycles_per_s,
            r.row.agent_rss_kib,
            r.row.agent_pss_kib,
            compute
        );
    }
    out
}

fn short(name: &str) -> String {
    let s = name.replace("_transport", "_tx");
    s.chars().take(11).collect()
}
