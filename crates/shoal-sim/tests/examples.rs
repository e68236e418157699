//! Every scenario shipped in `scenarios/` validates, runs, meets its own claims, and ends with
//! every follower inside the leaders' convex hull.

use shoal_core::params::{EstimatorStart, EstimatorStep, VirtualControlForm};
use shoal_core::Vec5;
use shoal_sim::metrics::claims_table;
use shoal_sim::recorder::NullSink;
use shoal_sim::{run, ClaimStatus, Scenario};
use std::path::PathBuf;

fn scenarios_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios")
}

fn check_example(name: &str) -> (shoal_sim::Model, shoal_sim::RunMetrics) {
    check_example_within(name, 1e-9)
}

/// [`check_example`] with every follower within `final_tolerance` m of the hull at the end and
/// after the claims' containment time (a follower whose desired point lies on the hull chatters
/// around it by the sign floor).
fn check_example_within(
    name: &str,
    final_tolerance: f64,
) -> (shoal_sim::Model, shoal_sim::RunMetrics) {
    check_example_as(name, final_tolerance, |_| {})
}

/// [`check_example_within`] with the scenario changed by `change` first.
fn check_example_as(
    name: &str,
    final_tolerance: f64,
    change: impl Fn(&mut Scenario),
) -> (shoal_sim::Model, shoal_sim::RunMetrics) {
    let text = std::fs::read_to_string(scenarios_dir().join(format!("{name}.toml"))).unwrap();
    let mut scenario = Scenario::from_toml(&text).unwrap_or_else(|e| panic!("{name}: {e}"));
    change(&mut scenario);
    let v = scenario
        .validate()
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    let m = run(&v, &mut NullSink, &mut |_, _| {}).unwrap();
    let rows = claims_table(&v, &m);
    for r in &rows {
        assert!(
            matches!(r.status, ClaimStatus::Pass | ClaimStatus::Info),
            "{name}: claim not met: {r:?}"
        );
    }
    assert!(
        rows.iter()
            .filter(|r| r.status == ClaimStatus::Pass)
            .count()
            >= 2,
        "{name}: fewer than two claims checked"
    );
    for f in &m.followers {
        assert!(
            f.final_hull_distance < final_tolerance,
            "{name}: {} ends {} m outside the hull",
            f.name,
            f.final_hull_distance
        );
        assert!(
            f.max_hull_distance_after < final_tolerance,
            "{name}: {} leaves the hull by {} m after {} s",
            f.name,
            f.max_hull_distance_after,
            m.containment_after
        );
    }
    (v, m)
}

/// The bounded virtual control (the pitch-over repair) on every shipped scenario: each still
/// meets its own claims and stays in the hull, and on the paper scenario — where the start far
/// from x̂(0) = 0 makes the bound active for seconds — so do the paper's claims.
#[test]
fn every_shipped_scenario_meets_its_claims_with_the_bounded_virtual_control() {
    for name in &shipped_scenarios() {
        // the follower of range-limited whose desired point lies on the hull chatters around it
        let tolerance = if name == "range-limited" { 0.01 } else { 1e-9 };
        let (v, _) = check_example_as(name, tolerance, |s| {
            s.controller.virtual_control = VirtualControlForm::Bounded
        });
        assert_eq!(v.controller.virtual_control, VirtualControlForm::Bounded);
    }
}

/// The names of every scenario file in `scenarios/`.
fn shipped_scenarios() -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(scenarios_dir())
        .unwrap()
        .filter_map(|e| {
            let p = e.unwrap().path();
            (p.extension()? == "toml").then(|| p.file_stem().unwrap().to_string_lossy().into())
        })
        .collect();
    names.sort();
    assert!(names.len() >= 10, "{names:?}");
    names
}

/// The upright form — the estimate started at each follower's own state, the virtual control
/// bounded at 1.1 m/s and the estimator's sign terms taken at the step's end — on every shipped
/// scenario: each meets its own claims and stays in the hull (range-limited's follower whose
/// desired point lies on the hull within 1 mm of it: 0.18 mm measured, where the explicit
/// step's chattering takes it 4.2 mm out).
#[test]
fn every_shipped_scenario_meets_its_claims_in_the_upright_form() {
    for name in &shipped_scenarios() {
        let tolerance = if name == "range-limited" { 1e-3 } else { 1e-9 };
        let (v, _) = check_example_as(name, tolerance, |s| {
            let c = &mut s.controller;
            c.estimator_start = EstimatorStart::OwnState;
            c.estimator_step = EstimatorStep::Implicit;
            c.virtual_control = VirtualControlForm::Bounded;
            c.alpha_bound = Vec5::new(1.1, 1.1, 1.1, f64::INFINITY, f64::INFINITY);
        });
        assert_eq!(v.controller.estimator_step, EstimatorStep::Implicit);
    }
}

#[test]
fn large_fleet_with_cycles_ends_inside_the_hull() {
    let text = std::fs::read_to_string(scenarios_dir().join("large-fleet.toml")).unwrap();
    let v = Scenario::validated_from_toml(&text).unwrap();
    assert_eq!((v.topology.followers(), v.topology.leaders()), (12, 6));
    check_example("large-fleet");
}

#[test]
fn helix_leaders_end_with_followers_inside_the_hull() {
    check_example("helix");
}

#[test]
fn model_mismatch_ends_inside_the_hull() {
    let text = std::fs::read_to_string(scenarios_dir().join("mismatch.toml")).unwrap();
    let v = Scenario::validated_from_toml(&text).unwrap();
    assert!(v.followers.iter().all(|f| f.nominal != f.truth));
    check_example("mismatch");
}

#[test]
fn tight_thrust_ends_inside_the_hull() {
    check_example("tight-thrust");
}

#[test]
fn rough_sea_ends_inside_the_hull() {
    check_example("rough-sea");
}

#[test]
fn paper_sweep_base_scenario_ends_inside_the_hull() {
    check_example("paper-sweep");
}

#[test]
fn acoustic_tdma_with_bursty_loss_ends_inside_the_hull() {
    let (v, m) = check_example("acoustic");
    assert!(!v.ideal_network());
    let c = v.communication.as_ref().unwrap();
    // seven heard senders share the 1.4 s cycle: one message each per 1 400 steps
    assert!(c
        .follower_send
        .iter()
        .chain(&c.leader_send)
        .all(|s| matches!(
            s,
            shoal_sim::comm::SendSchedule::Tdma { cycle: 1400, .. }
                | shoal_sim::comm::SendSchedule::Never
        )));
    let (sent, lost): (u64, u64) = m
        .links
        .iter()
        .fold((0, 0), |(s, l), x| (s + x.sent, l + x.lost));
    let share = lost as f64 / sent as f64;
    // Gilbert–Elliott 0.05 / 0.5: a stationary loss of 0.05 / 0.55 ≈ 9 %
    assert!((0.05..0.13).contains(&share), "lost {share} of {sent}");
}

#[test]
fn switching_between_two_disconnected_graphs_ends_inside_the_hull() {
    let (v, _) = check_example("switching");
    // neither phase satisfies Assumption 1; their union over 2 s does, over 1 s it does not
    let phases = shoal_sim::check::phases(&v);
    assert_eq!(phases.len(), 2);
    assert!(
        phases.iter().all(|p| !p.unreachable.is_empty()),
        "{phases:?}"
    );
    let joint = shoal_sim::check::joint_connectivity(&v, 2.0).unwrap();
    assert_eq!(joint.failure, None);
    let alone = shoal_sim::check::joint_connectivity(&v, 1.0).unwrap();
    let (from, to, who) = alone.failure.unwrap();
    assert_eq!((from, to), (0.0, 1.0));
    assert_eq!(who, vec!["F5".to_string()]);
}

#[test]
fn a_range_limited_graph_changes_as_the_fleet_moves_and_ends_on_the_hull() {
    // F3 ends on an edge of the leaders' tetrahedron, its followers on the faces: within the
    // 1 cm hull claim of the sign-chattering floor
    let (_, m) = check_example_within("range-limited", 0.01);
    let link = |from: &str| {
        m.links
            .iter()
            .find(|l| l.to == "F3" && l.from == from)
            .unwrap()
    };
    // heard at the start, out of range for the rest of the run
    let l7 = link("L7");
    assert!(l7.used_steps > 0 && l7.inactive_steps > 190_000, "{l7:?}");
    let l6 = link("L6");
    assert_eq!(l6.inactive_steps, 0, "{l6:?}");
}
