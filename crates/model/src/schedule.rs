//! The scheduler's policies ("demons"): FSYNC, SSYNC (random non-empty subsets), random ASYNC,
//! and adversarial ASYNC that holds every computed step as long as fairness allows; each picks
//! who acts next and in which private frame the model allows. Seeded; no clocks, no I/O.

use crate::Slot;
use grid::Iso;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Policy {
    /// Every robot, every round: Look together, move together.
    Fsync,
    /// A random non-empty subset per round, each robot in with probability `p`.
    Ssync,
    /// Look and Move are separate events; a uniformly random robot acts next.
    Async,
    /// ASYNC where a computed step is held until every other robot has completed a full cycle
    /// (Look and its own landing) since the step was computed: the longest fair delay.
    AsyncAdversarial,
}

impl Policy {
    /// The name scenario files and reports use (the serde name).
    pub fn name(self) -> &'static str {
        match self {
            Policy::Fsync => "fsync",
            Policy::Ssync => "ssync",
            Policy::Async => "async",
            Policy::AsyncAdversarial => "async-adversarial",
        }
    }

    pub fn is_async(self) -> bool {
        matches!(self, Policy::Async | Policy::AsyncAdversarial)
    }
}

/// Where a robot is in its cycle, as the scheduler sees it.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum RobotPhase {
    /// Waiting for its next activation.
    Idle,
    /// Looked and computed; the move waits to land. `step` is false for a null move.
    Pending { step: bool },
    /// Activated or scheduled and not yet heard back from: it cannot be chosen now.
    Busy,
    /// Will never be activated again (crashed).
    Gone,
}

/// What happens next.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Step {
    /// These robots Look at the same configuration, each in its frame, and their moves land
    /// together (FSYNC/SSYNC).
    Round { robots: Vec<(Slot, Iso)> },
    /// One robot Looks and computes (ASYNC).
    Look { robot: Slot, frame: Iso },
    /// One robot's pending move lands (ASYNC).
    Land { robot: Slot },
    /// Nobody can act.
    Idle,
}

/// Where a runtime's steps come from: a seeded demon, or a fixed script (an explorer's
/// counterexample, a recorded schedule).
pub trait StepSource {
    fn next_step(&mut self, phases: &[RobotPhase], cycles_done: &[u64]) -> Step;
}

impl StepSource for Demon {
    fn next_step(&mut self, phases: &[RobotPhase], cycles_done: &[u64]) -> Step {
        self.next(phases, cycles_done)
    }
}

/// A fixed sequence of steps; `Idle` once it is used up.
#[derive(Clone, Debug, Default)]
pub struct Script {
    steps: std::collections::VecDeque<Step>,
}

impl Script {
    pub fn new(steps: impl IntoIterator<Item = Step>) -> Script {
        Script {
            steps: steps.into_iter().collect(),
        }
    }
}

impl StepSource for Script {
    fn next_step(&mut self, _: &[RobotPhase], _: &[u64]) -> Step {
        self.steps.pop_front().unwrap_or(Step::Idle)
    }
}

/// A seeded scheduler. It keeps the adversary's own bookkeeping (robots keep none).
#[derive(Clone, Debug)]
pub struct Demon {
    policy: Policy,
    ssync_p: f64,
    rng: ChaCha8Rng,
    /// The private frames the model allows (all 8, the 4 rotations, or the identity).
    frames: &'static [Iso],
    /// Adversarial hold: the robot whose step is held and each robot's cycle count at hold start.
    hold: Option<(Slot, Vec<u64>)>,
}

impl Demon {
    pub fn new(policy: Policy, seed: u64, ssync_p: f64, frames: &'static [Iso]) -> Demon {
        Demon {
            policy,
            ssync_p: ssync_p.clamp(0.01, 1.0),
            rng: ChaCha8Rng::seed_from_u64(seed),
            frames: if frames.is_empty() { &Iso::ALL } else { frames },
            hold: None,
        }
    }

    pub fn policy(&self) -> Policy {
        self.policy
    }

    /// A fresh private frame for an activation.
    pub fn frame(&mut self) -> Iso {
        match self.frames {
            [only] => *only,
            // A `u8` draw, as the run logs of every earlier version were made with: the same
            // seed must give the same frames.
            frames => frames[self.rng.gen_range(0..frames.len() as u8) as usize],
        }
    }

    /// A uniform draw in [0, 1), for delay distributions built on this demon's stream.
    pub fn unit(&mut self) -> f64 {
        self.rng.gen::<f64>()
    }

    /// The next step, given each robot's phase and how many cycles each has completed.
    pub fn next(&mut self, phases: &[RobotPhase], cycles_done: &[u64]) -> Step {
        if self.policy == Policy::Async {
            return self.next_async(phases);
        }
        let alive: Vec<Slot> = phases
            .iter()
            .enumerate()
            .filter(|(_, p)| **p != RobotPhase::Gone)
            .map(|(i, _)| i as Slot)
            .collect();
        let selectable: Vec<Slot> = alive
            .iter()
            .copied()
            .filter(|&r| phases[r as usize] != RobotPhase::Busy)
            .collect();
        if alive.is_empty() || (selectable.is_empty() && self.policy.is_async()) {
            return Step::Idle;
        }
        match self.policy {
            Policy::Fsync => Step::Round {
                robots: alive.iter().map(|&r| (r, self.frame())).collect(),
            },
            Policy::Ssync => {
                let mut chosen: Vec<Slot> = alive
                    .iter()
                    .copied()
                    .filter(|_| self.rng.gen_bool(self.ssync_p))
                    .collect();
                if chosen.is_empty() {
                    chosen.push(alive[self.rng.gen_range(0..alive.len())]);
                }
                Step::Round {
                    robots: chosen.into_iter().map(|r| (r, self.frame())).collect(),
                }
            }
            Policy::Async => unreachable!("ASYNC steps are chosen by next_async"),
            Policy::AsyncAdversarial => self.adversarial(&alive, &selectable, phases, cycles_done),
        }
    }

    /// ASYNC: a robot drawn uniformly among those that can act (idle or pending). The same draw
    /// as picking from the list of them, without building it: the scheduler asks once per step,
    /// and at N = 4096 two lists per step were a third of its CPU.
    fn next_async(&mut self, phases: &[RobotPhase]) -> Step {
        let can_act = |p: &RobotPhase| !matches!(p, RobotPhase::Gone | RobotPhase::Busy);
        let count = phases.iter().filter(|p| can_act(p)).count();
        if count == 0 {
            return Step::Idle;
        }
        let k = self.rng.gen_range(0..count);
        let Some(r) = phases.iter().enumerate().filter(|(_, p)| can_act(p)).nth(k) else {
            unreachable!("the k-th of {count} robots that can act exists");
        };
        self.act(r.0 as Slot, phases)
    }

    fn act(&mut self, r: Slot, phases: &[RobotPhase]) -> Step {
        match phases[r as usize] {
            RobotPhase::Idle => Step::Look {
                robot: r,
                frame: self.frame(),
            },
            _ => Step::Land { robot: r },
        }
    }

    fn adversarial(
        &mut self,
        alive: &[Slot],
        selectable: &[Slot],
        phases: &[RobotPhase],
        cycles: &[u64],
    ) -> Step {
        if let Some((held, _)) = &self.hold {
            if phases[*held as usize] != (RobotPhase::Pending { step: true }) {
                self.hold = None;
            }
        }
        if self.hold.is_none() {
            if let Some(&r) = alive
                .iter()
                .find(|&&r| phases[r as usize] == RobotPhase::Pending { step: true })
            {
                self.hold = Some((r, cycles.to_vec()));
            }
        }
        let Some((held, base)) = &self.hold else {
            let r = selectable[self.rng.gen_range(0..selectable.len())];
            return self.act(r, phases);
        };
        let held = *held;
        let behind: Vec<Slot> = alive
            .iter()
            .copied()
            .filter(|&s| s != held && cycles[s as usize] <= base[s as usize])
            .collect();
        if behind.is_empty() {
            self.hold = None;
            return Step::Land { robot: held };
        }
        let ready: Vec<Slot> = behind
            .into_iter()
            .filter(|s| selectable.contains(s))
            .collect();
        if ready.is_empty() {
            return Step::Idle; // the robots still behind are busy: wait for them
        }
        let s = ready[self.rng.gen_range(0..ready.len())];
        self.act(s, phases)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_schedule() {
        let phases = vec![RobotPhase::Idle; 5];
        let cycles = vec![0; 5];
        let mut a = Demon::new(Policy::Async, 9, 0.5, &Iso::ALL);
        let mut b = Demon::new(Policy::Async, 9, 0.5, &Iso::ALL);
        for _ in 0..100 {
            assert_eq!(a.next(&phases, &cycles), b.next(&phases, &cycles));
        }
    }

    proptest::proptest! {
        /// The ASYNC draw without a list is the draw from the list of robots that can act (the
        /// way every earlier run log was made: the same seed must give the same schedule).
        #[test]
        fn the_async_draw_is_the_draw_from_the_list(
            seed in 0u64..1000,
            codes in proptest::collection::vec(0u8..4, 1..40),
        ) {
            let phases: Vec<RobotPhase> = codes
                .iter()
                .map(|c| match c {
                    0 => RobotPhase::Idle,
                    1 => RobotPhase::Pending { step: true },
                    2 => RobotPhase::Busy,
                    _ => RobotPhase::Gone,
                })
                .collect();
            let mut demon = Demon::new(Policy::Async, seed, 0.5, &Iso::ALL);
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            for _ in 0..5 {
                let selectable: Vec<Slot> = (0..phases.len() as Slot)
                    .filter(|&r| !matches!(phases[r as usize], RobotPhase::Busy | RobotPhase::Gone))
                    .collect();
                let expected = if selectable.is_empty() {
                    Step::Idle
                } else {
                    let r = selectable[rng.gen_range(0..selectable.len())];
                    match phases[r as usize] {
                        RobotPhase::Idle => Step::Look {
                            robot: r,
                            frame: Iso::ALL[rng.gen_range(0..Iso::ALL.len() as u8) as usize],
                        },
                        _ => Step::Land { robot: r },
                    }
                };
                proptest::prop_assert_eq!(demon.next(&phases, &[]), expected);
            }
        }
    }

    #[test]
    fn ssync_rounds_are_non_empty_and_fsync_takes_all() {
        let phases = vec![RobotPhase::Idle; 4];
        let cycles = vec![0; 4];
        let mut d = Demon::new(Policy::Ssync, 1, 0.01, &Iso::ALL);
        for _ in 0..50 {
            let Step::Round { robots } = d.next(&phases, &cycles) else {
                panic!()
            };
            assert!(!robots.is_empty());
        }
        let mut f = Demon::new(Policy::Fsync, 1, 0.5, &Iso::ALL);
        let Step::Round { robots } = f.next(&phases, &cycles) else {
            panic!()
        };
        assert_eq!(robots.len(), 4);
    }

    #[test]
    fn adversary_holds_a_step_until_everyone_else_cycled() {
        let mut d = Demon::new(Policy::AsyncAdversarial, 3, 0.5, &Iso::ALL);
        let mut phases = vec![RobotPhase::Idle; 3];
        phases[0] = RobotPhase::Pending { step: true };
        let mut cycles = vec![0u64; 3];
        let mut landed_0 = false;
        for _ in 0..100 {
            match d.next(&phases, &cycles) {
                Step::Look { robot, .. } => {
                    phases[robot as usize] = RobotPhase::Pending { step: false }
                }
                Step::Land { robot } => {
                    if robot == 0 {
                        assert!(
                            cycles[1] >= 1 && cycles[2] >= 1,
                            "landed before others cycled"
                        );
                        landed_0 = true;
                        break;
                    }
                    phases[robot as usize] = RobotPhase::Idle;
                    cycles[robot as usize] += 1;
                }
                other => panic!("unexpected {other:?}"),
            }
        }
        assert!(landed_0);
    }
}
