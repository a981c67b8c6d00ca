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

/// Ten colours that stay apart in print (matplotlib's tab10); a series past the tenth reuses
/// them dashed.
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Width of the legend column right of each panel (legends stay off the data).
const LEGEND_WIDTH: u32 = 320;
/// The most ticks a count axis gets.
const MAX_INTEGER_TICKS: usize = 12;
/// A series with at most this many points gets markers (a CDF is a curve).
const MARKED_POINTS: usize = 50;

/// How series `i` of a panel is drawn: its colour, dashed past the palette, and a marker shape.
#[derive(Copy, Clone)]
struct Look {
    color: RGBColor,
    dashed: bool,
    marker: usize,
}

fn look_of(i: usize) -> Look {
    Look {
        color: PALETTE[i % PALETTE.len()],
        dashed: i >= PALETTE.len(),
        marker: i % 4,
    }
}

/// Draws `$draw` with the marker of shape `$l.marker` at `$p` bound to `$m` (one concrete
/// element type per shape).
macro_rules! with_marker {
    ($l:expr, $p:expr, |$m:ident| $draw:expr) => {{
        let (l, p) = ($l, $p);
        let fill = l.color.filled();
        match l.marker {
            0 => {
                let $m = Circle::new(p, 4, fill);
                $draw
            }
            1 => {
                let $m = TriangleMarker::new(p, 5, fill);
                $draw
            }
            2 => {
                let $m = Cross::new(p, 4, l.color.stroke_width(2));
                $draw
            }
            _ => {
                let $m = Circle::new(p, 4, l.color.stroke_width(2));
                $draw
            }
        }
    }};
}

/// Series whose points are the same drawn as one, named after all of them ("a = b"), so that
/// no series hides under another.
fn merge_coinciding(series: &Series) -> Vec<(String, Vec<(f64, f64)>)> {
    let mut out: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for (name, pts) in series {
        let pts: Vec<(f64, f64)> = pts.iter().copied().filter(|p| p.1.is_finite()).collect();
        match out.iter_mut().find(|(_, q)| *q == pts) {
            Some((n, _)) => {
                n.push_str(" = ");
                n.push_str(name);
            }
            None => out.push((name.clone(), pts)),
        }
    }
    out
}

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

/// `by_n` in one panel per algorithm when the rows hold several (named after it), else one.
fn by_n_panels(
    rows: &[BatchRow],
    value: &dyn Fn(&BatchRow) -> Option<f64>,
    with_bound: bool,
) -> Vec<(String, Series)> {
    let mut algorithms: Vec<&str> = rows.iter().map(|r| r.algorithm.as_str()).collect();
    algorithms.sort_unstable();
    algorithms.dedup();
    algorithms
        .iter()
        .map(|&a| {
            let mine: Vec<BatchRow> = rows.iter().filter(|r| r.algorithm == a).cloned().collect();
            let mut series = by_n(&mine, value);
            if with_bound {
                let bound = by_n(&mine, &|r| r.move_lower_bound.map(|b| b as f64));
                if let Some(b) = bound.into_values().next() {
                    series.insert("lower bound".into(), b);
                }
            }
            let name = if algorithms.len() > 1 {
                a.to_string()
            } else {
                String::new()
            };
            (name, series)
        })
        .collect()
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
    let axes = Axes {
        x_desc,
        y_desc,
        log_x,
        integer_x: false,
    };
    panel_chart(path, title, &axes, &[(String::new(), series.clone())])
}

/// What the axes of every panel of a chart say.
struct Axes<'a> {
    x_desc: &'a str,
    y_desc: &'a str,
    log_x: bool,
    /// x is a count (robots N): ticks at whole numbers only.
    integer_x: bool,
}

/// The smallest box holding every finite point: (x0, x1, y1), y from 0.
fn extent(panels: &[(String, Series)]) -> (f64, f64, f64) {
    let all: Vec<(f64, f64)> = panels
        .iter()
        .flat_map(|(_, s)| s.values().flatten().copied())
        .filter(|p| p.0.is_finite() && p.1.is_finite())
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
    (x0, x1, y1)
}

/// One chart per panel (one per algorithm when a sweep has several), side by side in rows of
/// two, every panel on the same axes, each with its legend in a column of its own.
fn panel_chart(
    path: &Path,
    title: &str,
    axes: &Axes,
    panels: &[(String, Series)],
) -> Result<(), PlotError> {
    let e = draw_err(path);
    let (x0, x1, y1) = extent(panels);
    let cols = panels.len().clamp(1, 2);
    let rows = panels.len().div_ceil(cols).max(1);
    let (w, h) = (1110 * cols as u32, 520 * rows as u32);
    // Drawn into memory, then written whole (never through a link planted in the folder).
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|x| e(x.to_string()))?;
        let root = root
            .titled(title, ("sans-serif", 22))
            .map_err(|x| e(x.to_string()))?;
        for (area, (name, series)) in root.split_evenly((rows, cols)).iter().zip(panels) {
            let (plot_area, legend_area) =
                area.split_horizontally(area.dim_in_pixel().0 - LEGEND_WIDTH);
            let merged = merge_coinciding(series);
            draw_panel(&plot_area, name, axes, (x0, x1, y1), &merged).map_err(&e)?;
            draw_legend(&legend_area, &merged).map_err(&e)?;
        }
        root.present().map_err(|x| e(x.to_string()))?;
    }
    model::input_file::write_atomically(path, svg.as_bytes()).map_err(|x| e(x.to_string()))
}

type Area<'a> = DrawingArea<SVGBackend<'a>, plotters::coord::Shift>;

fn draw_panel(
    area: &Area,
    name: &str,
    axes: &Axes,
    (x0, x1, y1): (f64, f64, f64),
    series: &[(String, Vec<(f64, f64)>)],
) -> Result<(), String> {
    let mut builder = ChartBuilder::on(area);
    builder
        .caption(name, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(64);
    macro_rules! finish {
        ($chart:expr) => {{
            let mut chart = $chart;
            let mut mesh = chart.configure_mesh();
            mesh.x_desc(axes.x_desc).y_desc(axes.y_desc);
            if axes.integer_x {
                // One tick per whole number when they fit, never between two.
                let whole = (x1 - x0).round().max(1.0) as usize + 1;
                mesh.x_labels(whole.min(MAX_INTEGER_TICKS))
                    .x_label_formatter(&|v: &f64| {
                        if (v - v.round()).abs() < 1e-6 {
                            format!("{}", v.round())
                        } else {
                            String::new()
                        }
                    });
            }
            mesh.draw().map_err(|x| x.to_string())?;
            for (i, (_, pts)) in series.iter().enumerate() {
                let l = look_of(i);
                let style = l.color.stroke_width(2);
                if l.dashed {
                    chart
                        .draw_series(DashedLineSeries::new(pts.clone(), 8, 5, style))
                        .map_err(|x| x.to_string())?;
                } else {
                    chart
                        .draw_series(LineSeries::new(pts.clone(), style))
                        .map_err(|x| x.to_string())?;
                }
                if pts.len() <= MARKED_POINTS {
                    for &p in pts {
                        with_marker!(l, p, |m| chart
                            .draw_series(std::iter::once(m))
                            .map_err(|x| x.to_string())?);
                    }
                }
            }
        }};
    }
    if axes.log_x {
        let chart = builder
            .build_cartesian_2d((x0.max(1e-3)..x1).log_scale(), 0.0..y1)
            .map_err(|x| x.to_string())?;
        finish!(chart);
    } else {
        let chart = builder
            .build_cartesian_2d(x0..x1, 0.0..y1)
            .map_err(|x| x.to_string())?;
        finish!(chart);
    }
    Ok(())
}

/// The legend beside a panel: each series' line (dashed where it is), marker and name.
fn draw_legend(area: &Area, series: &[(String, Vec<(f64, f64)>)]) -> Result<(), String> {
    for (i, (name, pts)) in series.iter().enumerate() {
        let l = look_of(i);
        let y = 60 + 22 * i as i32;
        let style = l.color.stroke_width(2);
        let line: Vec<(i32, i32)> = if l.dashed {
            vec![(8, y), (16, y)]
        } else {
            vec![(8, y), (32, y)]
        };
        area.draw(&PathElement::new(line, style))
            .map_err(|x| x.to_string())?;
        if l.dashed {
            area.draw(&PathElement::new(vec![(22, y), (32, y)], style))
                .map_err(|x| x.to_string())?;
        }
        if pts.len() <= MARKED_POINTS {
            with_marker!(l, (20, y), |m| area.draw(&m).map_err(|x| x.to_string())?);
        }
        area.draw(&Text::new(name.clone(), (40, y - 7), ("sans-serif", 14)))
            .map_err(|x| x.to_string())?;
    }
    Ok(())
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
    let per_n = |name: &str, title: &str, y: &str, panels: &[(String, Series)]| {
        let p = dir.join(name);
        let axes = Axes {
            x_desc: "robots N",
            y_desc: y,
            log_x: false,
            integer_x: true,
        };
        panel_chart(&p, title, &axes, panels).map(|()| p)
    };
    let moves = by_n_panels(&rows, &|r| Some(r.moves as f64), true);
    written.push(per_n(
        "moves_vs_n.svg",
        "moves against N (median of replicates)",
        "moves",
        &moves,
    )?);
    if rows.iter().any(|r| r.moves_over_bound.is_some()) {
        let over = by_n_panels(&rows, &|r| r.moves_over_bound, false);
        written.push(per_n(
            "moves_over_bound_vs_n.svg",
            "moves over the lower bound against N (median of replicates)",
            "moves / lower bound",
            &over,
        )?);
    }
    let epochs = by_n_panels(&rows, &|r| Some(r.epochs as f64), false);
    written.push(per_n(
        "epochs_vs_n.svg",
        "epochs against N (median of replicates)",
        "epochs",
        &epochs,
    )?);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coinciding_series_are_one_line_named_after_both_and_the_others_stay_apart() {
        let mut s = Series::new();
        s.insert("async".into(), vec![(4.0, 10.0), (6.0, 20.0)]);
        s.insert("ssync".into(), vec![(4.0, 10.0), (6.0, 20.0)]);
        s.insert("fsync".into(), vec![(4.0, 10.0), (6.0, 21.0)]);
        let m = merge_coinciding(&s);
        let names: Vec<&str> = m.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["async = ssync", "fsync"]);
        // Past the palette a series is dashed; markers cycle through four shapes.
        assert!(!look_of(PALETTE.len() - 1).dashed && look_of(PALETTE.len()).dashed);
        assert_ne!(look_of(0).marker, look_of(1).marker);
    }
}
