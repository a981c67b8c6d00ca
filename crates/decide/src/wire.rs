//! The decision service's byte layout: a batch of (Look, input) asked, a batch of decisions
//! answered, little-endian, as `docs/wire-abi.md` writes it. Encoding and checked decoding
//! only; the pipe is `service`'s.

use algorithm::{Decision, Input, Label, Look, LookCell, SpaceView};
use grid::{Dir, Move, Point, SpaceKind};

/// The first bytes of a batch of Looks.
pub const ASK_MAGIC: [u8; 4] = *b"RLK1";
/// The first bytes of a batch of decisions.
pub const ANSWER_MAGIC: [u8; 4] = *b"RDC1";
/// The protocol's version (in every header; `docs/wire-abi.md`).
pub const VERSION: u16 = 1;
/// Bytes of a batch header: magic, version, reserved, count, body bytes.
pub const HEADER_BYTES: usize = 16;
/// Bytes of a Look's fixed part: input, light, space, cells, ring nodes, room in 4 directions.
pub const LOOK_BYTES: usize = 28;
/// Bytes of one cell: x, y, count, lights.
pub const CELL_BYTES: usize = 16;
/// Bytes of one decision: move, label, light, reserved.
pub const DECISION_BYTES: usize = 4;
/// The most Looks in one batch (a batch is also bounded by `MAX_BATCH_BYTES`).
pub const MAX_BATCH_LOOKS: usize = 4096;
/// The most bytes of a batch's body.
pub const MAX_BATCH_BYTES: usize = 16 << 20;
/// A light byte that means "no change".
pub const NO_LIGHT: u8 = 0xff;
/// A room value that means "no wall in sight".
const NO_WALL: i32 = -1;

/// The space byte of a Look.
fn space_code(kind: SpaceKind) -> Option<u8> {
    match kind {
        SpaceKind::Grid => Some(0),
        SpaceKind::Line => Some(1),
        SpaceKind::Ring => Some(2),
        SpaceKind::FiniteGrid => Some(3),
        SpaceKind::Graph => None,
    }
}

const ROOM_DIRS: [Dir; 4] = [Dir::Up, Dir::Down, Dir::Left, Dir::Right];

/// Appends one Look and its input, `None` (nothing appended) in a graph space, whose Looks
/// the protocol does not carry.
pub fn push_look(out: &mut Vec<u8>, look: &Look, input: Input) -> Option<()> {
    let space = space_code(look.space_kind())?;
    let cells = u16::try_from(look.cells().len()).ok()?;
    out.extend_from_slice(&input.0.to_le_bytes());
    out.push(look.light());
    out.push(space);
    out.extend_from_slice(&cells.to_le_bytes());
    out.extend_from_slice(&look.ring_nodes().unwrap_or(0).to_le_bytes());
    for d in ROOM_DIRS {
        let room = look
            .room(d)
            .map_or(NO_WALL, |r| i32::try_from(r).unwrap_or(i32::MAX));
        out.extend_from_slice(&room.to_le_bytes());
    }
    for c in look.cells() {
        let x = i32::try_from(c.at.x).ok()?;
        let y = i32::try_from(c.at.y).ok()?;
        out.extend_from_slice(&x.to_le_bytes());
        out.extend_from_slice(&y.to_le_bytes());
        out.extend_from_slice(&c.count.to_le_bytes());
        out.extend_from_slice(&c.lights.to_le_bytes());
    }
    Some(())
}

/// A batch header.
pub fn header(magic: [u8; 4], count: usize, body: usize) -> [u8; HEADER_BYTES] {
    let mut h = [0u8; HEADER_BYTES];
    h[..4].copy_from_slice(&magic);
    h[4..6].copy_from_slice(&VERSION.to_le_bytes());
    h[8..12].copy_from_slice(&(count as u32).to_le_bytes());
    h[12..16].copy_from_slice(&(body as u32).to_le_bytes());
    h
}

/// What is wrong with bytes a program answered.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum WireError {
    #[error("the answer starts with {0:02x?}, not the magic {ANSWER_MAGIC:?} (`RDC1`)")]
    Magic([u8; 4]),
    #[error("the answer is of protocol version {0}, not {VERSION}")]
    Version(u16),
    #[error("the answer holds {got} decisions for {asked} Looks")]
    Count { asked: usize, got: usize },
    #[error("the answer's body is {got} bytes, not {want}")]
    Body { got: usize, want: usize },
    #[error("decision {index} has move code {code}, not a move (0 stay, 1 up, 2 down, 3 left, 4 right, 16 + port)")]
    MoveCode { index: usize, code: u8 },
    #[error("decision {index}'s reserved byte is {0}, not 0", .byte)]
    Reserved { index: usize, byte: u8 },
}

/// The decision count and body length an answer header announces, checked against `asked`.
pub fn answer_header(h: &[u8; HEADER_BYTES], asked: usize) -> Result<usize, WireError> {
    let magic = [h[0], h[1], h[2], h[3]];
    if magic != ANSWER_MAGIC {
        return Err(WireError::Magic(magic));
    }
    let version = u16::from_le_bytes([h[4], h[5]]);
    if version != VERSION {
        return Err(WireError::Version(version));
    }
    let got = u32::from_le_bytes([h[8], h[9], h[10], h[11]]) as usize;
    if got != asked {
        return Err(WireError::Count { asked, got });
    }
    let body = u32::from_le_bytes([h[12], h[13], h[14], h[15]]) as usize;
    let want = asked * DECISION_BYTES;
    if body != want {
        return Err(WireError::Body { got: body, want });
    }
    Ok(want)
}

/// The decisions of an answer's body (`answer_header` checked its length).
pub fn decisions(body: &[u8]) -> Result<Vec<Decision>, WireError> {
    body.chunks_exact(DECISION_BYTES)
        .enumerate()
        .map(|(index, d)| {
            let mv = Move::from_code(d[0]).ok_or(WireError::MoveCode { index, code: d[0] })?;
            if d[3] != 0 {
                return Err(WireError::Reserved { index, byte: d[3] });
            }
            Ok(Decision {
                mv,
                label: Label(d[1]),
                light: (d[2] != NO_LIGHT).then_some(d[2]),
            })
        })
        .collect()
}

/// The bytes of one decision (what a program writes; the tests' programs and the docs' example).
pub fn push_decision(out: &mut Vec<u8>, d: &Decision) {
    out.extend_from_slice(&[d.mv.code(), d.label.0, d.light.unwrap_or(NO_LIGHT), 0]);
}

/// The Looks of a batch body (what a program reads; Rust tests and the reference reader).
pub fn looks(body: &[u8], count: usize) -> Option<Vec<(Look, Input)>> {
    let mut at = 0usize;
    let mut out = Vec::with_capacity(count.min(MAX_BATCH_LOOKS));
    let u32_at = |b: &[u8], k: usize| -> Option<u32> {
        Some(u32::from_le_bytes(b.get(k..k + 4)?.try_into().ok()?))
    };
    for _ in 0..count {
        let fixed = body.get(at..at + LOOK_BYTES)?;
        let input = Input(u32_at(fixed, 0)?);
        let (light, space) = (fixed[4], fixed[5]);
        let cells = u16::from_le_bytes([fixed[6], fixed[7]]) as usize;
        let ring = u32_at(fixed, 8)?;
        let mut room = [None; 4];
        for (k, r) in room.iter_mut().enumerate() {
            let v = i32::from_le_bytes(fixed[12 + 4 * k..16 + 4 * k].try_into().ok()?);
            *r = u64::try_from(v).ok();
        }
        at += LOOK_BYTES;
        let mut list = Vec::with_capacity(cells);
        for _ in 0..cells {
            let c = body.get(at..at + CELL_BYTES)?;
            let x = i32::from_le_bytes(c[0..4].try_into().ok()?);
            let y = i32::from_le_bytes(c[4..8].try_into().ok()?);
            list.push(LookCell {
                at: Point::new(x.into(), y.into()),
                count: u32_at(c, 8)?,
                lights: u32_at(c, 12)?,
            });
            at += CELL_BYTES;
        }
        let kind = match space {
            0 => SpaceKind::Grid,
            1 => SpaceKind::Line,
            2 => SpaceKind::Ring,
            3 => SpaceKind::FiniteGrid,
            _ => return None,
        };
        let view = SpaceView {
            kind,
            ring_nodes: (ring != 0).then_some(ring),
            room,
            ball: None,
        };
        out.push((Look::new(list, light).ok()?.in_space(view), input));
    }
    (at == body.len()).then_some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn look(cells: &[(i64, i64, u32, u32)], light: u8) -> Look {
        Look::new(
            cells
                .iter()
                .map(|&(x, y, count, lights)| LookCell {
                    at: Point::new(x, y),
                    count,
                    lights,
                })
                .collect(),
            light,
        )
        .unwrap()
    }

    #[test]
    fn a_look_survives_its_bytes() {
        let l = look(&[(0, 0, 1, 2), (-3, 4, 2, 0), (5, -1, 1, 1)], 1);
        let mut b = Vec::new();
        push_look(&mut b, &l, Input(7)).unwrap();
        assert_eq!(b.len(), LOOK_BYTES + 3 * CELL_BYTES);
        let back = looks(&b, 1).unwrap();
        assert_eq!(back, vec![(l, Input(7))]);
        assert_eq!(looks(&b[..b.len() - 1], 1), None, "a short body");
    }

    proptest! {
        #[test]
        fn any_answer_decodes_or_is_refused_without_a_panic(
            bytes in proptest::collection::vec(any::<u8>(), 0..64),
            asked in 0usize..20,
        ) {
            let mut h = [0u8; HEADER_BYTES];
            let n = bytes.len().min(HEADER_BYTES);
            h[..n].copy_from_slice(&bytes[..n]);
            let _ = answer_header(&h, asked);
            let body = &bytes[n..];
            let body = &body[..body.len() / DECISION_BYTES * DECISION_BYTES];
            if let Ok(d) = decisions(body) {
                prop_assert_eq!(d.len(), body.len() / DECISION_BYTES);
                let mut again = Vec::new();
                for x in &d {
                    push_decision(&mut again, x);
                }
                prop_assert_eq!(&again[..], body);
            }
        }

        #[test]
        fn any_look_body_decodes_or_is_refused_without_a_panic(
            bytes in proptest::collection::vec(any::<u8>(), 0..200),
            count in 0usize..4,
        ) {
            let _ = looks(&bytes, count);
        }
    }

    #[test]
    fn a_decision_of_a_bad_move_or_reserved_byte_is_refused() {
        assert_eq!(
            decisions(&[9, 0, 0xff, 0]),
            Err(WireError::MoveCode { index: 0, code: 9 })
        );
        assert_eq!(
            decisions(&[0, 0, 0xff, 0, 1, 0, 0xff, 3]),
            Err(WireError::Reserved { index: 1, byte: 3 })
        );
        let h = header(ANSWER_MAGIC, 2, 8);
        assert_eq!(answer_header(&h, 2), Ok(8));
        assert_eq!(
            answer_header(&h, 3),
            Err(WireError::Count { asked: 3, got: 2 })
        );
        assert!(matches!(
            answer_header(&header(*b"XXXX", 2, 8), 2),
            Err(WireError::Magic(_))
        ));
    }
}
