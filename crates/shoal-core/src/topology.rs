//! The directed communication graph (Section 2.1, docs/paper.md §2).
//!
//! a_ij > 0 when follower i receives from node j. The Laplacian has l_ij = −a_ij (i ≠ j) and
//! l_ii = Σ_j a_ij, leaders included in a follower's degree; leaders receive from nobody, so
//! L = [[0, 0], [L1, L2]] with L1 ∈ R^{N×M}, L2 ∈ R^{N×N}. The desired positions are
//! η_dF = (W ⊗ I5) φ_L with W = −L2⁻¹ L1 (Lemma 1).
//!
//! Lemma 1 as printed claims L2 is symmetric positive definite, which is false on a directed
//! graph. What holds under Assumption 1 (every follower has a directed path from some leader) is
//! that L2 is a nonsingular M-matrix, W ≥ 0 entrywise and every row of W sums to 1. This module
//! checks Assumption 1 structurally and the properties of W numerically.

use nalgebra::DMatrix;

/// A node of the graph: followers are numbered 0..N, leaders 0..M.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Node {
    /// The i-th follower.
    Follower(usize),
    /// The j-th virtual leader.
    Leader(usize),
}

/// An edge into a follower: it receives from `from` with weight a > 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InEdge {
    /// The sender.
    pub from: Node,
    /// The weight a_kj > 0 (1 in the paper).
    pub weight: f64,
}

/// Errors in a graph. Names are those given to [`Topology::new`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TopologyError {
    /// Assumption 1 fails: these followers have no directed path from any leader.
    #[error("Assumption 1 fails: no directed path from any leader reaches {}", .followers.join(", "))]
    Unreachable {
        /// The unreachable followers' names.
        followers: Vec<String>,
    },
    /// An edge from a follower to itself.
    #[error("self-loop on {name}: a follower cannot receive from itself")]
    SelfLoop {
        /// The follower.
        name: String,
    },
    /// The same edge given twice.
    #[error("duplicate edge {to} <- {from}")]
    DuplicateEdge {
        /// Receiver.
        to: String,
        /// Sender.
        from: String,
    },
    /// A weight that is not a positive finite number.
    #[error("edge {to} <- {from} has weight {weight}; weights must be positive and finite")]
    BadWeight {
        /// Receiver.
        to: String,
        /// Sender.
        from: String,
        /// The weight.
        weight: f64,
    },
    /// An index out of range.
    #[error("edge into follower #{to} names node {from:?}, which does not exist")]
    NoSuchNode {
        /// Receiving follower index.
        to: usize,
        /// The missing node.
        from: Node,
    },
    /// The graph has no leader or no follower.
    #[error("a containment graph needs at least one leader and one follower (got {followers} followers, {leaders} leaders)")]
    Empty {
        /// Number of followers.
        followers: usize,
        /// Number of leaders.
        leaders: usize,
    },
    /// W failed its numerical check (should be impossible once Assumption 1 holds).
    #[error("W = −L2⁻¹L1 failed its check at row {row} ({name}): {what}")]
    BadWeights {
        /// Row index.
        row: usize,
        /// Follower name.
        name: String,
        /// What was wrong.
        what: String,
    },
}

/// A directed graph of N followers and M leaders, stored as in-edge lists (the only thing a
/// follower's controller needs to know about it).
#[derive(Debug, Clone, PartialEq)]
pub struct Topology {
    follower_names: Vec<String>,
    leader_names: Vec<String>,
    in_edges: Vec<Vec<InEdge>>,
}

/// The checks of one edge into follower `k` given the edges it already has: no self-loop, no
/// duplicate, a positive finite weight. `name` names a node. [`Topology::structural`] runs it on
/// every edge; a scenario reader runs it as it reads each edge, to name the line.
pub fn check_in_edge(
    k: usize,
    edge: &InEdge,
    earlier: &[InEdge],
    name: impl Fn(Node) -> String,
) -> Result<(), TopologyError> {
    if edge.from == Node::Follower(k) {
        return Err(TopologyError::SelfLoop {
            name: name(edge.from),
        });
    }
    if !(edge.weight.is_finite() && edge.weight > 0.0) {
        return Err(TopologyError::BadWeight {
            to: name(Node::Follower(k)),
            from: name(edge.from),
            weight: edge.weight,
        });
    }
    if earlier.iter().any(|p| p.from == edge.from) {
        return Err(TopologyError::DuplicateEdge {
            to: name(Node::Follower(k)),
            from: name(edge.from),
        });
    }
    Ok(())
}

impl Topology {
    /// Builds and validates a graph. `in_edges[k]` lists what follower k receives from.
    /// Checks: no self-loop, no duplicate edge, positive weights, and Assumption 1.
    pub fn new(
        follower_names: Vec<String>,
        leader_names: Vec<String>,
        in_edges: Vec<Vec<InEdge>>,
    ) -> Result<Self, TopologyError> {
        let topo = Self::structural(follower_names, leader_names, in_edges)?;
        let unreachable = topo.unreachable_followers();
        if !unreachable.is_empty() {
            return Err(TopologyError::Unreachable {
                followers: unreachable
                    .into_iter()
                    .map(|k| topo.follower_names[k].clone())
                    .collect(),
            });
        }
        Ok(topo)
    }

    /// [`Self::new`] without Assumption 1: the structural checks alone (nodes exist, no
    /// self-loop, no duplicate edge, positive finite weights). One phase of a switching graph
    /// need not give every follower a path from a leader; only the union over time must.
    /// [`Self::containment_weights`] needs Assumption 1 and fails without it.
    pub fn structural(
        follower_names: Vec<String>,
        leader_names: Vec<String>,
        in_edges: Vec<Vec<InEdge>>,
    ) -> Result<Self, TopologyError> {
        let (n, m) = (follower_names.len(), leader_names.len());
        if n == 0 || m == 0 || in_edges.len() != n {
            return Err(TopologyError::Empty {
                followers: n,
                leaders: m,
            });
        }
        let topo = Topology {
            follower_names,
            leader_names,
            in_edges,
        };
        for (k, edges) in topo.in_edges.iter().enumerate() {
            for (idx, e) in edges.iter().enumerate() {
                match e.from {
                    Node::Follower(i) if i >= n => {
                        return Err(TopologyError::NoSuchNode {
                            to: k,
                            from: e.from,
                        })
                    }
                    Node::Leader(j) if j >= m => {
                        return Err(TopologyError::NoSuchNode {
                            to: k,
                            from: e.from,
                        })
                    }
                    _ => {}
                }
                check_in_edge(k, e, &edges[..idx], |node| topo.name(node).to_string())?;
            }
        }
        Ok(topo)
    }

    /// Number of followers N.
    pub fn followers(&self) -> usize {
        self.follower_names.len()
    }

    /// Number of leaders M.
    pub fn leaders(&self) -> usize {
        self.leader_names.len()
    }

    /// Follower names, in index order.
    pub fn follower_names(&self) -> &[String] {
        &self.follower_names
    }

    /// Leader names, in index order.
    pub fn leader_names(&self) -> &[String] {
        &self.leader_names
    }

    /// A node's name.
    pub fn name(&self, node: Node) -> &str {
        match node {
            Node::Follower(i) => &self.follower_names[i],
            Node::Leader(j) => &self.leader_names[j],
        }
    }

    /// What follower k receives from.
    pub fn in_edges(&self, k: usize) -> &[InEdge] {
        &self.in_edges[k]
    }

    /// Number of edges.
    pub fn edge_count(&self) -> usize {
        self.in_edges.iter().map(Vec::len).sum()
    }

    /// Followers with no directed path from any leader (Assumption 1), by index, ascending.
    /// Linear in nodes + edges: a breadth-first search along edges sender → receiver.
    pub fn unreachable_followers(&self) -> Vec<usize> {
        let n = self.followers();
        // out-lists among followers, built once
        let mut out: Vec<Vec<usize>> = vec![Vec::new(); n];
        let mut reached = vec![false; n];
        let mut queue = std::collections::VecDeque::new();
        for (k, edges) in self.in_edges.iter().enumerate() {
            for e in edges {
                match e.from {
                    Node::Follower(i) if i < n => out[i].push(k),
                    Node::Leader(_) if !reached[k] => {
                        reached[k] = true;
                        queue.push_back(k);
                    }
                    _ => {}
                }
            }
        }
        while let Some(i) = queue.pop_front() {
            for &k in &out[i] {
                if !reached[k] {
                    reached[k] = true;
                    queue.push_back(k);
                }
            }
        }
        (0..n).filter(|&k| !reached[k]).collect()
    }

    /// The Laplacian blocks (L1, L2) of Section 2.1, dense. For diagnostics and small fleets.
    pub fn laplacian_blocks(&self) -> (DMatrix<f64>, DMatrix<f64>) {
        let (n, m) = (self.followers(), self.leaders());
        let mut l1 = DMatrix::zeros(n, m);
        let mut l2 = DMatrix::zeros(n, n);
        for (k, edges) in self.in_edges.iter().enumerate() {
            for e in edges {
                l2[(k, k)] += e.weight;
                match e.from {
                    Node::Follower(i) => l2[(k, i)] -= e.weight,
                    Node::Leader(j) => l1[(k, j)] -= e.weight,
                }
            }
        }
        (l1, l2)
    }

    /// W = −L2⁻¹ L1 (Lemma 1), computed without any N×N matrix and checked: W ≥ 0 entrywise,
    /// unit row sums (to 1e-9) and residual ‖L2 W + L1‖∞ ≤ 1e-9.
    ///
    /// Row k of L2 W = −L1 reads d_k W_k = Σ_leaders a_kj e_j + Σ_followers a_ki W_i with d_k the
    /// in-degree. L2 is a nonsingular M-matrix under Assumption 1, so Gauss–Seidel sweeps over
    /// these rows converge (Varga, *Matrix Iterative Analysis*, Thm. 3.10). Rows are swept in
    /// breadth-first order from the leaders, which makes an acyclic graph converge in one sweep.
    /// Cost: O((N + E)·M) per sweep, memory O(N·M).
    pub fn containment_weights(&self) -> Result<DMatrix<f64>, TopologyError> {
        let (n, m) = (self.followers(), self.leaders());
        let fail = |row: usize, what: String| TopologyError::BadWeights {
            row,
            name: self.follower_names[row].clone(),
            what,
        };
        let order = self.bfs_order();
        let degree: Vec<f64> = self
            .in_edges
            .iter()
            .map(|e| e.iter().map(|x| x.weight).sum())
            .collect();
        let mut w = vec![0.0f64; n * m];
        let mut row = vec![0.0f64; m];
        const MAX_SWEEPS: usize = 100_000;
        let mut converged = false;
        for _sweep in 0..MAX_SWEEPS {
            let mut change: f64 = 0.0;
            for &k in &order {
                row.iter_mut().for_each(|r| *r = 0.0);
                for e in &self.in_edges[k] {
                    match e.from {
                        Node::Leader(j) => row[j] += e.weight,
                        Node::Follower(i) => {
                            for j in 0..m {
                                row[j] += e.weight * w[i * m + j];
                            }
                        }
                    }
                }
                for j in 0..m {
                    let v = row[j] / degree[k];
                    change = change.max((v - w[k * m + j]).abs());
                    w[k * m + j] = v;
                }
            }
            if change <= 1e-15 {
                converged = true;
                break;
            }
        }
        if !converged {
            return Err(fail(
                0,
                format!("Gauss–Seidel did not converge in {MAX_SWEEPS} sweeps"),
            ));
        }
        for k in 0..n {
            let r = &w[k * m..(k + 1) * m];
            let min = r.iter().copied().fold(f64::INFINITY, f64::min);
            let sum: f64 = r.iter().sum();
            if min.is_nan() || min < -1e-12 {
                return Err(fail(k, format!("negative entry {min:e}")));
            }
            if sum.is_nan() || (sum - 1.0).abs() > 1e-9 {
                return Err(fail(k, format!("row sum {sum} ≠ 1")));
            }
            // residual of row k of L2 W + L1 = 0
            for j in 0..m {
                let mut res = degree[k] * r[j];
                for e in &self.in_edges[k] {
                    res -= e.weight
                        * match e.from {
                            Node::Leader(l) => f64::from(u8::from(l == j)),
                            Node::Follower(i) => w[i * m + j],
                        };
                }
                if res.abs() > 1e-9 * degree[k] {
                    return Err(fail(k, format!("residual {res:e} in column {j}")));
                }
            }
        }
        Ok(DMatrix::from_row_slice(n, m, &w))
    }

    /// Followers in breadth-first order from the leaders (unreachable ones last).
    fn bfs_order(&self) -> Vec<usize> {
        let n = self.followers();
        let mut out: Vec<Vec<usize>> = vec![Vec::new(); n];
        let mut seen = vec![false; n];
        let mut order = Vec::with_capacity(n);
        for (k, edges) in self.in_edges.iter().enumerate() {
            for e in edges {
                match e.from {
                    Node::Follower(i) => out[i].push(k),
                    Node::Leader(_) if !seen[k] => {
                        seen[k] = true;
                        order.push(k);
                    }
                    _ => {}
                }
            }
        }
        let mut head = 0;
        while head < order.len() {
            let i = order[head];
            head += 1;
            for &k in &out[i] {
                if !seen[k] {
                    seen[k] = true;
                    order.push(k);
                }
            }
        }
        order.extend((0..n).filter(|&k| !seen[k]));
        order
    }

    /// The Fig. 3 graph of the paper (docs/paper.md §2): F1 ← {F2, L6}, F2 ← {F3, L6, L9},
    /// F3 ← {L6, L7, L8, L9}, F4 ← {F3, L8}, F5 ← {F4, L9}, unit weights.
    pub fn paper_fig3() -> Self {
        use Node::{Follower as F, Leader as L};
        let e = |from| InEdge { from, weight: 1.0 };
        let followers = (1..=5).map(|i| format!("F{i}")).collect();
        let leaders = (6..=9).map(|i| format!("L{i}")).collect();
        let edges = vec![
            vec![e(F(1)), e(L(0))],
            vec![e(F(2)), e(L(0)), e(L(3))],
            vec![e(L(0)), e(L(1)), e(L(2)), e(L(3))],
            vec![e(F(2)), e(L(2))],
            vec![e(F(3)), e(L(3))],
        ];
        match Topology::new(followers, leaders, edges) {
            Ok(t) => t,
            // constant data, checked by the tests below
            Err(e) => unreachable!("the Fig. 3 graph is invalid: {e}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(p: &str, n: usize) -> Vec<String> {
        (1..=n).map(|i| format!("{p}{i}")).collect()
    }

    #[test]
    fn fig3_weights_equal_the_papers() {
        let w = Topology::paper_fig3().containment_weights().unwrap();
        let expected = [
            [34.0, 2.0, 2.0, 10.0],
            [20.0, 4.0, 4.0, 20.0],
            [12.0, 12.0, 12.0, 12.0],
            [6.0, 6.0, 30.0, 6.0],
            [3.0, 3.0, 15.0, 27.0],
        ];
        for k in 0..5 {
            for j in 0..4 {
                let err = (w[(k, j)] - expected[k][j] / 48.0).abs();
                assert!(
                    err < 1e-12,
                    "W[{k},{j}] = {} vs {}/48",
                    w[(k, j)],
                    expected[k][j]
                );
            }
        }
    }

    #[test]
    fn sparse_weights_equal_the_dense_solve() {
        // a pseudo-random graph with cycles: the Gauss–Seidel W equals −L2⁻¹L1 by dense LU
        let n = 60;
        let mut x = 12345u64;
        let mut rnd = |k: u64| {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 33) % k
        };
        let mut edges: Vec<Vec<InEdge>> = vec![Vec::new(); n];
        for (k, e) in edges.iter_mut().enumerate() {
            if k % 7 == 0 {
                e.push(InEdge {
                    from: Node::Leader((k / 7) % 3),
                    weight: 1.0,
                });
            }
            while e.len() < 3 {
                let i = rnd(n as u64) as usize;
                if i != k && !e.iter().any(|p| p.from == Node::Follower(i)) {
                    e.push(InEdge {
                        from: Node::Follower(i),
                        weight: 0.5 + rnd(4) as f64,
                    });
                }
            }
        }
        let t = Topology::new(names("F", n), names("L", 3), edges).unwrap();
        let w = t.containment_weights().unwrap();
        let (l1, l2) = t.laplacian_blocks();
        let dense = l2.lu().solve(&(-l1)).unwrap();
        assert!((w - dense).abs().max() < 1e-12);
    }

    #[test]
    fn fig3_l2_is_not_symmetric() {
        // docs/paper.md §2: Lemma 1's symmetry claim is false on the paper's own directed graph.
        let (_, l2) = Topology::paper_fig3().laplacian_blocks();
        assert!((l2.clone() - l2.transpose()).abs().max() > 0.5);
    }

    #[test]
    fn unreachable_follower_is_named() {
        // F3 and F4 listen only to each other: a cycle with no leader upstream.
        let e = |from| InEdge { from, weight: 1.0 };
        let err = Topology::new(
            names("F", 4),
            names("L", 2),
            vec![
                vec![e(Node::Leader(0))],
                vec![e(Node::Follower(0)), e(Node::Leader(1))],
                vec![e(Node::Follower(3))],
                vec![e(Node::Follower(2))],
            ],
        )
        .unwrap_err();
        assert_eq!(
            err,
            TopologyError::Unreachable {
                followers: vec!["F3".into(), "F4".into()]
            }
        );
        assert!(err.to_string().contains("F3, F4"));
    }

    #[test]
    fn fig3_names_edges_and_counts() {
        let t = Topology::paper_fig3();
        assert_eq!(t.follower_names(), names("F", 5).as_slice());
        let leaders: Vec<String> = (6..=9).map(|i| format!("L{i}")).collect();
        assert_eq!(t.leader_names(), leaders.as_slice());
        assert_eq!(
            (t.name(Node::Follower(2)), t.name(Node::Leader(1))),
            ("F3", "L7")
        );
        assert_eq!(t.edge_count(), 13);
        let f3: Vec<Node> = t.in_edges(2).iter().map(|e| e.from).collect();
        let all_leaders: Vec<Node> = (0..4).map(Node::Leader).collect();
        assert_eq!(f3, all_leaders);
        assert_eq!(t.in_edges(4)[0].from, Node::Follower(3));
    }

    /// Gauss–Seidel sweeps the followers outward from the leaders (each row then reads rows
    /// already updated in the same sweep), the unreachable ones last: here only F3 hears a
    /// leader, F1 ← F3, F2 ← F1 and F5 ← F2, F4 hears nobody.
    #[test]
    fn followers_are_swept_breadth_first_from_the_leaders() {
        let e = |from| InEdge { from, weight: 1.0 };
        let t = Topology::structural(
            names("F", 5),
            names("L", 1),
            vec![
                vec![e(Node::Follower(2))],
                vec![e(Node::Follower(0))],
                vec![e(Node::Leader(0))],
                vec![],
                vec![e(Node::Follower(1))],
            ],
        )
        .unwrap();
        assert_eq!(t.bfs_order(), vec![2, 0, 1, 4, 3]);
        assert_eq!(t.unreachable_followers(), vec![3]);
    }

    #[test]
    fn structural_errors_name_the_culprit() {
        let e = |from| InEdge { from, weight: 1.0 };
        let self_loop = Topology::new(
            names("F", 1),
            names("L", 1),
            vec![vec![e(Node::Leader(0)), e(Node::Follower(0))]],
        );
        assert!(matches!(self_loop, Err(TopologyError::SelfLoop { name }) if name == "F1"));
        let dup = Topology::new(
            names("F", 1),
            names("L", 1),
            vec![vec![e(Node::Leader(0)), e(Node::Leader(0))]],
        );
        assert!(matches!(dup, Err(TopologyError::DuplicateEdge { .. })));
        let bad_w = Topology::new(
            names("F", 1),
            names("L", 1),
            vec![vec![InEdge {
                from: Node::Leader(0),
                weight: f64::NAN,
            }]],
        );
        assert!(matches!(bad_w, Err(TopologyError::BadWeight { .. })));
        for weight in [0.0, -1.0, f64::INFINITY] {
            let bad = Topology::new(
                names("F", 1),
                names("L", 1),
                vec![vec![InEdge {
                    from: Node::Leader(0),
                    weight,
                }]],
            );
            assert!(
                matches!(bad, Err(TopologyError::BadWeight { weight: w, .. }) if w == weight),
                "weight {weight}"
            );
        }
        // nodes that do not exist, and graphs without followers or leaders
        for from in [Node::Follower(1), Node::Leader(1)] {
            let missing = Topology::new(names("F", 1), names("L", 1), vec![vec![e(from)]]);
            assert_eq!(
                missing.unwrap_err(),
                TopologyError::NoSuchNode { to: 0, from }
            );
        }
        for (f, l, rows) in [(0, 1, 0), (1, 0, 1), (2, 1, 1)] {
            let empty = Topology::new(names("F", f), names("L", l), vec![vec![]; rows]);
            assert!(
                matches!(empty, Err(TopologyError::Empty { .. })),
                "{f} followers, {l} leaders, {rows} rows: {empty:?}"
            );
        }
    }

    #[test]
    fn weights_on_a_cyclic_weighted_graph_match_the_hand_solution() {
        // A ring of followers with one leader feeding F1 and another feeding F3.
        let n = 6;
        let mut edges: Vec<Vec<InEdge>> = (0..n)
            .map(|k| {
                vec![InEdge {
                    from: Node::Follower((k + n - 1) % n),
                    weight: 0.5 + k as f64,
                }]
            })
            .collect();
        edges[0].push(InEdge {
            from: Node::Leader(0),
            weight: 2.0,
        });
        edges[2].push(InEdge {
            from: Node::Leader(1),
            weight: 0.3,
        });
        let w = Topology::new(names("F", n), names("L", 2), edges)
            .unwrap()
            .containment_weights()
            .unwrap();
        // By hand, with p_k the share of L0 in row k: F1 hears only F0 and F3…F5 only their
        // predecessor, so W1 = W0 and W5 = W4 = W3 = W2; F0 (degree 0.5 + 2) gives
        // p0 = (0.5 p2 + 2)/2.5, F2 (degree 2.5 + 0.3) gives p2 = 2.5 p0/2.8; so p0 = 22.4/23
        // and p2 = 20/23.
        let (p0, p2) = (22.4 / 23.0, 20.0 / 23.0);
        for (k, p) in [p0, p0, p2, p2, p2, p2].into_iter().enumerate() {
            assert!((w[(k, 0)] - p).abs() < 1e-12, "W[{k},0] = {}", w[(k, 0)]);
            assert!(
                (w[(k, 1)] - (1.0 - p)).abs() < 1e-12,
                "W[{k},1] = {}",
                w[(k, 1)]
            );
        }
    }
}
