//! Property test over random directed graphs: the validator accepts exactly the graphs in which
//! every follower is reachable from a leader (Assumption 1), and then the containment weights
//! W = −L1⁻¹L2 equal an independent dense LU solve built here from the edge list (so a weight
//! misapplied, a dropped edge or a wrong sign in the code under test shows), with W ≥ 0 and unit
//! row sums checked on that independent solution.

use proptest::prelude::*;
use shoal_sim::Scenario;

/// Per follower, its in-neighbours as (is_leader, index, weight).
type Adjacency = Vec<Vec<(bool, usize, f64)>>;

/// (followers, leaders, adjacency).
fn graphs() -> impl Strategy<Value = (usize, usize, Adjacency)> {
    (1usize..9, 1usize..5).prop_flat_map(|(n, m)| {
        let senders = n + m;
        let lists = proptest::collection::vec(
            proptest::collection::vec((any::<bool>(), 0.1f64..3.0), senders),
            n,
        );
        (Just(n), Just(m), lists).prop_map(move |(n, m, lists)| {
            let adj = lists
                .into_iter()
                .enumerate()
                .map(|(k, row)| {
                    row.into_iter()
                        .enumerate()
                        // keep about a third of the possible edges, never a self-loop
                        .filter(|(s, (keep, w))| *keep && *w < 1.1 && *s != k)
                        .map(|(s, (_, w))| {
                            if s < n {
                                (false, s, w)
                            } else {
                                (true, s - n, w)
                            }
                        })
                        .collect()
                })
                .collect();
            (n, m, adj)
        })
    })
}

/// Reachability from any leader by a fixed-point iteration, independent of the code under test.
fn all_reachable(n: usize, adj: &[Vec<(bool, usize, f64)>]) -> bool {
    let mut reached = vec![false; n];
    loop {
        let mut changed = false;
        for k in 0..n {
            if !reached[k]
                && adj[k]
                    .iter()
                    .any(|&(is_leader, i, _)| is_leader || reached[i])
            {
                reached[k] = true;
                changed = true;
            }
        }
        if !changed {
            return reached.iter().all(|&r| r);
        }
    }
}

/// W = −L1⁻¹L2 by nalgebra's dense LU, with L1 (n×n) and L2 (n×m) the blocks of the Laplacian
/// written out from the adjacency: L1[k][k] = in-degree, L1[k][i] = −a_ki, L2[k][j] = −b_kj.
fn weights_by_lu(n: usize, m: usize, adj: &[Vec<(bool, usize, f64)>]) -> nalgebra::DMatrix<f64> {
    let mut l1 = nalgebra::DMatrix::<f64>::zeros(n, n);
    let mut l2 = nalgebra::DMatrix::<f64>::zeros(n, m);
    for (k, row) in adj.iter().enumerate() {
        for &(is_leader, i, w) in row {
            l1[(k, k)] += w;
            if is_leader {
                l2[(k, i)] -= w;
            } else {
                l1[(k, i)] -= w;
            }
        }
    }
    l1.lu()
        .solve(&(-l2))
        .expect("L1 is nonsingular when every follower is reachable")
}

fn scenario(n: usize, m: usize, adj: &[Vec<(bool, usize, f64)>]) -> Scenario {
    let mut s = Scenario::paper();
    s.simulation.horizon = 1.0;
    s.claims = Default::default();
    let leader = s.leaders[0].clone();
    s.leaders = (0..m)
        .map(|j| {
            let mut l = leader.clone();
            l.name = format!("L{j}");
            l
        })
        .collect();
    let follower = s.followers[0].clone();
    s.followers = (0..n)
        .map(|k| {
            let mut f = follower.clone();
            f.name = format!("F{k}");
            f
        })
        .collect();
    s.graph.edges = adj
        .iter()
        .enumerate()
        .filter(|(_, row)| !row.is_empty())
        .map(|(k, row)| {
            let senders: Vec<String> = row
                .iter()
                .map(|&(is_leader, i, w)| format!("{}{i}*{w}", if is_leader { "L" } else { "F" }))
                .collect();
            format!("F{k} <- {}", senders.join(", "))
        })
        .collect();
    s
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn validator_accepts_exactly_the_reachable_graphs((n, m, adj) in graphs()) {
        let s = scenario(n, m, &adj);
        let expected = all_reachable(n, &adj);
        match s.validate() {
            Ok(v) => {
                prop_assert!(expected, "accepted a graph with an unreachable follower: {:?}", s.graph.edges);
                let w = v.topology.containment_weights().unwrap();
                let lu = weights_by_lu(n, m, &adj);
                for k in 0..n {
                    for j in 0..m {
                        prop_assert!(
                            (w[(k, j)] - lu[(k, j)]).abs() < 1e-9,
                            "W[{k},{j}] = {} where the LU solve gives {} ({:?})",
                            w[(k, j)], lu[(k, j)], s.graph.edges
                        );
                        prop_assert!(lu[(k, j)] >= -1e-12, "W[{k},{j}] = {}", lu[(k, j)]);
                    }
                    prop_assert!((lu.row(k).sum() - 1.0).abs() < 1e-9);
                }
            }
            Err(e) => {
                prop_assert!(!expected, "rejected a valid graph {:?}: {e}", s.graph.edges);
                prop_assert!(e.to_string().contains("Assumption 1"), "{e}");
            }
        }
    }
}
