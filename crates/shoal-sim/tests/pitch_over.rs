//! Pitching over: the paper fleet's Monte Carlo study (`scenarios/paper-sweep.toml`, starts
//! shifted by up to ±5 m) with the linear virtual control as printed and with the bounded one,
//! and the pitch-authority check of `shoal check` on the same set-ups.

use shoal_core::params::{EstimatorStart, EstimatorStep, VirtualControlForm};
use shoal_core::Vec5;
use shoal_sim::check::pitch_authority;
use shoal_sim::sweep::{run_sweep, seed_scenario, validate_spec, Shard, SweepRow};
use shoal_sim::Scenario;

fn sweep_scenario(form: VirtualControlForm) -> Scenario {
    let text = include_str!("../../../scenarios/paper-sweep.toml");
    let mut s = Scenario::from_toml(text).unwrap();
    s.controller.virtual_control = form;
    s
}

fn quantile(mut v: Vec<f64>, p: f64) -> f64 {
    assert!(!v.is_empty(), "no samples: not evaluated");
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

/// A quantity's values over the runs that settle in both sweeps: (first sweep, second sweep).
fn over_runs_settled_both(
    a: &[SweepRow],
    b: &[SweepRow],
    f: impl Fn(&SweepRow) -> Option<f64>,
) -> (Vec<f64>, Vec<f64>) {
    let both: Vec<(&SweepRow, &SweepRow)> = a
        .iter()
        .zip(b)
        .filter(|(x, y)| x.settle_time.is_some() && y.settle_time.is_some())
        .collect();
    assert!(both.len() >= 100, "{} runs settle both ways", both.len());
    both.iter()
        .map(|(x, y)| (f(x).unwrap(), f(y).unwrap()))
        .unzip()
}

fn failed_seeds(rows: &[SweepRow]) -> Vec<u64> {
    rows.iter().filter(|r| r.diverged).map(|r| r.seed).collect()
}

/// The 200 draws three ways: the linear form loses runs to a follower pitching over in the first
/// seconds; the bounded form loses none, and over the runs both complete its worst containment
/// error and its slowest settling are no worse; the upright form (the bound at 1.1 m/s, the
/// estimate started at each follower's own state and stepped implicitly) loses none either and
/// is no worse at every quantile of both.
#[test]
fn the_repairs_keep_every_run_of_the_paper_sweep_upright() {
    let none = |_: usize, _: usize| {};
    let linear = run_sweep(
        &sweep_scenario(VirtualControlForm::Linear),
        Shard::ALL,
        &none,
    )
    .unwrap();
    let bounded = run_sweep(
        &sweep_scenario(VirtualControlForm::Bounded),
        Shard::ALL,
        &none,
    )
    .unwrap();
    assert_eq!((linear.len(), bounded.len()), (200, 200));
    let failed: Vec<&SweepRow> = linear.iter().filter(|r| r.diverged).collect();
    assert!(failed.len() >= 20, "{} linear runs failed", failed.len());
    for r in &failed {
        assert_eq!(
            r.failure.as_deref(),
            Some("singular_pitch"),
            "seed {}",
            r.seed
        );
        assert!(r.failed_at.unwrap() < 10.0, "seed {}", r.seed);
    }
    let bounded_failed = failed_seeds(&bounded);
    assert!(
        bounded_failed.is_empty(),
        "bounded runs failed: {bounded_failed:?}"
    );

    let ec = |r: &SweepRow| Some(r.max_ec_after).filter(|x| x.is_finite());
    let settle = |r: &SweepRow| r.settle_time;
    let (ec_l, ec_b) = over_runs_settled_both(&linear, &bounded, ec);
    let (settle_l, settle_b) = over_runs_settled_both(&linear, &bounded, settle);
    for p in [0.5, 0.95, 1.0] {
        let (l, b) = (quantile(ec_l.clone(), p), quantile(ec_b.clone(), p));
        assert!(
            b <= l * 1.01,
            "max ‖E_c‖ after 40 s, quantile {p}: bounded {b} > linear {l}"
        );
    }
    for p in [0.95, 1.0] {
        let (l, b) = (quantile(settle_l.clone(), p), quantile(settle_b.clone(), p));
        assert!(
            b <= l,
            "settling time, quantile {p}: bounded {b} > linear {l}"
        );
    }

    // the upright form: the estimate started at each follower's own state, the bound at
    // 1.1 m/s and the estimator's sign terms taken at the step's end. No run pitches over, and
    // over the runs both complete every quantile of the settling time and of the worst
    // containment error after 40 s is no worse than the printed law's (measured: settling
    // 10.9 / 15.7 / 20.3 / 23.1 s against 14.0 / 15.8 / 32.7 / 51.2 s at p05 / p50 / p95 /
    // max; max ‖E_c‖ 0.5 / 0.6 / 0.7 / 0.8 mm against 5.8 / 5.9 / 6.0 / 860 mm)
    let mut upright = sweep_scenario(VirtualControlForm::Bounded);
    upright.controller.estimator_start = EstimatorStart::OwnState;
    upright.controller.estimator_step = EstimatorStep::Implicit;
    upright.controller.alpha_bound = Vec5::new(1.1, 1.1, 1.1, f64::INFINITY, f64::INFINITY);
    let upright = run_sweep(&upright, Shard::ALL, &none).unwrap();
    let upright_failed = failed_seeds(&upright);
    assert!(upright_failed.is_empty(), "runs failed: {upright_failed:?}");
    let (settle_l, settle_u) = over_runs_settled_both(&linear, &upright, settle);
    let (ec_l, ec_u) = over_runs_settled_both(&linear, &upright, ec);
    for p in [0.05, 0.5, 0.95, 1.0] {
        let (l, u) = (quantile(settle_l.clone(), p), quantile(settle_u.clone(), p));
        assert!(
            u <= l,
            "settling time, quantile {p}: upright {u} > linear {l}"
        );
        let (l, u) = (quantile(ec_l.clone(), p), quantile(ec_u.clone(), p));
        assert!(
            u <= l,
            "max ‖E_c‖ after 40 s, quantile {p}: upright {u} > linear {l}"
        );
    }
}

/// The paper scenario with the estimate started at each follower's own state and the bound at
/// 1.1 m/s meets every claim, and settles: the start changes the run (every ‖E_c(0)‖ is the
/// paper's, the chase is not).
#[test]
fn the_paper_scenario_meets_its_claims_with_the_own_state_start() {
    use shoal_sim::metrics::claims_table;
    use shoal_sim::{run, ClaimStatus, NullSink};
    let mut s = Scenario::from_toml(shoal_sim::PAPER_TOML).unwrap();
    let zero = s.validate().unwrap();
    s.controller.estimator_start = EstimatorStart::OwnState;
    s.controller.virtual_control = VirtualControlForm::Bounded;
    s.controller.alpha_bound = Vec5::new(1.1, 1.1, 1.1, f64::INFINITY, f64::INFINITY);
    let v = s.validate().unwrap();
    let m = run(&v, &mut NullSink, &mut |_, _| {}).unwrap();
    let rows = claims_table(&v, &m);
    let passed = rows
        .iter()
        .filter(|r| r.status == ClaimStatus::Pass)
        .count();
    for r in &rows {
        assert!(
            matches!(r.status, ClaimStatus::Pass | ClaimStatus::Info),
            "{r:?}"
        );
    }
    assert_eq!(passed, 19, "{rows:#?}");
    let m_zero = run(&zero, &mut NullSink, &mut |_, _| {}).unwrap();
    for (a, b) in m.followers.iter().zip(&m_zero.followers) {
        assert_eq!(a.ec0, b.ec0, "{}", a.name);
    }
    assert_ne!(m.fleet_settle_time(), m_zero.fleet_settle_time());
    assert!(m.fleet_settle_time().unwrap() < 20.0);
}

/// The check flags the follower that pitches over in the failing draws it is given, and
/// passes the paper's own set-up, both forms.
#[test]
fn the_pitch_authority_check_flags_the_failing_draws_and_passes_the_paper() {
    for form in [VirtualControlForm::Linear, VirtualControlForm::Bounded] {
        let mut paper = Scenario::from_toml(shoal_sim::PAPER_TOML).unwrap();
        paper.controller.virtual_control = form;
        let all = pitch_authority(&paper.validate().unwrap());
        assert_eq!(all.len(), 5);
        for p in &all {
            assert!(p.steady_holds() && p.chase_holds(), "{form:?}: {p:?}");
            assert!(p.margin > 100.0 && p.margin < 200.0, "{p:?}");
            assert!(
                p.steady_moment > 100.0,
                "the Munk load of the cruise: {p:?}"
            );
        }
    }
    // the first linear failures of the study: (seed, vehicle); the bounded form has none
    let s = sweep_scenario(VirtualControlForm::Linear);
    let spec = validate_spec(&s).unwrap();
    let none = |_: usize, _: usize| {};
    let rows = run_sweep(&s, Shard::ALL, &none).unwrap();
    let failing: Vec<(u64, String)> = rows
        .iter()
        .filter(|r| r.diverged)
        .take(12)
        .map(|r| (r.seed, r.failed_vehicle.clone().unwrap()))
        .collect();
    assert!(failing.len() >= 10);
    for (seed, vehicle) in &failing {
        let (_, model, _) = seed_scenario(&s, &spec, *seed).unwrap();
        let all = pitch_authority(&model);
        let p = all.iter().find(|p| &p.follower == vehicle).unwrap();
        assert!(
            !p.chase_holds(),
            "seed {seed}: {vehicle} not flagged: {p:?}"
        );
        assert!(p.behind > 0.0 && p.chase > p.surge_headroom, "{p:?}");
    }
    // with an input bound too small for the cruise, the steady part fails and names the vehicle
    let mut weak = Scenario::from_toml(shoal_sim::PAPER_TOML).unwrap();
    weak.controller.tau_max[3] = 100.0;
    let all = pitch_authority(&weak.validate().unwrap());
    assert!(
        all.iter().all(|p| !p.steady_holds() && p.margin < 0.0),
        "{all:?}"
    );
}

fn paper_csv(form: VirtualControlForm, bound: shoal_core::Vec5, horizon: f64) -> String {
    let mut s = Scenario::paper();
    s.simulation.horizon = horizon;
    s.controller.virtual_control = form;
    s.controller.alpha_bound = bound;
    let mut sink = shoal_sim::CsvSink::new(Vec::new());
    shoal_sim::run(&s.validate().unwrap(), &mut sink, &mut |_, _| {}).unwrap();
    String::from_utf8(sink.into_inner()).unwrap()
}

/// A bound the paper run never reaches leaves it unchanged byte for byte (σ and ρ are the
/// identity inside the knee); the default bound is reached in the first seconds (x̂(0) = 0 puts
/// e1(0) metres away) and changes the run (its claims: the examples tests).
#[test]
fn the_bounded_form_is_the_linear_run_byte_for_byte_while_the_bound_is_never_reached() {
    use shoal_core::params::default_alpha_bound;
    use shoal_core::Vec5;
    let linear = paper_csv(VirtualControlForm::Linear, default_alpha_bound(), 30.0);
    assert!(linear.lines().count() > 300);
    // |H1 e1| ≤ 5 · 30 m on every channel: a knee at 500 is never reached
    let wide = paper_csv(VirtualControlForm::Bounded, Vec5::repeat(1000.0), 30.0);
    assert!(wide == linear, "an unreached bound changed the run");
    let active = paper_csv(VirtualControlForm::Bounded, default_alpha_bound(), 30.0);
    assert!(
        active != linear,
        "the default bound is never reached in the paper run"
    );
}
