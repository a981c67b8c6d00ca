//! The live terminal view of a run: the grid drawn with ANSI colours, scaled to the terminal,
//! with the counts of moves, activations and epochs. It draws what it is given; it never reads
//! a run's state by itself.

use algorithm::Style;
use grid::Point;
use std::collections::HashMap;
use std::io::Write;
use std::time::{Duration, Instant};

/// What a frame of the live view shows.
pub struct ViewState<'a> {
    pub positions: &'a [Point],
    /// Each robot's style (glyph and colour), by slot.
    pub styles: &'a [Style],
    pub moves: u64,
    pub activations: u64,
    pub epochs: u64,
    /// The label of the last move applied, when known.
    pub label: Option<&'a str>,
    pub collisions: Option<u64>,
    pub title: &'a str,
}

/// Draws at most `fps` frames per second to standard error (standard output keeps the report).
pub struct TerminalView {
    last: Option<Instant>,
    every: Duration,
    started: Instant,
}

fn terminal_size() -> (usize, usize) {
    let mut ws: libc::winsize = unsafe { std::mem::zeroed() };
    // SAFETY: TIOCGWINSZ writes a winsize into `ws`.
    let ok = unsafe { libc::ioctl(libc::STDERR_FILENO, libc::TIOCGWINSZ, &mut ws) } == 0;
    if ok && ws.ws_col > 0 && ws.ws_row > 0 {
        (ws.ws_col as usize, ws.ws_row as usize)
    } else {
        (80, 24)
    }
}

impl TerminalView {
    pub fn new(fps: u32) -> TerminalView {
        TerminalView {
            last: None,
            every: Duration::from_secs_f64(1.0 / fps.max(1) as f64),
            started: Instant::now(),
        }
    }

    /// Draws `s` unless the previous frame is too recent (`force` draws anyway).
    pub fn draw(&mut self, s: &ViewState, force: bool) {
        if !force && self.last.is_some_and(|t| t.elapsed() < self.every) {
            return;
        }
        self.last = Some(Instant::now());
        let (cols, rows) = terminal_size();
        let text = render_frame(
            s,
            cols,
            rows.saturating_sub(4).max(4),
            self.started.elapsed(),
        );
        let mut err = std::io::stderr().lock();
        // Home the cursor and clear below: the frame replaces the previous one.
        let _ = write!(err, "\x1b[H\x1b[J{text}");
        let _ = err.flush();
    }
}

/// One frame as text: a header line, then the grid (y upwards), each character covering a
/// `scale × scale` block of vertices. Each robot is its style's glyph in its colour, a
/// multiplicity point a magenta count.
pub fn render_frame(s: &ViewState, cols: usize, rows: usize, elapsed: Duration) -> String {
    let mut out = format!(
        "\x1b[1m{}\x1b[0m  moves {}  activations {}  epochs {}  {}{}  {:.1} s\n",
        s.title,
        s.moves,
        s.activations,
        s.epochs,
        s.label.unwrap_or("-"),
        s.collisions
            .map_or(String::new(), |c| format!("  collisions {c}")),
        elapsed.as_secs_f64()
    );
    if s.positions.is_empty() {
        return out;
    }
    let (mut min, mut max) = (s.positions[0], s.positions[0]);
    for p in s.positions {
        min = Point::new(min.x.min(p.x), min.y.min(p.y));
        max = Point::new(max.x.max(p.x), max.y.max(p.y));
    }
    let (w, h) = ((max.x - min.x + 1) as usize, (max.y - min.y + 1) as usize);
    // Two characters per vertex across, one down, when it fits.
    let cols = cols.max(8) / 2;
    let scale = w.div_ceil(cols).max(h.div_ceil(rows)).max(1);
    let (gw, gh) = (w.div_ceil(scale), h.div_ceil(scale));
    let mut cells: HashMap<(usize, usize), (u32, Style)> = HashMap::new();
    for (p, t) in s.positions.iter().zip(s.styles) {
        let c = (
            (p.x - min.x) as usize / scale,
            (max.y - p.y) as usize / scale,
        );
        let e = cells.entry(c).or_insert((0, *t));
        e.0 += 1;
    }
    if scale > 1 {
        out.push_str(&format!("(each cell: {scale}×{scale} vertices)\n"));
    }
    for row in 0..gh {
        for col in 0..gw {
            match cells.get(&(col, row)) {
                None => out.push_str("\x1b[90m·\x1b[0m "),
                Some((c, _)) if *c > 1 => {
                    let d = if *c > 9 {
                        '+'
                    } else {
                        char::from(b'0' + *c as u8)
                    };
                    out.push_str(&format!("\x1b[35;1m{d}\x1b[0m "));
                }
                Some((_, st)) => {
                    out.push_str(&format!("\x1b[{};1m{}\x1b[0m ", st.ansi, st.glyph));
                }
            }
        }
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const O: Style = Style {
        role: "o",
        fill: "#000",
        glyph: 'o',
        ansi: 34,
    };
    const H: Style = Style {
        role: "h",
        fill: "#000",
        glyph: '#',
        ansi: 33,
    };

    #[test]
    fn a_frame_shows_every_robot_and_the_counts() {
        let positions = [Point::new(0, 0), Point::new(2, 1), Point::new(2, 1)];
        let styles = [O, H, O];
        let s = ViewState {
            positions: &positions,
            styles: &styles,
            moves: 5,
            activations: 40,
            epochs: 2,
            label: Some("line"),
            collisions: None,
            title: "t",
        };
        let f = render_frame(&s, 80, 20, Duration::ZERO);
        assert!(f.contains("moves 5  activations 40  epochs 2  line"));
        // Two rows (y = 1 above y = 0): the multiplicity at (2,1) on top, the robot at (0,0)
        // below.
        let grid: Vec<&str> = f.lines().skip(1).collect();
        assert_eq!(grid.len(), 2);
        assert!(grid[0].contains("\x1b[35;1m2"));
        assert!(grid[1].starts_with("\x1b[34;1mo"));
    }

    #[test]
    fn a_wide_swarm_is_scaled_to_the_terminal() {
        let positions: Vec<Point> = (0..500).map(|i| Point::new(i, 0)).collect();
        let styles = vec![O; 500];
        let s = ViewState {
            positions: &positions,
            styles: &styles,
            moves: 0,
            activations: 0,
            epochs: 0,
            label: None,
            collisions: None,
            title: "wide",
        };
        let f = render_frame(&s, 80, 20, Duration::ZERO);
        assert!(f.contains("each cell"));
        assert!(f
            .lines()
            .all(|l| l.chars().filter(|c| *c == 'o' || *c == '·').count() <= 40));
    }
}
