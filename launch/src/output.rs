//! What the command line prints, as library types: the multi-process run's report (text and
//! JSON), a replay's verdict, and the registered algorithms' descriptions. Formatting only.

use crate::supervisor::injector::FaultRecord;
use crate::supervisor::{Integrity, MultiResult, ProcessFigures};
use algorithm::LabelInfo;
use messages::Transport;
use model::Report;
use serde::Serialize;
use std::fmt::Write;
use viz::latency::LatencyReport;

/// `launch run --json`: the report with the run's processes, integrity and faults.
#[derive(Serialize)]
pub struct RunOutput<'a> {
    #[serde(flatten)]
    pub report: &'a Report,
    pub processes: &'a ProcessFigures,
    pub integrity: &'a Integrity,
    pub faults: &'a [FaultRecord],
    pub transport: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub latency: Option<LatencyReport>,
    /// Each worker host's share and figures, for runs across hosts.
    #[serde(skip_serializing_if = "<[_]>::is_empty")]
    pub hosts: &'a [crate::hosts::remote::HostReport],
}

impl<'a> RunOutput<'a> {
    pub fn new(r: &'a MultiResult, transport: Transport, with_latency: bool) -> RunOutput<'a> {
        RunOutput {
            report: &r.report,
            processes: &r.processes,
            integrity: &r.integrity,
            faults: &r.faults,
            transport: transport.name(),
            latency: with_latency.then(|| viz::latency::latency_report(&r.cycles)),
            hosts: &r.hosts,
        }
    }

    /// The human form: the report, the faults, integrity, processes, and the latency table.
    pub fn text(&self, latency_table: bool) -> String {
        let mut s = format!("{}\n", self.report.summary());
        for f in self.faults {
            let on = f
                .robot
                .map_or("the scheduler".to_string(), |r| format!("robot {r}"));
            let _ = writeln!(
                s,
                "fault: {} on {on} at {:.0} ms ({}): {}",
                f.kind, f.at_ms, f.trigger, f.effect
            );
        }
        let i = self.integrity;
        let _ = writeln!(
            s,
            "integrity: {} moves refused ({} forged), {} forged control messages, {} forged landings, {} dropped, {} transient faults",
            i.refused_moves, i.forged_moves, i.forged_control, i.forged_landings, i.dropped_moves, i.teleports
        );
        if !i.foreign_processes.is_empty() {
            let _ = writeln!(
                s,
                "intruders: processes outside the run opened its services: pids {:?}",
                i.foreign_processes
            );
        }
        let p = self.processes;
        let _ = writeln!(
            s,
            "processes: world-server pid {} ({:.0} ms CPU), scheduler pid {} ({:.0} ms CPU), {} agents ({:.0} ms CPU in all)",
            p.world_server_pid, p.cpu_ms_world_server, p.scheduler_pid, p.cpu_ms_scheduler,
            p.agent_pids.len(), p.cpu_ms_agents_total
        );
        let _ = writeln!(
            s,
            "all agents connected after {:.0} ms; per agent (median): RSS {} KiB, PSS {} KiB, {} fds; shared memory {} KiB",
            p.all_connected_ms, p.agent_rss_kib_median, p.agent_pss_kib_median, p.agent_fds_median,
            p.shared_memory_kib
        );
        for h in self.hosts {
            let _ = writeln!(
                s,
                "host {} (worker {}): {} robots, {} agent processes, {:.0} ms CPU, RSS {} KiB (median){}{}",
                h.endpoint,
                h.worker,
                h.robots,
                h.figures.agent_pids.len(),
                h.figures.cpu_ms_agents,
                h.figures.agent_rss_kib_median,
                if h.figures.network.is_empty() {
                    String::new()
                } else {
                    format!("; network: {}", h.figures.network.join("; "))
                },
                h.lost.as_deref().map(|l| format!("; LOST: {l}")).unwrap_or_default()
            );
        }
        if let (true, Some(l)) = (latency_table, &self.latency) {
            s.push_str(&viz::latency::latency_table(l));
        }
        s
    }
}

/// The run's Chrome trace, with every process named.
pub fn chrome_trace_of(r: &MultiResult, labels: &[LabelInfo]) -> serde_json::Value {
    let p = &r.processes;
    let mut names = viz::chrome_trace::ProcessNames::default();
    names.insert(p.world_server_pid, "world-server");
    names.insert(p.scheduler_pid, "scheduler");
    for (slot, pid) in p.agent_pids.iter().enumerate() {
        names.insert(*pid, format!("robot-agent {slot}"));
    }
    viz::chrome_trace::chrome_trace(&r.cycles, &names, labels)
}

/// `launch replay --json`.
#[derive(Serialize)]
pub struct ReplayOutput {
    pub replayed: bool,
    pub summary: sim::ReplaySummary,
}

/// One key of an algorithm, for `launch algorithms`.
#[derive(Serialize)]
pub struct KeyInfo {
    pub key: &'static str,
    pub help: &'static str,
    pub required: bool,
}

/// A registered algorithm as `launch algorithms` describes it.
#[derive(Serialize)]
pub struct AlgorithmInfo {
    pub name: &'static str,
    pub summary: &'static str,
    pub params: Vec<KeyInfo>,
    pub robot_keys: Vec<KeyInfo>,
    pub generator_axes: Vec<KeyInfo>,
    pub labels: Vec<&'static str>,
    pub requires: String,
    /// The spaces it runs in ("grid", "ring", "line", "finite grid").
    pub spaces: Vec<&'static str>,
    /// How many robots it takes ("at least 1", "exactly 3").
    pub robots: String,
    /// The synchrony it is proved under ("fsync", "ssync", "async").
    pub proved_under: &'static str,
}

fn keys(k: &'static [algorithm::ParamInfo]) -> Vec<KeyInfo> {
    k.iter()
        .map(|p| KeyInfo {
            key: p.key,
            help: p.help,
            required: p.required,
        })
        .collect()
}

impl AlgorithmInfo {
    /// Every registered algorithm, then `external` (robots that are other programs).
    pub fn all() -> Vec<AlgorithmInfo> {
        let external: &'static dyn algorithm::Plugin = &algorithms::external::PLUGIN;
        algorithms::all()
            .iter()
            .copied()
            .chain(std::iter::once(external))
            .map(|p| {
                let r = p.requires();
                let mut requires = vec![
                    format!("multiplicity >= {}", r.multiplicity.name()),
                    format!("axes >= {}", r.axes.name()),
                ];
                if r.unlimited_visibility {
                    requires.push("unlimited visibility".into());
                }
                if r.colors > 0 {
                    requires.push(format!("colors >= {}", r.colors));
                }
                AlgorithmInfo {
                    name: p.name(),
                    summary: p.summary(),
                    params: keys(p.params()),
                    robot_keys: keys(p.robot_keys()),
                    generator_axes: keys(p.gen_axes()),
                    labels: p.labels().iter().map(|l| l.name).collect(),
                    requires: requires.join(", "),
                    spaces: r.spaces.iter().map(|k| k.name()).collect(),
                    robots: p.robot_count().describe(),
                    proved_under: p.synchrony().name(),
                }
            })
            .collect()
    }

    pub fn text(&self) -> String {
        let mut s = format!("{}\n  {}\n", self.name, self.summary);
        let list = |title: &str, k: &[KeyInfo]| -> String {
            if k.is_empty() {
                return format!("  {title}: none\n");
            }
            let mut s = format!("  {title}:\n");
            for key in k {
                let req = if key.required { " (required)" } else { "" };
                s.push_str(&format!("    {}{req}: {}\n", key.key, key.help));
            }
            s
        };
        s.push_str(&list("[algorithm] keys", &self.params));
        s.push_str(&list("[[robots]] keys", &self.robot_keys));
        s.push_str(&list(
            "generator axes (gen --param, batch)",
            &self.generator_axes,
        ));
        s.push_str(&format!("  labels: {}\n", self.labels.join(", ")));
        s.push_str(&format!("  spaces: {}\n", self.spaces.join(", ")));
        s.push_str(&format!(
            "  robots: {}; proved under: {}\n",
            self.robots, self.proved_under
        ));
        s.push_str(&format!("  requires: {}\n\n", self.requires));
        s
    }
}
