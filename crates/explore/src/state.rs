//! An explored state and its byte encoding: every robot's position (translated so that the
//! smallest x and y are 0 in the infinite spaces), light and phase (idle, or holding a computed
//! move), and what the referee remembers; and the canonical key under a group of the space's
//! symmetries. Encoding only; the symmetries themselves are `grid::Space`'s.

use grid::{Iso, Move, Point, Space, Symmetry};

/// The most vertices a referee may remember in an infinite space (the two-team gathering
/// vertex is one); in a finite space, every node (a visited set), up to `MAX_FINITE_MEMORY`.
pub const MAX_MEMORY: usize = 2;
/// The most vertices a referee may remember in a finite space.
pub const MAX_FINITE_MEMORY: usize = 64;
/// Bytes of a point at most: x and y as i16 each (one byte each in a narrow codec).
const POINT_BYTES: usize = 4;
/// The longest encoding (`crate::MAX_ROBOTS` robots): per robot a point, a light, a phase, a
/// pending light and a scheduler byte per robot.
const MAX_STRIDE: usize =
    crate::MAX_ROBOTS * (POINT_BYTES + 3 + crate::MAX_ROBOTS) + 1 + POINT_BYTES * MAX_FINITE_MEMORY;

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
    /// The robots the adversary crashed (bit i: robot i): they keep their node, are still
    /// seen, and never act again.
    pub crashed: u32,
    /// With Look, Compute and Move as separate events: the robots that Looked and have not
    /// Computed yet (bit i), and the colour each will show at its Compute.
    pub looked: u32,
    pub pending_lights: Vec<Option<u8>>,
    /// What the scheduler remembers of each robot, where its definition needs it (empty
    /// otherwise): under `permutation` 1 if the robot has acted in the pass under way, under
    /// `bounded` the rounds since it last acted.
    pub sched: Vec<u8>,
}

/// The phase byte's flag for a crashed robot.
const CRASHED: u8 = 0x80;
/// The phase byte's flag for a robot that Looked and has not Computed (separate events).
const LOOKED: u8 = 0x40;
/// A pending light byte: none.
const NO_PENDING: u8 = 0xff;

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

    /// The same state in the normal form of `space`: translated so that the smallest x and the
    /// smallest y are 0 where translation is a symmetry (the infinite spaces); else itself.
    pub fn normalized_in(self, space: Space) -> State {
        if space.is_translation_invariant() {
            self.normalized()
        } else {
            self
        }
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

    /// The image of the state under symmetry `g` of `space` (positions, moves held and
    /// memory), normalized.
    pub fn transformed(&self, space: Space, g: Symmetry) -> State {
        State {
            positions: self.positions.iter().map(|p| space.image(g, *p)).collect(),
            lights: self.lights.clone(),
            phases: self
                .phases
                .iter()
                .map(|ph| ph.map(|m| g.iso.apply_move(m)))
                .collect(),
            memory: self.memory.iter().map(|p| space.image(g, *p)).collect(),
            crashed: self.crashed,
            looked: self.looked,
            pending_lights: self.pending_lights.clone(),
            sched: self.sched.clone(),
        }
        .normalized_in(space)
    }
}

/// Encodes and decodes states of `n` robots in `space` into fixed-size byte strings.
#[derive(Copy, Clone, Debug)]
pub struct Codec {
    pub n: usize,
    pub space: Space,
    /// How many vertices of referee memory a state holds (a set: stored sorted).
    pub memory: usize,
    /// Robots are interchangeable (FSYNC, one input for all): a key holds them sorted.
    pub anonymous: bool,
    /// A decided light may wait to show (Look, Compute and Move apart, or Compute and Move
    /// one event): a key also holds each robot's pending light (one more byte a robot).
    pub pending_light: bool,
    /// The scheduler's bytes per robot (`State::sched`; 0: none).
    pub sched: usize,
    /// Coordinates as one signed byte each instead of two (a third less memory a state at
    /// N = 16): an encoding fails where one does not fit, and the explorer then starts again
    /// with two (`Explorer::run`).
    pub narrow: bool,
}

fn memory_for(space: Space) -> usize {
    match space.nodes() {
        Some(k) => (k as usize).min(MAX_FINITE_MEMORY),
        None => MAX_MEMORY,
    }
}

fn coord(v: i64) -> Option<[u8; 2]> {
    i16::try_from(v).ok().map(i16::to_le_bytes)
}

fn narrow_coord(v: i64) -> Option<u8> {
    i8::try_from(v).ok().map(|c| c as u8)
}

impl Codec {
    /// The codec of `n` robots in `space`, robots told apart.
    pub fn new(n: usize, space: Space) -> Codec {
        Codec {
            n,
            space,
            memory: memory_for(space),
            anonymous: false,
            pending_light: false,
            sched: 0,
            narrow: false,
        }
    }

    /// Bytes of one point (x then y).
    fn point_bytes(&self) -> usize {
        if self.narrow {
            2
        } else {
            POINT_BYTES
        }
    }

    /// The bytes of point `q` (the first `point_bytes` of them; the rest 0), `None` if a
    /// coordinate does not fit.
    fn point(&self, q: Point) -> Option<[u8; POINT_BYTES]> {
        if self.narrow {
            Some([narrow_coord(q.x)?, narrow_coord(q.y)?, 0, 0])
        } else {
            let (x, y) = (coord(q.x)?, coord(q.y)?);
            Some([x[0], x[1], y[0], y[1]])
        }
    }

    /// The point encoded at `b[k..]`.
    fn point_at(&self, b: &[u8], k: usize) -> Point {
        if self.narrow {
            Point::new(b[k] as i8 as i64, b[k + 1] as i8 as i64)
        } else {
            let c = |k: usize| i16::from_le_bytes([b[k], b[k + 1]]) as i64;
            Point::new(c(k), c(k + 2))
        }
    }

    /// Bytes of one encoded state.
    pub fn stride(&self) -> usize {
        self.place()
            + 2 * self.n
            + if self.pending_light { self.n } else { 0 }
            + self.n * self.sched
    }

    fn sched_at(&self, i: usize) -> usize {
        self.place() + 2 * self.n + if self.pending_light { self.n } else { 0 } + i * self.sched
    }

    fn pending_at(&self, i: usize) -> usize {
        self.place() + 2 * self.n + i
    }

    /// The encoding's layout: every robot's position (`point`), then the referee's memory
    /// (a count and `memory` points), then every light, then every phase. The first two parts
    /// (`place`) come first so that images that differ only in phases compare by place first.
    fn place(&self) -> usize {
        self.n * self.point_bytes() + 1 + self.point_bytes() * self.memory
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
            crashed: 0,
            looked: 0,
            pending_lights: Vec::new(),
            sched: Vec::new(),
        };
        self.decode_into(b, &mut s);
        s
    }

    /// `decode` into an existing state, reusing its storage.
    pub fn decode_into(&self, b: &[u8], s: &mut State) {
        let pb = self.point_bytes();
        s.positions.clear();
        s.lights.clear();
        s.phases.clear();
        s.memory.clear();
        s.crashed = 0;
        s.looked = 0;
        s.pending_lights.clear();
        s.sched.clear();
        for i in 0..self.n {
            s.positions.push(self.point_at(b, pb * i));
            s.lights.push(b[self.light_at(i)]);
            let phase = b[self.phase_at(i)];
            if phase & CRASHED != 0 {
                s.crashed |= 1 << i;
            }
            if phase & LOOKED != 0 {
                s.looked |= 1 << i;
            }
            if self.pending_light {
                let l = b[self.pending_at(i)];
                s.pending_lights.push((l != NO_PENDING).then_some(l));
            }
            let at = self.sched_at(i);
            s.sched.extend_from_slice(&b[at..at + self.sched]);
            s.phases.push(match phase & !(CRASHED | LOOKED) {
                0 => None,
                c => Move::from_code(c - 1),
            });
        }
        let o = self.n * pb;
        for j in 0..(b[o] as usize).min(self.memory) {
            s.memory.push(self.point_at(b, o + 1 + pb * j));
        }
    }

    /// Writes the encoding of the image of `s` under `g`, normalized, into `out` (`stride`
    /// bytes) without building the image; `false` if a coordinate does not fit or the memory
    /// is larger than the encoding holds.
    pub fn encode_image(&self, s: &State, g: Symmetry, out: &mut [u8]) -> bool {
        let space = self.space;
        if s.memory.len() > self.memory {
            return false;
        }
        let mut image = [Point::ORIGIN; crate::MAX_ROBOTS];
        for (q, p) in image.iter_mut().zip(&s.positions) {
            *q = space.image(g, *p);
        }
        let off = if space.is_translation_invariant() {
            let min_x = image[..self.n].iter().map(|q| q.x).min().unwrap_or(0);
            let min_y = image[..self.n].iter().map(|q| q.y).min().unwrap_or(0);
            Point::new(min_x, min_y)
        } else {
            Point::ORIGIN
        };
        let bytes = |q: Point| self.point(q.minus(off));
        let pb = self.point_bytes();
        // Each robot's place, light and phase byte; sorted when robots are interchangeable.
        let mut robots = [([0u8; 4], 0u8, 0u8, 0u8); crate::MAX_ROBOTS];
        for i in 0..self.n {
            let Some(b) = bytes(image[i]) else {
                return false;
            };
            let flags = if s.crashed >> i & 1 == 1 { CRASHED } else { 0 }
                | if s.looked >> i & 1 == 1 { LOOKED } else { 0 };
            let pending = s
                .pending_lights
                .get(i)
                .copied()
                .flatten()
                .unwrap_or(NO_PENDING);
            robots[i] = (
                b,
                s.lights[i],
                Self::phase_byte(s.phases[i], g.iso) | flags,
                pending,
            );
        }
        if self.anonymous {
            robots[..self.n].sort_unstable();
        }
        for (i, (b, light, phase, pending)) in robots.iter().take(self.n).enumerate() {
            out[pb * i..pb * (i + 1)].copy_from_slice(&b[..pb]);
            out[self.light_at(i)] = *light;
            out[self.phase_at(i)] = *phase;
            if self.pending_light {
                out[self.pending_at(i)] = *pending;
            }
            if self.sched > 0 {
                // Robots keep their slots whenever the scheduler remembers anything.
                debug_assert!(
                    !self.anonymous,
                    "no interchangeable robots with scheduler memory"
                );
                let at = self.sched_at(i);
                let w = self.sched;
                out[at..at + w].copy_from_slice(&s.sched[i * w..(i + 1) * w]);
            }
        }
        let o = self.n * pb;
        let k = s.memory.len();
        out[o] = k as u8;
        let mut memory = [[0u8; POINT_BYTES]; MAX_FINITE_MEMORY];
        for (m, p) in memory.iter_mut().zip(&s.memory) {
            let Some(b) = bytes(space.image(g, *p)) else {
                return false;
            };
            *m = b;
        }
        // The referee's memory is a set of vertices: its images are compared sorted.
        memory[..k].sort_unstable();
        let slots = out[o + 1..o + 1 + pb * self.memory].chunks_exact_mut(pb);
        for (j, slot) in slots.enumerate() {
            match memory.get(j).filter(|_| j < k) {
                Some(m) => slot.copy_from_slice(&m[..pb]),
                None => slot.fill(0),
            }
        }
        true
    }

    /// The phase byte of `phase` in the image under `g`.
    pub fn phase_byte(phase: Phase, g: Iso) -> u8 {
        phase.map_or(0, |m| g.apply_move(m).code() + 1)
    }

    /// The indices of `group`'s symmetries whose images of `s` have the smallest place
    /// (positions and memory, in encoding order), into `ties`, found robot by robot: the image's
    /// offset follows from the bounding box, so most symmetries drop out after a robot or two
    /// and only the survivors are ever encoded. Interchangeable robots and sorted memory have
    /// no fixed order: every symmetry stays a candidate. `false` if a coordinate does not fit.
    pub fn place_ties(&self, s: &State, group: &[Symmetry], ties: &mut Vec<usize>) -> bool {
        ties.clear();
        ties.extend(0..group.len());
        if self.anonymous || s.memory.len() > 1 {
            return true;
        }
        let space = self.space;
        let (mut lo, mut hi) = (s.positions[0], s.positions[0]);
        for p in &s.positions {
            lo = Point::new(lo.x.min(p.x), lo.y.min(p.y));
            hi = Point::new(hi.x.max(p.x), hi.y.max(p.y));
        }
        // Each image coordinate is ± one coordinate, so its minimum is at `lo` or `hi`.
        let offset = |g: Symmetry| {
            if !space.is_translation_invariant() {
                return Point::ORIGIN;
            }
            let (a, b) = (g.iso.apply(lo), g.iso.apply(hi));
            Point::new(a.x.min(b.x), a.y.min(b.y))
        };
        let bytes = |g: Symmetry, p: Point| self.point(space.image(g, p).minus(offset(g)));
        let points = s.positions.iter().chain(s.memory.iter());
        for &p in points {
            if ties.len() == 1 {
                break;
            }
            let mut best: Option<[u8; POINT_BYTES]> = None;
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
        group: &[Symmetry],
        out: &mut Vec<u8>,
        ties: &mut Vec<usize>,
    ) -> bool {
        // Sorted robots move when one robot's bytes change: nothing to patch then.
        if self.anonymous || self.pending_light || !self.place_ties(s, group, ties) {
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
        group: &[Symmetry],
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
            image[p] = Self::phase_byte(phase, group[k].iso);
            if t == 0 || *image < out[..] {
                out.clear();
                out.extend_from_slice(image);
            }
            image[l] = saved[0];
            image[p] = saved[1];
        }
    }

    /// The canonical key of `s` under `group` (the identity first): the smallest encoding of
    /// its images; and the symmetry that gives it. `None` if a coordinate does not fit.
    pub fn canonical(&self, s: &State, group: &[Symmetry], out: &mut Vec<u8>) -> Option<Symmetry> {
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
            crashed: 0,
            looked: 0,
            pending_lights: Vec::new(),
            sched: Vec::new(),
        }
    }

    fn plane(iso: Iso) -> Symmetry {
        Symmetry::lattice(iso, Point::ORIGIN)
    }

    #[test]
    fn encoding_round_trips_a_normalized_state() {
        let c = Codec::new(3, Space::Grid);
        let s = state().normalized();
        let mut b = vec![0; c.stride()];
        assert!(c.encode_image(&s, Symmetry::IDENTITY, &mut b));
        assert_eq!(c.decode(&b), s);
    }

    #[test]
    fn one_byte_coordinates_round_trip_and_pick_the_image_two_bytes_pick() {
        let wide = Codec::new(3, Space::Grid);
        let narrow = Codec {
            narrow: true,
            ..wide
        };
        assert_eq!(wide.stride() - narrow.stride(), 3 * 2 + 2 * MAX_MEMORY);
        let all = Space::Grid.symmetries(&Iso::ALL);
        let mut s = state();
        // The referee's memory may lie outside the robots' box: below their smallest x.
        s.memory.push(Point::new(-4, 7));
        for &g in &all {
            let img = s.transformed(Space::Grid, g);
            let (mut kn, mut kw) = (Vec::new(), Vec::new());
            let gn = narrow.canonical(&img, &all, &mut kn).unwrap();
            let gw = wide.canonical(&img, &all, &mut kw).unwrap();
            assert_eq!(narrow.decode(&kn), wide.decode(&kw), "{g:?}");
            assert_eq!(gn, gw);
        }
        // A coordinate beyond a signed byte does not fit one, and does fit two.
        let mut far = state().normalized();
        far.positions[2] = Point::new(3, 130);
        let mut b = vec![0; narrow.stride()];
        assert!(!narrow.encode_image(&far, Symmetry::IDENTITY, &mut b));
        let mut b = vec![0; wide.stride()];
        assert!(wide.encode_image(&far, Symmetry::IDENTITY, &mut b));
        assert_eq!(wide.decode(&b), far);
    }

    #[test]
    fn a_state_and_its_images_have_one_canonical_key() {
        let c = Codec::new(3, Space::Grid);
        let all = Space::Grid.symmetries(&Iso::ALL);
        let s = state();
        let mut k0 = Vec::new();
        c.canonical(&s, &all, &mut k0).unwrap();
        for &g in &all {
            let mut k = Vec::new();
            let img = s.transformed(Space::Grid, g);
            let best = c.canonical(&img, &all, &mut k).unwrap();
            assert_eq!(k, k0, "{g:?}");
            // The symmetry found maps the image to the key.
            let mut again = vec![0; c.stride()];
            assert!(c.encode_image(&img, best, &mut again));
            assert_eq!(again, k0);
        }
        // Without reduction, a rotated state is another state; a translated one is not.
        let id = [Symmetry::IDENTITY];
        let mut plain = Vec::new();
        c.canonical(&s, &id, &mut plain).unwrap();
        let mut moved = s.clone();
        for p in &mut moved.positions {
            *p = p.plus(Point::new(10, -3));
        }
        moved.memory[0] = moved.memory[0].plus(Point::new(10, -3));
        let mut k = Vec::new();
        c.canonical(&moved, &id, &mut k).unwrap();
        assert_eq!(k, plain);
        c.canonical(&s.transformed(Space::Grid, plane(Iso::ALL[1])), &id, &mut k)
            .unwrap();
        assert_ne!(k, plain);
    }

    #[test]
    fn on_a_graph_its_automorphisms_give_one_key_and_keep_port_moves() {
        use grid::graph::{GraphFile, GraphId, GraphNode};
        // An oriented 5-cycle: port 0 one way round, port 1 the other; 5 rotations.
        let node = (0..5)
            .map(|v| GraphNode {
                name: format!("v{v}"),
                neighbours: vec![format!("v{}", (v + 1) % 5), format!("v{}", (v + 4) % 5)],
            })
            .collect();
        let space = Space::Graph(GraphId::intern(GraphFile { node }).unwrap());
        let group = space.symmetries(space.frames(grid::Agreement::Nothing));
        assert_eq!(group.len(), 5);
        let s = State {
            positions: vec![Point::new(0, 0), Point::new(2, 0)],
            lights: vec![0, 0],
            phases: vec![Some(Move::Port(1)), None],
            memory: Vec::new(),
            crashed: 0,
            looked: 0,
            pending_lights: Vec::new(),
            sched: Vec::new(),
        };
        let c = Codec::new(2, space);
        let mut k0 = Vec::new();
        c.canonical(&s, &group, &mut k0).unwrap();
        for &g in &group {
            let image = s.transformed(space, g);
            assert_eq!(image.phases[0], Some(Move::Port(1)), "ports are kept");
            let mut k = Vec::new();
            c.canonical(&image, &group, &mut k).unwrap();
            assert_eq!(k, k0, "{g:?}");
            let back = c.decode(&k);
            assert!(back.positions.iter().all(|p| space.contains(*p)));
        }
        let moved = State {
            phases: vec![Some(Move::Port(0)), None],
            ..s.clone()
        };
        let mut k = Vec::new();
        c.canonical(&moved, &group, &mut k).unwrap();
        assert_ne!(k, k0, "another port is another state");
    }

    #[test]
    fn on_a_ring_rotations_and_reflections_give_one_key_and_memory_is_a_set() {
        let ring = Space::Ring { n: 7 };
        let group = ring.symmetries(ring.frames(grid::Agreement::Nothing));
        let s = State {
            positions: vec![Point::new(0, 0), Point::new(1, 0), Point::new(5, 0)],
            lights: vec![1, 0, 0],
            phases: vec![None; 3],
            memory: vec![Point::new(0, 0), Point::new(1, 0), Point::new(6, 0)],
            crashed: 0b010,
            looked: 0,
            pending_lights: Vec::new(),
            sched: Vec::new(),
        };
        let c = Codec::new(3, ring);
        assert_eq!(c.memory, 7);
        let mut k0 = Vec::new();
        c.canonical(&s, &group, &mut k0).unwrap();
        for &g in &group {
            let mut k = Vec::new();
            c.canonical(&s.transformed(ring, g), &group, &mut k)
                .unwrap();
            assert_eq!(k, k0, "{g:?}");
        }
        // Not a translation-invariant space: the identity alone tells rotations apart.
        let (mut a, mut b) = (Vec::new(), Vec::new());
        c.canonical(&s, &[Symmetry::IDENTITY], &mut a).unwrap();
        c.canonical(
            &s.transformed(ring, group[1]),
            &[Symmetry::IDENTITY],
            &mut b,
        )
        .unwrap();
        assert_ne!(a, b);
        // Interchangeable robots: a permutation is the same key.
        let anonymous = Codec {
            anonymous: true,
            ..c
        };
        let mut permuted = s.clone();
        permuted.positions.swap(0, 2);
        permuted.lights.swap(0, 2);
        // Robot 1 (crashed) stays in the middle of the swap.
        let (mut a, mut b) = (Vec::new(), Vec::new());
        anonymous.canonical(&s, &group, &mut a).unwrap();
        anonymous.canonical(&permuted, &group, &mut b).unwrap();
        assert_eq!(a, b);
    }
}
