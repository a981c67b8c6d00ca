//! Conditions C0–C10 and phases I–VII of Bose et al.'s grid APF (spec §4–§6), evaluated on a
//! configuration and the embedded target, both in the agreed frame. Owns what one robot decides;
//! it must not compute frames (that is `frame`) nor know about Looks or the world.
//!
//! Two rule sets: `Peer` is the Java peer's reading, defects included, so that its move counts
//! can be reproduced move for move; `Fixed` (the default) repairs the four defects of spec §8
//! (see docs/algorithms/bose-apf.md for each deviation and the test that shows it).

use super::frame::{before_on_path, orient, path_index, Oriented};
use grid::{symmetry_of, Point};
use std::collections::HashSet;

/// Which reading of the rules a robot follows.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Rules {
    /// The Java peer's rules, defects included.
    Peer,
    /// The peer's rules with the defects of spec §8 repaired.
    Fixed,
}

/// The seven phases, and the terminal state in which no phase applies (C0).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Phase {
    I,
    II,
    III,
    IV,
    V,
    VI,
    VII,
    Formed,
}

impl Phase {
    pub const ALL: [Phase; 8] = [
        Phase::I,
        Phase::II,
        Phase::III,
        Phase::IV,
        Phase::V,
        Phase::VI,
        Phase::VII,
        Phase::Formed,
    ];

    pub fn index(self) -> usize {
        Phase::ALL.iter().position(|p| *p == self).unwrap_or(0)
    }
}

/// A step in the agreed frame: north is +y (away from the key corner's row), east is +x.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Step {
    North,
    East,
    South,
    West,
}

impl Step {
    pub fn vector(self) -> Point {
        match self {
            Step::North => Point::new(0, 1),
            Step::East => Point::new(1, 0),
            Step::South => Point::new(0, -1),
            Step::West => Point::new(-1, 0),
        }
    }
}

/// One robot's view of the conditions: the configuration C and the target, both oriented.
pub struct Situation<'a> {
    pub c: &'a Oriented,
    pub t: &'a Oriented,
    pub rules: Rules,
}

impl Situation<'_> {
    fn k(&self) -> usize {
        self.c.len()
    }

    /// C0: C equals the embedded target.
    pub fn c0(&self) -> bool {
        self.c.points == self.t.points
    }

    /// C1: every robot but the tail is on its target.
    pub fn c1(&self) -> bool {
        let k = self.k();
        self.c.points[..k - 1] == self.t.points[..k - 1]
    }

    /// C2: every inner robot is on its target.
    pub fn c2(&self) -> bool {
        let k = self.k();
        k < 3 || self.c.points[1..k - 1] == self.t.points[1..k - 1]
    }

    /// C3: the tail is in t_target's column. Under the fixed rules, when C′ is already the
    /// target's C′ and mirror-symmetric (C1 ∧ C10), the mirror image of that column counts too:
    /// the frame always shows the tail on one side of C′'s axis, so the other side is never
    /// reached, and either column gives the pattern (spec §8, defect 5).
    pub fn c3(&self) -> bool {
        let (x, goal) = (self.c.tail().x, self.t.tail().x);
        x == goal || (self.mirror_goal_counts() && x == self.mirror_of(goal))
    }

    /// Under the fixed rules: C1 ∧ C10, so t_target's mirror column is as good as its own.
    fn mirror_goal_counts(&self) -> bool {
        self.rules == Rules::Fixed && self.c1() && self.c10()
    }

    /// Column `x` mirrored about C′'s own vertical axis.
    fn mirror_of(&self, x: i64) -> i64 {
        let k = self.k();
        let prime = &self.c.points[..k - 1];
        let min_x = prime.iter().map(|p| p.x).min().unwrap_or(0);
        let max_x = prime.iter().map(|p| p.x).max().unwrap_or(0);
        min_x + max_x - x
    }

    /// C4: no robot but the tail, and no target point, on or above the tail's row.
    pub fn c4(&self) -> bool {
        let y = self.c.tail().y;
        let k = self.k();
        self.c.points[..k - 1].iter().all(|p| p.y < y) && self.t.points.iter().all(|p| p.y < y)
    }

    /// C5: the tail's row runs left to right on P (0-based y even).
    pub fn c5(&self) -> bool {
        self.c.tail().y.rem_euclid(2) == 0
    }

    /// C6: the enclosing rectangle is not a square.
    pub fn c6(&self) -> bool {
        self.c.w != self.c.h
    }

    /// C7: no robot but the tail, and no target point, on or right of the tail's column.
    pub fn c7(&self) -> bool {
        let x = self.c.tail().x;
        let k = self.k();
        self.c.points[..k - 1].iter().all(|p| p.x < x) && self.t.points.iter().all(|p| p.x < x)
    }

    /// C8: the head is at the origin.
    pub fn c8(&self) -> bool {
        self.c.head() == Point::ORIGIN
    }

    /// C9: with the head moved to corner A and the tail to corner C, the configuration would
    /// still be asymmetric.
    pub fn c9(&self) -> bool {
        let mut moved = self.c.points.clone();
        let k = moved.len();
        moved[0] = Point::ORIGIN;
        moved[k - 1] = Point::new(self.c.w - 1, self.c.h - 1);
        match self.rules {
            Rules::Peer => !peer_is_symmetric(&moved),
            Rules::Fixed => {
                moved.sort_unstable();
                moved.dedup();
                symmetry_of(&moved, &[]).is_none()
            }
        }
    }

    /// C10: C′ (C without the tail) is mirror-symmetric about a vertical line.
    pub fn c10(&self) -> bool {
        let k = self.k();
        let prime = &self.c.points[..k - 1];
        let max_x = prime.iter().map(|p| p.x).max().unwrap_or(0);
        match self.rules {
            // About x = max/2, and mirrored points looked up in all of C (spec §8.4).
            Rules::Peer => prime
                .iter()
                .all(|p| self.c.contains(Point::new(max_x - p.x, p.y))),
            Rules::Fixed => {
                let min_x = prime.iter().map(|p| p.x).min().unwrap_or(0);
                let set: HashSet<Point> = prime.iter().copied().collect();
                prime
                    .iter()
                    .all(|p| set.contains(&Point::new(min_x + max_x - p.x, p.y)))
            }
        }
    }

    /// The tail is parked: C4 ∧ C5 ∧ C6.
    fn parked(&self) -> bool {
        self.c4() && self.c5() && self.c6()
    }

    /// The phase that applies (spec §5, tested in this order).
    pub fn phase(&self) -> Phase {
        let parked = self.parked();
        if !(parked || self.c1() && self.c3()) {
            Phase::I
        } else if parked && !self.c8() && (!self.c2() || !self.c3()) {
            Phase::II
        } else if parked && self.c8() && !self.c2() && !self.c7() {
            Phase::III
        } else if parked && self.c7() && self.c8() && !self.c2() {
            Phase::IV
        } else if parked && self.c2() && self.c8() && !self.c3() {
            Phase::V
        } else if parked && self.c2() && self.c3() && !self.c1() {
            Phase::VI
        } else if self.c1() && self.c3() && !self.c0() {
            Phase::VII
        } else {
            Phase::Formed
        }
    }

    /// What the robot at `me` does: the phase and its step, if it moves.
    pub fn decide(&self, me: Point) -> (Phase, Option<Step>) {
        let phase = self.phase();
        let (head, tail) = (self.c.head(), self.c.tail());
        let step = match phase {
            Phase::I => (me == tail).then_some(Step::North),
            Phase::II => (me == head).then_some(Step::West),
            Phase::III => (me == tail).then(|| self.phase_iii()),
            Phase::IV if me != head && me != tail => self.rearrange(me),
            Phase::IV => None,
            Phase::V => (me == tail).then(|| self.phase_v()),
            Phase::VI => (me == head && head != self.t.head()).then_some(Step::East),
            Phase::VII => (me == tail && tail != self.t.tail()).then(|| {
                if self.t.tail().y > tail.y {
                    Step::North
                } else {
                    Step::South
                }
            }),
            Phase::Formed => None,
        };
        (phase, step)
    }

    /// Phase III: the tail goes right, out of the way of every robot and target; north when
    /// a sideways step would leave no room (m = n + 1), make the start symmetric (¬C9), or,
    /// under the fixed rules, lose the frame (spec §8.1).
    fn phase_iii(&self) -> Step {
        let room = self.c.h > self.c.w + 1;
        let sideways = if self.c10() && self.west_under_c10() {
            Some(Step::West)
        } else if self.c9() {
            Some(Step::East)
        } else {
            None
        };
        match sideways {
            Some(s) if room && (self.rules == Rules::Peer || self.keeps_the_frame(s)) => s,
            _ => Step::North,
        }
    }

    /// Under C10 the peer always steps west; a tail already right of C′ steps east instead
    /// (spec §8.2): west would walk it back over C′'s axis and mirror the frame.
    fn west_under_c10(&self) -> bool {
        match self.rules {
            Rules::Peer => true,
            Rules::Fixed => {
                let k = self.k();
                let max_x = self.c.points[..k - 1].iter().map(|p| p.x).max().unwrap_or(0);
                self.c.tail().x <= max_x
            }
        }
    }

    /// Whether the tail's sideways step keeps the tail robot the tail (the peer's frame rule can
    /// swap head and tail when the tail reaches a corner), and, if it
    /// brings the tail to the top-right corner, keeps them through every configuration Phase IV
    /// can pass through: the reading from the tail's corner must start with more empty cells
    /// than the reading from the origin can ever have before its second robot.
    fn keeps_the_frame(&self, step: Step) -> bool {
        let k = self.k();
        let mut after = self.c.points.clone();
        after[k - 1] = after[k - 1].plus(step.vector());
        let Some((frame, o)) = orient(&after) else {
            return false;
        };
        // The tail must stay the tail. (The head may move to the other end of a mirror-symmetric
        // C′: which end is the head is then decided by the tail's side, and Phase II follows.)
        if frame.to_canonical(after[k - 1]) != o.tail() {
            return false;
        }
        if o.tail() != Point::new(o.w - 1, o.h - 1) || k < 3 {
            return true;
        }
        origin_reading_wins_through_phase_iv(&o, self.t)
    }

    /// Phase IV, Rearrange (Algorithm 2): the inner robot at `me` moves towards its target
    /// along P when the stretch between them is free (spec §6.4).
    fn rearrange(&self, me: Point) -> Option<Step> {
        let i = self.c.index_of(me)?;
        let ti = self.t.points[i];
        if me == ti {
            return None;
        }
        let w = self.c.w;
        if before_on_path(ti, me) {
            // Back along P: the stretch from t_i up to (not including) r_i must be free.
            if self.c.any_index_in(path_index(ti, w), path_index(me, w) - 1) {
                return None;
            }
            Some(if me.x == ti.x {
                Step::South
            } else if me.y == ti.y {
                row_step(ti.y, false)
            } else if before_on_path(Point::new(me.x, me.y - 1), ti) {
                row_step(me.y, false)
            } else {
                Step::South
            })
        } else {
            // Forward: only once no inner robot must still go back, and the stretch after
            // r_i up to and including t_i is free.
            let k = self.k();
            let someone_back =
                (1..k - 1).any(|j| before_on_path(self.t.points[j], self.c.points[j]));
            if someone_back || self.c.any_index_in(path_index(me, w) + 1, path_index(ti, w)) {
                return None;
            }
            Some(if me.x == ti.x {
                Step::North
            } else if me.y == ti.y {
                row_step(ti.y, true)
            } else if before_on_path(Point::new(me.x, me.y + 1), ti) {
                Step::North
            } else {
                row_step(me.y, true)
            })
        }
    }

    /// Phase V: the tail goes sideways to t_target's column.
    fn phase_v(&self) -> Step {
        let tail = self.c.tail();
        let mut goal = self.t.tail().x;
        if self.mirror_goal_counts() {
            // The nearer of t_target's column and its mirror image: the distance to the pair
            // is the same in both mirror frames, so every step shortens it.
            let mirror = self.mirror_of(goal);
            if (mirror - tail.x).abs() < (goal - tail.x).abs() {
                goal = mirror;
            }
            return if goal < tail.x { Step::West } else { Step::East };
        }
        let toward = if goal < tail.x { Step::West } else { Step::East };
        if !self.c10() {
            return toward;
        }
        let k = self.k();
        let c = self.c.points[..k - 1].iter().map(|p| p.x).max().unwrap_or(0);
        let e = c.div_euclid(2);
        if (tail.x > c && goal > c) || (tail.x <= e && goal <= e) {
            toward
        } else {
            Step::West
        }
    }
}

/// Whether, with the tail at the top-right corner of `o`, the reading from the origin stays
/// larger than the reading from the tail's corner in every configuration Phase IV can pass
/// through, so that the peer's frame rule keeps head and tail. A reading is larger when its
/// sorted index list is lexicographically smaller. Each inner robot stays on the cells of P
/// between its place and its target (Rearrange moves it along P towards its target, never past
/// it); the head stays at the origin and the tail at the corner. So the origin's sorted list is
/// at most, element by element, the sorted list of each robot's largest index, and the corner's
/// (P read from the corner: the half turn of the rectangle) at least the sorted list of each
/// robot's smallest; if the first is lexicographically smaller than the second, so is every
/// pair of actual readings (at their first difference, the origin's index is the smaller).
fn origin_reading_wins_through_phase_iv(o: &Oriented, t: &Oriented) -> bool {
    let (w, h, k) = (o.w, o.h, o.len());
    let from_corner = |p: Point| path_index(Point::new(w - 1 - p.x, h - 1 - p.y), w);
    let mut origin_most = vec![path_index(o.head(), w), path_index(o.tail(), w)];
    let mut corner_least = vec![from_corner(o.head()), from_corner(o.tail())];
    for j in 1..k - 1 {
        let (a, b) = (path_index(o.points[j], w), path_index(t.points[j], w));
        origin_most.push(a.max(b));
        let least = (a.min(b)..=a.max(b))
            .map(|i| from_corner(point_on_path(i, w)))
            .min()
            .unwrap_or(w * h);
        corner_least.push(least);
    }
    origin_most.sort_unstable();
    corner_least.sort_unstable();
    origin_most < corner_least
}

/// The cell at index `i` of P in a rectangle `w` wide (`path_index`'s inverse).
fn point_on_path(i: i64, w: i64) -> Point {
    let (y, along) = (i.div_euclid(w), i.rem_euclid(w));
    let x = if y.rem_euclid(2) == 0 { along } else { w - 1 - along };
    Point::new(x, y)
}

/// One step along row `y` of P: forward (in the row's direction) or back.
fn row_step(y: i64, forward: bool) -> Step {
    let left_to_right = y.rem_euclid(2) == 0;
    if left_to_right == forward {
        Step::East
    } else {
        Step::West
    }
}

/// The peer's symmetry test (OrientationHelper.isSymmetric): mirror lines and centre taken at
/// the rounded-down middle of the box, so half-integer axes and centres are missed (spec §8.3).
pub(super) fn peer_is_symmetric(points: &[Point]) -> bool {
    let set: HashSet<Point> = points.iter().copied().collect();
    let (min_x, max_x) = (
        points.iter().map(|p| p.x).min().unwrap_or(0),
        points.iter().map(|p| p.x).max().unwrap_or(0),
    );
    let (min_y, max_y) = (
        points.iter().map(|p| p.y).min().unwrap_or(0),
        points.iter().map(|p| p.y).max().unwrap_or(0),
    );
    // Java's integer division truncates towards zero.
    let (mx, my) = ((min_x + max_x) / 2, (min_y + max_y) / 2);
    let fixed_by = |f: &dyn Fn(Point) -> Point| set.iter().all(|&p| set.contains(&f(p)));
    fixed_by(&|p| Point::new(2 * mx - p.x, p.y))
        || fixed_by(&|p| Point::new(p.x, 2 * my - p.y))
        || fixed_by(&|p| Point::new(mx - (my - p.y), my - (mx - p.x)))
        || fixed_by(&|p| Point::new(mx + (my - p.y), my + (mx - p.x)))
        || fixed_by(&|p| Point::new(2 * mx - p.x, 2 * my - p.y))
}
