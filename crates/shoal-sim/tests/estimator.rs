//! Theorem 1 on the paper's own graph: the distributed estimator (9) alone, driven by the Table 2
//! leaders over the Fig. 3 graph, reaches η_d = (W ⊗ I5) φ_L within the paper's 6 s and stays
//! within the δ·dt chattering floor; with its sign terms taken at the step's end it stays on η_d.

use shoal_core::blocks::estimator::{Estimate, Estimator};
use shoal_core::leader::{Leader, LeaderState, SinePath};
use shoal_core::params::EstimatorStep;
use shoal_core::topology::{Node, Topology};
use shoal_core::Vec5;

/// Per follower: when ‖x̂1 − η_d‖ first fell below 0.012 m, and the largest ‖x̂1 − η_d‖ and
/// ‖x̂2 − η̇_d‖ from 6 s to 100 s, with the estimator stepped as `step` says.
struct Convergence {
    entered: [Option<f64>; 5],
    max_after_6: [f64; 5],
    max_rate_err_after_6: [f64; 5],
}

fn estimators_on_fig3(step: EstimatorStep) -> Convergence {
    let topo = Topology::paper_fig3();
    let w = topo.containment_weights().unwrap();
    let mut leaders: Vec<Leader> = SinePath::paper_leaders()
        .into_iter()
        .map(|p| Leader::new(std::sync::Arc::new(p)))
        .collect();
    let (dt, delta1, delta2) = (1e-3, 5.0, 5.0);
    let mut est = vec![Estimator::new(delta1, delta2).with_step(step); 5];
    let mut entered = [None::<f64>; 5];
    let mut max_after_6 = [0.0f64; 5];
    let mut max_rate_err_after_6 = [0.0f64; 5];
    for n in 0..=100_000u64 {
        let t = n as f64 * dt;
        let phi: Vec<LeaderState> = leaders.iter_mut().map(|l| l.state(t).unwrap()).collect();
        let snapshot: Vec<Estimate> = est.iter().map(|e| e.estimate).collect();
        for k in 0..5 {
            let mut eta_d = Vec5::zeros();
            let mut eta_d_dot = Vec5::zeros();
            for (j, p) in phi.iter().enumerate() {
                eta_d += p.phi * w[(k, j)];
                eta_d_dot += p.phi_dot * w[(k, j)];
            }
            let err = (snapshot[k].xhat1 - eta_d).norm();
            if err < 0.012 && entered[k].is_none() {
                entered[k] = Some(t);
            }
            if t >= 6.0 {
                max_after_6[k] = max_after_6[k].max(err);
                max_rate_err_after_6[k] =
                    max_rate_err_after_6[k].max((snapshot[k].xhat2 - eta_d_dot).norm());
            }
            let edges = topo.in_edges(k);
            let ls = edges.iter().filter_map(|e| match e.from {
                Node::Leader(j) => Some((e.weight, &phi[j])),
                _ => None,
            });
            let fs = edges.iter().filter_map(|e| match e.from {
                Node::Follower(i) => Some((e.weight, &snapshot[i])),
                _ => None,
            });
            let rates = est[k].rates(ls, fs, dt);
            est[k].advance(&rates, dt);
        }
    }
    Convergence {
        entered,
        max_after_6,
        max_rate_err_after_6,
    }
}

#[test]
fn estimator_converges_to_eta_d_within_6_s_on_fig3() {
    let Convergence {
        entered,
        max_after_6,
        max_rate_err_after_6,
    } = estimators_on_fig3(EstimatorStep::Explicit);
    for k in 0..5 {
        let t = entered[k].expect("never converged");
        assert!(t < 6.0, "F{} entered the 0.012 band at {t} s", k + 1);
        assert!(
            max_after_6[k] <= 0.012,
            "F{}: {} after 6 s",
            k + 1,
            max_after_6[k]
        );
        assert!(
            max_rate_err_after_6[k] < 0.05,
            "F{} x̂2: {}",
            k + 1,
            max_rate_err_after_6[k]
        );
    }
}

/// Stepped with its sign terms at the step's end, the estimator reaches η_d no later and then
/// sits on it instead of chattering around it: from 6 s on, every ‖x̂1 − η_d‖ stays below
/// 1e-7 m (measured: at most 8.8e-9) and every ‖x̂2 − η̇_d‖ below 1e-4 m/s (8.2e-6), where the
/// explicit step's floor is 8.8–10.8 mm and 8.8 mm/s.
#[test]
fn the_implicit_step_converges_as_soon_and_removes_the_chattering_floor() {
    let explicit = estimators_on_fig3(EstimatorStep::Explicit);
    let implicit = estimators_on_fig3(EstimatorStep::Implicit);
    for k in 0..5 {
        let f = k + 1;
        let (te, ti) = (explicit.entered[k].unwrap(), implicit.entered[k].unwrap());
        assert!(
            ti <= te,
            "F{f} entered the band at {ti} s, explicitly at {te} s"
        );
        let (pe, pi) = (explicit.max_after_6[k], implicit.max_after_6[k]);
        assert!(
            pi < 1e-7 && pe > 5e-3,
            "F{f} ‖x̂1 − η_d‖ after 6 s: {pi} (explicit {pe})"
        );
        let (re, ri) = (
            explicit.max_rate_err_after_6[k],
            implicit.max_rate_err_after_6[k],
        );
        assert!(
            ri < 1e-4 && re > 5e-3,
            "F{f} ‖x̂2 − η̇_d‖ after 6 s: {ri} (explicit {re})"
        );
    }
}
