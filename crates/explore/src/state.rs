//! An explored state and its byte encoding: every robot's position (translated so that the
//! smallest x and y are 0), light and phase (idle, or holding a computed move), and what the
//! referee remembers; and the canonical key under a group of isometries. Encoding only.

use grid::{Iso, Move, Point};

/// The most vertices a referee may remember (the two-team gathering vertex is one).
pub const MAX_MEMORY: usize = 2;
/// Bytes per robot: x and y (i16 each), light, phase (see `Codec::place`).
const ROBOT_BYTES: usize = 6;
/// The longest encoding (`crate::MAX_ROBOTS` robots).
const MAX_STRIDE: usize = crate::MAX_ROBOTS * ROBOT_BYTES + 1 + 4 * MAX_MEMORY;

/// A robot's phase: idle, or holding the move (in world coordinates) it computed from an
/// earlier Look that has not landed yet.
pub type Phase = Option<Move>;

#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct State {
    pub positions: Vec<Point>,
    pub lights: Vec<u8>,
    pub phases: Vec<Phase>,
    /// What the referee remembers (in the same coordinates as the positions).
    pub memory: Vec<Point>,
}

impl State {
    /// The smallest box (width, height) around every robot.
    pub fn extent(&self) -> (i64, i64) {
        let (mut lo, mut hi) = (self.positions[0], self.positions[0]);
        for p in &self.positions {
            lo = Point::new(lo.x.min(p.x), lo.y.min(p.y));
            hi = Point::new(hi.x.max(p.x), hi.y.max(p.y));
        }
        (hi.x - lo.x + 1, hi.y - lo.y + 1)
    }

    /// The same state translated so that the smallest x and the smallest y are 0.
    pub fn normalized(mut self) -> State {
        let min_x = self.positions.iter().map(|p| p.x).min().unwrap_or(0);
        let min_y = self.positions.iter().map(|p| p.y).min().unwrap_or(0);
        let off = Point::new(min_x, min_y);
        for p in self.positions.iter_mut().chain(self.memory.iter_mut()) {
            *p = p.minus(off);
        }
        self
    }

    /// The image of the state under isometry `g` (positions, moves held and memory), normalized.
    pub fn transformed(&self, g: Iso) -> State {
        State {
            positions: self.positions.iter().map(|p| g.apply(*p)).collect(),
            lights: self.lights.clone(),
            phases: self
                .phases
                .iter()
                .map(|ph| ph.map(|m| g.apply_move(m)))
                .collect(),
            memory: self.memory.iter().map(|p| g.apply(*p)).collect(),
        }
        .normalized()
    }
}

/// Encodes and decodes states of `n` robots into fixed-size byte strings.
#[derive(Copy, Clone, Debug)]
pub struct Codec {
    pub n: usize,
}

fn coord(v: i64) -> Option<[u8; 2]> {
    i16::try_from(v).ok().map(i16::to_le_bytes)
}

impl Codec {
    /// Bytes of one encoded state.
    pub fn stride(&self) -> usize {
        self.n * ROBOT_BYTES + 1 + 4 * MAX_MEMORY
    }

    /// The encoding's layout: every robot's position (x, y as i16), then the referee's memory
    /// (a count and MAX_MEMORY points), then every light, then every phase. The first two parts
    /// (`place`) come first so that images that differ only in phases compare by place first.
    fn place(&self) -> usize {
        self.n * 4 + 1 + 4 * MAX_MEMORY
    }

    fn light_at(&self, i: usize) -> usize {
        self.place() + i
    }

    fn phase_at(&self, i: usize) -> usize {
        self.place() + self.n + i
    }

    pub fn decode(&self, b: &[u8]) -> State {
        let mut s = State {
            positions: Vec::with_capacity(self.n),
            lights: Vec::with_capacity(self.n),
            phases: Vec::with_capacity(self.n),
            memory: Vec::new(),
        };
        self.decode_into(b, &mut s);
        s
    }

    /// `decode` into an existing state, reusing its storage.
    pub fn decode_into(&self, b: &[u8], s: &mut State) {
        let i16_at = |k: usize| i16::from_le_bytes([b[k], b[k + 1]]) as i64;
        s.positions.clear();
        s.lights.clear();
        s.phases.clear();
        s.memory.clear();
        for i in 0..self.n {
            s.positions
                .push(Point::new(i16_at(4 * i), i16_at(4 * i + 2)));
            s.lights.push(b[self.light_at(i)]);
            s.phases.push(match b[self.phase_at(i)] {
                0 => None,
                c => Move::from_code(c - 1),
            });
        }
        let o = self.n * 4;
        for j in 0..(b[o] as usize).min(MAX_MEMORY) {
            let k = o + 1 + 4 * j;
            s.memory.push(Point::new(i16_at(k), i16_at(k + 2)));
        }
    }

    /// Writes the encoding of the image of `s` under `g`, normalized, into `out` (`stride`
    /// bytes) without building the image; `false` if a coordinate does not fit.
    pub fn encode_image(&self, s: &State, g: Iso, out: &mut [u8]) -> bool {
        let (mut min_x, mut min_y) = (i64::MAX, i64::MAX);
        let mut image = [Point::ORIGIN; crate::MAX_ROBOTS];
        for (q, p) in image.iter_mut().zip(&s.positions) {
            *q = g.apply(*p);
            min_x = min_x.min(q.x);
            min_y = min_y.min(q.y);
        }
        let off = Point::new(min_x, min_y);
        let write = |out: &mut [u8], at: usize, q: Point| -> bool {
            let q = q.minus(off);
            match (coord(q.x), coord(q.y)) {
                (Some(x), Some(y)) => {
                    out[at..at + 2].copy_from_slice(&x);
                    out[at + 2..at + 4].copy_from_slice(&y);
                    true
                }
                _ => false,
            }
        };
        for (i, q) in image.iter().take(self.n).enumerate() {
            if !write(out, 4 * i, *q) {
                return false;
            }
        }
        let o = self.n * 4;
        let k = s.memory.len().min(MAX_MEMORY);
        out[o] = k as u8;
        for j in 0..MAX_MEMORY {
            let at = o + 1 + 4 * j;
            if j < k {
                if !write(out, at, g.apply(s.memory[j])) {
                    return false;
                }
            } else {
                out[at..at + 4].fill(0);
            }
        }
        for i in 0..self.n {
            out[self.light_at(i)] = s.lights[i];
            out[self.phase_at(i)] = Self::phase_byte(s.phases[i], g);
        }
        true
    }

    /// The phase byte of `phase` in the image under `g`.
    pub fn phase_byte(phase: Phase, g: Iso) -> u8 {
        phase.map_or(0, |m| g.apply_move(m).code() + 1)
    }

    /// The indices of `group`'s isometries whose images of `s` have the smallest place
    /// (positions and memory, in encoding order), into `ties`, found robot by robot: the image's
    /// offset follows from the bounding box, so most isometries drop out after a robot or two
    /// and only the survivors are ever encoded. `false` if a coordinate does not fit.
    pub fn place_ties(&self, s: &State, group: &[Iso], ties: &mut Vec<usize>) -> bool {
        let (mut lo, mut hi) = (s.positions[0], s.positions[0]);
        for p in &s.positions {
            lo = Point::new(lo.x.min(p.x), lo.y.min(p.y));
            hi = Point::new(hi.x.max(p.x), hi.y.max(p.y));
        }
        // Each image coordinate is ± one coordinate, so its minimum is at `lo` or `hi`.
        let offset = |g: Iso| {
            let (a, b) = (g.apply(lo), g.apply(hi));
            Point::new(a.x.min(b.x), a.y.min(b.y))
        };
        let bytes = |g: Iso, p: Point| -> Option<[u8; 4]> {
            let q = g.apply(p).minus(offset(g));
            let (x, y) = (coord(q.x)?, coord(q.y)?);
            Some([x[0], x[1], y[0], y[1]])
        };
        ties.clear();
        ties.extend(0..group.len());
        let points = s.positions.iter().chain(s.memory.iter().take(MAX_MEMORY));
        for &p in points {
            if ties.len() == 1 {
                break;
            }
            let mut best: Option<[u8; 4]> = None;
            let mut keep = 0;
            for t in 0..ties.len() {
                let Some(b) = bytes(group[ties[t]], p) else {
                    return false;
                };
                if best.is_some_and(|m| b > m) {
                    continue;
                }
                if best.is_none_or(|m| b < m) {
                    best = Some(b);
                    keep = 0;
                }
                ties[keep] = ties[t];
                keep += 1;
            }
            ties.truncate(keep);
        }
        true
    }

    /// The images of `s` under the isometries of `group` whose place is the smallest (their
    /// indices into `ties`), `stride` bytes each in the order of `ties`, into `out`: what
    /// `canonical_after_change` patches. `false` if a coordinate does not fit.
    pub fn images(
        &self,
        s: &State,
        group: &[Iso],
        out: &mut Vec<u8>,
        ties: &mut Vec<usize>,
    ) -> bool {
        if !self.place_ties(s, group, ties) {
            return false;
        }
        let st = self.stride();
        out.resize(st * ties.len(), 0);
        ties.iter()
            .zip(out.chunks_exact_mut(st))
            .all(|(&k, image)| self.encode_image(s, group[k], image))
    }

    /// The canonical key of the state whose `images` (and place `ties`) are given, after robot
    /// `robot`'s phase becomes `phase` and its light `light`: only the images whose place is the
    /// smallest can give the key, so only those are patched and compared.
    pub fn canonical_after_change(
        &self,
        images: &mut [u8],
        ties: &[usize],
        group: &[Iso],
        change: (usize, Phase, u8),
        out: &mut Vec<u8>,
    ) {
        let (robot, phase, light) = change;
        let st = self.stride();
        let (l, p) = (self.light_at(robot), self.phase_at(robot));
        for (t, &k) in ties.iter().enumerate() {
            let image = &mut images[t * st..(t + 1) * st];
            let saved = [image[l], image[p]];
            image[l] = light;
            image[p] = Self::phase_byte(phase, group[k]);
            if t == 0 || *image < out[..] {
                out.clear();
                out.extend_from_slice(image);
            }
            image[l] = saved[0];
            image[p] = saved[1];
        }
    }

    /// The canonical key of `s` under `group` (the identity first): the smallest encoding of
    /// its images; and the isometry that gives it. `None` if a coordinate does not fit.
    pub fn canonical(&self, s: &State, group: &[Iso], out: &mut Vec<u8>) -> Option<Iso> {
        let mut ties = Vec::with_capacity(group.len());
        if !self.place_ties(s, group, &mut ties) {
            return None;
        }
        let st = self.stride();
        out.resize(st, 0);
        let mut best = group[ties[0]];
        if !self.encode_image(s, best, out) {
            return None;
        }
        let mut scratch = [0u8; MAX_STRIDE];
        let scratch = &mut scratch[..st];
        for &k in &ties[1..] {
            if !self.encode_image(s, group[k], scratch) {
                return None;
            }
            if *scratch < **out {
                out.copy_from_slice(scratch);
                best = group[k];
            }
        }
        Some(best)
    }

    /// The configuration part of a normalized state's encoding (positions and lights): what a
    /// Look depends on.
    pub fn configuration(&self, s: &State, out: &mut Vec<u8>) -> bool {
        out.clear();
        for i in 0..self.n {
            let (Some(x), Some(y)) = (coord(s.positions[i].x), coord(s.positions[i].y)) else {
                return false;
            };
            out.extend_from_slice(&x);
            out.extend_from_slice(&y);
            out.push(s.lights[i]);
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state() -> State {
        State {
            positions: vec![Point::new(3, 5), Point::new(4, 5), Point::new(3, 9)],
            lights: vec![0, 1, 0],
            phases: vec![None, Some(Move::UP), None],
            memory: vec![Point::new(3, 5)],
        }
    }

    #[test]
    fn encoding_round_trips_a_normalized_state() {
        let c = Codec { n: 3 };
        let s = state().normalized();
        let mut b = vec![0; c.stride()];
        assert!(c.encode_image(&s, Iso::IDENTITY, &mut b));
        assert_eq!(c.decode(&b), s);
    }

    #[test]
    fn a_state_and_its_images_have_one_canonical_key() {
        let c = Codec { n: 3 };
        let s = state();
        let mut k0 = Vec::new();
        c.canonical(&s, &Iso::ALL, &mut k0).unwrap();
        for g in Iso::ALL {
            let mut k = Vec::new();
            let img = s.transformed(g);
            let best = c.canonical(&img, &Iso::ALL, &mut k).unwrap();
            assert_eq!(k, k0, "{g:?}");
            // The isometry found maps the image to the key.
            let mut again = vec![0; c.stride()];
            assert!(c.encode_image(&img, best, &mut again));
            assert_eq!(again, k0);
        }
        // Without reduction, a rotated state is another state; a translated one is not.
        let mut plain = Vec::new();
        c.canonical(&s, &[Iso::IDENTITY], &mut plain).unwrap();
        let mut moved = s.clone();
        for p in &mut moved.positions {
            *p = p.plus(Point::new(10, -3));
        }
        moved.memory[0] = moved.memory[0].plus(Point::new(10, -3));
        let mut k = Vec::new();
        c.canonical(&moved, &[Iso::IDENTITY], &mut k).unwrap();
        assert_eq!(k, plain);
        c.canonical(&s.transformed(Iso::ALL[1]), &[Iso::IDENTITY], &mut k)
            .unwrap();
        assert_ne!(k, plain);
    }
}
