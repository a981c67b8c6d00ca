//! Small port-labelled graphs as a space: the graph file's form and its checks, the interned
//! graphs every `Space::Graph` names, their distances and port-preserving automorphisms, and
//! the rooted neighbourhood ("ball") a robot sees. No robots, no I/O but what serde hands in.
//!
//! A graph is undirected and connected; node v's neighbours are listed in port order, so the
//! edge {v, w} has a port at v (w's index in v's list) and one at w. Robots are anonymous and see
//! no node names: what tells one node from another is the port structure alone. The space's
//! symmetries are the automorphisms that keep every port number (a robot cannot tell a
//! configuration from its image under one). Each is fixed by the image of one node (follow the
//! ports outward from it), so they are found in O(n · (n + m)).

use serde::{Deserialize, Serialize};
use std::collections::{HashMap, VecDeque};
use std::sync::{Arc, OnceLock, RwLock};

/// The most nodes a graph space may have: distances are kept for every pair (2 bytes each) and
/// the automorphism search costs n · (n + m) steps, a few milliseconds at this size.
pub const MAX_GRAPH_NODES: usize = 1024;
/// The most distinct graphs one process interns (a bound on what a long-lived process keeps).
pub const MAX_INTERNED_GRAPHS: usize = 4096;
/// The most neighbours one node may have (a port move fits the explorer's 6-bit phase code).
pub const MAX_PORTS: usize = 32;

/// A graph as its file (or a scenario's inline table) writes it: `[[node]]` entries in order,
/// each with its `name` and its `neighbours` by name in port order.
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraphFile {
    pub node: Vec<GraphNode>,
}

#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraphNode {
    pub name: String,
    pub neighbours: Vec<String>,
}

/// A checked graph: names, ports, all distances and the port-preserving automorphisms.
#[derive(Debug)]
pub struct Graph {
    file: GraphFile,
    /// `ports[v][k]`: the neighbour at port k of node v.
    ports: Vec<Vec<u32>>,
    /// `back[v][k]`: the port at `ports[v][k]` that leads back to v.
    back: Vec<Vec<u8>>,
    /// Row-major n × n hop distances.
    distances: Vec<u16>,
    /// Each automorphism as the image of every node (the identity first).
    automorphisms: Vec<Vec<u32>>,
    diameter: u32,
}

impl Graph {
    /// Checks a graph file: at least one node, unique non-empty names, every neighbour named,
    /// no loops or repeated neighbours, every edge listed at both ends, connected, and within
    /// `MAX_GRAPH_NODES` and `MAX_PORTS`. The message names the node at fault.
    pub fn check(file: GraphFile) -> Result<Graph, String> {
        let n = file.node.len();
        if n == 0 {
            return Err("a graph needs at least one node".into());
        }
        if n > MAX_GRAPH_NODES {
            return Err(format!(
                "a graph of {n} nodes is too large for the automorphism search (at most {MAX_GRAPH_NODES})"
            ));
        }
        let mut index = HashMap::new();
        for (v, node) in file.node.iter().enumerate() {
            if node.name.is_empty() {
                return Err(format!("node {v} has an empty name"));
            }
            if index.insert(node.name.as_str(), v as u32).is_some() {
                return Err(format!("node {:?} is named twice", node.name));
            }
        }
        let mut ports = Vec::with_capacity(n);
        for node in &file.node {
            if node.neighbours.len() > MAX_PORTS {
                return Err(format!(
                    "node {:?} has {} neighbours (at most {MAX_PORTS})",
                    node.name,
                    node.neighbours.len()
                ));
            }
            let mut list = Vec::with_capacity(node.neighbours.len());
            for w in &node.neighbours {
                let Some(&wi) = index.get(w.as_str()) else {
                    return Err(format!(
                        "node {:?} names a missing node {w:?} as a neighbour",
                        node.name
                    ));
                };
                if *w == node.name {
                    return Err(format!("node {:?} is its own neighbour", node.name));
                }
                if list.contains(&wi) {
                    return Err(format!("node {:?} lists {w:?} twice", node.name));
                }
                list.push(wi);
            }
            ports.push(list);
        }
        let mut back = Vec::with_capacity(n);
        for (v, list) in ports.iter().enumerate() {
            let mut row = Vec::with_capacity(list.len());
            for &w in list {
                let Some(k) = ports[w as usize].iter().position(|&u| u as usize == v) else {
                    return Err(format!(
                        "node {:?} lists {:?}, which does not list it back",
                        file.node[v].name, file.node[w as usize].name
                    ));
                };
                row.push(k as u8);
            }
            back.push(row);
        }
        let distances = all_distances(&ports);
        if let Some(v) = (0..n).find(|&v| distances[v] == u16::MAX) {
            return Err(format!(
                "the graph is not connected: node {:?} cannot be reached from {:?}",
                file.node[v].name, file.node[0].name
            ));
        }
        let diameter = distances.iter().copied().max().unwrap_or(0) as u32;
        let mut graph = Graph {
            file,
            ports,
            back,
            distances,
            automorphisms: Vec::new(),
            diameter,
        };
        graph.automorphisms = graph.find_automorphisms();
        Ok(graph)
    }

    pub fn nodes(&self) -> usize {
        self.ports.len()
    }

    pub fn name(&self, v: u32) -> &str {
        &self.file.node[v as usize].name
    }

    /// The node named `name`.
    pub fn node_named(&self, name: &str) -> Option<u32> {
        self.file
            .node
            .iter()
            .position(|n| n.name == name)
            .map(|v| v as u32)
    }

    pub fn degree(&self, v: u32) -> usize {
        self.ports[v as usize].len()
    }

    /// The neighbour at port `k` of node `v`.
    pub fn neighbour(&self, v: u32, k: u8) -> Option<u32> {
        self.ports.get(v as usize)?.get(k as usize).copied()
    }

    /// The port of edge (v, port k) at its other end.
    pub fn back_port(&self, v: u32, k: u8) -> Option<u8> {
        self.back.get(v as usize)?.get(k as usize).copied()
    }

    pub fn distance(&self, a: u32, b: u32) -> u32 {
        let n = self.nodes();
        u32::from(self.distances[a as usize * n + b as usize])
    }

    pub fn diameter(&self) -> u32 {
        self.diameter
    }

    pub fn automorphisms(&self) -> &[Vec<u32>] {
        &self.automorphisms
    }

    /// The edges, each once (v < w), for drawing.
    pub fn edges(&self) -> Vec<(u32, u32)> {
        let mut edges = Vec::new();
        for (v, list) in self.ports.iter().enumerate() {
            for &w in list {
                if (v as u32) < w {
                    edges.push((v as u32, w));
                }
            }
        }
        edges
    }

    pub fn file(&self) -> &GraphFile {
        &self.file
    }

    /// The port-preserving automorphisms: for each candidate image u of node 0, follow the
    /// ports outward from (0 ↦ u); the map is an automorphism if it is consistent and onto.
    fn find_automorphisms(&self) -> Vec<Vec<u32>> {
        let n = self.nodes();
        let mut found = Vec::new();
        'candidates: for u in 0..n as u32 {
            let mut image = vec![u32::MAX; n];
            let mut used = vec![false; n];
            image[0] = u;
            used[u as usize] = true;
            let mut queue = VecDeque::from([0u32]);
            while let Some(v) = queue.pop_front() {
                let fv = image[v as usize];
                if self.degree(v) != self.degree(fv) {
                    continue 'candidates;
                }
                for (k, &w) in self.ports[v as usize].iter().enumerate() {
                    let fw = self.ports[fv as usize][k];
                    if self.back[v as usize][k] != self.back[fv as usize][k] {
                        continue 'candidates;
                    }
                    match image[w as usize] {
                        u32::MAX if !used[fw as usize] => {
                            image[w as usize] = fw;
                            used[fw as usize] = true;
                            queue.push_back(w);
                        }
                        mapped if mapped == fw => {}
                        _ => continue 'candidates,
                    }
                }
            }
            found.push(image);
        }
        // Node 0's own image comes first: the identity.
        debug_assert!(found
            .first()
            .is_some_and(|g| g.iter().enumerate().all(|(v, &w)| v as u32 == w)));
        found
    }

    /// The rooted neighbourhood of `root` within `radius` hops (all of the graph for `None`):
    /// see `rooted_view`.
    pub fn ball(&self, root: u32, radius: Option<u32>) -> Ball {
        rooted_view(&self.ports, root, radius)
    }
}

/// The rooted neighbourhood of `root` in the graph whose node v has neighbours `ports[v]` (in
/// port order), within `radius` hops (all for `None`): its nodes in the order a breadth-first
/// walk over ports meets them (the root first), each with its distance and its neighbours by
/// port as ball indices (`None` past the radius). Two roots have the same ball exactly when a
/// port-preserving automorphism maps one onto the other (within the radius): a robot standing
/// at either sees the same, and the ball is the rooted graph's canonical form.
pub fn rooted_view(ports: &[Vec<u32>], root: u32, radius: Option<u32>) -> Ball {
    let mut index: HashMap<u32, u32> = HashMap::from([(root, 0)]);
    let mut order = vec![root];
    let mut depth = vec![0u32];
    let mut i = 0;
    while i < order.len() {
        let (v, d) = (order[i], depth[i]);
        if radius.is_none_or(|r| d < r) {
            for &w in &ports[v as usize] {
                if let std::collections::hash_map::Entry::Vacant(e) = index.entry(w) {
                    e.insert(order.len() as u32);
                    order.push(w);
                    depth.push(d + 1);
                }
            }
        }
        i += 1;
    }
    let nodes = order
        .iter()
        .zip(&depth)
        .map(|(&v, &d)| BallNode {
            distance: d,
            neighbours: ports[v as usize]
                .iter()
                .map(|w| index.get(w).copied())
                .collect(),
        })
        .collect();
    Ball { nodes, order }
}

/// Hop distances from `from` to every node of the graph `ports` (`u32::MAX` where unreached).
pub fn distances_from(ports: &[Vec<u32>], from: u32) -> Vec<u32> {
    let mut d = vec![u32::MAX; ports.len()];
    let mut queue = VecDeque::from([from]);
    d[from as usize] = 0;
    while let Some(v) = queue.pop_front() {
        for &w in &ports[v as usize] {
            if d[w as usize] == u32::MAX {
                d[w as usize] = d[v as usize] + 1;
                queue.push_back(w);
            }
        }
    }
    d
}

/// What a robot sees of a graph around itself, without names: node i of the ball is the i-th
/// a breadth-first walk over ports meets (0 is the robot's own).
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Ball {
    pub nodes: Vec<BallNode>,
    /// The graph node behind each ball index (for the world's side, never shown to a robot).
    order: Vec<u32>,
}

#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct BallNode {
    /// Hops from the robot.
    pub distance: u32,
    /// The ball index of the neighbour at each port; `None` past the visibility.
    pub neighbours: Vec<Option<u32>>,
}

impl Ball {
    /// The whole graph as the robot sees it, its nodes named by ball index (`ports[i]`: ball
    /// node i's neighbours in port order), if the ball holds all of it (no port leads past it).
    pub fn whole_graph(&self) -> Option<Vec<Vec<u32>>> {
        self.nodes
            .iter()
            .map(|n| n.neighbours.iter().copied().collect::<Option<Vec<u32>>>())
            .collect()
    }

    /// The ball index of graph node `v`, if the robot sees it.
    pub fn index_of(&self, v: u32) -> Option<u32> {
        self.order.iter().position(|&w| w == v).map(|i| i as u32)
    }

    /// The degree of ball node i.
    pub fn degree(&self, i: u32) -> usize {
        self.nodes.get(i as usize).map_or(0, |n| n.neighbours.len())
    }
}

fn all_distances(ports: &[Vec<u32>]) -> Vec<u16> {
    (0..ports.len() as u32)
        .flat_map(|from| distances_from(ports, from))
        .map(|d| u16::try_from(d).unwrap_or(u16::MAX))
        .collect()
}

/// Every graph a space has named in this process, each once: `Space` stays a small `Copy`
/// value that names its graph by index.
fn interned() -> &'static RwLock<Vec<Arc<Graph>>> {
    static GRAPHS: OnceLock<RwLock<Vec<Arc<Graph>>>> = OnceLock::new();
    GRAPHS.get_or_init(|| RwLock::new(Vec::new()))
}

/// A graph space's graph, by its index among the interned ones.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct GraphId(u32);

impl GraphId {
    /// Checks `file` and interns the graph (the same file gives the same id).
    pub fn intern(file: GraphFile) -> Result<GraphId, String> {
        {
            let graphs = interned().read().unwrap_or_else(|e| e.into_inner());
            if let Some(i) = graphs.iter().position(|g| g.file == file) {
                return Ok(GraphId(i as u32));
            }
        }
        let graph = Graph::check(file)?;
        let mut graphs = interned().write().unwrap_or_else(|e| e.into_inner());
        if let Some(i) = graphs.iter().position(|g| g.file == graph.file) {
            return Ok(GraphId(i as u32));
        }
        if graphs.len() >= MAX_INTERNED_GRAPHS {
            return Err(format!(
                "this process has read {MAX_INTERNED_GRAPHS} different graphs, the most it keeps"
            ));
        }
        graphs.push(Arc::new(graph));
        Ok(GraphId(graphs.len() as u32 - 1))
    }

    /// The graph (ids are only made by `intern`, so it is there).
    pub fn graph(self) -> Arc<Graph> {
        let graphs = interned().read().unwrap_or_else(|e| e.into_inner());
        Arc::clone(&graphs[self.0 as usize])
    }
}

impl Serialize for GraphId {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.graph().file.serialize(s)
    }
}

impl<'de> Deserialize<'de> for GraphId {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<GraphId, D::Error> {
        GraphId::intern(GraphFile::deserialize(d)?).map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    pub(crate) fn file_of(edges: &[(&str, &[&str])]) -> GraphFile {
        GraphFile {
            node: edges
                .iter()
                .map(|(name, ns)| GraphNode {
                    name: name.to_string(),
                    neighbours: ns.iter().map(|s| s.to_string()).collect(),
                })
                .collect(),
        }
    }

    /// A cycle of n nodes whose port 0 goes one way round and port 1 the other.
    fn oriented_cycle(n: usize) -> GraphFile {
        let names: Vec<String> = (0..n).map(|i| format!("v{i}")).collect();
        GraphFile {
            node: (0..n)
                .map(|i| GraphNode {
                    name: names[i].clone(),
                    neighbours: vec![names[(i + 1) % n].clone(), names[(i + n - 1) % n].clone()],
                })
                .collect(),
        }
    }

    #[test]
    fn bad_graphs_are_refused_naming_the_node() {
        let missing = file_of(&[("a", &["b"]), ("b", &["a", "c"])]);
        let e = Graph::check(missing).unwrap_err();
        assert!(e.contains("missing node \"c\""), "{e}");
        let one_way = file_of(&[("a", &["b"]), ("b", &[])]);
        assert!(Graph::check(one_way)
            .unwrap_err()
            .contains("does not list it back"));
        let apart = file_of(&[("a", &["b"]), ("b", &["a"]), ("c", &[])]);
        let e = Graph::check(apart).unwrap_err();
        assert!(e.contains("not connected") && e.contains("\"c\""), "{e}");
        let twice = file_of(&[("a", &[]), ("a", &[])]);
        assert!(Graph::check(twice).unwrap_err().contains("named twice"));
        let big = oriented_cycle(MAX_GRAPH_NODES + 1);
        assert!(Graph::check(big).unwrap_err().contains("too large"));
    }

    #[test]
    fn a_path_has_the_mirror_only_where_the_ports_allow_it() {
        // a - b - c with b's ports a then c: the mirror swaps a and c but maps b's port 0 (to
        // a) onto port 0 (to c) only if it exchanges them, which it cannot: only the identity.
        let path =
            Graph::check(file_of(&[("a", &["b"]), ("b", &["a", "c"]), ("c", &["b"])])).unwrap();
        assert_eq!(path.automorphisms().len(), 1);
        assert_eq!(path.distance(0, 2), 2);
        assert_eq!(path.diameter(), 2);
        // The oriented cycle is symmetric under its n rotations.
        let cycle = Graph::check(oriented_cycle(6)).unwrap();
        assert_eq!(cycle.automorphisms().len(), 6);
        // A star whose leaves all see the centre by port 0: the centre's ports tell the leaves
        // apart, so again only the identity.
        let star = Graph::check(file_of(&[
            ("c", &["x", "y", "z"]),
            ("x", &["c"]),
            ("y", &["c"]),
            ("z", &["c"]),
        ]))
        .unwrap();
        assert_eq!(star.automorphisms().len(), 1);
    }

    #[test]
    fn a_ball_shows_the_ports_within_the_radius() {
        let g = Graph::check(oriented_cycle(6)).unwrap();
        let near = g.ball(0, Some(1));
        assert_eq!(near.nodes.len(), 3);
        assert_eq!(near.nodes[0].neighbours, vec![Some(1), Some(2)]);
        assert_eq!(near.nodes[1].neighbours, vec![None, Some(0)]);
        assert_eq!(near.index_of(5), Some(2));
        assert_eq!(near.index_of(3), None);
        // Every node of the cycle sees the same: the rotations are its automorphisms.
        assert_eq!(g.ball(0, None).nodes, g.ball(3, None).nodes);
    }

    #[test]
    fn a_graph_round_trips_through_its_id() {
        let id = GraphId::intern(oriented_cycle(4)).unwrap();
        let text = serde_json::to_string(&id).unwrap();
        let back: GraphId = serde_json::from_str(&text).unwrap();
        assert_eq!(back, id, "the same graph interns once");
        assert!(
            serde_json::from_str::<GraphId>(r#"{"node":[{"name":"a","neighbours":["b"]}]}"#)
                .is_err()
        );
    }

    fn any_graph() -> impl Strategy<Value = GraphFile> {
        // A random connected graph: a random tree plus a few extra edges, ports shuffled.
        (2usize..9, proptest::collection::vec(any::<u32>(), 24)).prop_map(|(n, r)| {
            let mut adj: Vec<Vec<usize>> = vec![Vec::new(); n];
            for v in 1..n {
                let p = r[v] as usize % v;
                adj[v].push(p);
                adj[p].push(v);
            }
            for k in 0..(r[0] as usize % 4) {
                let (a, b) = (r[10 + 2 * k] as usize % n, r[11 + 2 * k] as usize % n);
                if a != b && !adj[a].contains(&b) {
                    adj[a].push(b);
                    adj[b].push(a);
                }
            }
            for (v, list) in adj.iter_mut().enumerate() {
                let turn = r[(v + 3) % 24] as usize % list.len().max(1);
                list.rotate_left(turn);
            }
            GraphFile {
                node: adj
                    .iter()
                    .enumerate()
                    .map(|(v, ns)| GraphNode {
                        name: format!("n{v}"),
                        neighbours: ns.iter().map(|w| format!("n{w}")).collect(),
                    })
                    .collect(),
            }
        })
    }

    proptest! {
        /// Every automorphism found keeps every edge with its ports, and keeps balls.
        #[test]
        fn automorphisms_keep_ports_and_balls(file in any_graph()) {
            let g = Graph::check(file).unwrap();
            for f in g.automorphisms() {
                for v in 0..g.nodes() as u32 {
                    for k in 0..g.degree(v) as u8 {
                        let w = g.neighbour(v, k).unwrap();
                        prop_assert_eq!(g.neighbour(f[v as usize], k), Some(f[w as usize]));
                    }
                    prop_assert_eq!(&g.ball(v, Some(2)).nodes, &g.ball(f[v as usize], Some(2)).nodes);
                }
            }
        }
    }
}
