//! The property campaigns: for every registered algorithm, random valid starts of its own
//! generator under every scheduler policy succeed with no collision (and, where the algorithm
//! claims it, with at most one robot enabled); and the two-team algorithm's deeper campaign over
//! its team splits and pattern shapes. `CAMPAIGN_CASES` raises the counts.

use algorithm::StartShape;
use model::{Outcome, Policy};
use proptest::prelude::*;
use scenario::{generate, GenSpec};
use sim::{run_in_process, SimOptions};

fn cases() -> u32 {
    std::env::var("CAMPAIGN_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2000)
}

fn shape() -> impl Strategy<Value = StartShape> {
    prop_oneof![
        4 => Just(StartShape::Box),
        2 => Just(StartShape::Tall),
        1 => Just(StartShape::Line),
        1 => Just(StartShape::LinePlusOne),
    ]
}

fn policy() -> impl Strategy<Value = Policy> {
    prop_oneof![
        Just(Policy::Fsync),
        Just(Policy::Ssync),
        Just(Policy::Async),
        Just(Policy::AsyncAdversarial),
        Just(Policy::Sequential),
        Just(Policy::Permutation),
        Just(Policy::Bounded),
        Just(Policy::KAsync),
    ]
}

/// `policy`, or the algorithm's own synchrony where `policy` is a weaker adversary than the one
/// its correctness is proved under (an FSYNC algorithm runs only under FSYNC).
fn within_claim(policy: Policy, proved: algorithm::Synchrony) -> Policy {
    use algorithm::Synchrony;
    let of = |p: Policy| match p {
        Policy::Fsync => Synchrony::Fsync,
        // Rounds of one robot, or of any set: SSYNC schedules.
        Policy::Ssync | Policy::Sequential | Policy::Permutation | Policy::Bounded => {
            Synchrony::Ssync
        }
        Policy::Async | Policy::AsyncAdversarial | Policy::KAsync | Policy::Script => {
            Synchrony::Async
        }
    };
    if of(policy) <= proved {
        policy
    } else {
        match proved {
            Synchrony::Fsync => Policy::Fsync,
            Synchrony::Ssync => Policy::Ssync,
            Synchrony::Async => Policy::Async,
        }
    }
}

/// (robots, apf): every split with at least 3 gather robots, robots up to `max`.
fn split(max: usize) -> impl Strategy<Value = (usize, usize)> {
    (4usize..=max).prop_flat_map(|r| (Just(r), 1usize..=r - 3))
}

fn check(spec: GenSpec) -> Result<(), TestCaseError> {
    let scn = generate(&spec).map_err(|e| TestCaseError::reject(e.to_string()))?;
    let opts = SimOptions {
        check_unique_mover: true,
        record_log: false,
    };
    let r = run_in_process(&scn, &opts)
        .map_err(|e| TestCaseError::fail(e.to_string()))?
        .report;
    let toml = scn.to_toml();
    prop_assert_eq!(r.outcome, Outcome::Success, "{}\n{}", r.reason, toml);
    prop_assert_eq!(r.collisions, 0);
    prop_assert_eq!(r.irregular_decisions, 0, "{}", toml);
    let claims = scn
        .prepare()
        .map_err(|e| TestCaseError::fail(e.to_string()))?
        .configured
        .problem
        .claims_unique_mover();
    if claims {
        prop_assert!(r.max_multiplicity_points <= 1, "{}", toml);
        prop_assert!(
            r.max_enabled.unwrap_or(0) <= 1,
            "two robots enabled\n{}",
            toml
        );
    }
    Ok(())
}

fn two_teams(robots: usize, apf: usize, seed: u64) -> GenSpec {
    GenSpec::new("two-teams", robots, seed).axis("apf", apf as i64)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: (cases() / 4).max(20), ..ProptestConfig::default() })]

    /// Every registered algorithm, on starts its own generator makes.
    #[test]
    fn every_algorithm_succeeds_under_every_policy(
        which in 0usize..64,
        robots in 4usize..=14,
        seed in any::<u64>(),
        shape in shape(),
        policy in policy(),
    ) {
        let all = algorithms::all();
        let plugin = all[which % all.len()];
        let robots = plugin.robot_count().fit(robots);
        let policy = within_claim(policy, plugin.synchrony());
        let mut spec = GenSpec::new(plugin.name(), robots, seed).shape(shape).policy(policy);
        for a in plugin.gen_axes().iter().filter(|a| a.required) {
            spec = spec.axis(a.key, 1 + (seed % (robots as u64 - 3)) as i64);
        }
        check(spec)?;
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), ..ProptestConfig::default() })]

    #[test]
    fn small_instances_succeed_under_every_policy(
        (robots, apf) in split(12),
        seed in any::<u64>(),
        spread in 0i64..12,
        shape in shape(),
        policy in policy(),
        line_pattern in proptest::bool::weighted(0.2),
        pattern_box in 0i64..6,
    ) {
        let spec = two_teams(robots, apf, seed)
            .spread(spread)
            .shape(shape)
            .policy(policy)
            .axis("line_pattern", line_pattern as i64)
            .axis("pattern_box", pattern_box);
        check(spec)?;
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: (cases() / 10).max(5), ..ProptestConfig::default() })]

    #[test]
    fn larger_instances_succeed(
        (robots, apf) in split(30),
        seed in any::<u64>(),
        sparse in proptest::bool::ANY,
        shape in shape(),
        policy in policy(),
    ) {
        let spec = two_teams(robots, apf, seed)
            .spread(if sparse { 4 * robots as i64 } else { 0 })
            .shape(shape)
            .policy(policy);
        check(spec)?;
    }
}

/// The three grid algorithms under every scheduler the issue of adversaries added, on seeded
/// starts of their generators (sequential in each order, k = 1..3): every run succeeds with no
/// collision and no irregular decision. `docs/algorithm.md` has the table.
#[test]
fn the_grid_algorithms_hold_under_the_sequential_permutation_bounded_and_k_async_schedulers() {
    use model::SequentialOrder;
    let per_point = (cases() / 100).max(10) as u64;
    let mut runs = 0;
    for algorithm in ["two-teams", "compass-gathering", "bose-apf"] {
        for (policy, k, order) in [
            (Policy::Sequential, 1, SequentialOrder::RoundRobin),
            (Policy::Sequential, 1, SequentialOrder::Random),
            (Policy::Sequential, 1, SequentialOrder::Slots(Vec::new())), // every robot, reversed, 0 twice
            (Policy::Permutation, 1, SequentialOrder::RoundRobin),
            (Policy::Bounded, 1, SequentialOrder::RoundRobin),
            (Policy::Bounded, 3, SequentialOrder::RoundRobin),
            (Policy::KAsync, 1, SequentialOrder::RoundRobin),
            (Policy::KAsync, 3, SequentialOrder::RoundRobin),
        ] {
            for seed in 0..per_point {
                let robots = 5 + (seed % 6) as usize;
                let mut spec = GenSpec::new(algorithm, robots, seed)
                    .policy(policy)
                    .k(k.max(1));
                if algorithm == "two-teams" {
                    spec = spec.axis("apf", 1 + (seed % (robots as u64 - 3)) as i64);
                }
                let mut scn = generate(&spec).unwrap();
                scn.order = match &order {
                    SequentialOrder::Slots(_) => SequentialOrder::Slots(
                        (0..robots as model::Slot).rev().chain([0]).collect(),
                    ),
                    o => o.clone(),
                };
                let r = run_in_process(&scn, &SimOptions::default()).unwrap().report;
                assert_eq!(
                    r.outcome,
                    Outcome::Success,
                    "{}: {}\n{}",
                    policy.name(),
                    r.reason,
                    scn.to_toml()
                );
                assert_eq!(
                    (r.collisions, r.irregular_decisions),
                    (0, 0),
                    "{}",
                    scn.to_toml()
                );
                runs += 1;
            }
        }
    }
    assert_eq!(runs, 3 * 8 * per_point);
}
