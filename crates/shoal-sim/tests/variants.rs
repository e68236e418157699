//! Each controller variant of `shoal compare` does what its name says.

use shoal_core::params::{AuxiliaryVariant, ObserverVariant, Reference};
use shoal_sim::compare::{compare, variant};
use shoal_sim::recorder::{Recorded, Sink};
use shoal_sim::{run, Scenario};
use std::io;

/// Calls `check` on every step (record_every = dt).
struct Every<F: FnMut(&Recorded)>(F);

impl<F: FnMut(&Recorded)> Sink for Every<F> {
    fn begin(&mut self, _: &[String], _: &[String]) -> io::Result<()> {
        Ok(())
    }
    fn record(&mut self, step: &Recorded) -> io::Result<()> {
        (self.0)(step);
        Ok(())
    }
    fn finish(&mut self) -> io::Result<()> {
        Ok(())
    }
}

fn every_step(mut s: Scenario, horizon: f64, check: impl FnMut(&Recorded) + Send) {
    s.simulation.horizon = horizon;
    s.simulation.record_every = s.simulation.dt;
    let v = s.validate().unwrap();
    run(&v, &mut Every(check), &mut |_, _| {}).unwrap();
}

fn scenario_file(name: &str) -> Scenario {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join(format!("../../scenarios/{name}.toml"));
    Scenario::from_toml(&std::fs::read_to_string(p).unwrap()).unwrap()
}

#[test]
fn no_observer_keeps_omega3_at_zero() {
    let mut s = Scenario::paper();
    s.controller.observer = ObserverVariant::Off;
    let mut q_seen = 0.0f64;
    every_step(s, 10.0, |st| {
        for f in st.followers {
            assert_eq!(f.vehicle.qhat, shoal_core::Vec5::zeros());
            q_seen = q_seen.max(f.vehicle.q_true.norm());
        }
    });
    assert!(q_seen > 0.1, "the disturbance it ignores is real: {q_seen}");
}

/// The centralised baseline hands every controller η_d = (W ⊗ I5) φ_L instead of its estimate:
/// the reference each vehicle reports equals the combination of the recorded leaders' states with
/// the weights of Fig. 3 worked out here by hand (F3 hears all four leaders, F2 ← F3, L6, L9,
/// F1 ← F2, L6, F4 ← F3, L8, F5 ← F4, L9, unit weights).
#[test]
fn centralised_reference_is_the_hand_computed_combination_of_the_leaders() {
    let w: [[f64; 4]; 5] = [
        [17.0 / 24.0, 1.0 / 24.0, 1.0 / 24.0, 5.0 / 24.0],
        [5.0 / 12.0, 1.0 / 12.0, 1.0 / 12.0, 5.0 / 12.0],
        [0.25, 0.25, 0.25, 0.25],
        [1.0 / 8.0, 1.0 / 8.0, 5.0 / 8.0, 1.0 / 8.0],
        [1.0 / 16.0, 1.0 / 16.0, 5.0 / 16.0, 9.0 / 16.0],
    ];
    let mut s = Scenario::paper();
    s.controller.reference = Reference::Centralised;
    let (mut max_ec, mut steps) = (0.0f64, 0);
    every_step(s, 10.0, |st| {
        steps += 1;
        for (k, f) in st.followers.iter().enumerate() {
            let mut eta_d = shoal_core::Vec5::zeros();
            for (j, l) in st.leaders.iter().enumerate() {
                eta_d += l.phi * w[k][j];
            }
            let off = (f.vehicle.xhat1 - eta_d).abs().max();
            assert!(
                off < 1e-12 * (1.0 + eta_d.abs().max()),
                "F{}: reference {} ≠ η_d {} at t = {}",
                k + 1,
                f.vehicle.xhat1,
                eta_d,
                st.t
            );
            max_ec = max_ec.max(f.ec.norm());
        }
    });
    assert_eq!(steps, 10_001);
    assert!(max_ec > 1.0, "the followers still have to travel: {max_ec}");
}

#[test]
fn no_aux_keeps_gamma_at_zero_while_saturated() {
    let mut s = scenario_file("tight-thrust");
    s.controller.auxiliary = AuxiliaryVariant::Off;
    let mut saturated = 0;
    every_step(s, 20.0, |st| {
        for f in st.followers {
            assert_eq!(f.vehicle.gamma_norm, 0.0);
            saturated += f.vehicle.saturated.iter().filter(|&&x| x).count();
        }
    });
    assert!(
        saturated > 10_000,
        "tight-thrust must saturate: {saturated}"
    );
}

/// With the paper's H4 = I (λmin > ½) the bounded form never ends a step outside the ball
/// (docs/anti-windup.md), engages from γ = 0 under saturation, and sits on the ball while the
/// saturation lasts; the printed form, from the same start, never moves (the paper's defect:
/// from γ(0) = 0 it is the same run as `off`, which the block's unit tests tell apart).
#[test]
fn bounded_aux_engages_and_stays_in_the_ball_where_the_printed_form_is_inert() {
    let s = scenario_file("tight-thrust");
    let b = s.controller.b;
    let mut bounded = s.clone();
    bounded.controller.auxiliary = AuxiliaryVariant::Bounded;
    let (mut engaged, mut on_ball, mut saturated) = (0, 0, 0);
    every_step(bounded, 20.0, |st| {
        for (k, f) in st.followers.iter().enumerate() {
            let g = f.vehicle.gamma_norm;
            assert!(
                g <= b * (1.0 + 1e-12),
                "follower {k}: ‖γ‖ = {g} outside the ball at t = {}",
                st.t
            );
            engaged += usize::from(g > 0.0);
            on_ball += usize::from(g >= b * (1.0 - 1e-9));
            saturated += usize::from(f.vehicle.saturated.iter().any(|&x| x));
        }
    });
    assert!(
        engaged > 1000 && on_ball > 100 && saturated > 1000,
        "the bounded form must engage and reach the ball: {engaged} steps engaged, {on_ball} \
         on the ball, {saturated} saturated"
    );
    let mut paper = s;
    paper.controller.auxiliary = AuxiliaryVariant::Paper;
    every_step(paper, 20.0, |st| {
        assert!(st.followers.iter().all(|f| f.vehicle.gamma_norm == 0.0));
    });
}

#[test]
fn compare_is_deterministic_and_reports_divergence() {
    let mut s = Scenario::paper();
    s.simulation.horizon = 40.0;
    let vs = [
        variant("full").unwrap(),
        variant("no-aux").unwrap(),
        variant("no-td").unwrap(),
    ];
    let model = s.validate().unwrap();
    let a = compare(&model, &vs);
    let b = compare(&model, &vs);
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.variant, y.variant);
        assert_eq!(x.outcome.iae.to_bits(), y.outcome.iae.to_bits());
        assert_eq!(x.trace, y.trace);
    }
    assert!(!a[0].outcome.failed() && !a[1].outcome.failed());
    // without the tracking differentiator the backward difference of a chattering α blows up
    assert!(a[2].outcome.failed(), "{:?}", a[2]);
    let message = &a[2].outcome.failure.as_ref().unwrap().message;
    assert!(message.contains(" failed at t = "));
    // compare.csv keeps the error, quoted (it holds commas), and a reader gets it back
    let text = shoal_sim::compare::to_csv(&a).unwrap();
    let mut rows = csv::Reader::from_reader(text.as_bytes());
    let header = rows.headers().unwrap().clone();
    let error_col = header.iter().position(|h| h == "error").unwrap();
    let records: Vec<csv::StringRecord> = rows.records().map(|r| r.unwrap()).collect();
    assert_eq!(records.len(), 3);
    assert_eq!(&records[2][error_col], message.as_str());
    assert_eq!(&records[0][error_col], "");
}
