//! Theorem 1 on the paper's own graph: the distributed estimator (9) alone, driven by the Table 2
//! leaders over the Fig. 3 graph, reaches η_d = (W ⊗ I5) φ_L within the paper's 6 s and stays
//! within the δ·dt chattering floor.

use shoal_core::blocks::estimator::{Estimate, Estimator};
use shoal_core::leader::{Leader, LeaderState, SinePath};
use shoal_core::topology::{Node, Topology};
use shoal_core::Vec5;

#[test]
fn estimator_converges_to_eta_d_within_6_s_on_fig3() {
    let topo = Topology::paper_fig3();
    let w = topo.containment_weights().unwrap();
    let mut leaders: Vec<Leader> = SinePath::paper_leaders()
        .into_iter()
        .map(|p| Leader::new(std::sync::Arc::new(p)))
        .collect();
    let (dt, delta1, delta2) = (1e-3, 5.0, 5.0);
    let mut est = vec![Estimator::new(delta1, delta2); 5];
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
            let rates = est[k].rates(ls, fs);
            est[k].advance(&rates, dt);
        }
    }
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
