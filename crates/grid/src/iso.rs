//! The dihedral group D4 of the square lattice (the 8 isometries that fix the origin) and
//! frames `p ↦ g·p − off`. Owns only linear algebra on points; no configurations here.

use crate::point::{Move, Point};
use serde::{Deserialize, Serialize};

/// One of the 8 lattice isometries fixing the origin, as the matrix `[[a, b], [c, d]]`.
/// Index 0 is the identity; 1..=3 rotations by 90°, 180°, 270°; 4..=7 reflections.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Iso(u8);

const MATRICES: [[i64; 4]; 8] = [
    [1, 0, 0, 1],
    [0, -1, 1, 0],
    [-1, 0, 0, -1],
    [0, 1, -1, 0],
    [-1, 0, 0, 1],
    [1, 0, 0, -1],
    [0, 1, 1, 0],
    [0, -1, -1, 0],
];

impl Iso {
    pub const IDENTITY: Iso = Iso(0);
    /// All 8 isometries, by index: the private frames of robots that agree on nothing.
    pub const ALL: [Iso; 8] = [
        Iso(0),
        Iso(1),
        Iso(2),
        Iso(3),
        Iso(4),
        Iso(5),
        Iso(6),
        Iso(7),
    ];
    /// The 4 rotations (identity first): the frames of robots that agree on chirality.
    pub const ROTATIONS: [Iso; 4] = [Iso(0), Iso(1), Iso(2), Iso(3)];

    pub fn all() -> impl Iterator<Item = Iso> + Clone {
        (0..8u8).map(Iso)
    }

    /// The isometry with index `i` (0..8), as stored in logs and wire messages.
    pub fn from_index(i: u8) -> Option<Iso> {
        (i < 8).then_some(Iso(i))
    }

    pub fn index(self) -> u8 {
        self.0
    }

    fn m(self) -> [i64; 4] {
        MATRICES[self.0 as usize]
    }

    /// The matrix `[a, b, c, d]` of `(x, y) ↦ (a·x + b·y, c·x + d·y)`.
    pub fn matrix(self) -> [i64; 4] {
        self.m()
    }

    pub fn apply(self, p: Point) -> Point {
        let [a, b, c, d] = self.m();
        Point::new(a * p.x + b * p.y, c * p.x + d * p.y)
    }

    /// The inverse, which for an orthogonal matrix is the transpose.
    pub fn inverse(self) -> Iso {
        let [a, b, c, d] = self.m();
        Self::from_matrix([a, c, b, d])
    }

    /// `self ∘ other`: first `other`, then `self`.
    pub fn compose(self, other: Iso) -> Iso {
        let [a, b, c, d] = self.m();
        let [e, f, g, h] = other.m();
        Self::from_matrix([a * e + b * g, a * f + b * h, c * e + d * g, c * f + d * h])
    }

    fn from_matrix(m: [i64; 4]) -> Iso {
        // Closed under product and transpose: the search always succeeds for D4 inputs.
        let i = MATRICES.iter().position(|x| *x == m).unwrap_or(0);
        Iso(i as u8)
    }

    /// The image of a move under this isometry.
    pub fn apply_move(self, mv: Move) -> Move {
        if let Move::Port(_) = mv {
            return mv; // a node's port numbers are its own: no frame changes them
        }
        Move::from_vector(self.apply(mv.vector())).unwrap_or(Move::Stay)
    }

    pub fn is_identity(self) -> bool {
        self.0 == 0
    }

    /// Whether this isometry keeps orientation (a rotation, not a reflection).
    pub fn is_rotation(self) -> bool {
        self.0 < 4
    }

    /// A human name, for error messages ("rotation by 90°", "reflection across the diagonal").
    pub fn name(self) -> &'static str {
        [
            "identity",
            "rotation by 90°",
            "rotation by 180°",
            "rotation by 270°",
            "reflection across a vertical axis",
            "reflection across a horizontal axis",
            "reflection across the main diagonal",
            "reflection across the anti-diagonal",
        ][self.0 as usize]
    }
}

/// A coordinate frame: `canonical(p) = iso·p − offset`. Moves map back with `iso⁻¹`.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct Frame {
    pub iso: Iso,
    pub offset: Point,
}

impl Frame {
    pub fn to_canonical(&self, p: Point) -> Point {
        self.iso.apply(p).minus(self.offset)
    }

    pub fn from_canonical(&self, q: Point) -> Point {
        self.iso.inverse().apply(q.plus(self.offset))
    }

    /// A move given in canonical coordinates, expressed in the frame the points came from.
    pub fn move_back(&self, mv: Move) -> Move {
        self.iso.inverse().apply_move(mv)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn any_iso() -> impl Strategy<Value = Iso> {
        (0u8..8).prop_map(Iso)
    }

    fn any_point() -> impl Strategy<Value = Point> {
        (-1000i64..1000, -1000i64..1000).prop_map(|(x, y)| Point::new(x, y))
    }

    #[test]
    fn group_is_closed_and_distinct() {
        let mut seen = std::collections::HashSet::new();
        for g in Iso::all() {
            for h in Iso::all() {
                seen.insert(g.compose(h));
            }
            assert_eq!(g.compose(g.inverse()), Iso::IDENTITY);
        }
        assert_eq!(seen.len(), 8);
    }

    proptest! {
        #[test]
        fn compose_agrees_with_application(g in any_iso(), h in any_iso(), p in any_point()) {
            prop_assert_eq!(g.compose(h).apply(p), g.apply(h.apply(p)));
        }

        #[test]
        fn inverse_undoes(g in any_iso(), p in any_point()) {
            prop_assert_eq!(g.inverse().apply(g.apply(p)), p);
            prop_assert_eq!(g.apply(g.inverse().apply(p)), p);
        }

        #[test]
        fn isometries_preserve_l1(g in any_iso(), p in any_point(), q in any_point()) {
            prop_assert_eq!(g.apply(p).l1(g.apply(q)), p.l1(q));
        }

        #[test]
        fn moves_map_to_moves(g in any_iso(), k in 0u8..5) {
            let mv = Move::from_code(k).unwrap();
            let img = g.apply_move(mv);
            prop_assert_eq!(img.vector(), g.apply(mv.vector()));
            prop_assert_eq!(g.inverse().apply_move(img), mv);
        }

        #[test]
        fn frame_round_trips(g in any_iso(), off in any_point(), p in any_point()) {
            let f = Frame { iso: g, offset: off };
            prop_assert_eq!(f.from_canonical(f.to_canonical(p)), p);
        }
    }
}
