//! Property test over random directed graphs: the validator accepts exactly the graphs in which
//! every follower is reachable from a leader (Assumption 1), and then W = −L2⁻¹L1 ≥ 0 with unit
//! row sums.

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
                for k in 0..n {
                    for j in 0..m {
                        prop_assert!(w[(k, j)] >= -1e-12, "W[{k},{j}] = {}", w[(k, j)]);
                    }
                    prop_assert!((w.row(k).sum() - 1.0).abs() < 1e-9);
                }
            }
            Err(e) => {
                prop_assert!(!expected, "rejected a valid graph {:?}: {e}", s.graph.edges);
                prop_assert!(e.to_string().contains("Assumption 1"), "{e}");
            }
        }
    }
}
