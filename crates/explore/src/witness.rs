//! Counterexamples: a path of the explored graph turned into the steps a runtime takes (which
//! robot Looks in which frame, whose move lands), found by following the concrete state along
//! the path; and those steps run through the in-process runtime, whose run log replays.

use crate::engine::{step_text, Explorer};
use crate::state::State;
use model::{RunLog, Script, Step};

/// The edges from the start to `target` along the breadth-first tree (a shortest path).
pub(crate) fn tree_path(x: &Explorer, target: u32) -> Vec<(u32, u32, Option<u32>)> {
    let mut path = Vec::new();
    let mut v = target;
    while x.parent[v as usize] != u32::MAX {
        let p = x.parent[v as usize];
        path.push((p, v, None));
        v = p;
    }
    path.reverse();
    path
}

/// The steps that walk `edges` from concrete state `from`: at each edge, the transition of the
/// current concrete state that reaches the edge's class (with its label, where one is required).
/// States of one class have transitions into the same classes (the frame group maps them onto
/// each other), so one is always found. Returns the steps and the state reached.
pub(crate) fn steps_along(
    x: &mut Explorer,
    from: State,
    edges: &[(u32, u32, Option<u32>)],
) -> Result<(Walk, State), String> {
    let mut at = from;
    let mut walk = Walk::default();
    let group = x.group.clone();
    let mut key = Vec::new();
    for &(a, b, label) in edges {
        let want = x.key_of(b).to_vec();
        let mut found = None;
        for (step, next) in x.successors(&at) {
            if label.is_some_and(|l| l != crate::engine::edge_label(&step)) {
                continue;
            }
            if x.codec.canonical(&next, &group, &mut key).is_some() && key == want {
                found = Some((step, next));
                break;
            }
        }
        let Some((step, next)) = found else {
            return Err(format!("no transition from state {a} reaches state {b}"));
        };
        walk.byzantine.extend(byzantine_moves(x, &step, &at, &next));
        walk.steps.push(step);
        at = next;
    }
    Ok((walk, at))
}

/// A counterexample's steps, and the moves the adversary gave its Byzantine robots' Looks in
/// order (a runtime's Byzantine strategy would not make them).
#[derive(Default)]
pub(crate) struct Walk {
    pub steps: Vec<Step>,
    pub byzantine: Vec<grid::Move>,
}

impl Walk {
    pub(crate) fn extend(&mut self, other: Walk) {
        self.steps.extend(other.steps);
        self.byzantine.extend(other.byzantine);
    }
}

/// The moves of the Byzantine robots that Look in `step` from `at` to `next`, in the order a
/// runtime takes their Looks.
fn byzantine_moves(x: &Explorer, step: &Step, at: &State, next: &State) -> Vec<grid::Move> {
    let space = x.scn.model.space;
    let is_byzantine = |r: model::Slot| x.byzantine >> r & 1 == 1;
    match step {
        Step::Look { robot, .. } if is_byzantine(*robot) => {
            vec![next.phases[*robot as usize].unwrap_or(grid::Move::Stay)]
        }
        Step::Round { robots } => robots
            .iter()
            .filter(|(r, _)| is_byzantine(*r))
            .map(|&(r, _)| {
                let (from, to) = (at.positions[r as usize], next.positions[r as usize]);
                space
                    .moves_from(from)
                    .find(|&m| space.step(from, m) == Some(to))
                    .unwrap_or(grid::Move::Stay)
            })
            .collect(),
        _ => Vec::new(),
    }
}

/// Runs `steps` through the in-process runtime and returns its run log (runtime "explore"),
/// under the explorer's semantics: ASYNC steps under an ASYNC scheduler, with the events the
/// exploration separated.
pub(crate) fn run_log(x: &Explorer, walk: &Walk) -> Result<RunLog, String> {
    let opts = sim::SimOptions {
        check_unique_mover: false,
        record_log: true,
    };
    let mut scn = x.scn.clone();
    if x.opts.semantics.is_async() && !scn.policy.is_async() {
        scn.policy = model::Policy::Async;
    }
    scn.events = x.opts.events;
    let mut script =
        Script::new(walk.steps.clone()).with_byzantine_moves(walk.byzantine.iter().copied());
    let r = sim::run_steps(&scn, &opts, &mut script, "explore", &mut |_| {})
        .map_err(|e| e.to_string())?;
    r.log.ok_or_else(|| "the runtime kept no log".to_string())
}

/// The steps as text, one per line (for reports).
pub fn describe(steps: &[Step]) -> Vec<String> {
    steps.iter().map(step_text).collect()
}
