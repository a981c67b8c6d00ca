//! Every start of a small family: each placement of the template's robots (with their inputs)
//! on the nodes of a box (the whole space where it is finite), up to the space's symmetries
//! (and translation in the infinite spaces), that the algorithm accepts; towers where the
//! algorithm allows them. Enumeration only; each start is explored on its own.

use algorithm::Input;
use grid::{Point, Space, Symmetry};
use scenario::Scenario;
use std::collections::HashSet;

/// The most starts one family may have before it is refused (a bigger box or more robots).
pub const MAX_STARTS: usize = 2_000_000;
/// The most placements (cells chosen, inputs arranged) one family's enumeration may look at.
pub const MAX_CANDIDATES: usize = MAX_STARTS * 8;

/// C(cells, n) times the distinct orderings of `inputs`: the placements an enumeration would
/// look at; `None` past u128.
fn candidate_count(cells: u128, inputs: &[Input]) -> Option<u128> {
    let n = inputs.len() as u128;
    let mut count: u128 = 1;
    // C(cells, n), one exact division at a time.
    for k in 0..n {
        count = count.checked_mul(cells.checked_sub(k)?)? / (k + 1);
    }
    // The multinomial n! / (k_1! k_2! ...), built as a product of binomials.
    let mut sorted = inputs.to_vec();
    sorted.sort_unstable();
    let mut placed: u128 = 0;
    for run in sorted.chunk_by(|a, b| a == b) {
        for k in 0..run.len() as u128 {
            count = count.checked_mul(placed + k + 1)? / (k + 1);
        }
        placed += run.len() as u128;
    }
    Some(count)
}

/// One start of the family, with a stable key (its canonical placement) for results files.
pub struct Start {
    pub key: String,
    pub scenario: Scenario,
}

/// The canonical form of a placement with inputs: the smallest (sorted, translated in the
/// infinite spaces) list of (point, input) over the group.
fn canonical(cells: &[(Point, Input)], space: Space, group: &[Symmetry]) -> Vec<(i64, i64, u32)> {
    group
        .iter()
        .map(|g| {
            let mut v: Vec<(Point, Input)> = cells
                .iter()
                .map(|(p, i)| (space.image(*g, *p), *i))
                .collect();
            let (min_x, min_y) = if space.is_translation_invariant() {
                (
                    v.iter().map(|c| c.0.x).min().unwrap_or(0),
                    v.iter().map(|c| c.0.y).min().unwrap_or(0),
                )
            } else {
                (0, 0)
            };
            let mut k: Vec<(i64, i64, u32)> = v
                .drain(..)
                .map(|(p, i)| (p.x - min_x, p.y - min_y, i.0))
                .collect();
            k.sort_unstable();
            k
        })
        .min()
        .unwrap_or_default()
}

/// The nodes a family's robots are placed on: a `side × side` box of the grid, `side` nodes of
/// the line, every node of a ring, a finite grid or a graph.
fn family_nodes(space: Space, side: i64) -> Vec<Point> {
    match space {
        Space::Grid => (0..side)
            .flat_map(|y| (0..side).map(move |x| Point::new(x, y)))
            .collect(),
        Space::Line => (0..side).map(|x| Point::new(x, 0)).collect(),
        Space::Ring { n } => (0..n as i64).map(|x| Point::new(x, 0)).collect(),
        Space::Graph(g) => (0..g.graph().nodes() as i64)
            .map(|x| Point::new(x, 0))
            .collect(),
        Space::FiniteGrid { w, h } => (0..h as i64)
            .flat_map(|y| (0..w as i64).map(move |x| Point::new(x, y)))
            .collect(),
    }
}

/// How many nodes a family's robots are placed on (`family_nodes`, without making them).
fn family_size(space: Space, side: i64) -> u128 {
    match space {
        Space::Grid => (side as u128) * (side as u128),
        Space::Line => side as u128,
        _ => u128::from(space.nodes().unwrap_or(0)),
    }
}

/// Refuses, from the count alone, a family with more placements than an enumeration looks at.
fn refuse_large_families(
    box_cells: u128,
    n: usize,
    towers: bool,
    inputs: &[Input],
) -> Result<(), String> {
    if !towers && n as u128 > box_cells {
        return Err(format!(
            "{n} robots do not fit the {box_cells} nodes of the family"
        ));
    }
    // Placements with towers are multisets: C(cells + n - 1, n).
    let choose_from = if towers {
        box_cells + n as u128 - 1
    } else {
        box_cells
    };
    match candidate_count(choose_from, inputs) {
        Some(c) if c <= MAX_CANDIDATES as u128 => Ok(()),
        count => {
            let count = count.map_or("more than 2^128".to_string(), |c| c.to_string());
            Err(format!(
                "the family has {count} placements of {n} robots on {box_cells} nodes, more \
                 than the {MAX_CANDIDATES} an enumeration looks at: take a smaller box or fewer robots"
            ))
        }
    }
}

/// The symmetries a family's starts are told apart up to under `model`: the space's own, for
/// the model's frames.
pub fn start_group(model: &algorithm::ModelOptions) -> Vec<Symmetry> {
    model.space.symmetries(model.frames())
}

/// The distinct orderings of a multiset of inputs.
fn arrangements(inputs: &[Input]) -> Vec<Vec<Input>> {
    let mut sorted = inputs.to_vec();
    sorted.sort_unstable();
    let mut out = vec![sorted.clone()];
    // Next permutation in lexicographic order, until it wraps.
    loop {
        let v = out.last().cloned().unwrap_or_default();
        let mut v = v;
        let Some(i) = (0..v.len().saturating_sub(1))
            .rev()
            .find(|&i| v[i] < v[i + 1])
        else {
            break;
        };
        let j = (i + 1..v.len())
            .rev()
            .find(|&j| v[j] > v[i])
            .unwrap_or(i + 1);
        v.swap(i, j);
        v[i + 1..].reverse();
        out.push(v);
    }
    out
}

/// Every start of `template`'s robots on the family's nodes (`family_nodes`) that validates
/// (the algorithm's own preconditions included), one per class up to `group` (and translation
/// in the infinite spaces); several robots on a node where the algorithm allows towers. `Err`
/// when the family is too large.
pub fn all_starts(
    template: &Scenario,
    side: i64,
    group: &[Symmetry],
) -> Result<Vec<Start>, String> {
    let n = template.robots();
    let space = template.model.space;
    if side <= 0 || side > i64::from(grid::MAX_SPACE_SIDE) {
        return Err(format!("a box of side {side} is not a box"));
    }
    let towers = algorithms::find(&template.algorithm).is_some_and(|p| p.allows_towers_at_start());
    let box_cells = family_size(space, side);
    refuse_large_families(box_cells, n, towers, &template.inputs)?;
    // Allocated only now that the count is known to be small.
    let cells = family_nodes(space, side);
    let orders = arrangements(&template.inputs);
    let mut seen = HashSet::new();
    let mut out = Vec::new();
    // The first placement: 0, 1, .., n-1 (distinct) or 0, 0, .., 0 (towers).
    let mut pick: Vec<usize> = if towers { vec![0; n] } else { (0..n).collect() };
    let mut candidates = 0usize;
    loop {
        let placement: Vec<Point> = pick.iter().map(|&i| cells[i]).collect();
        for inputs in &orders {
            candidates += 1;
            if candidates > MAX_CANDIDATES {
                return Err(format!(
                    "the family has more than {MAX_STARTS} starts: take a smaller box or fewer robots"
                ));
            }
            let with: Vec<(Point, Input)> = placement
                .iter()
                .copied()
                .zip(inputs.iter().copied())
                .collect();
            let key = canonical(&with, space, group);
            if !seen.insert(key.clone()) {
                continue;
            }
            let mut scn = template.clone();
            scn.positions = placement.clone();
            scn.inputs = inputs.clone();
            let file = scn.to_file();
            if let Ok(valid) = Scenario::validate(file, std::path::Path::new("<start>")) {
                let key = key
                    .iter()
                    .map(|(x, y, i)| format!("{x},{y},{i}"))
                    .collect::<Vec<_>>()
                    .join(";");
                out.push(Start {
                    key,
                    scenario: valid,
                });
                if out.len() > MAX_STARTS {
                    return Err(format!("the family has more than {MAX_STARTS} starts"));
                }
            }
        }
        // The next n-subset (n-multiset with towers) of the cells, in lexicographic order.
        let last = |i: usize| {
            if towers {
                cells.len() - 1
            } else {
                cells.len() - n + i
            }
        };
        let Some(i) = (0..n).rev().find(|&i| pick[i] < last(i)) else {
            break;
        };
        pick[i] += 1;
        for j in i + 1..n {
            pick[j] = pick[j - 1] + usize::from(!towers);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arrangements_of_a_multiset_are_distinct_and_complete() {
        let a = arrangements(&[Input(0), Input(1), Input(0), Input(1)]);
        assert_eq!(a.len(), 6);
        let set: HashSet<Vec<Input>> = a.into_iter().collect();
        assert_eq!(set.len(), 6);
    }

    #[test]
    fn placements_are_counted_once_per_class() {
        // Two robots of one input in a 2×2 box: a horizontal or a vertical pair and a
        // diagonal pair; up to isometries: one pair and one diagonal.
        let two = [(Point::new(0, 0), Input(0)), (Point::new(1, 0), Input(0))];
        let vertical = [(Point::new(0, 0), Input(0)), (Point::new(0, 1), Input(0))];
        let all = Space::Grid.symmetries(&grid::Iso::ALL);
        let id = [Symmetry::IDENTITY];
        assert_eq!(
            canonical(&two, Space::Grid, &all),
            canonical(&vertical, Space::Grid, &all)
        );
        assert_ne!(
            canonical(&two, Space::Grid, &id),
            canonical(&vertical, Space::Grid, &id)
        );
    }

    #[test]
    fn the_placement_count_is_exact_and_overflow_is_none() {
        let i = |v: &[u32]| v.iter().map(|&x| Input(x)).collect::<Vec<_>>();
        // C(9, 3) = 84; with inputs {0, 0, 1}: three orderings.
        assert_eq!(candidate_count(9, &i(&[0, 0, 0])), Some(84));
        assert_eq!(candidate_count(9, &i(&[0, 0, 1])), Some(252));
        assert_eq!(candidate_count(9, &i(&[0, 1, 2])), Some(504));
        assert_eq!(candidate_count(2, &i(&[0, 0, 0])), Some(0));
        assert_eq!(candidate_count(u128::MAX, &i(&[0, 0, 0, 0])), None);
    }

    #[test]
    fn a_huge_box_is_refused_from_its_count_at_once() {
        let text = "[algorithm]\nname = \"compass-gathering\"\n[model]\naxes = \"compass\"\n\
                    [[robots]]\nat = [0, 0]\n[[robots]]\nat = [3, 1]\n[[robots]]\nat = [1, 4]\n";
        let t = Scenario::from_toml(text, std::path::Path::new("<test>")).unwrap();
        for side in [1000, 1 << 40, i64::MAX] {
            let started = std::time::Instant::now();
            let e = all_starts(&t, side, &[Symmetry::IDENTITY]).err().unwrap();
            assert!(e.contains("placements") || e.contains("not a box"), "{e}");
            assert!(started.elapsed() < std::time::Duration::from_secs(5));
        }
    }
}
