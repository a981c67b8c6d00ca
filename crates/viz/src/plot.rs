//! Plots for papers: from batch results, moves and epochs against N per policy and the success
//! rate per policy; from a traced run, the latency CDF per stage. SVG via plotters; it reads
//! results and traces, it never runs anything.

use crate::stats::median;
use plotters::prelude::*;
use scenario::results::{read_rows, BatchRow, ResultsError};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum PlotError {
    #[error("{path}: {message}")]
    Input { path: PathBuf, message: String },
    #[error(transparent)]
    Results(#[from] ResultsError),
    #[error("drawing {path}: {message}")]
    Draw { path: PathBuf, message: String },
}

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

/// Series name → sorted (x, y) points.
type Series = BTreeMap<String, Vec<(f64, f64)>>;

/// The series a row belongs to: its policy and runtime, and its algorithm when several ran.
fn series_name(r: &BatchRow, several: bool) -> String {
    if several {
        format!("{} {} ({})", r.algorithm, r.policy, r.runtime)
    } else {
        format!("{} ({})", r.policy, r.runtime)
    }
}

fn several_algorithms(rows: &[BatchRow]) -> bool {
    rows.iter().any(|r| r.algorithm != rows[0].algorithm)
}

/// Median of `value` per series and robot count (rows without a value are left out).
fn by_n(rows: &[BatchRow], value: &dyn Fn(&BatchRow) -> Option<f64>) -> Series {
    let several = several_algorithms(rows);
    let mut groups: BTreeMap<(String, usize), Vec<f64>> = BTreeMap::new();
    for r in rows {
        if let Some(v) = value(r) {
            groups
                .entry((series_name(r, several), r.robots))
                .or_default()
                .push(v);
        }
    }
    let mut series = Series::new();
    for ((name, n), mut v) in groups {
        series
            .entry(name)
            .or_default()
            .push((n as f64, median(&mut v)));
    }
    series
}

fn draw_err(path: &Path) -> impl Fn(String) -> PlotError + '_ {
    move |message| PlotError::Draw {
        path: path.to_path_buf(),
        message,
    }
}

/// A line chart of several series; `log_x` for latency axes.
fn line_chart(
    path: &Path,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    series: &Series,
    log_x: bool,
) -> Result<(), PlotError> {
    let e = draw_err(path);
    let all: Vec<(f64, f64)> = series
        .values()
        .flatten()
        .copied()
        .filter(|p| p.1.is_finite())
        .collect();
    let (mut x0, mut x1) = all
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.0), b.max(p.0))
        });
    let y1 = all.iter().map(|p| p.1).fold(0.0f64, f64::max) * 1.08 + 1e-9;
    if !x0.is_finite() {
        (x0, x1) = (0.0, 1.0);
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    // Drawn into memory, then written whole (never through a link planted in the folder).
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (860, 520)).into_drawing_area();
        root.fill(&WHITE).map_err(|x| e(x.to_string()))?;
        let mut builder = ChartBuilder::on(&root);
        builder
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(64);
        macro_rules! finish {
            ($chart:expr) => {{
                let mut chart = $chart;
                chart
                    .configure_mesh()
                    .x_desc(x_desc)
                    .y_desc(y_desc)
                    .draw()
                    .map_err(|x| e(x.to_string()))?;
                for (i, (name, pts)) in series.iter().enumerate() {
                    let color = PALETTE[i % PALETTE.len()];
                    let pts: Vec<(f64, f64)> =
                        pts.iter().copied().filter(|p| p.1.is_finite()).collect();
                    chart
                        .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
                        .map_err(|x| e(x.to_string()))?
                        .label(name.as_str())
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                        });
                    // Markers only where there are few points (a CDF is a curve).
                    if pts.len() <= 50 {
                        chart
                            .draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled())))
                            .map_err(|x| e(x.to_string()))?;
                    }
                }
                chart
                    .configure_series_labels()
                    .position(if log_x {
                        SeriesLabelPosition::LowerRight
                    } else {
                        SeriesLabelPosition::UpperLeft
                    })
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .draw()
                    .map_err(|x| e(x.to_string()))?;
            }};
        }
        if log_x {
            let chart = builder
                .build_cartesian_2d((x0.max(1e-3)..x1).log_scale(), 0.0..y1)
                .map_err(|x| e(x.to_string()))?;
            finish!(chart);
        } else {
            let chart = builder
                .build_cartesian_2d(x0..x1, 0.0..y1)
                .map_err(|x| e(x.to_string()))?;
            finish!(chart);
        }
        root.present().map_err(|x| e(x.to_string()))?;
    }
    model::input_file::write_atomically(path, svg.as_bytes()).map_err(|x| e(x.to_string()))
}

/// Success rate per (policy, runtime), as bars.
fn success_chart(path: &Path, rows: &[BatchRow]) -> Result<(), PlotError> {
    let e = draw_err(path);
    let several = several_algorithms(rows);
    let mut groups: BTreeMap<String, (usize, usize)> = BTreeMap::new();
    for r in rows {
        let g = groups.entry(series_name(r, several)).or_default();
        g.0 += r.success as usize;
        g.1 += 1;
    }
    let names: Vec<String> = groups.keys().cloned().collect();
    // Drawn into memory, then written whole (never through a link planted in the folder).
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (860, 520)).into_drawing_area();
        root.fill(&WHITE).map_err(|x| e(x.to_string()))?;
        let mut chart = ChartBuilder::on(&root)
            .caption("success rate per policy", ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(64)
            .build_cartesian_2d((0..names.len().max(1)).into_segmented(), 0.0..105.0)
            .map_err(|x| e(x.to_string()))?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_desc("policy (runtime)")
            .y_desc("successful runs, %")
            .x_label_formatter(&|v| match v {
                SegmentValue::CenterOf(i) => names.get(*i).cloned().unwrap_or_default(),
                _ => String::new(),
            })
            .draw()
            .map_err(|x| e(x.to_string()))?;
        chart
            .draw_series(groups.values().enumerate().map(|(i, (ok, all))| {
                let pct = 100.0 * *ok as f64 / (*all).max(1) as f64;
                let mut bar = Rectangle::new(
                    [
                        (SegmentValue::Exact(i), 0.0),
                        (SegmentValue::Exact(i + 1), pct),
                    ],
                    PALETTE[i % PALETTE.len()].filled(),
                );
                bar.set_margin(0, 0, 18, 18);
                bar
            }))
            .map_err(|x| e(x.to_string()))?;
        root.present().map_err(|x| e(x.to_string()))?;
    }
    model::input_file::write_atomically(path, svg.as_bytes()).map_err(|x| e(x.to_string()))
}

/// The empirical CDF of every stage in a Chrome trace written by `launch run --trace`.
/// The durations (µs) of every complete span of a Chrome trace, by span name; spans whose
/// duration is not a finite number are left out.
pub fn trace_stages(text: &str) -> Result<BTreeMap<String, Vec<f64>>, String> {
    let doc: serde_json::Value =
        serde_json::from_str(text).map_err(|e| format!("not JSON: {e}"))?;
    let events = doc["traceEvents"]
        .as_array()
        .ok_or_else(|| "not a Chrome trace: no `traceEvents` array".to_string())?;
    let mut by_stage: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for ev in events.iter().filter(|e| e["ph"] == "X") {
        let (Some(name), Some(dur)) = (ev["name"].as_str(), ev["dur"].as_f64()) else {
            continue;
        };
        if dur.is_finite() {
            by_stage
                .entry(name.to_string())
                .or_default()
                .push(dur.clamp(0.01, 1e12));
        }
    }
    if by_stage.is_empty() {
        return Err("the trace has no cycle spans".into());
    }
    Ok(by_stage)
}

/// The latency CDF's curves, one per stage, read from a Chrome trace.
fn latency_series(trace: &Path) -> Result<Series, PlotError> {
    let input = |message: String| PlotError::Input {
        path: trace.to_path_buf(),
        message,
    };
    let text = model::input_file::read_regular_text(trace, MAX_TRACE_BYTES)
        .map_err(|e| input(e.to_string()))?;
    let by_stage = trace_stages(&text).map_err(input)?;
    let mut series = Series::new();
    for (name, mut v) in by_stage {
        v.sort_by(|a, b| a.total_cmp(b));
        let n = v.len() as f64;
        // At most 400 points per curve.
        let step = (v.len() / 400).max(1);
        let mut pts: Vec<(f64, f64)> = v
            .iter()
            .enumerate()
            .step_by(step)
            .map(|(i, &x)| (x, (i + 1) as f64 / n))
            .collect();
        if let Some(&last) = v.last() {
            pts.push((last, 1.0));
        }
        series.insert(name, pts);
    }
    Ok(series)
}

fn latency_cdf(series: &Series, out: &Path) -> Result<(), PlotError> {
    line_chart(
        out,
        "cycle latency per stage (CDF)",
        "µs (log scale)",
        "fraction of cycles",
        series,
        true,
    )
}

/// Traces larger than this are not read.
pub const MAX_TRACE_BYTES: u64 = 1 << 30;

/// Writes the plots into `dir`; returns the files written.
pub fn plot(results: &Path, trace: Option<&Path>, dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    if std::fs::symlink_metadata(dir).is_ok_and(|m| !m.is_dir()) {
        return Err(PlotError::Input {
            path: dir.to_path_buf(),
            message: "--out must be a folder (this is a file)".into(),
        });
    }
    let (rows, _) = read_rows(results)?;
    if rows.is_empty() {
        return Err(PlotError::Input {
            path: results.to_path_buf(),
            message: "no result rows to plot".into(),
        });
    }
    // Every input is read before the first plot is written: a bad trace writes nothing.
    let latency = trace.map(latency_series).transpose()?;
    std::fs::create_dir_all(dir).map_err(|e| PlotError::Draw {
        path: dir.to_path_buf(),
        message: e.to_string(),
    })?;
    let mut written = Vec::new();
    let mut moves = by_n(&rows, &|r| Some(r.moves as f64));
    let bound = by_n(&rows, &|r| r.move_lower_bound.map(|b| b as f64));
    if let Some(b) = bound.into_values().next() {
        moves.insert("lower bound".into(), b);
    }
    let p = dir.join("moves_vs_n.svg");
    line_chart(
        &p,
        "moves against N (median of replicates)",
        "robots N",
        "moves",
        &moves,
        false,
    )?;
    written.push(p);
    let p = dir.join("epochs_vs_n.svg");
    let epochs = by_n(&rows, &|r| Some(r.epochs as f64));
    line_chart(
        &p,
        "epochs against N (median of replicates)",
        "robots N",
        "epochs",
        &epochs,
        false,
    )?;
    written.push(p);
    let p = dir.join("success_rate.svg");
    success_chart(&p, &rows)?;
    written.push(p);
    if let Some(series) = &latency {
        let p = dir.join("latency_cdf.svg");
        latency_cdf(series, &p)?;
        written.push(p);
    }
    Ok(written)
}
