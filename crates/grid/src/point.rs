//! Grid points and the five actions of a robot (stay or one unit step).
//! Owns coordinates only; it must not know about frames, teams or configurations.

use serde::{Deserialize, Serialize};
use std::fmt;

/// A vertex of Z². `i64` so that keys `y*w + x` over validated inputs never overflow.
#[derive(
    Copy, Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Default, Serialize, Deserialize,
)]
pub struct Point {
    pub x: i64,
    pub y: i64,
}

impl Point {
    pub const ORIGIN: Point = Point { x: 0, y: 0 };

    pub const fn new(x: i64, y: i64) -> Point {
        Point { x, y }
    }

    pub fn plus(self, o: Point) -> Point {
        Point::new(self.x + o.x, self.y + o.y)
    }

    pub fn minus(self, o: Point) -> Point {
        Point::new(self.x - o.x, self.y - o.y)
    }

    /// L1 (Manhattan) distance, the number of unit moves between two vertices.
    pub fn l1(self, o: Point) -> i64 {
        (self.x - o.x).abs() + (self.y - o.y).abs()
    }

    pub fn step(self, m: Move) -> Point {
        self.plus(m.vector())
    }
}

impl fmt::Display for Point {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "({}, {})", self.x, self.y)
    }
}

impl From<(i64, i64)> for Point {
    fn from((x, y): (i64, i64)) -> Self {
        Point::new(x, y)
    }
}

/// One of the four unit directions.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Dir {
    Up,
    Down,
    Left,
    Right,
}

/// What a robot does in one cycle: stay, or one unit step. Never anything longer.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub enum Move {
    #[default]
    Stay,
    Step(Dir),
    /// Leave by port k of the node (a graph space): the port numbers are the node's own, so no
    /// frame changes them.
    Port(u8),
}

/// The wire and log code of `Move::Port(0)`; port k is this plus k (ports past 239 share the
/// last code, and no space has that many).
pub const PORT_CODE_BASE: u8 = 16;

impl Move {
    pub const UP: Move = Move::Step(Dir::Up);
    pub const DOWN: Move = Move::Step(Dir::Down);
    pub const LEFT: Move = Move::Step(Dir::Left);
    pub const RIGHT: Move = Move::Step(Dir::Right);
    pub const ALL: [Move; 5] = [Move::Stay, Move::UP, Move::DOWN, Move::LEFT, Move::RIGHT];

    /// The step on the lattice; a port move has none (its space steps it: `Space::step`).
    pub fn vector(self) -> Point {
        match self {
            Move::Stay | Move::Port(_) => Point::new(0, 0),
            Move::Step(Dir::Up) => Point::new(0, 1),
            Move::Step(Dir::Down) => Point::new(0, -1),
            Move::Step(Dir::Left) => Point::new(-1, 0),
            Move::Step(Dir::Right) => Point::new(1, 0),
        }
    }

    /// The move whose vector is `v`, if `v` is zero or a unit vector.
    pub fn from_vector(v: Point) -> Option<Move> {
        match (v.x, v.y) {
            (0, 0) => Some(Move::Stay),
            (0, 1) => Some(Move::UP),
            (0, -1) => Some(Move::DOWN),
            (-1, 0) => Some(Move::LEFT),
            (1, 0) => Some(Move::RIGHT),
            _ => None,
        }
    }

    pub fn is_stay(self) -> bool {
        self == Move::Stay
    }

    /// A compact code for wire formats and logs: 0 stay, 1 up, 2 down, 3 left, 4 right,
    /// `PORT_CODE_BASE + k` port k.
    pub fn code(self) -> u8 {
        match self {
            Move::Stay => 0,
            Move::Step(Dir::Up) => 1,
            Move::Step(Dir::Down) => 2,
            Move::Step(Dir::Left) => 3,
            Move::Step(Dir::Right) => 4,
            Move::Port(k) => PORT_CODE_BASE.saturating_add(k),
        }
    }

    pub fn from_code(c: u8) -> Option<Move> {
        match c {
            PORT_CODE_BASE.. => Some(Move::Port(c - PORT_CODE_BASE)),
            _ => Move::ALL.get(c as usize).copied(),
        }
    }

    /// The port a move leaves by, for a port move.
    pub fn port(self) -> Option<u8> {
        match self {
            Move::Port(k) => Some(k),
            _ => None,
        }
    }
}

impl fmt::Display for Move {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = match self {
            Move::Stay => "stay",
            Move::Step(Dir::Up) => "up",
            Move::Step(Dir::Down) => "down",
            Move::Step(Dir::Left) => "left",
            Move::Step(Dir::Right) => "right",
            Move::Port(k) => return write!(f, "port {k}"),
        };
        f.write_str(s)
    }
}
