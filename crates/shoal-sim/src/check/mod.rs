//! `shoal check`: the conditions of the paper's theorems for a validated scenario, with values.
//!
//! Theorem 1 (estimator 9): δ1 > 0 and δ2 > μ, μ ≥ ‖φ̈_j(t)‖ for every leader over the horizon.
//! Theorem 3 (closed loop): λmin(H1) > 0, λmin(H2) > 3/2, H3 > 0, λmin(H4) > ½‖H3‖² + ½.
//! Assumption 1: every follower has a directed path from some leader (already enforced by
//! validation; listed for completeness). Gains are diagonal, so λmin is the smallest entry and
//! ‖H3‖ the largest.

mod network;
mod pitch;

pub use network::{
    default_window, information_age, joint_connectivity, phases, InformationAge, JointConnectivity,
    PhaseReport,
};

pub use pitch::{pitch_authority, PitchAuthority};

use crate::model::Model;
use shoal_core::leader::{leader_state, LeaderState};

/// One condition and whether it holds.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Condition {
    /// Which theorem or assumption.
    pub source: &'static str,
    /// The condition with its values, e.g. `λmin(H2) = 1.7 > 3/2`.
    pub text: String,
    /// Whether it holds.
    pub holds: bool,
}

/// The bound μ on the leaders' φ̈ over the horizon, and where it is reached.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MuBound {
    /// max over leaders and sampled times of ‖φ̈‖ (2-norm over the five channels).
    pub mu: f64,
    /// The leader reaching it.
    pub leader: String,
    /// The time reaching it.
    pub t: f64,
    /// Sampling interval used (s).
    pub sample_interval: f64,
}

/// μ = max ‖φ̈_j(t)‖. φ̇ is exact (analytic path derivatives); φ̈ is its central difference with
/// h = 1e-4 s on a grid of at most 200 001 points per leader (the maximum between grid points
/// may be missed by at most the variation of ‖φ̈‖ over one interval).
pub fn mu_bound(v: &Model) -> MuBound {
    let horizon = v.simulation.horizon;
    let n = ((horizon / 0.01).ceil() as usize).clamp(1, 200_000);
    let h = 1e-4;
    let mut best = MuBound {
        mu: 0.0,
        leader: v.topology.leader_names()[0].clone(),
        t: 0.0,
        sample_interval: horizon / n as f64,
    };
    let rate = |p: &dyn shoal_core::leader::Path, t: f64| -> Option<LeaderState> {
        leader_state(&p.sample(t), t, None).ok()
    };
    for (j, leader) in v.leaders.iter().enumerate() {
        let path = &leader.path;
        for i in 0..=n {
            let t = horizon * i as f64 / n as f64;
            let (Some(a), Some(b)) = (rate(path.as_ref(), t + h), rate(path.as_ref(), t - h))
            else {
                continue;
            };
            let acc = ((a.phi_dot - b.phi_dot) / (2.0 * h)).norm();
            if acc > best.mu {
                best.mu = acc;
                best.leader = v.topology.leader_names()[j].clone();
                best.t = t;
            }
        }
    }
    best
}

/// Every condition, in the order of the paper.
pub fn conditions(v: &Model, mu: &MuBound) -> Vec<Condition> {
    let g = &v.controller;
    let min = |x: &shoal_core::Vec5| x.min();
    let max = |x: &shoal_core::Vec5| x.max();
    let h3n = max(&g.h3);
    let h4_bound = 0.5 * h3n * h3n + 0.5;
    vec![
        Condition {
            source: "Assumption 1",
            text: format!(
                "every follower has a directed path from a leader ({} followers, {} edges)",
                v.topology.followers(),
                v.topology.edge_count()
            ),
            holds: v.topology.unreachable_followers().is_empty(),
        },
        Condition {
            source: "Theorem 1",
            text: format!("δ1 = {} > 0", g.delta1),
            holds: g.delta1 > 0.0,
        },
        Condition {
            source: "Theorem 1",
            text: format!(
                "δ2 = {} > μ = {:.6} (max ‖φ̈‖: {} at t = {:.2} s)",
                g.delta2, mu.mu, mu.leader, mu.t
            ),
            holds: g.delta2 > mu.mu,
        },
        Condition {
            source: "Theorem 3",
            text: format!("λmin(H1) = {} > 0", min(&g.h1)),
            holds: min(&g.h1) > 0.0,
        },
        Condition {
            source: "Theorem 3",
            text: format!("λmin(H2) = {} > 3/2", min(&g.h2)),
            holds: min(&g.h2) > 1.5,
        },
        Condition {
            source: "Theorem 3",
            text: format!("H3 > 0: λmin(H3) = {}", min(&g.h3)),
            holds: min(&g.h3) > 0.0,
        },
        Condition {
            source: "Theorem 3",
            text: format!("λmin(H4) = {} > ½‖H3‖² + ½ = {}", min(&g.h4), h4_bound),
            holds: min(&g.h4) > h4_bound,
        },
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Scenario;

    #[test]
    fn paper_meets_every_condition_and_mu_is_the_y_acceleration() {
        let v = Scenario::paper().validate().unwrap();
        let mu = mu_bound(&v);
        // ÿ = −280 (π/560)² sin(πt/560) peaks at 280 (π/560)² ≈ 0.00881, at t = 280 s
        let y_peak = 280.0 * (std::f64::consts::PI / 560.0).powi(2);
        assert!((mu.mu - y_peak).abs() < 2e-4, "μ = {}", mu.mu);
        let conds = conditions(&v, &mu);
        assert_eq!(conds.len(), 7);
        assert!(conds.iter().all(|c| c.holds), "{conds:?}");
    }

    #[test]
    fn violated_conditions_are_reported() {
        let mut s = Scenario::paper();
        s.controller.h2 = shoal_core::Vec5::repeat(1.2);
        s.controller.h4 = shoal_core::Vec5::repeat(0.6);
        s.controller.delta2 = 0.001;
        let v = s.validate().unwrap();
        let conds = conditions(&v, &mu_bound(&v));
        let failed: Vec<&str> = conds
            .iter()
            .filter(|c| !c.holds)
            .map(|c| c.text.as_str())
            .collect();
        assert_eq!(failed.len(), 3, "{failed:?}");
        assert!(failed[0].starts_with("δ2 = 0.001 > μ"));
        assert!(failed[1].contains("λmin(H2) = 1.2"));
        assert!(failed[2].contains("λmin(H4) = 0.6"));
    }
}
