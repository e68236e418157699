//! Edge weights reach the scheme: a weighted graph's W, computed by hand, and the estimators
//! of a run converging to the weighted combination of the leaders — not to the one unit weights
//! would give.

use shoal_sim::recorder::{Recorded, Sink};
use shoal_sim::{run, Scenario};
use std::io;

/// The paper's vehicles, gains and leaders; two followers on a weighted graph:
/// F1 hears L6 (weight 3) and L7 (1); F2 hears F1 (0.5) and L8 (1.5).
fn weighted() -> Scenario {
    let paper = include_str!("../../../scenarios/paper.toml");
    let head = &paper[..paper.find("[[followers]]").unwrap()];
    let text = format!(
        r#"{head}
[[followers]]
name = "F1"
vehicle = "auv"
eta0 = [-5.0, -2.0, 0.5, 0.0, 0.0]

[[followers]]
name = "F2"
vehicle = "auv"
eta0 = [-10.0, -3.5, -9.5, 0.0, 0.0]

[graph]
edges = ["F1 <- L6*3, L7", "F2 <- F1*0.5, L8*1.5"]
"#
    );
    Scenario::from_toml(&text).unwrap()
}

/// At consensus, 3(x − φ6) + (x − φ7) = 0 for F1 and 0.5(x − x1) + 1.5(x − φ8) = 0 for F2:
/// rows of W over (L6, L7, L8, L9).
const W_BY_HAND: [[f64; 4]; 2] = [[0.75, 0.25, 0.0, 0.0], [0.1875, 0.0625, 0.75, 0.0]];

#[test]
fn a_weighted_graph_gives_the_hand_computed_w() {
    let v = weighted().validate().unwrap();
    let w = v.topology.containment_weights().unwrap();
    assert_eq!((w.nrows(), w.ncols()), (2, 4));
    for (k, row) in W_BY_HAND.iter().enumerate() {
        for (j, want) in row.iter().enumerate() {
            assert!(
                (w[(k, j)] - want).abs() < 1e-12,
                "W[{k}][{j}] = {} (by hand {want})",
                w[(k, j)]
            );
        }
    }
}

/// One recorded step: time, every follower's x̂1, every leader's φ.
type Step = (f64, Vec<[f64; 5]>, Vec<[f64; 5]>);

/// The last recorded step.
struct Last(Option<Step>);

impl Sink for Last {
    fn begin(&mut self, _: &[String], _: &[String]) -> io::Result<()> {
        Ok(())
    }
    fn record(&mut self, step: &Recorded) -> io::Result<()> {
        let five = |v: &shoal_core::Vec5| [v[0], v[1], v[2], v[3], v[4]];
        self.0 = Some((
            step.t,
            step.followers
                .iter()
                .map(|f| five(&f.vehicle.xhat1))
                .collect(),
            step.leaders.iter().map(|l| five(&l.phi)).collect(),
        ));
        Ok(())
    }
    fn finish(&mut self) -> io::Result<()> {
        Ok(())
    }
}

#[test]
fn the_estimators_converge_to_the_weighted_combination_of_the_leaders() {
    let mut s = weighted();
    s.simulation.horizon = 10.0;
    let v = s.validate().unwrap();
    let mut last = Last(None);
    run(&v, &mut last, &mut |_, _| {}).unwrap();
    let (t, xhat1, phi) = last.0.expect("a recorded step");
    assert!((t - 10.0).abs() < 1e-9);
    // where unit weights would put the estimates: F1 midway between L6 and L7, F2 midway
    // between that and L8
    let unit = |k: usize, c: usize| {
        let f1 = (phi[0][c] + phi[1][c]) / 2.0;
        if k == 0 {
            f1
        } else {
            (f1 + phi[2][c]) / 2.0
        }
    };
    for (k, row) in W_BY_HAND.iter().enumerate() {
        let mut weights_matter = false;
        for c in 0..3 {
            let target: f64 = row.iter().zip(&phi).map(|(w, p)| w * p[c]).sum();
            // on the weighted target to the estimator's chattering floor (δ·dt)
            assert!(
                (xhat1[k][c] - target).abs() < 0.02,
                "F{}: x̂1[{c}] = {} against the weighted target {target}",
                k + 1,
                xhat1[k][c]
            );
            weights_matter |= (target - unit(k, c)).abs() > 1.0;
        }
        assert!(
            weights_matter,
            "F{}: the weights make no difference here",
            k + 1
        );
    }
}
