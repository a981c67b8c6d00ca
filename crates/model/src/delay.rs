//! Delay distributions (microseconds) the scheduler injects before each Look and each landing.
//! Drawn from the scheduler's own seeded stream; they decide timing, never order.

use serde::{Deserialize, Serialize};

/// Externally tagged so that bincode run logs can carry it; scenario files use their own
/// `{ dist = "..." }` form and convert.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Delay {
    /// No injected delay.
    Zero,
    /// Uniform in [min_us, max_us].
    Uniform { min_us: u64, max_us: u64 },
    /// Exponential with the given mean.
    Exponential { mean_us: u64 },
}

impl Delay {
    /// A draw, from a uniform `u` in [0, 1).
    pub fn sample_us(&self, u: f64) -> u64 {
        match *self {
            Delay::Zero => 0,
            Delay::Uniform { min_us, max_us } => {
                let (lo, hi) = (min_us.min(max_us), min_us.max(max_us));
                lo + ((hi - lo) as f64 * u) as u64
            }
            Delay::Exponential { mean_us } => (-(1.0 - u).ln() * mean_us as f64) as u64,
        }
    }

    /// The scenario file's form, `{ dist = "uniform", min_us = 0, max_us = 200 }`.
    pub fn to_table(&self) -> toml::Table {
        let mut t = toml::Table::new();
        let int = |v: u64| toml::Value::Integer(v.min(i64::MAX as u64) as i64);
        match *self {
            Delay::Zero => {
                t.insert("dist".into(), "zero".into());
            }
            Delay::Uniform { min_us, max_us } => {
                t.insert("dist".into(), "uniform".into());
                t.insert("min_us".into(), int(min_us));
                t.insert("max_us".into(), int(max_us));
            }
            Delay::Exponential { mean_us } => {
                t.insert("dist".into(), "exponential".into());
                t.insert("mean_us".into(), int(mean_us));
            }
        }
        t
    }

    /// Why this distribution is unusable, if it is.
    pub fn problem(&self) -> Option<String> {
        match *self {
            Delay::Uniform { min_us, max_us } if min_us > max_us => {
                Some(format!("min_us {min_us} is larger than max_us {max_us}"))
            }
            Delay::Uniform { max_us, .. } if max_us > 60_000_000 => {
                Some("max_us above 60 s".into())
            }
            Delay::Exponential { mean_us } if mean_us > 10_000_000 => {
                Some("mean_us above 10 s".into())
            }
            _ => None,
        }
    }
}

/// The default delays: short enough that a 40-robot ASYNC run ends in seconds, long and random
/// enough that Looks and landings interleave (moves land on stale Looks).
pub const DEFAULT_LOOK: Delay = Delay::Uniform {
    min_us: 0,
    max_us: 200,
};
pub const DEFAULT_LAND: Delay = Delay::Exponential { mean_us: 150 };

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_stay_in_range() {
        let d = Delay::Uniform {
            min_us: 10,
            max_us: 20,
        };
        for i in 0..100 {
            let v = d.sample_us(i as f64 / 100.0);
            assert!((10..=20).contains(&v));
        }
        let e = Delay::Exponential { mean_us: 100 };
        let mean: f64 = (0..10_000)
            .map(|i| e.sample_us((i as f64 + 0.5) / 10_000.0) as f64)
            .sum::<f64>()
            / 10_000.0;
        assert!((mean - 100.0).abs() < 5.0, "{mean}");
        assert!(Delay::Uniform {
            min_us: 5,
            max_us: 1
        }
        .problem()
        .is_some());
    }
}
