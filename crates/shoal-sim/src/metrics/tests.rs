//! The accumulator, the hull tracker and the claims table on samples written by hand, with
//! every expected number worked out beside it.

use super::*;
use crate::model::{Claims, ObserverClaim};
use crate::vehicle::VehicleStep;
use crate::Scenario;

fn v5(x: [f64; 5]) -> Vec5 {
    Vec5::from_column_slice(&x)
}

const ZERO: [f64; 5] = [0.0; 5];

#[derive(Clone, Copy)]
/// One follower's sample: E_c, E_e, τ applied, the saturated channels, and ω3 and Q.
struct S {
    ec: [f64; 5],
    ee: [f64; 5],
    tau: [f64; 5],
    sat: [bool; 5],
    qhat: [f64; 5],
    q: [f64; 5],
}

const QUIET: S = S {
    ec: ZERO,
    ee: ZERO,
    tau: ZERO,
    sat: [false; 5],
    qhat: ZERO,
    q: ZERO,
};

impl S {
    fn sample(&self) -> FollowerSample {
        FollowerSample {
            vehicle: VehicleStep {
                tau_applied: v5(self.tau),
                saturated: self.sat,
                qhat: v5(self.qhat),
                q_true: v5(self.q),
                ..Default::default()
            },
            ec: v5(self.ec),
            ee: v5(self.ee),
            ..Default::default()
        }
    }
}

/// The paper's fleet (five followers, τ_max = 300 in every channel) with dt = 0.5 s, a 2 s
/// horizon and claims whose windows split the four or five steps.
fn model(observer: ObserverClaim) -> Model {
    let mut s = Scenario::paper();
    s.simulation.horizon = 2.0;
    let mut v = s.validate().unwrap();
    // the accumulator reads only dt, the horizon, τ_max, the names and the claims
    v.simulation.dt = 0.5;
    v.claims = Claims {
        ec0: vec![Some(5.0), Some(1.0), None, None, None],
        ec0_tolerance: 1e-9,
        containment_after: 1.0,
        containment_bound: Some(1.0),
        hull_bound: Some(0.3),
        estimation_after: 0.5,
        estimation_bound: Some(3.0),
        saturation_free_after: 1.0,
        saturation_free_claimed: true,
        observer: Some(observer),
        settle_tolerance: 1.0,
        saturation_windows: vec![0.0, 1.0],
        saturation_share_reference: Some(vec![0.5, 0.25]),
    };
    v
}

const OBSERVER: ObserverClaim = ObserverClaim {
    follower: 2,
    channel: 1,
    after: 0.5,
    bound: 0.75,
};

/// Steps t = 0, 0.5, 1, 1.5 of three followers that do something (the other two are quiet).
fn steps() -> Vec<[S; 3]> {
    vec![
        [
            // F1: ‖E_c‖ 5, ‖E_e‖ 1, ‖τ‖ 10
            S {
                ec: [3.0, 4.0, 0.0, 0.0, 0.0],
                ee: [0.0, 0.0, 1.0, 0.0, 0.0],
                tau: [10.0, 0.0, 0.0, 0.0, 0.0],
                ..QUIET
            },
            // F2: ‖E_c‖ 1 (at the settle tolerance: unsettled), all five channels saturated
            S {
                ec: [0.0, 1.0, 0.0, 0.0, 0.0],
                sat: [true; 5],
                ..QUIET
            },
            // F3: an observer error of 9 before the claim's time
            S {
                qhat: [0.0, 9.0, 0.0, 0.0, 0.0],
                ..QUIET
            },
        ],
        [
            // F1: ‖E_c‖ 2, ‖E_e‖ 3, ‖τ‖ 40, one channel saturated
            S {
                ec: [0.0, 0.0, 0.0, 2.0, 0.0],
                ee: [0.0, 0.0, 0.0, 0.0, 3.0],
                tau: [0.0, -40.0, 0.0, 0.0, 0.0],
                sat: [true, false, false, false, false],
                ..QUIET
            },
            // F2: |τ| 400, beyond τ_max
            S {
                tau: [0.0, 0.0, -400.0, 0.0, 0.0],
                ..QUIET
            },
            // F3: |ω3 − Q| = |1 − 0.75| = 0.25 in the claim's channel (and 5 in another)
            S {
                qhat: [0.0, 1.0, 5.0, 0.0, 0.0],
                q: [0.0, 0.75, 0.0, 0.0, 0.0],
                ..QUIET
            },
        ],
        [
            // F1: ‖E_c‖ 0.5, ‖E_e‖ 2, ‖τ‖ 30, two channels saturated
            S {
                ec: [0.5, 0.0, 0.0, 0.0, 0.0],
                ee: [0.0, 2.0, 0.0, 0.0, 0.0],
                tau: [0.0, 0.0, 30.0, 0.0, 0.0],
                sat: [true, true, false, false, false],
                ..QUIET
            },
            // F2: ‖E_e‖ 3.5, |τ| 20
            S {
                ee: [0.0, 0.0, 0.0, 3.5, 0.0],
                tau: [0.0, 0.0, 0.0, 20.0, 0.0],
                ..QUIET
            },
            // F3: Q unknown: no observer sample
            S {
                qhat: [0.0, 3.0, 0.0, 0.0, 0.0],
                q: [0.0, f64::NAN, 0.0, 0.0, 0.0],
                ..QUIET
            },
        ],
        [
            // F1: ‖E_c‖ 0.25, ‖E_e‖ 0.5, |τ| 300 = τ_max (within), one channel saturated
            S {
                ec: [0.0, 0.0, 0.0, 0.0, 0.25],
                ee: [0.5, 0.0, 0.0, 0.0, 0.0],
                tau: [0.0, 0.0, 0.0, 0.0, 300.0],
                sat: [false, false, false, false, true],
                ..QUIET
            },
            // F2: ‖E_c‖ 1 at the last step
            S {
                ec: [0.0, 0.0, 0.0, 1.0, 0.0],
                ..QUIET
            },
            // F3: |ω3 − Q| = |−0.5 − 0.25| = 0.75
            S {
                qhat: [0.0, -0.5, 0.0, 0.0, 0.0],
                q: [0.0, 0.25, 0.0, 0.0, 0.0],
                ..QUIET
            },
        ],
    ]
}

/// The five followers' samples: the first ones given, the rest quiet.
fn samples(first: &[S]) -> Vec<FollowerSample> {
    let mut out: Vec<FollowerSample> = first.iter().map(S::sample).collect();
    out.resize(5, QUIET.sample());
    out
}

/// The hull distances of the recorded steps t = 0, 1, 1.5.
fn hull(acc: &MetricsAccumulator) -> HullStats {
    let mut hull = acc.hull_stats();
    hull.update(0.0, &[0.9, 0.1, 0.0, 0.0, 0.0]);
    hull.update(1.0, &[0.2, 0.05, 0.0, 0.0, 0.0]);
    hull.update(1.5, &[0.1, 0.3, 0.0, 0.0, 0.0]);
    hull
}

fn run(v: &Model) -> RunMetrics {
    let mut acc = MetricsAccumulator::new(v);
    assert_eq!(acc.followers(), 5);
    for (n, step) in steps().iter().enumerate() {
        acc.update(n as f64 * 0.5, &samples(step));
    }
    let hull = hull(&acc);
    acc.finish(&hull)
}

#[test]
fn the_accumulator_folds_every_step_into_the_metrics_worked_out_by_hand() {
    let m = run(&model(OBSERVER));
    let [f1, f2, f3, f4, _] = &m.followers[..] else {
        panic!("five followers");
    };
    assert_eq!((m.steps, m.t_end), (4, 1.5));
    // t ≥ 1 (containment, saturation): 2 steps; t ≥ 0.5 (estimation): 3; observer: t = 0.5 and
    // 1.5 (Q unknown at 1)
    assert_eq!(
        m.samples,
        WindowSamples {
            containment: 2,
            containment_recorded: 2,
            estimation: 3,
            saturation_free: 2,
            observer: 2,
        }
    );

    assert_eq!(f1.ec0, 5.0);
    assert_eq!(f1.final_ec, 0.25);
    assert_eq!(f1.iae_ec, (5.0 + 2.0 + 0.5 + 0.25) * 0.5);
    assert_eq!(f1.effort, (10.0 + 40.0 + 30.0 + 300.0) * 0.5);
    assert_eq!(f1.max_ec_after, 0.5);
    assert_eq!(f1.max_ee_after, 3.0);
    assert_eq!((f1.max_abs_tau, f1.max_abs_tau_after), (300.0, 300.0));
    assert!(f1.within_bounds, "|τ| = τ_max is within the bound");
    assert_eq!(f1.saturated_after, 3, "2 at t = 1 and 1 at t = 1.5");
    // last ‖E_c‖ ≥ 1 at t = 0.5: settled from the next step
    assert_eq!(f1.settle_time, Some(1.0));
    assert_eq!(
        (f1.final_hull_distance, f1.max_hull_distance_after),
        (0.1, 0.2)
    );

    assert_eq!(f2.ec0, 1.0);
    assert_eq!(f2.iae_ec, (1.0 + 0.0 + 0.0 + 1.0) * 0.5);
    assert_eq!(f2.effort, (400.0 + 20.0) * 0.5);
    assert_eq!(f2.max_ec_after, 1.0);
    assert_eq!(f2.max_ee_after, 3.5);
    assert_eq!((f2.max_abs_tau, f2.max_abs_tau_after), (400.0, 20.0));
    assert!(!f2.within_bounds);
    assert_eq!(f2.saturated_after, 0, "its saturated step is before t = 1");
    assert_eq!(f2.settle_time, None, "‖E_c‖ = tolerance at the last step");
    assert_eq!(
        (f2.final_hull_distance, f2.max_hull_distance_after),
        (0.3, 0.3)
    );

    // never above the tolerance: settled from the start
    assert_eq!((f3.settle_time, f4.settle_time), (Some(0.0), Some(0.0)));
    assert_eq!((f3.max_ec_after, f3.max_abs_tau_after), (0.0, 0.0));
    assert!(f1.missing.is_empty() && f2.missing.is_empty());

    // windows [0, 1) and [1, 2]: 10 steps × 5 channels each; saturated 5 + 1 and 2 + 1
    let windows: Vec<_> = m
        .saturation
        .iter()
        .map(|w| (w.from, w.to, w.saturated, w.total, w.share))
        .collect();
    assert_eq!(
        windows,
        [(0.0, 1.0, 6, 50, 0.12), (1.0, 2.0, 3, 50, 0.06)],
        "{:?}",
        m.saturation
    );
    assert_eq!(m.saturated_share, 9.0 / 100.0);
    assert_eq!(m.observer_max_error, Some(0.75));

    assert_eq!(m.fleet_max(|f| f.max_abs_tau), 400.0);
    assert_eq!(m.fleet_sum(|f| f.effort), 190.0 + 210.0);
    assert_eq!(m.fleet_settle_time(), None, "F2 never settles");
}

/// The metrics of followers folded four at a time in lanes ([`LaneMetrics`], as a fleet's
/// lane set folds them as it steps) are those of the per-follower fold, bit for bit, on the
/// steps worked out by hand (windows opening during the run, a follower at the settle
/// tolerance, |τ| beyond τ_max and at it, saturated channels, the observer claim): the first
/// four followers in one set, the fifth folded per follower.
#[test]
fn metrics_folded_in_lanes_are_those_of_the_per_follower_fold() {
    use shoal_core::lane::{gather5, Mask4};
    let v = model(OBSERVER);
    let mut acc = MetricsAccumulator::new(&v);
    for (n, step) in steps().iter().enumerate() {
        let t = n as f64 * 0.5;
        let samples = samples(step);
        let four: [&FollowerSample; 4] = std::array::from_fn(|i| &samples[i]);
        let (ec, ee) = (gather5(four.map(|s| &s.ec)), gather5(four.map(|s| &s.ee)));
        let tau = gather5(four.map(|s| &s.vehicle.tau_applied));
        let saturated: [Mask4; 5] =
            std::array::from_fn(|c| Mask4::from_bools(four.map(|s| s.vehicle.saturated[c])));
        let fold = acc.lane_fold(t).expect("no data is missing");
        fold.sets.resize_with(1, LaneMetrics::default);
        let lane_saturated = fold.sets[0].fold(&fold.step, (&ec, &ee, &tau), &saturated, 4);
        acc.update_after_lanes(t, &samples, lane_saturated);
    }
    let hull = hull(&acc);
    let in_lanes = serde_json::to_string(&acc.finish(&hull)).unwrap();
    assert_eq!(
        in_lanes,
        serde_json::to_string(&run(&model(OBSERVER))).unwrap()
    );
}

#[test]
fn fleet_wide_values_are_the_worst_follower_and_nan_when_one_is_not_measured() {
    let mut m = run(&model(OBSERVER));
    m.followers[1].settle_time = Some(0.5);
    assert_eq!(m.fleet_settle_time(), Some(1.0), "F1's 1 s is the latest");
    m.followers[0].settle_time = Some(0.0);
    assert_eq!(m.fleet_settle_time(), Some(0.5));
    assert_eq!(m.fleet_max(|f| f.max_ee_after), 3.5);
    m.followers[3].max_ee_after = f64::NAN;
    assert!(m.fleet_max(|f| f.max_ee_after).is_nan());
    m.followers[3].max_ee_after = 0.0;
    m.followers[4].max_ee_after = f64::NAN;
    assert!(
        m.fleet_max(|f| f.max_ee_after).is_nan(),
        "the last follower"
    );
}

#[test]
fn the_observer_claim_reads_its_follower_from_its_time_on() {
    let acc = MetricsAccumulator::new(&model(OBSERVER));
    assert_eq!(acc.observed_follower(0.25), None);
    assert_eq!(acc.observed_follower(0.5), Some(2));
    let mut v = model(OBSERVER);
    v.claims.observer = None;
    assert_eq!(MetricsAccumulator::new(&v).observed_follower(1.0), None);
}

fn row<'a>(rows: &'a [ClaimRow], quantity: &str) -> &'a ClaimRow {
    rows.iter()
        .find(|r| r.quantity.starts_with(quantity))
        .unwrap_or_else(|| panic!("no row {quantity:?} in {rows:#?}"))
}

fn verdict(rows: &[ClaimRow], quantity: &str) -> (String, ClaimStatus) {
    let r = row(rows, quantity);
    (r.measured.clone(), r.status)
}

fn s(measured: &str, status: ClaimStatus) -> (String, ClaimStatus) {
    (measured.to_string(), status)
}

#[test]
fn the_claims_table_judges_each_claim_at_its_bound() {
    use ClaimStatus::{Fail, Info, Pass};
    let v = model(OBSERVER);
    let m = run(&v);
    let rows = claims_table(&v, &m);
    assert_eq!(verdict(&rows, "‖E_c(0)‖ F1"), s("5.000000", Pass));
    assert_eq!(verdict(&rows, "‖E_c(0)‖ F2"), s("1.000000", Pass));
    assert!(!rows.iter().any(|r| r.quantity.starts_with("‖E_c(0)‖ F3")));
    // containment: < 1 (F2's 1 fails); estimation: ≤ 3 (F1's 3 passes)
    assert_eq!(verdict(&rows, "max ‖E_c‖ F1, t ≥ 1 s"), s("0.50000", Pass));
    assert_eq!(verdict(&rows, "max ‖E_c‖ F2, t ≥ 1 s"), s("1.00000", Fail));
    assert_eq!(
        verdict(&rows, "max ‖E_e‖ F1, t ≥ 0.5 s"),
        s("3.00000", Pass)
    );
    assert_eq!(
        verdict(&rows, "max ‖E_e‖ F2, t ≥ 0.5 s"),
        s("3.50000", Fail)
    );
    // hull: < 0.3 (F2's 0.3 fails)
    assert_eq!(
        verdict(&rows, "max distance to the leaders' hull"),
        s("3.00e-1 m (F2)", Fail)
    );
    let tau = row(&rows, "max |τ|, all followers");
    assert_eq!(
        (tau.expected.as_str(), tau.measured.as_str(), tau.status),
        ("≤ τ_max (300)", "400.00", Fail)
    );
    assert_eq!(
        verdict(&rows, "saturated input samples, t ≥ 1 s"),
        s("3", Fail)
    );
    // observer: < 0.75 (0.75 fails)
    assert_eq!(verdict(&rows, "max |ω3,y − Q_y| F3"), s("0.75000", Fail));
    let w0 = row(&rows, "saturated share 0–1 s");
    assert_eq!(
        (w0.expected.as_str(), w0.measured.as_str(), w0.status),
        ("50 % (reference)", "12.0 %", Info)
    );
    assert_eq!(verdict(&rows, "saturated share 1–2 s"), s("6.0 %", Info));
    assert_eq!(verdict(&rows, "max |τ|, t ≥ 1 s"), s("300.0", Info));
    assert_eq!(verdict(&rows, "all ‖E_c‖ < 1 from"), s("never", Info));
    assert_eq!(
        ClaimTally::of(&rows),
        ClaimTally {
            passed: 10,
            failed: 6,
            not_evaluated: 0
        }
    );

    // the same run against looser bounds: each claim that failed at its bound passes
    let mut loose = v.clone();
    loose.claims.containment_bound = Some(1.5);
    loose.claims.estimation_bound = Some(4.0);
    loose.claims.hull_bound = Some(0.5);
    loose.claims.observer = Some(ObserverClaim {
        bound: 1.0,
        ..OBSERVER
    });
    loose.claims.ec0 = vec![Some(5.0 + 2e-9), Some(1.0 - 0.5e-9), None, None, None];
    loose.claims.saturation_share_reference = None;
    let rows = claims_table(&loose, &m);
    assert_eq!(verdict(&rows, "‖E_c(0)‖ F1"), s("5.000000", Fail));
    assert_eq!(verdict(&rows, "‖E_c(0)‖ F2"), s("1.000000", Pass));
    assert_eq!(verdict(&rows, "max ‖E_c‖ F2, t ≥ 1 s"), s("1.00000", Pass));
    assert_eq!(
        verdict(&rows, "max ‖E_e‖ F2, t ≥ 0.5 s"),
        s("3.50000", Pass)
    );
    assert_eq!(
        verdict(&rows, "max distance to the leaders' hull"),
        s("3.00e-1 m (F2)", Pass)
    );
    assert_eq!(verdict(&rows, "max |ω3,y − Q_y| F3"), s("0.75000", Pass));
    assert_eq!(row(&rows, "saturated share 0–1 s").expected, "—");
    // and tighter ones: what passed fails
    let mut tight = v.clone();
    tight.claims.containment_bound = Some(0.5);
    tight.claims.estimation_bound = Some(2.9);
    tight.claims.observer = Some(ObserverClaim {
        bound: 0.5,
        ..OBSERVER
    });
    let rows = claims_table(&tight, &m);
    assert_eq!(verdict(&rows, "max ‖E_c‖ F1, t ≥ 1 s"), s("0.50000", Fail));
    assert_eq!(
        verdict(&rows, "max ‖E_e‖ F1, t ≥ 0.5 s"),
        s("3.00000", Fail)
    );
    assert_eq!(verdict(&rows, "max |ω3,y − Q_y| F3"), s("0.75000", Fail));

    // a fleet that settles and stays within its bounds
    let mut settled = m.clone();
    settled.followers[1].settle_time = Some(0.5);
    for f in &mut settled.followers {
        f.within_bounds = true;
        f.saturated_after = 0;
    }
    let rows = claims_table(&v, &settled);
    assert_eq!(verdict(&rows, "all ‖E_c‖ < 1 from"), s("1.00 s", Info));
    assert_eq!(verdict(&rows, "max |τ|, all followers").1, Pass);
    assert_eq!(
        verdict(&rows, "saturated input samples, t ≥ 1 s"),
        s("0", Pass)
    );
}

#[test]
fn a_run_that_ends_before_a_window_leaves_its_claims_not_evaluated() {
    let v = model(OBSERVER);
    let mut acc = MetricsAccumulator::new(&v);
    let steps = steps();
    // t = 0 only: before the containment, estimation, saturation and observer windows
    acc.update(0.0, &samples(&steps[0]));
    let mut hull = acc.hull_stats();
    hull.update(0.0, &[0.9, 0.1, 0.0, 0.0, 0.0]);
    let m = acc.finish(&hull);
    assert!(m.followers[0].max_ec_after.is_nan());
    assert!(m.followers[0].max_ee_after.is_nan());
    assert!(m.followers[0].max_abs_tau_after.is_nan());
    assert!(m.followers[0].max_hull_distance_after.is_nan());
    assert_eq!(m.followers[0].final_hull_distance, 0.9);
    assert_eq!(m.observer_max_error, None);
    assert!(m.saturation[1].share.is_nan(), "{:?}", m.saturation);
    let rows = claims_table(&v, &m);
    for quantity in [
        "max ‖E_c‖ F1",
        "max ‖E_e‖ F2",
        "max distance to the leaders' hull",
        "saturated input samples",
        "max |ω3,y − Q_y| F3",
    ] {
        let r = row(&rows, quantity);
        assert_eq!(
            (r.status, r.pass, r.measured.as_str()),
            (ClaimStatus::NotEvaluated, None, "—"),
            "{r:?}"
        );
        let note = r.note.as_deref().unwrap();
        assert!(note.contains("the run ends at 0 s"), "{note}");
    }
    // an information row without a sample says so, and is no claim
    for quantity in ["saturated share 1–2 s", "max |τ|, t ≥ 1 s"] {
        let r = row(&rows, quantity);
        assert_eq!((r.status, r.measured.as_str()), (ClaimStatus::Info, "—"));
        assert!(r.note.is_some(), "{r:?}");
    }
    assert_eq!(
        verdict(&rows, "saturated share 0–1 s"),
        s("20.0 %", ClaimStatus::Info)
    );
    let tally = ClaimTally::of(&rows);
    // 5 + 1 + 5 + 1 + 1 not evaluated; E_c(0) twice and |τ| ≤ τ_max judged
    assert_eq!((tally.not_evaluated, tally.claims()), (13, 16));
    assert!(!tally.all_passed());
}

#[test]
fn no_sample_at_all_is_no_saturated_share() {
    let v = model(OBSERVER);
    let acc = MetricsAccumulator::new(&v);
    let hull = acc.hull_stats();
    let m = acc.finish(&hull);
    assert_eq!(m.steps, 0);
    assert!(m.saturated_share.is_nan(), "{}", m.saturated_share);
}

#[test]
fn a_followers_missing_steps_are_left_out_and_named() {
    // F1's data is missing at t = 0.5 and 1 and again at the last step, t = 2; at those
    // steps its samples hold values no metric may show
    let v = model(ObserverClaim {
        follower: 0,
        after: 0.25,
        channel: 0,
        bound: 1.0,
    });
    let loud = S {
        ec: [1e6; 5],
        ee: [1e6; 5],
        tau: [1e6; 5],
        sat: [true; 5],
        qhat: [1e6; 5],
        q: ZERO,
    };
    let present = |ec: f64, qhat: f64| S {
        ec: [ec, 0.0, 0.0, 0.0, 0.0],
        tau: [ec, 0.0, 0.0, 0.0, 0.0],
        qhat: [qhat, 0.0, 0.0, 0.0, 0.0],
        ..QUIET
    };
    let f1 = [
        (present(2.0, 9.0), false),
        (loud, true),
        (loud, true),
        (present(0.5, 0.5), false),
        (loud, true),
    ];
    let mut acc = MetricsAccumulator::new(&v);
    for (n, (s, absent)) in f1.iter().enumerate() {
        // a slice shorter than the fleet: the others are present
        acc.update_with_absent(n as f64 * 0.5, &samples(&[*s]), &[*absent]);
    }
    let mut hull = acc.hull_stats();
    hull.update(1.0, &[0.0; 5]);
    hull.update(2.0, &[0.0; 5]);
    let m = acc.finish(&hull);
    let f = &m.followers[0];
    assert_eq!(f.missing, vec![[0.5, 1.0], [2.0, 2.0]]);
    assert_eq!(f.ec0, 2.0);
    assert!(f.final_ec.is_nan(), "missing at the last step");
    assert_eq!(f.iae_ec, (2.0 + 0.5) * 0.5);
    assert_eq!(f.effort, (2.0 + 0.5) * 0.5);
    assert_eq!((f.max_abs_tau, f.max_ec_after), (2.0, 0.5));
    assert!(f.within_bounds);
    assert_eq!(f.saturated_after, 0);
    assert_eq!(f.settle_time, None, "a missing step counts as unsettled");
    // the observer's samples: t = 1.5 only (t = 0 is before 0.25, the rest missing)
    assert_eq!((m.samples.observer, m.observer_max_error), (1, Some(0.5)));
    // 5 steps × 5 followers × 5 channels, less F1's 3 missing steps
    assert_eq!(m.saturated_share, 0.0);
    let totals: Vec<u64> = m.saturation.iter().map(|w| w.total).collect();
    assert_eq!(totals, [2 * 25 - 5, 3 * 25 - 10]);
    assert!(m.followers[1..].iter().all(|f| f.missing.is_empty()));

    let rows = claims_table(&v, &m);
    let gap = row(&rows, "data of F1 at every step");
    assert_eq!(
        (gap.measured.as_str(), gap.status),
        ("missing 0.5–1 s, 2–2 s", ClaimStatus::Fail)
    );
    // F1's max ‖E_c‖ after 1 s (0.5) would pass; the gap in its window fails it
    assert_eq!(
        verdict(&rows, "max ‖E_c‖ F1"),
        s("F1: no data 0.5–1 s, 2–2 s", ClaimStatus::Fail)
    );
    assert_eq!(
        verdict(&rows, "max |ω3,x − Q_x| F1"),
        s("F1: no data 0.5–1 s, 2–2 s", ClaimStatus::Fail)
    );
    assert!(verdict(&rows, "max distance to the leaders' hull")
        .0
        .starts_with("F1: no data 0.5–1 s"));
    assert_eq!(verdict(&rows, "max ‖E_c‖ F2").1, ClaimStatus::Pass);
}

#[test]
fn missing_times_are_those_that_overlap_the_window_rounded_to_the_nanosecond() {
    let f = FollowerMetrics {
        missing: vec![[0.1 + 0.2, 1.0], [1.5, 1.5]],
        ..run(&model(OBSERVER)).followers[0].clone()
    };
    assert_eq!(
        f.missing_within(0.0, 2.0).as_deref(),
        Some("0.3–1 s, 1.5–1.5 s")
    );
    assert_eq!(
        f.missing_within(1.0, 1.5).as_deref(),
        Some("0.3–1 s, 1.5–1.5 s")
    );
    assert_eq!(f.missing_within(1.1, 1.4), None);
    assert_eq!(f.missing_within(0.0, 0.2), None);
    assert_eq!(f.missing_within(1.2, 9.0).as_deref(), Some("1.5–1.5 s"));
    assert_eq!(f.missing_within(0.0, 0.5).as_deref(), Some("0.3–1 s"));
    assert_eq!(round_ns(1.0 / 3.0), 0.333333333);
}

#[test]
fn settle_times_are_the_step_after_the_last_one_above_rounded_to_the_nanosecond() {
    let mut v = model(OBSERVER);
    v.simulation.dt = 0.1;
    let mut acc = MetricsAccumulator::new(&v);
    let above = S {
        ec: [1.0, 0.0, 0.0, 0.0, 0.0],
        ..QUIET
    };
    for (n, s) in [above, above, above, QUIET].into_iter().enumerate() {
        acc.update(n as f64 * 0.1, &samples(&[s]));
    }
    let hull = acc.hull_stats();
    let m = acc.finish(&hull);
    // last above at t = 0.2 (0.1 · 2, written 0.2); 0.2 + 0.1 = 0.30000000000000004 → 0.3
    assert_eq!(m.followers[0].settle_time, Some(0.3));
}

#[test]
fn a_tally_counts_claims_and_passes_only_when_every_one_passed() {
    let r = |status| ClaimRow {
        quantity: String::new(),
        expected: String::new(),
        measured: String::new(),
        pass: None,
        status,
        note: None,
    };
    use ClaimStatus::*;
    let rows = [
        r(Pass),
        r(Info),
        r(Fail),
        r(NotEvaluated),
        r(Pass),
        r(NotEvaluated),
        r(NotEvaluated),
    ];
    let t = ClaimTally::of(&rows);
    assert_eq!(
        t,
        ClaimTally {
            passed: 2,
            failed: 1,
            not_evaluated: 3
        }
    );
    assert_eq!(t.claims(), 6);
    assert!(!t.all_passed());
    assert!(ClaimTally::of(&[r(Pass), r(Info), r(Pass)]).all_passed());
    assert!(!ClaimTally::of(&[r(Pass), r(Fail)]).all_passed());
    assert!(!ClaimTally::of(&[r(Pass), r(NotEvaluated)]).all_passed());
    assert_eq!(ClaimTally::of(&[r(Info)]).claims(), 0);
}

#[test]
fn a_bound_is_written_once_when_every_channel_has_it() {
    assert_eq!(fmt_vec(&v5([300.0; 5])), "300");
    assert_eq!(
        fmt_vec(&v5([300.0, 300.0, 200.0, 300.0, 300.0])),
        "[300.0, 300.0, 200.0, 300.0, 300.0]"
    );
}

#[test]
fn norm_matches_nalgebra_bit_for_bit() {
    // magnitudes from 1e-100 to 1e100 and both signs, so that rounding and the order of the
    // additions show
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let mut next = || rng.gen_range(-0.5..0.5) * 10f64.powi(rng.gen_range(-100..=100));
    for _ in 0..100_000 {
        let v = Vec5::new(next(), next(), next(), next(), next());
        assert_eq!(norm(&v).to_bits(), v.norm().to_bits(), "{v:?}");
    }
    assert_eq!(norm(&Vec5::zeros()).to_bits(), 0.0f64.to_bits());
    assert!(norm(&Vec5::new(f64::NAN, 0.0, 0.0, 0.0, 0.0)).is_nan());
}
