//! Liveness: the strongly connected components of the explored graph restricted to states
//! outside the goal (Tarjan's algorithm, iterative), and whether one of them holds a fair cycle:
//! one in which every live robot Looks and every held move lands (ASYNC), or every robot takes
//! part in a round (SSYNC); a robot the adversary crashed owes nothing. A component holds such a cycle exactly when it holds an edge of
//! each required kind, since a strongly connected component can visit all its edges in one
//! closed walk; the walk itself is the counterexample.

use crate::engine::{EdgeLabel, Explorer, Semantics};

/// A fair cycle outside the goal: a closed walk from `entry` back to it, as edges (from, to,
/// and the label the edge must carry where the fairness test chose it).
pub(crate) struct Livelock {
    pub entry: u32,
    pub walk: Vec<(u32, u32, Option<u32>)>,
}

fn as_edges(path: &[u32]) -> impl Iterator<Item = (u32, u32, Option<u32>)> + '_ {
    path.windows(2).map(|w| (w[0], w[1], None))
}

/// The strongly connected components (each a list of state ids) of the graph of expanded
/// states outside the goal that hold a cycle: a single state without an edge to itself holds
/// none, and most states are such (keeping each as a list was a third of the memory of an
/// exploration at N = 16).
fn components(x: &Explorer) -> Vec<Vec<u32>> {
    let n = x.edge_start.len().saturating_sub(1).min(x.states());
    // A terminating problem's run must also end: its goal states are no way out of a cycle.
    let inside = |v: u32| (v as usize) < n && (x.terminating || !x.goal[v as usize]);
    let succ = |v: u32| -> &[u32] {
        let (a, b) = (
            x.edge_start[v as usize] as usize,
            x.edge_start[v as usize + 1] as usize,
        );
        &x.edges[a..b]
    };
    const UNSEEN: u32 = u32::MAX;
    let mut index = vec![UNSEEN; n];
    let mut low = vec![0u32; n];
    let mut on_stack = vec![false; n];
    let mut stack: Vec<u32> = Vec::new();
    let mut out = Vec::new();
    let mut counter = 0u32;
    for root in 0..n as u32 {
        if index[root as usize] != UNSEEN || !inside(root) {
            continue;
        }
        // (vertex, next edge to look at)
        let mut call: Vec<(u32, u32)> = vec![(root, 0)];
        index[root as usize] = counter;
        low[root as usize] = counter;
        counter += 1;
        stack.push(root);
        on_stack[root as usize] = true;
        while let Some(&mut (v, ref mut k)) = call.last_mut() {
            let edges = succ(v);
            if (*k as usize) < edges.len() {
                let w = edges[*k as usize];
                *k += 1;
                if !inside(w) {
                    continue;
                }
                if index[w as usize] == UNSEEN {
                    index[w as usize] = counter;
                    low[w as usize] = counter;
                    counter += 1;
                    stack.push(w);
                    on_stack[w as usize] = true;
                    call.push((w, 0));
                } else if on_stack[w as usize] {
                    low[v as usize] = low[v as usize].min(index[w as usize]);
                }
                continue;
            }
            call.pop();
            if let Some(&(u, _)) = call.last() {
                low[u as usize] = low[u as usize].min(low[v as usize]);
            }
            if low[v as usize] == index[v as usize] && stack.last() == Some(&v) {
                // A component of one state: a cycle only through an edge to itself.
                stack.pop();
                on_stack[v as usize] = false;
                if succ(v).contains(&v) {
                    out.push(vec![v]);
                }
            } else if low[v as usize] == index[v as usize] {
                let mut comp = Vec::new();
                while let Some(w) = stack.pop() {
                    on_stack[w as usize] = false;
                    comp.push(w);
                    if w == v {
                        break;
                    }
                }
                out.push(comp);
            }
        }
    }
    out
}

/// The edge kinds a fair cycle must contain, as labels (see `EdgeLabel`): every robot but
/// the crashed ones (`crashed`, a bit per robot: crashes never undo, so a component's states
/// share them).
fn required(x: &Explorer, robots: usize, crashed: u32) -> Vec<Box<dyn Fn(u32) -> bool>> {
    let live = move |r: &u32| crashed >> r & 1 == 0;
    match x.opts.semantics {
        Semantics::Async | Semantics::KAsync => (0..robots as u32)
            .filter(live)
            .flat_map(|r| {
                let look: Box<dyn Fn(u32) -> bool> = Box::new(move |l| l == r << 1);
                let land: Box<dyn Fn(u32) -> bool> = Box::new(move |l| l == (r << 1 | 1));
                [look, land]
            })
            .collect(),
        // Under permutation and bounded every infinite schedule is fair by construction (every
        // robot acts once a pass, or once every k rounds): asking it again costs nothing.
        Semantics::Ssync | Semantics::Sequential | Semantics::Permutation | Semantics::Bounded => {
            (0..robots as u32)
                .filter(live)
                .map(|r| -> Box<dyn Fn(u32) -> bool> { Box::new(move |m| m >> r & 1 == 1) })
                .collect()
        }
        Semantics::Fsync => vec![Box::new(|_| true)],
    }
}

/// A shortest path inside `comp` from `a` to `b` (state ids, both ends included).
fn path_within(
    x: &Explorer,
    comp: &std::collections::HashSet<u32>,
    a: u32,
    b: u32,
) -> Option<Vec<u32>> {
    let mut prev: std::collections::HashMap<u32, u32> = std::collections::HashMap::new();
    let mut queue = std::collections::VecDeque::from([a]);
    prev.insert(a, a);
    while let Some(v) = queue.pop_front() {
        if v == b {
            let mut path = vec![b];
            let mut c = b;
            while c != a {
                c = prev[&c];
                path.push(c);
            }
            path.reverse();
            return Some(path);
        }
        let (s, e) = (
            x.edge_start[v as usize] as usize,
            x.edge_start[v as usize + 1] as usize,
        );
        for &to in &x.edges[s..e] {
            if comp.contains(&to) && !prev.contains_key(&to) {
                prev.insert(to, v);
                queue.push_back(to);
            }
        }
    }
    None
}

/// For each of `needs`, the first internal edge of component `comp` (states in order, each
/// state's edges in order) whose label it accepts, as (from, to, label); `None` if one has
/// none. One pass, stopping once every need is met.
fn internal_edge_of_each(
    x: &Explorer,
    comp: &[u32],
    set: &std::collections::HashSet<u32>,
    needs: &[Box<dyn Fn(EdgeLabel) -> bool>],
) -> Option<Vec<(u32, u32, EdgeLabel)>> {
    let mut chosen: Vec<Option<(u32, u32, EdgeLabel)>> = vec![None; needs.len()];
    for &v in comp {
        let (a, b) = (x.edge_start[v as usize], x.edge_start[v as usize + 1]);
        for k in a as usize..b as usize {
            let (to, label) = (x.edges[k], x.edge_labels.get(k));
            if !set.contains(&to) {
                continue;
            }
            for (slot, need) in chosen.iter_mut().zip(needs) {
                if slot.is_none() && need(label) {
                    *slot = Some((v, to, label));
                }
            }
        }
        if chosen.iter().all(Option::is_some) {
            break;
        }
    }
    chosen.into_iter().collect()
}

/// The first fair cycle outside the goal, if there is one; components made only of quiescent
/// states are the terminal-state check's business, not a livelock.
pub(crate) fn fair_livelock(x: &Explorer) -> Option<Livelock> {
    let robots = x.scn.robots();
    for comp in components(x) {
        if comp.iter().all(|&v| x.terminal[v as usize]) {
            continue;
        }
        // The adversary owes a Byzantine robot nothing: fairness is asked of the others.
        let needs = required(x, robots, x.state(comp[0]).crashed | x.byzantine);
        let set: std::collections::HashSet<u32> = comp.iter().copied().collect();
        // No robot owes anything (all crashed or Byzantine): not a livelock of the algorithm.
        let Some(chosen) = internal_edge_of_each(x, &comp, &set, &needs) else {
            continue;
        };
        if chosen.is_empty() {
            continue;
        }
        let entry = *comp.iter().min()?;
        let mut walk = Vec::new();
        let mut at = entry;
        for (u, v, label) in chosen {
            walk.extend(as_edges(&path_within(x, &set, at, u)?));
            walk.push((u, v, Some(label)));
            at = v;
        }
        walk.extend(as_edges(&path_within(x, &set, at, entry)?));
        return Some(Livelock { entry, walk });
    }
    None
}
