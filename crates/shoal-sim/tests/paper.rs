//! The paper scenario end to end, asserting docs/paper.md §6, and the defects of docs/paper.md §5.1 as tests.

use shoal_core::params::{AlphaFeedforward, E2Reference};
use shoal_core::plant::Integrator;
use shoal_sim::metrics::{claims_table, RunMetrics};
use shoal_sim::recorder::{NullSink, Recorded, Sink};
use shoal_sim::{run, Scenario};
use std::io;

/// A sink that sees every step (record_every = dt) and checks the physics independently of the
/// metrics code.
#[derive(Default)]
struct EveryStep {
    steps: u64,
    max_tau: f64,
    max_ec_after_40: Vec<f64>,
    max_ee_after_6: Vec<f64>,
    saturated_after_40: u64,
    max_dob_err_f3_after_20: f64,
    gamma_max: f64,
}

impl Sink for EveryStep {
    fn begin(&mut self, followers: &[String], _: &[String]) -> io::Result<()> {
        self.max_ec_after_40 = vec![0.0; followers.len()];
        self.max_ee_after_6 = vec![0.0; followers.len()];
        Ok(())
    }
    fn record(&mut self, step: &Recorded) -> io::Result<()> {
        let (t, fs) = (step.t, step.followers);
        self.steps += 1;
        for (k, s) in fs.iter().enumerate() {
            self.max_tau = self.max_tau.max(s.vehicle.tau_applied.abs().max());
            if t >= 40.0 {
                self.max_ec_after_40[k] = self.max_ec_after_40[k].max(s.ec.norm());
                self.saturated_after_40 +=
                    s.vehicle.saturated.iter().filter(|&&b| b).count() as u64;
            }
            if t >= 6.0 {
                self.max_ee_after_6[k] = self.max_ee_after_6[k].max(s.ee.norm());
            }
            self.gamma_max = self.gamma_max.max(s.vehicle.gamma_norm);
        }
        if t >= 20.0 {
            let f3 = &fs[2];
            self.max_dob_err_f3_after_20 = self
                .max_dob_err_f3_after_20
                .max((f3.vehicle.qhat[0] - f3.vehicle.q_true[0]).abs());
        }
        Ok(())
    }
    fn finish(&mut self) -> io::Result<()> {
        Ok(())
    }
}

fn metrics_of(s: &Scenario) -> RunMetrics {
    run(&s.validate().unwrap(), &mut NullSink, &mut |_, _| {}).unwrap()
}

#[test]
fn full_paper_scenario_meets_the_papers_claims() {
    let mut s = Scenario::paper();
    s.simulation.record_every = s.simulation.dt; // see every step
    let v = s.validate().unwrap();
    let mut sink = EveryStep::default();
    let m = run(&v, &mut sink, &mut |_, _| {}).unwrap();
    assert_eq!(sink.steps, 550_001, "t = 0 … 550 s inclusive");

    // ‖E_c(0)‖ per follower, authors' logs, to 1e-4
    let logs = [2.6056, 5.1739, 12.1131, 6.4113, 3.1869];
    for (fm, e) in m.followers.iter().zip(logs) {
        assert!(
            (fm.ec0 - e).abs() < 1e-4,
            "{}: ‖E_c(0)‖ = {}",
            fm.name,
            fm.ec0
        );
    }
    // containment below 0.01 after 40 s (the paper's bound). Estimation at most 0.012 after
    // 6 s, not the paper's 0.01: the sign term of (9) chatters at √5·δ1·dt ≈ 0.0112 over five
    // channels at dt = 1 ms, which the authors' own logs reach too (0.0095–0.0112); this run
    // measures 0.0095–0.0116 (docs/results.md)
    for k in 0..5 {
        assert!(
            sink.max_ec_after_40[k] < 0.01,
            "F{} ‖E_c‖ {}",
            k + 1,
            sink.max_ec_after_40[k]
        );
        assert!(
            sink.max_ee_after_6[k] <= 0.012,
            "F{} ‖E_e‖ {}",
            k + 1,
            sink.max_ee_after_6[k]
        );
        // the metrics code agrees with this independent check
        assert_eq!(m.followers[k].max_ec_after, sink.max_ec_after_40[k]);
        assert_eq!(m.followers[k].max_ee_after, sink.max_ee_after_6[k]);
    }
    // inputs within ±300 always, none saturated after 40 s, and violent at the start
    assert!(sink.max_tau <= 300.0);
    assert_eq!(
        sink.max_tau, 300.0,
        "the start saturates (Fig. 8: violent at the start)"
    );
    assert_eq!(sink.saturated_after_40, 0);
    assert!(
        m.saturation[0].share > 0.3,
        "0–5 s saturated share {}",
        m.saturation[0].share
    );
    assert_eq!(m.saturation[2].share, 0.0, "no saturation after 20 s");
    // the observer tracks Q_31 of F3 within 0.02: the paper gives no number, its logs reach
    // 0.017 and this run 0.0174 (the super-twisting observer's own chattering at dt = 1 ms)
    assert!(
        sink.max_dob_err_f3_after_20 < 0.02,
        "{}",
        sink.max_dob_err_f3_after_20
    );
    assert_eq!(m.observer_max_error, Some(sink.max_dob_err_f3_after_20));
    // every follower is inside the leaders' tetrahedron after 40 s (sampled at 1 kHz here)
    for fm in &m.followers {
        assert!(
            fm.max_hull_distance_after < 1e-9,
            "{} outside by {}",
            fm.name,
            fm.max_hull_distance_after
        );
    }
    // docs/paper.md §5.2: from γ(0) = 0 the printed auxiliary system never moves
    assert_eq!(sink.gamma_max, 0.0);
    // and the claims table agrees: every checked claim passes
    let rows = claims_table(&v, &m);
    assert!(rows.iter().filter(|r| r.pass.is_some()).count() >= 19);
    for r in &rows {
        assert_ne!(r.pass, Some(false), "claim failed: {r:?}");
    }
}

#[test]
fn paper_literal_alpha_stays_saturated_and_does_not_converge() {
    // docs/paper.md §5.1: with α = −H1 e1 + x̂̇1 and e2 = x2 − α, τ_s chatters by ~10³ N, most inputs
    // stay saturated after 20 s and ‖E_c‖ stays near 1.4.
    let mut s = Scenario::paper();
    s.simulation.horizon = 80.0;
    s.controller.alpha_feedforward = AlphaFeedforward::Raw;
    s.controller.e2_reference = E2Reference::Alpha;
    let m = metrics_of(&s);
    let late = &m.saturation[2];
    assert!(
        late.share > 0.5,
        "saturated share after 20 s: {}",
        late.share
    );
    for fm in &m.followers {
        assert!(
            fm.max_ec_after > 0.5,
            "{} converged: {}",
            fm.name,
            fm.max_ec_after
        );
        assert!(fm.final_ec > 0.3, "{} final ‖E_c‖ {}", fm.name, fm.final_ec);
        assert!(fm.settle_time.is_none());
    }
}

#[test]
fn both_repairs_of_the_printed_alpha_converge() {
    for (ff, e2) in [
        (AlphaFeedforward::Xhat2, E2Reference::Alpha),
        (AlphaFeedforward::Raw, E2Reference::AlphaD),
        (AlphaFeedforward::Xhat2, E2Reference::AlphaD),
    ] {
        let mut s = Scenario::paper();
        s.simulation.horizon = 80.0;
        s.controller.alpha_feedforward = ff;
        s.controller.e2_reference = e2;
        let m = metrics_of(&s);
        for fm in &m.followers {
            assert!(
                fm.max_ec_after < 0.01,
                "{ff:?}/{e2:?}: {} max ‖E_c‖ after 40 s = {}",
                fm.name,
                fm.max_ec_after
            );
        }
        assert_eq!(
            m.saturation[2].saturated, 0,
            "{ff:?}/{e2:?} saturates after 20 s"
        );
    }
}

/// The closed loop with the RK4 plant still meets the paper's containment claim (the plant's
/// convergence order itself is tested in shoal-core's `plant` module).
#[test]
fn rk4_plant_meets_the_containment_claim() {
    let mut s = Scenario::paper();
    s.simulation.horizon = 60.0;
    s.simulation.integrator = Integrator::Rk4;
    let rk4 = metrics_of(&s);
    for a in &rk4.followers {
        assert!(a.max_ec_after < 0.01, "{}: {}", a.name, a.max_ec_after);
        assert!(
            a.max_hull_distance_after < 1e-9,
            "{}: {}",
            a.name,
            a.max_hull_distance_after
        );
    }
}

#[test]
fn model_mismatch_is_absorbed_by_the_observer() {
    // The controller believes paper_fit, the plant is do_pan (heavier in surge): the composite
    // disturbance grows by J (M_true⁻¹ − M_nom⁻¹) τ and the observer must still close the loop.
    let text = shoal_sim::PAPER_TOML.replace(
        "[vehicles.auv]\npreset = \"paper_fit\"",
        "[vehicles.auv]\npreset = \"paper_fit\"\n\n[vehicles.real]\npreset = \"do_pan\"",
    );
    let mut s = Scenario::from_toml(&text).unwrap();
    for f in &mut s.followers {
        f.true_vehicle = Some("real".into());
    }
    s.simulation.horizon = 60.0;
    let m = metrics_of(&s);
    for fm in &m.followers {
        assert!(fm.max_ec_after < 0.02, "{}: {}", fm.name, fm.max_ec_after);
    }
}
