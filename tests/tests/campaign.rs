//! The algorithm's property campaign: many random valid instances under every scheduler policy;
//! every run must succeed with no collision, at most one multiplicity point, and at most one
//! robot enabled in any configuration reached. `CAMPAIGN_CASES` raises the count.

use launch::generate::{generate, GenSpec, StartShape};
use launch::{run_in_process, Outcome, SimOptions};
use proptest::prelude::*;
use scheduler::Policy;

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
    ]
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
    let toml = toml::to_string(&scn.to_file()).unwrap_or_default();
    prop_assert_eq!(r.outcome, Outcome::Success, "{}\n{}", r.reason, toml);
    prop_assert_eq!(r.collisions, 0);
    prop_assert!(r.max_multiplicity_points <= 1, "{}", toml);
    prop_assert!(
        r.max_enabled.unwrap_or(0) <= 1,
        "two robots enabled\n{}",
        toml
    );
    prop_assert_eq!(r.irregular_decisions, 0, "{}", toml);
    Ok(())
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
        let mut spec = GenSpec::new(robots, apf, seed);
        spec.spread = spread;
        spec.shape = shape;
        spec.policy = policy;
        spec.line_pattern = line_pattern;
        spec.pattern_box = pattern_box;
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
        let mut spec = GenSpec::new(robots, apf, seed);
        spec.spread = if sparse { 4 * robots as i64 } else { 0 };
        spec.shape = shape;
        spec.policy = policy;
        check(spec)?;
    }
}
