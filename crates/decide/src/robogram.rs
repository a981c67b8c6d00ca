//! A program's decisions as a `Robogram`: each distinct (Look, input) is asked once, by its
//! bytes, and the answers are kept; one cached answer in `VERIFY_EVERY` is asked again, and a
//! different answer means the program is not a function. The first failure is kept, later
//! asks answer "stay", and the tool reports the failure (`failure`) and exits 1.

use crate::service::{DecisionService, ServiceError};
use crate::wire;
use algorithm::{Decision, Input, Label, Look, Robogram};
use rustc_hash::FxHashMap;
use std::sync::{Arc, Mutex, PoisonError};

/// One cached answer in this many is asked again (a robogram must be a function).
pub const VERIFY_EVERY: u64 = 64;

/// What a program decided and what it was asked: the counts a benchmark reports.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct ServiceCounts {
    /// Looks asked of the robogram (cached or not).
    pub looks: u64,
    /// Looks sent to the program (distinct ones, and the re-asks).
    pub asked: u64,
    /// Batches sent.
    pub batches: u64,
}

struct Inner {
    service: Option<DecisionService>,
    cache: FxHashMap<Box<[u8]>, Decision>,
    hits: u64,
    counts: ServiceCounts,
    failure: Option<Arc<ServiceError>>,
}

/// A robogram that is a running program (see the module's doc).
pub struct ServiceRobogram {
    command: String,
    inner: Mutex<Inner>,
}

/// A Look as an error message names it.
pub fn describe_look(look: &Look, input: Input) -> String {
    let cells: Vec<String> = look
        .cells()
        .iter()
        .map(|c| {
            let mut s = format!("({}, {})", c.at.x, c.at.y);
            if c.count > 1 {
                s.push_str(&format!(" x{}", c.count));
            }
            if c.lights != 0 {
                s.push_str(&format!(" lights {:#x}", c.lights));
            }
            s
        })
        .collect();
    format!(
        "the Look [{}] (own light {}, input {})",
        cells.join(", "),
        look.light(),
        input.0
    )
}

fn show(d: &Decision) -> String {
    let light = d.light.map_or("unchanged".to_string(), |c| c.to_string());
    format!("(move {:?}, label {}, light {light})", d.mv, d.label.0)
}

/// One ask of a batch: its bytes, where its answer goes (the first slot also names the Look in
/// an error), and the cached answer it re-checks.
struct Pending {
    key: Box<[u8]>,
    slots: Vec<usize>,
    check: Option<Decision>,
}

impl ServiceRobogram {
    pub fn new(service: DecisionService) -> ServiceRobogram {
        ServiceRobogram {
            command: service.command().to_string(),
            inner: Mutex::new(Inner {
                service: Some(service),
                cache: FxHashMap::default(),
                hits: 0,
                counts: ServiceCounts::default(),
                failure: None,
            }),
        }
    }

    pub fn command(&self) -> &str {
        &self.command
    }

    /// The first failure of the program, if any (the run or exploration is then void).
    pub fn failure(&self) -> Option<Arc<ServiceError>> {
        self.lock().failure.clone()
    }

    pub fn counts(&self) -> ServiceCounts {
        self.lock().counts
    }

    /// Ends the program now (it is also ended when the robogram is dropped).
    pub fn stop(&self) {
        self.lock().service = None;
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Inner> {
        // A panic elsewhere cannot leave the cache half-written: every write is one insert.
        self.inner.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

impl Inner {
    /// The decisions of `asks`, from the cache or the program.
    fn decide_all(&mut self, asks: &[(&Look, Input)]) -> Vec<Decision> {
        let stay = Decision::stay(Label(0));
        let mut out = vec![stay; asks.len()];
        self.counts.looks += asks.len() as u64;
        if self.failure.is_some() {
            return out;
        }
        let mut pending: Vec<Pending> = Vec::new();
        let mut index: FxHashMap<Box<[u8]>, usize> = FxHashMap::default();
        for (slot, &(look, input)) in asks.iter().enumerate() {
            let mut key =
                Vec::with_capacity(wire::LOOK_BYTES + wire::CELL_BYTES * look.cells().len());
            if wire::push_look(&mut key, look, input).is_none() {
                continue;
            }
            let key: Box<[u8]> = key.into();
            if let Some(&p) = index.get(&key) {
                pending[p].slots.push(slot);
                continue;
            }
            let check = match self.cache.get(&key) {
                Some(&d) => {
                    out[slot] = d;
                    self.hits += 1;
                    if self.hits % VERIFY_EVERY != 0 {
                        continue;
                    }
                    Some(d)
                }
                None => None,
            };
            index.insert(key.clone(), pending.len());
            pending.push(Pending {
                key,
                slots: vec![slot],
                check,
            });
        }
        for chunk in pending.chunks(wire::MAX_BATCH_LOOKS) {
            if let Err(e) = self.ask(chunk, asks, &mut out) {
                tracing::error!("{e}");
                crate::note_failure(&e);
                self.failure = Some(Arc::new(e));
                self.service = None;
                out.fill(stay);
                break;
            }
        }
        out
    }

    fn ask(
        &mut self,
        chunk: &[Pending],
        asks: &[(&Look, Input)],
        out: &mut [Decision],
    ) -> Result<(), ServiceError> {
        let Some(service) = self.service.as_mut() else {
            return Err(ServiceError::Stopped);
        };
        let body: Vec<u8> = chunk.iter().flat_map(|p| p.key.iter().copied()).collect();
        // Looks are named only for an error message.
        let describe = |i: usize| {
            chunk.get(i).map_or_else(String::new, |p| {
                let (look, input) = asks[p.slots[0]];
                describe_look(look, input)
            })
        };
        let answers = service.ask(chunk.len(), &body, &describe)?;
        self.counts.asked += chunk.len() as u64;
        self.counts.batches += 1;
        for (i, (p, d)) in chunk.iter().zip(answers).enumerate() {
            if let Some(first) = p.check {
                if first != d {
                    return Err(ServiceError::NotAFunction {
                        command: service.command().to_string(),
                        look: describe(i),
                        first: show(&first),
                        second: show(&d),
                    });
                }
            }
            self.cache.insert(p.key.clone(), d);
            for &s in &p.slots {
                out[s] = d;
            }
        }
        Ok(())
    }
}

impl Robogram for ServiceRobogram {
    fn decide(&self, look: &Look, input: Input) -> Decision {
        self.decide_all(&[(look, input)])[0]
    }

    fn decide_all(&self, asks: &[(&Look, Input)]) -> Vec<Decision> {
        self.lock().decide_all(asks)
    }
}
