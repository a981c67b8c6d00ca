//! Counterexamples: a path of the explored graph turned into the steps a runtime takes (which
//! robot Looks in which frame, whose move lands), found by following the concrete state along
//! the path; and those steps run through the in-process runtime, whose run log replays.

use crate::engine::{step_text, Explorer, Pseudo};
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
) -> Result<(Vec<WalkStep>, State), String> {
    let mut at = from;
    let mut steps = Vec::with_capacity(edges.len());
    let group = x.group.clone();
    let mut key = Vec::new();
    for &(a, b, label) in edges {
        let want = x.key_of(b).to_vec();
        let mut found = None;
        for (step, next, pseudo) in x.successors(&at) {
            if label.is_some_and(|l| pseudo.is_some() || l != crate::engine::edge_label(&step)) {
                continue;
            }
            if x.codec.canonical(&next, &group, &mut key).is_some() && key == want {
                found = Some((step, pseudo, next));
                break;
            }
        }
        let Some((step, pseudo, next)) = found else {
            return Err(format!("no transition from state {a} reaches state {b}"));
        };
        steps.push(WalkStep { step, pseudo });
        at = next;
    }
    Ok((steps, at))
}

/// One step of a counterexample: a runtime step, or one of the explorer's own events (then
/// `step` is `Step::Idle`).
#[derive(Clone, Debug)]
pub(crate) struct WalkStep {
    pub step: Step,
    pub pseudo: Option<Pseudo>,
}

impl WalkStep {
    pub(crate) fn text(&self) -> String {
        match self.pseudo {
            Some(p) => p.text(),
            None => step_text(&self.step),
        }
    }
}

/// Runs `steps` through the in-process runtime and returns its run log (runtime "explore").
/// `None` when a step has no runtime counterpart yet (a Compute apart from its Look).
pub(crate) fn run_log(x: &Explorer, steps: &[WalkStep]) -> Result<Option<RunLog>, String> {
    if steps
        .iter()
        .any(|s| matches!(s.pseudo, Some(Pseudo::Compute(_))))
    {
        return Ok(None);
    }
    let opts = sim::SimOptions {
        check_unique_mover: false,
        record_log: true,
    };
    let steps: Vec<Step> = steps
        .iter()
        .filter(|s| s.pseudo.is_none())
        .map(|s| s.step.clone())
        .collect();
    let mut script = Script::new(steps);
    let r = sim::run_steps(x.scn, &opts, &mut script, "explore", &mut |_| {})
        .map_err(|e| e.to_string())?;
    r.log
        .map(Some)
        .ok_or_else(|| "the runtime kept no log".to_string())
}

/// The steps as text, one per line (for reports).
pub fn describe(steps: &[Step]) -> Vec<String> {
    steps.iter().map(step_text).collect()
}
