//! Named instances for the stages and corner cases of `docs/algorithm.md` (T-numbers follow the
//! spec's list), and the negative tests of its section 7.3: what breaks when preconditions fail.

use algorithm::{Look, LookCell, ModelOptions};
use algorithms::two_teams::{decide, PatternPlan, Stage, Team};
use grid::{Iso, Move, Point};
use model::{Outcome, Policy};
use scenario::{generate, GenSpec, Scenario};
use sim::{run_in_process, SimOptions};
use std::path::Path;

const G: Team = Team::Gather;
const A: Team = Team::Apf;

fn two_teams(robots: usize, apf: i64, seed: u64) -> GenSpec {
    GenSpec::new("two-teams", robots, seed).axis("apf", apf)
}

fn pts(v: &[(i64, i64)]) -> Vec<Point> {
    v.iter().map(|&p| Point::from(p)).collect()
}

fn scenario(
    start: &[(i64, i64)],
    teams: &[Team],
    pattern: &[(i64, i64)],
    policy: Policy,
    seed: u64,
) -> Scenario {
    let mut params = toml::Table::new();
    params.insert(
        "pattern".into(),
        algorithm::params::points_value(&pts(pattern)),
    );
    Scenario {
        seed,
        policy,
        ssync_probability: 0.5,
        k: 1,
        order: model::SequentialOrder::RoundRobin,
        crash: 0,
        events: model::CycleEvents::default(),
        byzantine: Vec::new(),
        byzantine_strategy: model::ByzantineStrategy::default(),
        script: Vec::new(),
        max_activations: Some(300_000),
        algorithm: "two-teams".into(),
        params,
        model: ModelOptions::default(),
        positions: pts(start),
        inputs: teams.iter().map(|t| t.input()).collect(),
        look_delay: model::DEFAULT_LOOK,
        land_delay: model::DEFAULT_LAND,
        faults: Vec::new(),
        agent_commands: Vec::new(),
    }
}

/// Validates like the CLI would, then runs under every policy and several seeds: each run must
/// succeed with no collision, at most one multiplicity point and one enabled robot at a time.
fn succeeds_everywhere(start: &[(i64, i64)], teams: &[Team], pattern: &[(i64, i64)]) {
    let file = scenario(start, teams, pattern, Policy::Async, 0).to_file();
    let valid = Scenario::validate(file, Path::new("named")).unwrap_or_else(|e| panic!("{e}"));
    for policy in [
        Policy::Fsync,
        Policy::Ssync,
        Policy::Async,
        Policy::AsyncAdversarial,
    ] {
        for seed in 0..6 {
            let scn = Scenario {
                policy,
                seed,
                ..valid.clone()
            };
            let opts = SimOptions {
                check_unique_mover: true,
                record_log: false,
            };
            let r = run_in_process(&scn, &opts).unwrap().report;
            assert_eq!(
                r.outcome,
                Outcome::Success,
                "{policy:?} seed {seed}: {}",
                r.reason
            );
            assert_eq!(r.collisions, 0);
            assert!(r.max_multiplicity_points <= 1);
            assert!(
                r.max_enabled.unwrap_or(0) <= 1,
                "{policy:?} seed {seed}: two movers"
            );
            assert_eq!(r.irregular_decisions, 0);
        }
    }
}

/// Every robot's decision on `config` in all 8 private frames: (stage, physical move) per robot.
/// Asserts the frames agree (the physical move is frame-independent).
fn decisions(config: &[(i64, i64)], teams: &[Team], pattern: &[(i64, i64)]) -> Vec<(Stage, Move)> {
    let plan = PatternPlan::new(&pts(pattern)).unwrap();
    let cfg = pts(config);
    cfg.iter()
        .zip(teams)
        .map(|(&me, &team)| {
            let per_frame: Vec<(Stage, Move)> = Iso::all()
                .map(|f| {
                    let cells = cfg
                        .iter()
                        .map(|&p| LookCell {
                            at: f.apply(p.minus(me)),
                            count: 1,
                            lights: 0,
                        })
                        .collect();
                    let d = decide(&Look::new(cells, 0).unwrap(), team, &plan);
                    (d.stage, f.inverse().apply_move(d.mv))
                })
                .collect();
            assert!(
                per_frame.windows(2).all(|w| w[0] == w[1]),
                "frames disagree at {me}: {per_frame:?}"
            );
            per_frame[0]
        })
        .collect()
}

fn single_mover(ds: &[(Stage, Move)]) -> (usize, Move) {
    let movers: Vec<usize> = (0..ds.len()).filter(|&i| !ds[i].1.is_stay()).collect();
    assert_eq!(movers.len(), 1, "{ds:?}");
    (movers[0], ds[movers[0]].1)
}

#[test]
fn t01_baseline() {
    succeeds_everywhere(
        &[(0, 0), (3, 1), (1, 4), (5, 2), (2, 6), (6, 5)],
        &[G, A, G, A, G, G],
        &[(0, 0), (1, 1)],
    );
}

#[test]
fn stage1_tail_climbs_alone() {
    let ds = decisions(&[(0, 0), (1, 0), (2, 1), (1, 3)], &[G, G, G, A], &[(0, 0)]);
    assert!(ds.iter().all(|d| d.0 == Stage::TailUp));
    assert_eq!(single_mover(&ds), (3, Move::UP));
}

#[test]
fn t02_thresholds_are_inequalities() {
    // n + 2 = 9 and 2(M + 2) = 10 differ: with the paper's equalities Stage 1 never ends.
    succeeds_everywhere(
        &[(0, 0), (2, 1), (4, 0), (6, 2), (7, 1)],
        &[G, G, A, G, A],
        &[(0, 0), (1, 3)],
    );
}

#[test]
fn stage2_head_walks_left() {
    // No robot on an SER corner, ReadyM holds (m = 6), the head (1,0) is not at the corner.
    let ds = decisions(&[(1, 0), (0, 2), (3, 1), (2, 5)], &[G, G, A, G], &[(0, 0)]);
    assert!(ds.iter().all(|d| d.0 == Stage::HeadLeft), "{ds:?}");
    assert_eq!(single_mover(&ds), (0, Move::LEFT));
}

#[test]
fn t03_single_point_pattern_long_line() {
    succeeds_everywhere(
        &[
            (0, 0),
            (1, 2),
            (3, 1),
            (4, 4),
            (6, 0),
            (2, 5),
            (5, 3),
            (7, 2),
        ],
        &[G, G, G, G, A, G, G, G],
        &[(3, 3)],
    );
}

#[test]
fn t04_t05_line_starts() {
    let line = [(0, 0), (1, 0), (3, 0), (4, 0), (7, 0)];
    succeeds_everywhere(&line, &[G, A, G, G, A], &[(0, 0), (1, 1)]);
    let vertical: Vec<(i64, i64)> = line.iter().map(|&(x, y)| (y, x)).collect();
    succeeds_everywhere(&vertical, &[A, G, G, A, G], &[(0, 0), (2, 0)]);
}

#[test]
fn t06_square_enclosing_rectangle() {
    succeeds_everywhere(
        &[(0, 0), (3, 0), (1, 1), (0, 3), (3, 2)],
        &[G, A, G, G, A],
        &[(0, 0), (0, 1)],
    );
}

#[test]
fn t07_wide_start_rotates_to_tall() {
    succeeds_everywhere(
        &[(0, 0), (9, 1), (4, 0), (2, 1), (7, 0)],
        &[G, G, A, G, G],
        &[(0, 0)],
    );
}

#[test]
fn t08_p10_tail_avoids_the_mirror_axis() {
    // C' = {(0,0),(2,0),(0,1),(2,1)} is mirror-symmetric about x = 1; ReadyM and P7 hold and
    // P8 fails, so the tail must move sideways but never onto the axis column x = 1.
    let cfg = [(0, 0), (2, 0), (0, 1), (2, 1), (0, 5)];
    let ds = decisions(&cfg, &[G, G, A, G, G], &[(0, 0)]);
    assert!(ds.iter().all(|d| d.0 == Stage::TailSide), "{ds:?}");
    let (who, mv) = single_mover(&ds);
    assert_eq!(who, 4);
    assert_eq!(
        Point::new(0, 5).step(mv),
        Point::new(-1, 5),
        "the tail must go left, away from the axis"
    );
    succeeds_everywhere(&cfg, &[G, G, A, G, G], &[(0, 0)]);
}

#[test]
fn t20_stage4_lands_beside_not_on_top() {
    // Row 0 = {(0,0),(1,0)}, first gap c = 2; the robot at (1,1) sits above an occupied cell.
    // It must step right to (2,1) and then down, never straight down onto (1,0).
    let cfg = [(0, 0), (1, 0), (1, 1), (3, 5)];
    let ds = decisions(&cfg, &[G, G, A, G], &[(0, 0)]);
    assert!(ds.iter().all(|d| d.0 == Stage::Line), "{ds:?}");
    assert_eq!(single_mover(&ds), (2, Move::RIGHT));
}

#[test]
fn stage4_gap_on_row_zero_closes_from_the_left() {
    let cfg = [(0, 0), (1, 0), (3, 0), (2, 2), (4, 7)];
    let ds = decisions(&cfg, &[G, G, A, G, G], &[(0, 0)]);
    assert!(ds.iter().all(|d| d.0 == Stage::Line), "{ds:?}");
    assert_eq!(single_mover(&ds), (2, Move::LEFT));
}

#[test]
fn stage5_line_plus_one_marker() {
    // A compact line of 4 and one robot off it: LP1. The off robot moves (right, then up).
    let cfg = [(0, 0), (1, 0), (2, 0), (3, 0), (5, 3)];
    let ds = decisions(&cfg, &[G, G, A, G, A], &[(0, 0), (0, 1)]);
    assert!(ds.iter().all(|d| d.0 == Stage::Marker), "{ds:?}");
    assert_eq!(single_mover(&ds).0, 4);
}

#[test]
fn t09_lp1_with_r_near_the_left_end() {
    succeeds_everywhere(
        &[(0, 0), (1, 0), (2, 0), (3, 0), (4, 0), (1, 3)],
        &[A, G, G, A, G, G],
        &[(0, 0), (1, 0)],
    );
    succeeds_everywhere(
        &[(0, 0), (1, 0), (2, 0), (3, 0), (4, 0), (1, 3)],
        &[G, G, G, A, G, A],
        &[(0, 0), (1, 0)],
    );
}

#[test]
fn stage6_dispatch_and_transit_have_one_mover() {
    // A marked dispatch state: head (0,0), block (1,0),(2,0),(3,0), tail parked at (5,10):
    // m = 11 is odd and ≥ max(n + 2, 2(M + 2)) + 1 with n = 6, pattern of 2 points (N = 1, M = 2).
    let cfg = [(0, 0), (1, 0), (2, 0), (3, 0), (5, 10)];
    let pattern = [(0, 0), (0, 1)];
    let ds = decisions(&cfg, &[G, G, A, G, A], &pattern);
    assert!(ds.iter().all(|d| d.0 == Stage::Dispatch), "{ds:?}");
    // The rightmost block robot leaves first; a gather robot with the block to its left steps
    // up into the low lane.
    assert_eq!(single_mover(&ds), (3, Move::UP));
    // A gather robot in transit on row 1 is the only mover; nobody else starts (T12).
    let cfg = [(0, 0), (1, 0), (2, 0), (3, 1), (5, 10)];
    let ds = decisions(&cfg, &[G, G, A, G, A], &pattern);
    assert!(ds.iter().all(|d| d.0 == Stage::Dispatch), "{ds:?}");
    assert_eq!(single_mover(&ds), (3, Move::LEFT));
}

#[test]
fn t13_column_pattern() {
    succeeds_everywhere(
        &[(0, 0), (2, 1), (5, 0), (1, 3), (4, 4), (6, 2), (3, 6)],
        &[G, A, G, A, G, A, G],
        &[(0, 0), (0, 1), (0, 2)],
    );
}

#[test]
fn t14_horizontal_line_pattern() {
    succeeds_everywhere(
        &[
            (0, 0),
            (2, 1),
            (5, 0),
            (1, 3),
            (4, 4),
            (6, 2),
            (3, 6),
            (7, 5),
        ],
        &[G, A, G, A, G, A, G, A],
        &[(0, 0), (1, 0), (2, 0), (4, 0)],
    );
}

#[test]
fn t15_symmetric_patterns_normalise_uniquely() {
    succeeds_everywhere(
        &[
            (0, 0),
            (2, 1),
            (5, 0),
            (1, 3),
            (4, 4),
            (6, 2),
            (3, 6),
            (7, 5),
        ],
        &[G, A, G, A, G, A, G, A],
        &[(0, 0), (1, 0), (0, 1), (1, 1)],
    );
    succeeds_everywhere(
        &[
            (0, 0),
            (2, 1),
            (5, 0),
            (1, 3),
            (4, 4),
            (6, 2),
            (3, 6),
            (7, 5),
            (8, 1),
        ],
        &[G, A, G, A, G, A, G, A, A],
        &[(1, 0), (0, 1), (1, 1), (2, 1), (1, 2)],
    );
}

#[test]
fn t16_pattern_with_empty_rows() {
    succeeds_everywhere(
        &[(0, 0), (2, 1), (5, 0), (1, 3), (4, 4), (6, 2)],
        &[G, A, G, A, G, A],
        &[(0, 0), (0, 3), (1, 3)],
    );
}

#[test]
fn t17_wide_pattern_keeps_the_lane_off_the_tail_column() {
    succeeds_everywhere(
        &[(0, 0), (2, 1), (5, 0), (1, 3), (4, 4), (6, 2), (3, 5)],
        &[G, A, G, A, G, A, G],
        &[(0, 0), (2, 0), (1, 2)],
    );
}

#[test]
fn t19_scale() {
    let scn = generate(&two_teams(30, 12, 7)).unwrap();
    let r = run_in_process(
        &scn,
        &SimOptions {
            check_unique_mover: true,
            record_log: false,
        },
    )
    .unwrap()
    .report;
    assert_eq!(r.outcome, Outcome::Success, "{}", r.reason);
    assert!(r.max_enabled.unwrap_or(0) <= 1);
}

// ---- Section 7.3: preconditions broken on purpose (validation bypassed). ----

#[test]
fn two_gather_robots_livelock_or_stick() {
    let scn = scenario(
        &[(3, 0), (3, 3), (0, 1), (4, 2)],
        &[A, A, G, G],
        &[(0, 1), (1, 3)],
        Policy::Async,
        1,
    );
    assert!(
        Scenario::validate(scn.to_file(), Path::new("neg")).is_err(),
        "validation must refuse |T_g| = 2"
    );
    let r = run_in_process(&scn, &SimOptions::default()).unwrap().report;
    assert_ne!(r.outcome, Outcome::Success, "{}", r.reason);
}

#[test]
fn mid_run_start_with_gather_robot_on_a_target_gets_stuck() {
    let start = [(0, 0), (1, 0), (2, 0), (1, 3), (5, 12)];
    let pattern = [(0, 0), (1, 1)];
    let bad = scenario(&start, &[G, G, A, G, A], &pattern, Policy::Async, 3);
    assert!(Scenario::validate(bad.to_file(), Path::new("neg")).is_err());
    let r = run_in_process(&bad, &SimOptions::default()).unwrap().report;
    assert_eq!(r.outcome, Outcome::Stuck, "{}", r.reason);
    // With an APF robot on that target the same start happens to succeed.
    let lucky = scenario(&start, &[G, G, G, A, A], &pattern, Policy::Async, 3);
    let r = run_in_process(&lucky, &SimOptions::default())
        .unwrap()
        .report;
    assert_eq!(r.outcome, Outcome::Success, "{}", r.reason);
}

#[test]
fn symmetric_start_never_moves() {
    let scn = scenario(
        &[(0, 0), (2, 0), (0, 2), (2, 2), (1, 1)],
        &[G, G, G, A, A],
        &[(0, 0), (0, 1)],
        Policy::Async,
        0,
    );
    let r = run_in_process(&scn, &SimOptions::default()).unwrap().report;
    assert_eq!(r.outcome, Outcome::Stuck);
    assert_eq!(r.moves, 0);
    assert!(r.irregular_decisions > 0);
}

#[test]
fn every_stage_moves_someone_across_a_small_campaign() {
    use std::collections::BTreeSet;
    let mut seen = BTreeSet::new();
    for seed in 0..40 {
        let spec = two_teams(7 + (seed as usize % 5), 1 + (seed as i64 % 3), seed);
        let scn = generate(&spec).unwrap();
        let r = run_in_process(&scn, &SimOptions::default()).unwrap().report;
        assert!(r.success, "{}", r.reason);
        seen.extend(r.moves_by_label.keys().cloned());
    }
    for stage in [
        "tail_up",
        "head_left",
        "tail_side",
        "line",
        "marker",
        "dispatch",
        "tail_leaves",
        "travelling",
        "head_leaves",
    ] {
        assert!(seen.contains(stage), "no move in stage {stage}: {seen:?}");
    }
}
