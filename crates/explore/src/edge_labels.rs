//! The labels of the explored graph's edges (who acted, for the fairness test), stored one
//! byte an edge where the semantics allows it (ASYNC: a Look, Compute or landing of one robot,
//! or a crash) and four otherwise (a round's set of robots). Storage only: what a label means
//! is `engine::edge_label`'s.

use crate::engine::{compute_label, EdgeLabel, CRASH_LABEL};

/// The first byte code of a Compute label (`compute_label`): Looks and landings of robot r are
/// 2r and 2r + 1, below it.
const COMPUTE_CODE: u8 = 64;
/// The byte code of `CRASH_LABEL`.
const CRASH_CODE: u8 = u8::MAX;

const _: () = assert!(2 * crate::MAX_ROBOTS < COMPUTE_CODE as usize);
const _: () = assert!(COMPUTE_CODE as usize + crate::MAX_ROBOTS < CRASH_CODE as usize);

pub(crate) enum EdgeLabels {
    /// One robot's event a label (ASYNC, k-async): its byte code.
    Events(Vec<u8>),
    /// A round's robots a label, as a bit mask.
    Rounds(Vec<EdgeLabel>),
}

impl EdgeLabels {
    pub(crate) fn new(events: bool) -> EdgeLabels {
        if events {
            EdgeLabels::Events(Vec::new())
        } else {
            EdgeLabels::Rounds(Vec::new())
        }
    }

    pub(crate) fn push(&mut self, label: EdgeLabel) {
        match self {
            EdgeLabels::Events(codes) => codes.push(code_of(label)),
            EdgeLabels::Rounds(masks) => masks.push(label),
        }
    }

    /// The label of edge `i`.
    pub(crate) fn get(&self, i: usize) -> EdgeLabel {
        match self {
            EdgeLabels::Events(codes) => label_of(codes[i]),
            EdgeLabels::Rounds(masks) => masks[i],
        }
    }

    /// Bytes an edge's label takes.
    pub(crate) fn width(&self) -> usize {
        match self {
            EdgeLabels::Events(_) => 1,
            EdgeLabels::Rounds(_) => std::mem::size_of::<EdgeLabel>(),
        }
    }
}

fn code_of(label: EdgeLabel) -> u8 {
    if label == CRASH_LABEL {
        return CRASH_CODE;
    }
    let compute = compute_label(0);
    let code = if label & compute == compute {
        COMPUTE_CODE as u32 + (label & !compute)
    } else {
        label
    };
    debug_assert!(code < CRASH_CODE as u32, "label {label:#x} of an event");
    code as u8
}

fn label_of(code: u8) -> EdgeLabel {
    match code {
        CRASH_CODE => CRASH_LABEL,
        c if c >= COMPUTE_CODE => compute_label((c - COMPUTE_CODE) as usize),
        c => c as EdgeLabel,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::edge_label;
    use model::Step;

    #[test]
    fn every_event_label_survives_its_byte() {
        let r = crate::MAX_ROBOTS as u32 - 1;
        let steps = [
            Step::Look {
                robot: 0,
                frame: grid::Iso::ALL[3],
            },
            Step::Look {
                robot: r,
                frame: grid::Iso::ALL[0],
            },
            Step::Land { robot: 0 },
            Step::Land { robot: r },
            Step::Compute { robot: 0 },
            Step::Compute { robot: r },
            Step::Crash { robot: r },
        ];
        let mut labels = EdgeLabels::new(true);
        for s in &steps {
            labels.push(edge_label(s));
        }
        let back: Vec<EdgeLabel> = (0..steps.len()).map(|i| labels.get(i)).collect();
        let want: Vec<EdgeLabel> = steps.iter().map(edge_label).collect();
        assert_eq!(back, want);
        let codes: std::collections::HashSet<u8> = match &labels {
            EdgeLabels::Events(c) => c.iter().copied().collect(),
            EdgeLabels::Rounds(_) => unreachable!(),
        };
        assert_eq!(codes.len(), steps.len(), "distinct labels, distinct bytes");
    }
}
