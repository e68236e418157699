//! `shoal gen fleet`: random scenarios of any size for benchmarks and studies.
//!
//! M leaders sit on a sphere (a Fibonacci lattice, radius 20 m) around a centre that moves along
//! x = 0.5t, y = 50 sin(2πt/600), z = 0.05t; N followers start scattered in a ball of that
//! radius around it. The graph is sparse, directed, satisfies Assumption 1 by construction and
//! has cycles among followers: followers are visited in a random order, each first receiving from
//! a leader (about one in two, and always the first) or from a follower visited earlier (a
//! spanning forest rooted at leaders), then extra random follower→follower edges are added, in
//! both directions of the visiting order, until the mean in-degree is `mean_in_degree`.

use crate::scenario::*;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashSet;

/// Parameters of a generated fleet.
#[derive(Debug, Clone, PartialEq)]
pub struct FleetSpec {
    /// N.
    pub followers: usize,
    /// M.
    pub leaders: usize,
    /// Seed of the generator (ChaCha8: the same seed gives the same file on every machine).
    pub seed: u64,
    /// Simulated time (s).
    pub horizon: f64,
    /// Target mean in-degree (≥ 1).
    pub mean_in_degree: f64,
}

impl Default for FleetSpec {
    fn default() -> Self {
        FleetSpec {
            followers: 20,
            leaders: 4,
            seed: 1,
            horizon: 100.0,
            mean_in_degree: 2.5,
        }
    }
}

fn round(x: f64, digits: i32) -> f64 {
    let s = 10f64.powi(digits);
    (x * s).round() / s
}

/// A random scenario (see the module doc).
pub fn random_fleet(spec: &FleetSpec) -> Scenario {
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let (n, m) = (spec.followers.max(1), spec.leaders.max(1));
    let radius = 20.0;
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let leaders: Vec<LeaderSpec> = (0..m)
        .map(|j| {
            let (ox, oy, oz) = if m == 1 {
                (0.0, 0.0, 0.0)
            } else {
                let z = 1.0 - 2.0 * (j as f64 + 0.5) / m as f64;
                let r = (1.0 - z * z).sqrt();
                let phi = golden * j as f64;
                (radius * r * phi.cos(), radius * r * phi.sin(), radius * z)
            };
            let axis = |base: &str, o: f64| {
                let o = round(o, 3);
                AxisSource::Formula(if o >= 0.0 {
                    format!("{base} + {o}")
                } else {
                    format!("{base} - {}", -o)
                })
            };
            LeaderSpec {
                name: format!("L{}", j + 1),
                preset: None,
                x: Some(axis("0.5*t", ox)),
                y: Some(axis("50*sin(2*pi*t/600)", oy)),
                z: Some(axis("0.05*t", oz)),
            }
        })
        .collect();
    let followers: Vec<FollowerSpec> = (0..n)
        .map(|k| {
            // uniform in a ball of radius 1.5 R
            let p = loop {
                let p: [f64; 3] = [
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                ];
                if p.iter().map(|v| v * v).sum::<f64>() <= 1.0 {
                    break p;
                }
            };
            let s = 1.0 * radius;
            FollowerSpec {
                name: format!("F{}", k + 1),
                vehicle: "auv".into(),
                true_vehicle: None,
                eta0: [
                    round(s * p[0], 2),
                    round(s * p[1], 2),
                    round(s * p[2], 2),
                    0.0,
                    round(rng.gen_range(-0.5..0.5), 3),
                ],
                nu0: [0.0; 5],
                disturbance: None,
            }
        })
        .collect();

    // the graph
    let mut order: Vec<usize> = (0..n).collect();
    order.shuffle(&mut rng);
    let mut senders: Vec<Vec<String>> = vec![Vec::new(); n];
    let mut edges: HashSet<(usize, usize)> = HashSet::new(); // (receiver, sender follower)
    let mut count = 0usize;
    for (pos, &k) in order.iter().enumerate() {
        if pos == 0 || rng.gen_bool(0.5) {
            senders[k].push(format!("L{}", rng.gen_range(0..m) + 1));
        } else {
            let i = order[rng.gen_range(0..pos)];
            senders[k].push(format!("F{}", i + 1));
            edges.insert((k, i));
        }
        count += 1;
    }
    let target = ((spec.mean_in_degree.max(1.0)) * n as f64).round() as usize;
    let max_edges = n * (n - 1) + n;
    let mut attempts = 0;
    while count < target.min(max_edges) && n > 1 && attempts < 20 * target {
        attempts += 1;
        let k = rng.gen_range(0..n);
        let i = rng.gen_range(0..n);
        if i == k || edges.contains(&(k, i)) {
            continue;
        }
        edges.insert((k, i));
        senders[k].push(format!("F{}", i + 1));
        count += 1;
    }
    let graph = GraphSpec {
        edges: senders
            .iter()
            .enumerate()
            .map(|(k, s)| format!("F{} <- {}", k + 1, s.join(", ")))
            .collect(),
    };

    // gains, vehicle and disturbance are the paper's (one source of truth: the embedded file)
    let paper = Scenario::paper();
    Scenario {
        name: format!("fleet-n{n}-m{m}-s{}", spec.seed),
        description: format!(
            "generated by `shoal gen fleet --followers {n} --leaders {m} --seed {}`",
            spec.seed
        ),
        simulation: Simulation {
            horizon: spec.horizon,
            ..paper.simulation
        },
        controller: paper.controller,
        vehicles: paper.vehicles,
        disturbance: paper.disturbance,
        leaders,
        followers,
        graph,
        claims: Claims::default(),
        sweep: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generated_fleets_are_valid_sparse_and_cyclic() {
        for (n, m, seed) in [(1, 1, 0), (5, 2, 1), (50, 4, 2), (400, 6, 3)] {
            let s = random_fleet(&FleetSpec {
                followers: n,
                leaders: m,
                seed,
                horizon: 10.0,
                mean_in_degree: 2.5,
            });
            let v = s.validate().unwrap_or_else(|e| panic!("n = {n}: {e}"));
            let mean = v.topology.edge_count() as f64 / n as f64;
            if n >= 50 {
                assert!((2.0..=3.0).contains(&mean), "mean in-degree {mean}");
                // a cycle among followers exists: some pair i→k→…→i; cheap check: a 2-cycle or
                // an edge against the visiting order is enough, so look for any follower edge
                // whose reverse path exists by DFS
                assert!(has_follower_cycle(&v.topology), "no cycle for n = {n}");
            }
        }
    }

    fn has_follower_cycle(t: &shoal_core::topology::Topology) -> bool {
        use shoal_core::topology::Node;
        let n = t.followers();
        // colour DFS over follower→follower edges (sender → receiver)
        let mut out = vec![Vec::new(); n];
        for k in 0..n {
            for e in t.in_edges(k) {
                if let Node::Follower(i) = e.from {
                    out[i].push(k);
                }
            }
        }
        let mut colour = vec![0u8; n];
        fn dfs(u: usize, out: &[Vec<usize>], colour: &mut [u8]) -> bool {
            colour[u] = 1;
            for &v in &out[u] {
                if colour[v] == 1 || (colour[v] == 0 && dfs(v, out, colour)) {
                    return true;
                }
            }
            colour[u] = 2;
            false
        }
        (0..n).any(|u| colour[u] == 0 && dfs(u, &out, &mut colour))
    }

    #[test]
    fn same_seed_same_fleet() {
        let spec = FleetSpec::default();
        assert_eq!(random_fleet(&spec), random_fleet(&spec));
        let other = FleetSpec { seed: 2, ..spec };
        assert_ne!(
            random_fleet(&other).graph,
            random_fleet(&FleetSpec::default()).graph
        );
    }
}
