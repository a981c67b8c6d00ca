//! Unit tests of the rules through a sequential driver (one robot at a time, each Look fresh),
//! which also watches the agreed frame: head and tail must keep their robots.

use super::*;
use algorithm::{observe, Occupied};
use grid::Iso;
use std::collections::HashSet;

/// What a sequential run did: moves per phase, how often the tail's robot changed, and how it
/// ended.
#[derive(Debug, Clone)]
pub(super) struct Trace {
    pub moves: [u64; 7],
    pub role_changes: u64,
    pub formed: bool,
    pub repeated: bool,
}

fn snapshot(points: &[Point]) -> Vec<Occupied> {
    let mut v: Vec<Occupied> = points
        .iter()
        .map(|&at| Occupied {
            at,
            count: 1,
            lights: 0,
        })
        .collect();
    v.sort_unstable_by_key(|o| o.at);
    v
}

/// Which robot (by index in `points`) is the tail.
fn roles(points: &[Point]) -> usize {
    let (frame, o) = orient(points).unwrap();
    points.iter().position(|&p| frame.to_canonical(p) == o.tail()).unwrap()
}

pub(super) fn run_sequential(start: &[Point], pattern: &[Point], rules: Rules) -> Trace {
    let (_, target) = orient(pattern).unwrap();
    let robot = Robot { target, rules };
    let model = ModelOptions {
        multiplicity: Multiplicity::None,
        ..ModelOptions::default()
    };
    let mut pos = start.to_vec();
    let mut trace = Trace {
        moves: [0; 7],
        role_changes: 0,
        formed: false,
        repeated: false,
    };
    let mut seen: HashSet<Vec<Point>> = HashSet::new();
    let mut last_roles = roles(&pos);
    for round in 0..20_000usize {
        let mut moved = false;
        for r in 0..pos.len() {
            // Each robot looks in its own frame (any isometry will do; vary it).
            let iso = Iso::from_index(((r + round) % 8) as u8).unwrap();
            let look = observe(&snapshot(&pos), pos[r], 0, iso, &model).unwrap();
            let d = robot.decide(&look, Input(0));
            let world = iso.inverse().apply_move(d.mv);
            if !world.is_stay() {
                trace.moves[d.label.0 as usize] += 1;
                pos[r] = pos[r].step(world);
                moved = true;
                let now = roles(&pos);
                // A symmetric configuration (a symmetric pattern, formed) has no roles.
                if now != last_roles && symmetry_of(&pos, &[]).is_none() {
                    trace.role_changes += 1;
                    last_roles = now;
                }
            }
        }
        if !moved {
            trace.formed = same_pattern(&pos, pattern);
            return trace;
        }
        let mut key = pos.clone();
        key.sort_unstable();
        if !seen.insert(key) {
            trace.repeated = true;
            return trace;
        }
    }
    trace
}

fn pts(v: &[(i64, i64)]) -> Vec<Point> {
    v.iter().map(|&p| Point::from(p)).collect()
}

#[test]
fn phase_labels_follow_the_phase_order() {
    for (i, p) in Phase::ALL.iter().enumerate() {
        assert_eq!(p.index(), i);
        assert!(LABELS[i].regular);
    }
    assert!(!LABELS[UNDEFINED.0 as usize].regular);
}

/// FIX_ME/4 of the peer's repository (3 robots): the peer's frame rule swaps head and tail
/// when the tail reaches the top-right corner and the run livelocks; ours completes.
#[test]
fn fix_me_4_livelocks_on_the_peer_rules_and_forms_on_ours() {
    let start = pts(&[(0, 0), (4, 4), (3, 6)]);
    let pattern = pts(&[(4, 0), (0, 1), (4, 5)]);
    let peer = run_sequential(&start, &pattern, Rules::Peer);
    assert!(!peer.formed && peer.role_changes > 0, "{peer:?}");
    let fixed = run_sequential(&start, &pattern, Rules::Fixed);
    assert!(fixed.formed, "{fixed:?}");
    assert_eq!(fixed.role_changes, 0, "{fixed:?}");
}

/// FIX_ME/2: under C10 the peer's tail always steps west, crosses C′'s axis, the frame mirrors
/// and it steps back: a two-state livelock. Ours steps east once it is right of C′.
#[test]
fn fix_me_2_livelocks_on_the_peer_rules_and_forms_on_ours() {
    let start = pts(&[
        (0, 0),
        (4, 0),
        (1, 1),
        (2, 1),
        (3, 1),
        (1, 2),
        (3, 2),
        (2, 3),
        (1, 4),
        (3, 4),
        (6, 7),
    ]);
    let pattern = pts(&[
        (5, 0),
        (4, 1),
        (3, 1),
        (0, 2),
        (2, 2),
        (5, 2),
        (6, 3),
        (0, 4),
        (3, 6),
        (4, 6),
        (4, 4),
    ]);
    let peer = run_sequential(&start, &pattern, Rules::Peer);
    assert!(!peer.formed && peer.repeated, "{peer:?}");
    let fixed = run_sequential(&start, &pattern, Rules::Fixed);
    assert!(fixed.formed, "{fixed:?}");
}


fn sit<'a>(c: &'a Oriented, rules: Rules) -> Situation<'a> {
    Situation { c, t: c, rules }
}

/// A configuration given directly in an agreed frame `w` × `h` (for condition tests).
fn framed(w: i64, h: i64, v: &[(i64, i64)]) -> Oriented {
    let mut keyed: Vec<(i64, Point)> = pts(v).into_iter().map(|p| (path_index(p, w), p)).collect();
    keyed.sort_unstable();
    Oriented {
        w,
        h,
        keys: keyed.iter().map(|(k, _)| *k).collect(),
        points: keyed.into_iter().map(|(_, p)| p).collect(),
    }
}

/// Spec §8.3: the peer's symmetry test rounds the centre down, so a configuration symmetric
/// under a half turn about a cell centre (here (1.5, 2.5)) passes for asymmetric, and C9 holds
/// where it must not.
#[test]
fn c9_sees_centres_between_vertices() {
    let c = framed(4, 6, &[(0, 0), (1, 2), (2, 3), (3, 5)]);
    assert!(sit(&c, Rules::Peer).c9(), "the peer misses the half turn");
    assert!(!sit(&c, Rules::Fixed).c9());
}

/// Spec §8.4: the peer checks C10 about x = max(C′)/2, C′'s own axis only when C′ starts at
/// column 0, and looks mirrored points up in all of C, the tail included.
#[test]
fn c10_uses_the_own_axis_of_c_prime_and_c_prime_alone() {
    // C′ = {(1,0), (3,0), (2,1)} is symmetric about x = 2; the peer tests x = 1.5.
    let c = framed(5, 7, &[(1, 0), (3, 0), (2, 1), (4, 6)]);
    assert!(!sit(&c, Rules::Peer).c10());
    assert!(sit(&c, Rules::Fixed).c10());
    // C′ = {(0,0), (2,0), (0,2)} is not symmetric; the peer finds (0,2)'s image (2,2) on the
    // tail and says it is.
    let c = framed(3, 4, &[(0, 0), (2, 0), (0, 2), (2, 2)]);
    assert_eq!(c.tail(), Point::new(2, 2));
    assert!(sit(&c, Rules::Peer).c10());
    assert!(!sit(&c, Rules::Fixed).c10());
}

/// A generated start of `k` robots of shape number `shape` (box, tall, line, line + 1) and its
/// pattern; a start the generator cannot make is rejected.
fn generated(
    k: usize,
    seed: u64,
    shape: usize,
) -> Result<(Vec<Point>, Vec<Point>), proptest::test_runner::TestCaseError> {
    let mut req = GenRequest::new(k, seed);
    req.shape = [
        algorithm::StartShape::Box,
        algorithm::StartShape::Tall,
        algorithm::StartShape::Line,
        algorithm::StartShape::LinePlusOne,
    ][shape];
    let g = generate(&req).map_err(proptest::test_runner::TestCaseError::reject)?;
    let pattern = params::distinct_points(&g.params, "pattern", 1000).unwrap();
    Ok((g.positions, pattern))
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig { cases: 48, ..Default::default() })]

    /// Random generated starts of 8 to 30 robots, every shape: the fixed rules form the pattern
    /// and the tail never changes robot (spec §8.1), one robot at a time with fresh Looks.
    #[test]
    fn random_starts_form_the_pattern_and_keep_the_tail(
        k in 8usize..=30, seed in proptest::prelude::any::<u64>(), shape in 0usize..4
    ) {
        let (start, pattern) = generated(k, seed, shape)?;
        let t = run_sequential(&start, &pattern, Rules::Fixed);
        proptest::prop_assert!(t.formed, "{:?} {:?}", start, t);
        proptest::prop_assert_eq!(t.role_changes, 0, "{:?}", start);
    }
}

/// Defect 5: C′ is the target's C′ and mirror-symmetric, and t_target's column lies on the side
/// of C′'s axis where the frame never shows the parked tail. The peer's Phase V walks the tail
/// back and forth for ever (its harness reports a repetition in Phase V); ours walks to the
/// nearer of the column and its mirror image. Found by the property campaign.
#[test]
fn phase_v_reaches_the_mirror_column_when_c_prime_is_symmetric() {
    let start = pts(&[
        (5, 2),
        (6, 3),
        (3, 5),
        (4, 7),
        (5, 6),
        (6, 4),
        (4, 0),
        (1, 0),
        (3, 2),
    ]);
    let pattern = pts(&[
        (0, 0),
        (0, 1),
        (0, 2),
        (0, 3),
        (1, 1),
        (1, 2),
        (2, 1),
        (2, 2),
        (2, 3),
    ]);
    let peer = run_sequential(&start, &pattern, Rules::Peer);
    // The configuration repeats while the tail walks in Phase V; it never descends (VII).
    assert!(!peer.formed && peer.repeated, "{peer:?}");
    assert!(peer.moves[4] > 0 && peer.moves[6] == 0, "{peer:?}");
    let fixed = run_sequential(&start, &pattern, Rules::Fixed);
    assert!(fixed.formed && fixed.role_changes == 0, "{fixed:?}");
}

/// Where the peer keeps its tail, its sideways Phase III step is safe: the fixed rules take it
/// too. On these two starts the first bound (the corner's reading starts with at least
/// (h − 1 − top)·w empty cells) refused the step, and the tail paid a north step, a parity step
/// and two steps back in Phase VII (4 moves over the peer's); on the second the bound through
/// Phase IV ties at the second robot and is decided at the third.
#[test]
fn the_fixed_rules_make_the_peers_moves_where_the_peer_keeps_its_tail() {
    for (start, pattern) in [
        (
            [(3, 5), (3, 4), (1, 3), (7, 1), (0, 3), (5, 2), (3, 1), (1, 2)],
            [(0, 0), (0, 3), (1, 1), (2, 0), (2, 2), (2, 3), (3, 0), (3, 3)],
        ),
        (
            [(4, 4), (2, 1), (1, 5), (5, 1), (7, 0), (1, 3), (5, 0), (0, 1)],
            [(0, 2), (0, 3), (1, 0), (1, 2), (2, 1), (2, 3), (3, 2), (3, 3)],
        ),
    ] {
        let (start, pattern) = (pts(&start), pts(&pattern));
        let peer = run_sequential(&start, &pattern, Rules::Peer);
        assert!(peer.formed && peer.role_changes == 0, "{peer:?}");
        let fixed = run_sequential(&start, &pattern, Rules::Fixed);
        assert!(fixed.formed && fixed.role_changes == 0, "{fixed:?}");
        assert_eq!(fixed.moves, peer.moves, "phase by phase");
    }
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig { cases: 64, ..Default::default() })]

    /// Random generated starts of 8 to 30 robots, every shape: where the peer's rules form the
    /// pattern and keep the tail, the fixed rules form it too, with no role change. (They can
    /// cost more moves than the peer: k = 19, shape 3, the seed in the regressions file, 172
    /// against 168; docs/algorithms/bose-apf.md.)
    #[test]
    fn the_fixed_rules_form_the_pattern_where_the_peer_keeps_its_tail(
        k in 8usize..=30, seed in proptest::prelude::any::<u64>(), shape in 0usize..4
    ) {
        let (start, pattern) = generated(k, seed, shape)?;
        let peer = run_sequential(&start, &pattern, Rules::Peer);
        proptest::prop_assume!(peer.formed && peer.role_changes == 0);
        let fixed = run_sequential(&start, &pattern, Rules::Fixed);
        let (p, f): (u64, u64) = (peer.moves.iter().sum(), fixed.moves.iter().sum());
        proptest::prop_assert!(
            fixed.formed && fixed.role_changes == 0,
            "{:?}: peer {} fixed {} ({:?})", start, p, f, fixed
        );
    }
}
