//! Pictures of a run: a self-contained HTML player (no network, no external script) and SVG
//! figures of one frame, both drawn from `RunFrames`. It formats; it never replays or runs.

use grid::Point;
use sim::frames::RunFrames;
use std::collections::HashMap;
use std::fmt::Write;

const PLAYER: &str = include_str!("../assets/player.html");

fn escape_html(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The HTML player: the frames as JSON inside the page, and the script that draws them.
pub fn render_html(frames: &RunFrames, title: &str) -> Result<String, serde_json::Error> {
    let mut data = serde_json::to_value(frames)?;
    if let (Some(graph), Some(obj)) = (frames.space.graph(), data.as_object_mut()) {
        let l = GraphLayout::of(&graph);
        obj.insert(
            "graph_layout".into(),
            serde_json::json!({
                "width": l.width, "height": l.height, "cell": l.cell,
                "nodes": l.nodes, "edges": graph.edges(),
            }),
        );
    }
    // `</` cannot end the JSON's script element once escaped as `<\/` (still valid JSON).
    let data = serde_json::to_string(&data)?.replace("</", "<\\/");
    Ok(PLAYER
        .replace("__TITLE__", &escape_html(title))
        .replace("__DATA__", &data))
}

/// The colours lights are drawn in (colour c uses entry c mod 8), the same as the player's.
pub const LIGHT_PALETTE: [&str; 8] = [
    "#bbbbbb", "#e41a1c", "#4daf4a", "#984ea3", "#ff7f00", "#a6cee3", "#f781bf", "#000000",
];

/// Where a graph's nodes are drawn: in rows by hops from a centre (the node of least
/// eccentricity, the first such), each row in the order a breadth-first walk over the ports
/// from the centre meets its nodes.
struct GraphLayout {
    /// Pixel centres, by node.
    nodes: Vec<(f64, f64)>,
    width: i64,
    height: i64,
    cell: i64,
}

/// A graph picture's width, and the height of one of its rows, in pixels.
const GRAPH_WIDTH: f64 = 720.0;
const GRAPH_ROW: f64 = 90.0;

impl GraphLayout {
    fn of(graph: &grid::graph::Graph) -> GraphLayout {
        let n = graph.nodes() as u32;
        let eccentricity = |v: u32| (0..n).map(|w| graph.distance(v, w)).max().unwrap_or(0);
        let centre = (0..n).min_by_key(|&v| (eccentricity(v), v)).unwrap_or(0);
        let ball = graph.ball(centre, None);
        let mut rows: Vec<Vec<u32>> = vec![Vec::new(); eccentricity(centre) as usize + 1];
        let mut by_walk: Vec<u32> = (0..n).collect();
        by_walk.sort_by_key(|&v| ball.index_of(v));
        for v in by_walk {
            rows[graph.distance(centre, v) as usize].push(v);
        }
        let widest = rows.iter().map(Vec::len).max().unwrap_or(1).max(1);
        let cell = (GRAPH_WIDTH / widest as f64 * 0.6).clamp(4.0, 40.0) as i64;
        let mut nodes = vec![(0.0, 0.0); n as usize];
        for (r, row) in rows.iter().enumerate() {
            for (i, &v) in row.iter().enumerate() {
                nodes[v as usize] = (
                    GRAPH_WIDTH * (i as f64 + 0.5) / row.len() as f64,
                    CAPTION as f64 + GRAPH_ROW * (r as f64 + 0.5),
                );
            }
        }
        GraphLayout {
            nodes,
            width: GRAPH_WIDTH as i64,
            height: CAPTION + (GRAPH_ROW * rows.len() as f64) as i64,
            cell,
        }
    }
}

/// Where a picture puts each node: the grid's cells (y up, as in the paper), a ring's nodes
/// on a circle (node 0 at the top, numbers growing clockwise), or a graph's in rows.
struct Layout {
    /// Pixels per cell (the size robots are drawn at).
    cell: i64,
    width: i64,
    height: i64,
    min: Point,
    /// The grid's cells wide and tall, padding included.
    h: i64,
    ring: Option<u32>,
    graph: Option<Vec<(f64, f64)>>,
}

const PAD: i64 = 1;
/// The height of the caption above a figure.
const CAPTION: i64 = 28;
/// A ring's radius, in pixels.
const RING_RADIUS: f64 = 300.0;

impl Layout {
    fn of(frames: &RunFrames) -> Layout {
        let (min, max) = (frames.min, frames.max);
        if let Some(graph) = frames.space.graph() {
            let g = GraphLayout::of(&graph);
            return Layout {
                cell: g.cell,
                width: g.width,
                height: g.height,
                min,
                h: 0,
                ring: None,
                graph: Some(g.nodes),
            };
        }
        if let grid::Space::Ring { n } = frames.space {
            let spacing = 2.0 * std::f64::consts::PI * RING_RADIUS / n.max(1) as f64;
            let cell = (spacing * 0.9).clamp(4.0, 40.0) as i64;
            let side = (2.0 * RING_RADIUS) as i64 + 2 * cell;
            return Layout {
                cell,
                width: side,
                height: side + CAPTION,
                min,
                h: 0,
                ring: Some(n),
                graph: None,
            };
        }
        let w = max.x - min.x + 1 + 2 * PAD;
        let h = max.y - min.y + 1 + 2 * PAD;
        let cell: i64 = (720 / w.max(h)).clamp(4, 40);
        Layout {
            cell,
            width: w * cell,
            height: h * cell + CAPTION,
            min,
            h,
            ring: None,
            graph: None,
        }
    }

    /// The pixel centre of node `p`.
    fn at(&self, p: Point) -> (f64, f64) {
        if let Some(nodes) = &self.graph {
            return usize::try_from(p.x)
                .ok()
                .and_then(|v| nodes.get(v).copied())
                .unwrap_or((0.0, 0.0));
        }
        match self.ring {
            Some(n) => {
                let a = 2.0 * std::f64::consts::PI * p.x as f64 / n.max(1) as f64;
                let c = self.width as f64 / 2.0;
                (
                    c + RING_RADIUS * a.sin(),
                    CAPTION as f64 + c - RING_RADIUS * a.cos(),
                )
            }
            None => {
                let x = (p.x - self.min.x + PAD) * self.cell + self.cell / 2;
                let y = (self.h - 1 - (p.y - self.min.y + PAD)) * self.cell + self.cell / 2;
                (x as f64, (y + CAPTION) as f64)
            }
        }
    }
}

/// The space itself: a grid's lines, a finite grid's walls, a ring's circle and nodes, a
/// graph's edges and named nodes.
fn draw_space(s: &mut String, frames: &RunFrames, l: &Layout) {
    let cell = l.cell;
    if let Some(graph) = frames.space.graph() {
        let _ = write!(
            s,
            r##"<g class="edges" stroke="#cccccc" stroke-width="2">"##
        );
        for (a, b) in graph.edges() {
            let ((x1, y1), (x2, y2)) =
                (l.at(Point::new(a.into(), 0)), l.at(Point::new(b.into(), 0)));
            let _ = write!(
                s,
                r#"<line x1="{x1:.1}" y1="{y1:.1}" x2="{x2:.1}" y2="{y2:.1}"/>"#
            );
        }
        let _ = writeln!(s, "</g>");
        for v in 0..graph.nodes() as u32 {
            let (x, y) = l.at(Point::new(v.into(), 0));
            let _ = write!(
                s,
                r##"<circle cx="{x:.1}" cy="{y:.1}" r="3" fill="#cccccc"/><text x="{x:.1}" y="{:.1}" font-family="sans-serif" font-size="11" fill="#888" text-anchor="middle">{}</text>"##,
                y + cell as f64 * 0.6 + 10.0,
                escape_html(graph.name(v))
            );
        }
        let _ = writeln!(s);
        return;
    }
    if let Some(n) = l.ring {
        let c = l.width as f64 / 2.0;
        let _ = writeln!(
            s,
            r##"<circle class="ring" cx="{c}" cy="{:.1}" r="{RING_RADIUS}" fill="none" stroke="#cccccc" stroke-width="2"/>"##,
            CAPTION as f64 + c
        );
        for v in 0..n as i64 {
            let (x, y) = l.at(Point::new(v, 0));
            let _ = write!(
                s,
                r##"<circle cx="{x:.1}" cy="{y:.1}" r="3" fill="#cccccc"/>"##
            );
            if n <= 64 {
                let (tx, ty) = (
                    c + (x - c) * 1.12,
                    CAPTION as f64 + c + (y - CAPTION as f64 - c) * 1.12,
                );
                let _ = write!(
                    s,
                    r##"<text x="{tx:.1}" y="{ty:.1}" font-family="sans-serif" font-size="11" fill="#888" text-anchor="middle">{v}</text>"##
                );
            }
        }
        let _ = writeln!(s);
        return;
    }
    if cell >= 6 {
        let (w, h) = (l.width / cell, l.h);
        let _ = write!(s, r##"<g stroke="#eeeeee" stroke-width="1">"##);
        for i in 0..=w {
            let _ = write!(
                s,
                r#"<line x1="{0}" y1="{CAPTION}" x2="{0}" y2="{1}"/>"#,
                i * cell,
                l.height
            );
        }
        for j in 0..=h {
            let y = j * cell + CAPTION;
            let _ = write!(s, r#"<line x1="0" y1="{y}" x2="{}" y2="{y}"/>"#, l.width);
        }
        let _ = writeln!(s, "</g>");
    }
    if let grid::Space::FiniteGrid { w, h } = frames.space {
        let (x0, y1) = l.at(Point::new(0, h as i64 - 1));
        let half = cell as f64 / 2.0;
        let _ = writeln!(
            s,
            r##"<rect class="walls" x="{:.1}" y="{:.1}" width="{}" height="{}" fill="none" stroke="#555555" stroke-width="3"/>"##,
            x0 - half,
            y1 - half,
            w as i64 * cell,
            h as i64 * cell
        );
    }
}

/// One frame as an SVG figure: the space, robots by role, their lights, multiplicity points,
/// the problem's targets (once the frame is fixed), and the robots a collision hit.
pub fn render_svg(frames: &RunFrames, frame: usize) -> String {
    let frame = frame.min(frames.len() - 1);
    let pos = frames.positions_at(frame);
    let l = Layout::of(frames);
    let (cell, width, height) = (l.cell, l.width, l.height);
    let cx = |p: Point| l.at(p).0;
    let cy = |p: Point| l.at(p).1;
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" viewBox="0 0 {width} {height}">"#
    );
    let _ = writeln!(s, r##"<rect width="100%" height="100%" fill="#ffffff"/>"##);
    let label = frames.label_at(frame).unwrap_or("start");
    let _ = writeln!(
        s,
        r##"<text x="6" y="18" font-family="sans-serif" font-size="14" fill="#222">move {frame} of {} · {} · {label} · {} robots · {}</text>"##,
        frames.len() - 1,
        escape_html(&frames.algorithm),
        pos.len(),
        escape_html(&frames.scheduler)
    );
    draw_space(&mut s, frames, &l);
    if let (Some(targets), true) = (&frames.targets, frame >= frames.targets_from) {
        for t in targets {
            let _ = writeln!(
                s,
                r##"<rect x="{:.1}" y="{:.1}" width="{}" height="{}" fill="none" stroke="#2ca02c" stroke-width="{}"/>"##,
                cx(*t) - (cell * 9 / 20) as f64,
                cy(*t) - (cell * 9 / 20) as f64,
                cell * 9 / 10,
                cell * 9 / 10,
                (cell / 10).max(1)
            );
        }
    }
    let r = (cell as f64 * 0.32).max(1.5);
    let lights = frames.lights_at(frame);
    for ((p, style), light) in pos.iter().zip(&frames.robots).zip(&lights) {
        let fill = escape_html(&style.fill);
        let (x, y) = (cx(*p), cy(*p));
        let _ = match style.shape {
            0 => writeln!(s, r#"<circle cx="{x}" cy="{y}" r="{r:.1}" fill="{fill}"/>"#),
            1 => writeln!(
                s,
                r#"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="{fill}"/>"#,
                x - r,
                y - r,
                2.0 * r,
                2.0 * r
            ),
            _ => writeln!(
                s,
                r#"<polygon points="{x:.1},{:.1} {:.1},{y:.1} {x:.1},{:.1} {:.1},{y:.1}" fill="{fill}"/>"#,
                y - r,
                x + r,
                y + r,
                x - r
            ),
        };
        if frames.colors > 0 {
            let _ = writeln!(
                s,
                r#"<circle cx="{x}" cy="{y}" r="{:.1}" fill="none" stroke="{}" stroke-width="{:.1}"><title>light {light}</title></circle>"#,
                r * 0.55,
                LIGHT_PALETTE[*light as usize % 8],
                (r * 0.4).max(1.0)
            );
        }
    }
    let mut count: HashMap<Point, u32> = HashMap::new();
    for p in &pos {
        *count.entry(*p).or_default() += 1;
    }
    let mut multiples: Vec<(Point, u32)> = count.into_iter().filter(|(_, c)| *c >= 2).collect();
    multiples.sort_unstable_by_key(|(p, _)| (p.y, p.x));
    let collided = frame > 0 && frames.steps[frame - 1].collision;
    for (p, c) in multiples {
        let at_landmark = frames.landmarks.iter().any(|m| m.at == p);
        let color = if at_landmark || !collided {
            "#6a3d9a"
        } else {
            "#d62728"
        };
        let _ = writeln!(
            s,
            r#"<circle cx="{:.1}" cy="{:.1}" r="{:.1}" fill="none" stroke="{color}" stroke-width="{}"><title>{c} robots</title></circle>"#,
            cx(p),
            cy(p),
            cell as f64 * 0.48,
            (cell / 8).max(2)
        );
    }
    let _ = writeln!(s, "</svg>");
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use scenario::{generate, GenSpec};
    use sim::frames::run_frames;
    use sim::{run_in_process, SimOptions};

    fn two_teams(robots: usize, apf: i64, seed: u64) -> GenSpec {
        GenSpec::new("two-teams", robots, seed).axis("apf", apf)
    }

    fn frames() -> RunFrames {
        let scn = generate(&two_teams(8, 3, 4)).unwrap();
        let r = run_in_process(
            &scn,
            &SimOptions {
                record_log: true,
                ..Default::default()
            },
        )
        .unwrap();
        assert!(r.report.success);
        run_frames(&r.log.unwrap()).unwrap()
    }

    #[test]
    fn frames_follow_the_run_to_its_final_configuration() {
        let scn = generate(&two_teams(8, 3, 4)).unwrap();
        let r = run_in_process(
            &scn,
            &SimOptions {
                record_log: true,
                ..Default::default()
            },
        )
        .unwrap();
        let f = run_frames(r.log.as_ref().unwrap()).unwrap();
        assert_eq!(
            f.steps.len() as u64,
            r.report.moves,
            "one frame per applied move"
        );
        let last: Vec<[i64; 2]> = f
            .positions_at(f.len() - 1)
            .iter()
            .map(|p| [p.x, p.y])
            .collect();
        let reported: Vec<[i64; 2]> = r.report.final_positions.iter().map(|x| x.at).collect();
        assert_eq!(last, reported);
        assert!(f.goal_reached);
        assert_eq!(f.targets.as_ref().unwrap().len(), 3);
        assert!(f.targets_from <= f.steps.len());
        assert!(f.steps.iter().all(|s| s.label.is_some() && !s.collision));
    }

    #[test]
    fn svg_is_well_formed_and_shows_every_robot() {
        let f = frames();
        let svg = render_svg(&f, usize::MAX);
        let doc = roxmltree::Document::parse(&svg).expect("well-formed SVG");
        assert_eq!(doc.root_element().tag_name().name(), "svg");
        let robots = doc
            .descendants()
            .filter(|n| matches!(n.attribute("fill"), Some("#2a6fdb" | "#e08a00")))
            .count();
        assert_eq!(robots, 8);
    }

    #[test]
    fn html_is_self_contained() {
        let f = frames();
        let html = render_html(&f, "a <test> run").unwrap();
        assert!(html.contains("&lt;test&gt;"));
        assert!(!html.contains("__DATA__") && !html.contains("__TITLE__"));
        // No network: no external script, style, image or font.
        for bad in [
            "src=\"http",
            "href=\"http",
            "src='http",
            "@import",
            "url(http",
        ] {
            assert!(!html.contains(bad), "{bad}");
        }
        let start = html.find("application/json\">").unwrap() + "application/json\">".len();
        let end = start + html[start..].find("</script>").unwrap();
        let data: serde_json::Value = serde_json::from_str(&html[start..end]).unwrap();
        assert_eq!(data["steps"].as_array().unwrap().len(), f.steps.len());
    }
}
