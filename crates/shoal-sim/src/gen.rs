//! `shoal gen fleet`: random scenarios of any size for benchmarks and studies.
//!
//! M leaders sit on a sphere (a Fibonacci lattice, radius [`LEADER_RADIUS`]) around a centre
//! that moves along x = 0.5t, y = 50 sin(2πt/600), z = 0.05t. Each of the N followers starts at
//! a random point of a ball of radius [`START_RADIUS`] around its own desired position
//! η_d(0) = (W ⊗ I5) φ_L(0), pitch 0 and heading that of η_d(0) ± 0.25 rad: initial errors like
//! the paper's (‖E_c(0)‖ up to 5 m here, 2.6–12 m there), and estimation errors
//! ‖x̂1(0) − η_d(0)‖ (the estimators start at 0) under about 12 m.
//!
//! Why so close: the saturated inputs cannot handle every large initial error. Chasing a target
//! 20–40 m away (the first version: leaders 20 m out, followers anywhere in that sphere), a
//! follower moving at u ≈ 2 m/s and w ≈ 2 m/s meets a Munk moment 180·u·w above the 300 N·m pitch
//! bound and pitches over (seeds 7 and 8, N = 10 000: a follower at ±90° within 4.3 s, and with
//! followers around their own targets but leaders 20 m out, still one per seed). With the
//! present sizes, seed 7, N = 10 000, 40 s (`shoal gen fleet --followers 10000 --leaders 6
//! --seed 7 --horizon 40`): every follower settles (‖E_c‖ < tolerance) by 7.9 s, final ‖E_c‖
//! ≤ 0.015 m. The graph is sparse, directed, satisfies Assumption 1 by construction and
//! has cycles among followers: followers are visited in a random order, each first receiving from
//! a leader (about one in two, and always the first) or from a follower visited earlier (a
//! spanning forest rooted at leaders), then extra random follower→follower edges are added, in
//! both directions of the visiting order, until the mean in-degree is `mean_in_degree`.

use crate::scenario::*;
use crate::vehicle::desired_position;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use shoal_core::leader::Leader;
use shoal_core::Vec5;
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

/// Radius (m) of the leaders' sphere around the moving centre.
pub const LEADER_RADIUS: f64 = 10.0;
/// Radius (m) of the ball around its desired position in which a follower starts.
pub const START_RADIUS: f64 = 5.0;

fn round(x: f64, digits: i32) -> f64 {
    let s = 10f64.powi(digits);
    (x * s).round() / s
}

/// A random scenario (see the module doc).
pub fn random_fleet(spec: &FleetSpec) -> Scenario {
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let (n, m) = (spec.followers.max(1), spec.leaders.max(1));
    let radius = LEADER_RADIUS;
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
    // per follower, in this order: a point of the unit ball, a heading offset
    let draws: Vec<([f64; 3], f64)> = (0..n)
        .map(|_| {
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
            (p, rng.gen_range(-0.25..0.25))
        })
        .collect();
    // placed around the centre for now; around their desired positions once W is known
    let followers: Vec<FollowerSpec> = draws
        .iter()
        .enumerate()
        .map(|(k, draw)| FollowerSpec {
            name: format!("F{}", k + 1),
            vehicle: "auv".into(),
            true_vehicle: None,
            eta0: start_near(&Vec5::zeros(), draw),
            nu0: [0.0; 5],
            disturbance: None,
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
        phases: Vec::new(),
        dwell: None,
        range: None,
        edges: senders
            .iter()
            .enumerate()
            .map(|(k, s)| format!("F{} <- {}", k + 1, s.join(", ")))
            .collect(),
    };

    // gains, vehicle and disturbance are the paper's (one source of truth: the embedded file)
    let paper = Scenario::paper();
    let mut scenario = Scenario {
        name: format!("fleet-n{n}-m{m}-s{}", spec.seed),
        description: format!(
            "generated by `shoal gen fleet --followers {n} --leaders {m} --seed {}`",
            spec.seed
        ),
        simulation: SimulationSpec {
            horizon: spec.horizon,
            ..paper.simulation
        },
        controller: paper.controller,
        vehicles: paper.vehicles,
        disturbance: paper.disturbance,
        leaders,
        followers,
        graph,
        claims: ClaimsSpec::default(),
        communication: None,
        sweep: None,
    };
    place_around_desired(&mut scenario, &draws);
    scenario
}

/// η(0) of a follower whose start is `draw` (a point of the unit ball, a heading offset) around
/// `centre`: within [`START_RADIUS`] of it, pitch 0, heading that of `centre` plus the offset.
fn start_near(centre: &Vec5, (p, dpsi): &([f64; 3], f64)) -> [f64; 5] {
    [
        round(centre[0] + START_RADIUS * p[0], 2),
        round(centre[1] + START_RADIUS * p[1], 2),
        round(centre[2] + START_RADIUS * p[2], 2),
        0.0,
        round(centre[4] + dpsi, 3),
    ]
}

/// Moves every follower to its desired position η_d(0) plus its drawn offset (and heading
/// offset). Left around the centre if the scenario does not validate or a leader has no state
/// at t = 0 (neither happens for the paths above).
fn place_around_desired(scenario: &mut Scenario, draws: &[([f64; 3], f64)]) {
    let Ok(v) = scenario.validate() else {
        return;
    };
    let Ok(leaders0): Result<Vec<_>, _> = v
        .leaders
        .iter()
        .map(|l| Leader::new(l.path.clone()).state(0.0))
        .collect()
    else {
        return;
    };
    let mut w_row = vec![0.0; leaders0.len()];
    for (k, (f, draw)) in scenario.followers.iter_mut().zip(draws).enumerate() {
        for (j, w) in w_row.iter_mut().enumerate() {
            *w = v.weights[(k, j)];
        }
        f.eta0 = start_near(&desired_position(&w_row, &leaders0), draw);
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

    /// Every follower of generated fleets (three seeds, 300 followers, 6 leaders) runs to the end
    /// without pitching over and is contained: max ‖E_c‖ over the last second below 0.05 m.
    /// (The first generator failed this: followers 20–40 m from their targets pitched over.)
    #[test]
    fn generated_fleets_settle() {
        for seed in [7, 8, 9] {
            let s = random_fleet(&FleetSpec {
                followers: 300,
                leaders: 6,
                seed,
                horizon: 12.0,
                mean_in_degree: 2.5,
            });
            let v = s.validate().unwrap();
            for f in &s.followers {
                assert_eq!(f.eta0[3], 0.0);
            }
            let mut fleet = crate::fleet::Fleet::new(&v);
            let mut worst: f64 = 0.0;
            for n in 0..=v.simulation.steps {
                let t = fleet.time();
                if let Err(e) = fleet.step() {
                    panic!("seed {seed}, step {n}: {e}");
                }
                if t >= 11.0 {
                    worst = fleet
                        .samples()
                        .iter()
                        .map(|s| s.ec.norm())
                        .fold(worst, f64::max);
                }
            }
            assert!(
                worst < 0.05,
                "seed {seed}: max ‖E_c‖ over 11–12 s = {worst}"
            );
        }
    }

    #[test]
    fn generated_followers_start_near_their_desired_positions() {
        let s = random_fleet(&FleetSpec {
            followers: 500,
            leaders: 5,
            seed: 4,
            horizon: 1.0,
            mean_in_degree: 2.5,
        });
        let v = s.validate().unwrap();
        let mut fleet = crate::fleet::Fleet::new(&v);
        fleet.step().unwrap();
        for (f, sample) in s.followers.iter().zip(fleet.samples()) {
            // position within the start ball (rounded to cm), heading within 0.25 rad
            let d = sample.eta_desired;
            let dist = ((f.eta0[0] - d[0]).powi(2)
                + (f.eta0[1] - d[1]).powi(2)
                + (f.eta0[2] - d[2]).powi(2))
            .sqrt();
            assert!(
                dist <= START_RADIUS + 0.01,
                "{}: {dist} m from η_d(0)",
                f.name
            );
            assert!(
                (f.eta0[4] - d[4]).abs() <= 0.25 + 1e-3,
                "{}: heading",
                f.name
            );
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
