//! Geometry: points, unit moves, the 8 lattice isometries, the spaces (grid, ring, line, finite
//! grid, port-labelled graph), enclosing rectangles, the paper's λ corner strings, symmetry tests and normal forms.
//! Pure and allocation-light; it knows nothing of robots, teams, time, processes or I/O.

pub mod graph;
mod iso;
mod lambda;
mod point;
mod space;
mod symmetry;

pub use iso::{Frame, Iso};
pub use lambda::{
    anchored_candidates, image_rect, lambda_candidates, lambda_string_naive, maximal_frame,
    Candidate, CornerRead, FrameChoice, Rect, Sides, SortedCells,
};
pub use point::{Dir, Move, Point, PORT_CODE_BASE};
pub use space::{Agreement, Space, SpaceKind, Symmetry, MAX_SPACE_SIDE, MIN_RING_NODES};
pub use symmetry::{normal_form, same_pattern, symmetry_of};
