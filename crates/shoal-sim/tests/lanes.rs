//! Followers stepped four at a time in lanes (three, with a copy of the first, in a padded set)
//! equal the same followers stepped one at a time,
//! bit for bit: every sample of every step, with one thread and with two, in the printed form
//! and in the upright form, on a generated fleet whose followers differ in their true vehicle,
//! their disturbance, their in-degree and their heading (beyond π/4, where sin and cos go lane
//! by lane). A follower that fails in a lane is named as it is alone, at the same step.

use shoal_core::params::{
    AuxiliaryVariant, EstimatorStart, EstimatorStep, Reference, VirtualControlForm,
};
use shoal_core::plant::Integrator;
use shoal_sim::fleet::{Diagnostics, Fleet, FollowerSample, LeaderFeedChoice};
use shoal_sim::gen::{random_fleet, FleetSpec};
use shoal_sim::recorder::CsvSink;
use shoal_sim::run::Analysis;
use shoal_sim::scenario::DisturbanceSpec;
use shoal_sim::Scenario;

fn scenario_file(name: &str) -> Scenario {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join(format!("../../scenarios/{name}.toml"));
    Scenario::from_toml(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// A generated fleet of `n` followers made unlike each other: every third one's true vehicle
/// is Do & Pan's, every third the 1.3× heavier one (the nominal model stays the paper's); every
/// fifth has a formula disturbance of its own and every seventh none; every fourth starts
/// heading 2.5 rad off (its sin and cos leave the four-lane kernels).
fn mixed_fleet(n: usize) -> Scenario {
    let mut s = random_fleet(&FleetSpec {
        followers: n,
        leaders: 5,
        seed: 3,
        horizon: 10.0,
        mean_in_degree: 2.5,
    });
    let mismatch = scenario_file("mismatch");
    s.vehicles.extend(mismatch.vehicles.clone());
    for (k, f) in s.followers.iter_mut().enumerate() {
        f.true_vehicle =
            [None, Some("do_pan".to_string()), Some("heavy".to_string())][k % 3].clone();
        if k % 5 == 0 {
            f.disturbance = Some(mismatch.disturbance.clone());
        } else if k % 7 == 0 {
            f.disturbance = Some(DisturbanceSpec::None);
        }
        if k % 4 == 1 {
            f.eta0[4] += 2.5;
        }
    }
    s
}

/// The upright form: own-state start, implicit estimator step, bounded virtual control and
/// auxiliary system (the smooth bound's tanh and the bounded γ go through the lanes' masks).
fn upright(mut s: Scenario) -> Scenario {
    let c = &mut s.controller;
    c.estimator_start = EstimatorStart::OwnState;
    c.estimator_step = EstimatorStep::Implicit;
    c.virtual_control = VirtualControlForm::Bounded;
    c.alpha_bound = shoal_core::Vec5::new(1.1, 1.1, 1.1, f64::INFINITY, f64::INFINITY);
    c.auxiliary = AuxiliaryVariant::Bounded;
    s
}

/// Every number of a sample, as bits.
fn bits(s: &FollowerSample) -> Vec<u64> {
    let v = &s.vehicle;
    let vectors = [
        &v.eta_earth,
        &v.nu_body,
        &v.xhat1,
        &v.tau_applied,
        &v.tau_cmd,
        &v.q_true,
        &v.qhat,
        &s.eta_desired,
        &s.ec,
        &s.ee,
    ];
    let mut out: Vec<u64> = vectors
        .iter()
        .flat_map(|x| x.iter().map(|c| c.to_bits()))
        .collect();
    out.push(v.gamma_norm.to_bits());
    out.extend(v.saturated.iter().map(|&b| u64::from(b)));
    out
}

fn assert_same_samples(a: &Fleet, b: &Fleet, what: &str) {
    assert_eq!(a.samples().len(), b.samples().len());
    for (k, (x, y)) in a.samples().iter().zip(b.samples()).enumerate() {
        assert_eq!(bits(x), bits(y), "{what}: follower {k}");
    }
}

/// Steps a fleet in lanes and the same fleet one follower at a time, for `steps` steps, on a
/// pool of `threads`, comparing every sample of every step; returns how many followers were
/// in lanes and how many samples were compared.
fn compare(s: &Scenario, steps: usize, threads: usize) -> (usize, usize) {
    compare_validated(&s.validate().unwrap(), steps, threads)
}

/// [`compare`] of a validated scenario.
fn compare_validated(v: &shoal_sim::model::Model, steps: usize, threads: usize) -> (usize, usize) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let (mut lanes, mut alone) = (Fleet::new(v), Fleet::new(v));
    alone.set_lanes(false);
    let mut compared = 0;
    pool.install(|| {
        for n in 0..steps {
            lanes.step().unwrap();
            alone.step().unwrap();
            assert_same_samples(&lanes, &alone, &format!("{threads} threads, step {n}"));
            compared += lanes.samples().len();
        }
    });
    assert_eq!(alone.followers_in_lanes(), 0);
    (lanes.followers_in_lanes(), compared)
}

#[test]
fn a_mixed_fleet_in_lanes_equals_its_followers_stepped_alone_with_one_and_two_threads() {
    // 1 003 followers: 250 lane sets and a padded one of three; on the pool from 256 on
    let s = mixed_fleet(1003);
    for threads in [1, 2] {
        let (in_lanes, compared) = compare(&s, 400, threads);
        assert_eq!(in_lanes, 1003);
        assert_eq!(compared, 1003 * 400);
    }
}

/// Three followers left over after the sets of four are stepped in a padded set (its fourth
/// lane a copy of the first, which nothing reads); one or two are stepped alone. Either way
/// every sample equals the follower's stepped alone.
#[test]
fn fleets_of_every_size_up_to_nine_in_lanes_equal_their_followers_alone() {
    for n in 1..=9 {
        let (in_lanes, compared) = compare(&mixed_fleet(n), 1500, 1);
        let expected = [0, 0, 0, 3, 4, 4, 4, 7, 8, 8][n];
        assert_eq!((n, in_lanes), (n, expected));
        assert_eq!(compared, n * 1500);
    }
}

#[test]
fn a_formula_or_a_scaled_model_every_follower_shares_in_lanes_equals_them_alone() {
    // the fleet's model shared by all (each lane set evaluates it over its four lanes): the
    // mismatch scenario's formulas, then those scaled as a sweep scales a run's models (the
    // paper's built-in model scaled, and the formulas scaled)
    let mut s = mixed_fleet(40);
    s.disturbance = scenario_file("mismatch").disturbance;
    for f in &mut s.followers {
        f.disturbance = None;
    }
    let (in_lanes, _) = compare(&s, 500, 1);
    assert_eq!(in_lanes, 40);
    for formula in [false, true] {
        let mut s = s.clone();
        if !formula {
            s.disturbance = scenario_file("paper").disturbance;
        }
        let mut v = s.validate().unwrap();
        let shared: std::sync::Arc<dyn shoal_core::disturbance::DisturbanceModel> =
            std::sync::Arc::new(shoal_core::disturbance::ScaledDisturbance {
                factor: 1.37,
                inner: v.followers[0].disturbance.clone(),
            });
        for f in &mut v.followers {
            f.disturbance = shared.clone();
        }
        let (in_lanes, _) = compare_validated(&v, 500, 1);
        assert_eq!(in_lanes, 40, "formula {formula}");
    }
}

#[test]
fn the_upright_form_in_lanes_equals_its_followers_stepped_alone() {
    let s = upright(mixed_fleet(101));
    let (in_lanes, _) = compare(&s, 3000, 1);
    assert_eq!(in_lanes, 100);
}

#[test]
fn the_paper_fleet_steps_four_followers_in_lanes_and_equals_them_alone() {
    let mut s = Scenario::paper();
    s.simulation.horizon = 20.0;
    let (in_lanes, _) = compare(&s, 20_000, 1);
    assert_eq!(in_lanes, 4);
}

/// The diagnostics a step is asked for (the true Q and ‖γ‖ of one follower) are that
/// follower's, in a lane as alone; the others' are NaN: in a set of four, and in lane 0 of a
/// padded set (which its lane 3 repeats).
#[test]
fn diagnostics_of_one_follower_in_a_lane_are_its_own() {
    for (n, k) in [(12, 6), (7, 4)] {
        let v = mixed_fleet(n).validate().unwrap();
        let (mut lanes, mut alone) = (Fleet::new(&v), Fleet::new(&v));
        alone.set_lanes(false);
        for _ in 0..200 {
            lanes.step_with(Diagnostics::One(k)).unwrap();
            alone.step_with(Diagnostics::One(k)).unwrap();
            assert_same_samples(&lanes, &alone, &format!("Diagnostics::One({k})"));
        }
        assert_eq!(lanes.followers_in_lanes(), n);
        let s = lanes.samples();
        assert!(s[k].vehicle.q_true.iter().all(|q| q.is_finite()));
        assert!(s[k].vehicle.gamma_norm.is_finite());
        let (before, after) = (&s[k - 1].vehicle, &s[k + 1].vehicle);
        assert!(before.q_true.iter().all(|q| q.is_nan()) && after.gamma_norm.is_nan());
    }
}

/// The mismatch example's vehicle with a flipped restoring moment, its Munk moment flipped too,
/// pitches over at t ≈ 2.41 s; put in a fleet of eight (lane 2 of the first set) or of seven
/// (lane 0 of the padded set, which its lane 3 repeats, or its lane 2), its run stops at the
/// same step with the same error in lanes as alone, its estimators stepped ahead with the
/// leaders or with their followers, and it is the one named.
#[test]
fn a_follower_failing_in_a_lane_is_named_at_the_same_step_as_alone() {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/mismatch.toml");
    let text = std::fs::read_to_string(p).unwrap();
    let flipped_munk = "munk_sign = 1.0     # -1 too";
    assert_eq!(text.matches(flipped_munk).count(), 1);
    let base = Scenario::from_toml(&text.replace(flipped_munk, "munk_sign = -1.0    #")).unwrap();
    assert_eq!(base.simulation.integrator, Integrator::Euler);
    for (fleet_size, position) in [(8, 2), (7, 4), (7, 6)] {
        let mut s = base.clone();
        let flipped = s.followers.remove(4);
        // more followers, then the flipped one at its position
        for i in 0..fleet_size - 5 {
            let mut f = s.followers[0].clone();
            f.name = format!("F{}", 6 + i);
            f.eta0[0] += 5.0 * (i + 1) as f64;
            s.graph.edges.push(format!("{} <- L6, F1", f.name));
            s.followers.push(f);
        }
        s.followers.insert(position, flipped.clone());
        let v = s.validate().unwrap();
        // (each with its estimators stepped ahead with the leaders, and with its followers)
        let run = |lanes: bool, feed: LeaderFeedChoice| {
            let mut fleet = Fleet::new(&v);
            fleet.set_lanes(lanes);
            fleet.set_leader_feed(feed);
            for n in 0..10_000 {
                if let Err(e) = fleet.step() {
                    let ahead = fleet.estimators_stepped_ahead();
                    assert_eq!(ahead, feed == LeaderFeedChoice::Ahead, "at {position}");
                    return (n, e, fleet.followers_in_lanes());
                }
            }
            panic!("no follower failed in 10 s: not evaluated");
        };
        let (n_lanes, e_lanes, in_lanes) = run(true, LeaderFeedChoice::Ahead);
        assert_eq!(in_lanes, fleet_size);
        assert_eq!(e_lanes.vehicle, flipped.name, "at {position}");
        for (lanes, feed) in [
            (true, LeaderFeedChoice::Inline),
            (false, LeaderFeedChoice::Ahead),
            (false, LeaderFeedChoice::Inline),
        ] {
            let (n, e, _) = run(lanes, feed);
            let what = format!("at {position}, lanes {lanes}, {feed:?}");
            assert_eq!((n_lanes, &e_lanes), (n, &e), "{what}");
        }
    }
}

/// Two followers of one lane set failing in the same step at different checks: the flipped
/// vehicle of the test above (lane 2) at its measurement's pitch, and lane 0 (a lower index)
/// only at its plant, whose disturbance turns NaN from that step on. Stepped alone, the fleet
/// names the lower index; in lanes every lane finishes the step, and the same follower is named
/// with the same error.
#[test]
fn two_followers_failing_at_different_checks_of_one_step_name_the_lower_in_lanes_as_alone() {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/mismatch.toml");
    let text = std::fs::read_to_string(p).unwrap();
    let flipped_munk = "munk_sign = 1.0     # -1 too";
    let mut s = Scenario::from_toml(&text.replace(flipped_munk, "munk_sign = -1.0    #")).unwrap();
    let flipped = s.followers.remove(4);
    s.followers.insert(2, flipped.clone());
    let run = |s: &Scenario, lanes: bool| {
        let v = s.validate().unwrap();
        let mut fleet = Fleet::new(&v);
        fleet.set_lanes(lanes);
        let mut t_before = f64::NAN;
        for n in 0..10_000 {
            let t = fleet.time();
            if let Err(e) = fleet.step() {
                return (n, e, t_before, fleet.followers_in_lanes());
            }
            t_before = t;
        }
        panic!("no follower failed in 10 s: not evaluated");
    };
    let (n_flip, e_flip, t_before, _) = run(&s, false);
    assert_eq!(e_flip.vehicle, flipped.name);
    assert!(matches!(
        e_flip.cause,
        shoal_core::CoreError::SingularPitch { .. }
    ));
    // lane 0's τ_d,u: finite up to the step before, NaN at the flipped vehicle's failing step
    // (state-dependent, so evaluated in the step, not ahead as a time part)
    s.followers[0].disturbance = Some(DisturbanceSpec::Formula {
        u: format!("sqrt({t_before} - t + 0*u)"),
        v: "0".into(),
        w: "0".into(),
        q: "0".into(),
        r: "0".into(),
    });
    let (n_alone, e_alone, _, _) = run(&s, false);
    let (n_lanes, e_lanes, _, in_lanes) = run(&s, true);
    assert_eq!(in_lanes, 4);
    assert_eq!(n_alone, n_flip, "both fail in the same step");
    assert_eq!(e_alone.vehicle, s.followers[0].name);
    assert!(
        matches!(
            e_alone.cause,
            shoal_core::CoreError::NonFinite {
                quantity: "nu_body",
                ..
            }
        ),
        "lane 0 fails at its plant: {e_alone}"
    );
    // (the cause holds a NaN, which equals nothing: compared as printed)
    assert_eq!(
        (n_lanes, format!("{e_lanes:?}")),
        (n_alone, format!("{e_alone:?}"))
    );
}

/// What lanes cannot step is stepped alone: RK4, the centralised reference, a network other
/// than the ideal one.
#[test]
fn fleets_lanes_cannot_step_are_stepped_one_follower_at_a_time() {
    let mut rk4 = Scenario::paper();
    rk4.simulation.integrator = Integrator::Rk4;
    let mut centralised = Scenario::paper();
    centralised.controller.reference = Reference::Centralised;
    let acoustic = scenario_file("acoustic");
    for s in [rk4, centralised, acoustic] {
        let mut fleet = Fleet::new(&s.validate().unwrap());
        fleet.step().unwrap();
        assert_eq!(fleet.followers_in_lanes(), 0, "{}", s.name);
    }
}

/// The CSV and the metrics (as summary.json writes them) of a run's steps
/// ([`Analysis::step_fleet`], the step of `shoal run`) of `v`, in lanes or one follower at a
/// time, on a pool of `threads` (stepping its followers there if `parallel`).
fn analysed(
    v: &shoal_sim::Model,
    lanes: bool,
    (threads, parallel): (usize, bool),
) -> (String, String, usize) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let mut sink = CsvSink::new(Vec::new());
    let mut fleet = Fleet::new(v);
    fleet.set_lanes(lanes);
    fleet.set_parallel(parallel);
    let metrics = pool.install(|| {
        let mut analysis = Analysis::new(v, &mut sink).unwrap();
        let mut ages = Vec::new();
        for n in 0..=v.simulation.steps {
            analysis.step_fleet(n, &mut fleet, &mut ages).unwrap();
        }
        analysis.finish().unwrap()
    });
    let csv = String::from_utf8(sink.into_inner()).unwrap();
    let json = serde_json::to_string(&metrics).unwrap();
    (csv, json, fleet.followers_in_lanes())
}

/// A run whose lane sets fold their followers' metrics in as they step (writing their samples
/// only on recorded steps and for the observer claim's follower) gives the CSV and the metrics
/// of the same run stepped one follower at a time, byte for byte: stepped on one thread, on a
/// pool of one and of two (where each task folds its sets in): with windows that open during the run, a
/// settle tolerance crossed, saturated channels and an observer claim on a follower in a lane.
#[test]
fn metrics_folded_in_lanes_equal_the_per_follower_fold_in_a_run() {
    let mut s = mixed_fleet(259);
    s.simulation.horizon = 1.0;
    s.simulation.record_every = 0.1;
    let c = &mut s.claims;
    (c.containment_after, c.estimation_after) = (Some(0.3), Some(0.2));
    c.saturation_free_after = Some(0.5);
    c.saturation_windows = vec![0.0, 0.25, 0.6];
    c.settle_tolerance = 5.0;
    c.observer = Some(shoal_sim::scenario::ObserverClaimSpec {
        // lane 0 of the padded set, which its lane 3 repeats
        follower: s.followers[256].name.clone(),
        channel: "y".into(),
        after: 0.4,
        bound: 1e9,
    });
    let v = s.validate().unwrap();
    for threads in [(1, false), (1, true), (2, true)] {
        let (csv_alone, json_alone, none) = analysed(&v, false, threads);
        let (csv_lanes, json_lanes, in_lanes) = analysed(&v, true, threads);
        assert_eq!((none, in_lanes), (0, 259), "64 sets and a padded one");
        assert_eq!(
            csv_lanes.lines().count(),
            12,
            "a header and rows at 0, 0.1, …, 1 s"
        );
        assert!(csv_lanes == csv_alone, "{threads:?}: the CSV differs");
        assert_eq!(json_lanes, json_alone, "{threads:?}");
        // (the run saturates, crosses the tolerance and measures the observer)
        let m: serde_json::Value = serde_json::from_str(&json_lanes).unwrap();
        let sat = m["saturation"].as_array().unwrap();
        assert!(
            sat.iter().all(|w| w["saturated"].as_u64() > Some(0)),
            "{sat:?}"
        );
        assert!(m["samples"]["observer"].as_u64() > Some(0));
        let settled = m["followers"].as_array().unwrap().iter();
        let settled = settled.filter(|f| f["settle_time"].as_f64() > Some(0.0));
        assert!(settled.count() > 10, "some followers settle during the run");
    }
}
