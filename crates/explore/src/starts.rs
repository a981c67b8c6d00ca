//! Every start of a small family: each placement of the template's robots (with their inputs)
//! in a box, up to translation and the frame group's isometries, that the algorithm accepts.
//! Enumeration only; each start is explored on its own.

use algorithm::Input;
use grid::{Iso, Point};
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

/// The canonical form of a placement with inputs: the smallest (sorted, translated) list of
/// (point, input) over the group.
fn canonical(cells: &[(Point, Input)], group: &[Iso]) -> Vec<(i64, i64, u32)> {
    group
        .iter()
        .map(|g| {
            let mut v: Vec<(Point, Input)> = cells.iter().map(|(p, i)| (g.apply(*p), *i)).collect();
            let min_x = v.iter().map(|c| c.0.x).min().unwrap_or(0);
            let min_y = v.iter().map(|c| c.0.y).min().unwrap_or(0);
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

/// Every start of `template`'s robots in a `side × side` box that validates (the algorithm's
/// own preconditions included), one per class up to translation and `group`. `Err` when the
/// family is too large.
pub fn all_starts(template: &Scenario, side: i64, group: &[Iso]) -> Result<Vec<Start>, String> {
    let n = template.robots();
    let box_cells = u128::try_from(side)
        .ok()
        .and_then(|s| s.checked_mul(s))
        .ok_or_else(|| format!("a box of side {side} is not a box"))?;
    if n as u128 > box_cells {
        return Err(format!("{n} robots do not fit a {side}×{side} box"));
    }
    // Refused from the count, before anything is enumerated or allocated.
    match candidate_count(box_cells, &template.inputs) {
        Some(c) if c <= MAX_CANDIDATES as u128 => {}
        count => {
            let count = count.map_or("more than 2^128".to_string(), |c| c.to_string());
            return Err(format!(
                "the family has {count} placements of {n} robots in a {side}×{side} box, more \
                 than the {MAX_CANDIDATES} an enumeration looks at: take a smaller box or fewer robots"
            ));
        }
    }
    let cells: Vec<Point> = (0..side)
        .flat_map(|y| (0..side).map(move |x| Point::new(x, y)))
        .collect();
    if n > cells.len() {
        return Err(format!("{n} robots do not fit a {side}×{side} box"));
    }
    let orders = arrangements(&template.inputs);
    let mut seen = HashSet::new();
    let mut out = Vec::new();
    let mut pick: Vec<usize> = (0..n).collect();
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
            let key = canonical(&with, group);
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
        // The next n-subset of the cells, in lexicographic order.
        let Some(i) = (0..n).rev().find(|&i| pick[i] < cells.len() - n + i) else {
            break;
        };
        pick[i] += 1;
        for j in i + 1..n {
            pick[j] = pick[j - 1] + 1;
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
        assert_eq!(canonical(&two, &Iso::ALL), canonical(&vertical, &Iso::ALL));
        assert_ne!(
            canonical(&two, &[Iso::IDENTITY]),
            canonical(&vertical, &[Iso::IDENTITY])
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
            let e = all_starts(&t, side, &[Iso::IDENTITY]).err().unwrap();
            assert!(e.contains("placements") || e.contains("not a box"), "{e}");
            assert!(started.elapsed() < std::time::Duration::from_secs(5));
        }
    }
}
