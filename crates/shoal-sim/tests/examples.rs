//! Every scenario shipped in `scenarios/` validates, runs, meets its own claims, and ends with
//! every follower inside the leaders' convex hull.

use shoal_sim::metrics::claims_table;
use shoal_sim::recorder::NullSink;
use shoal_sim::{run, Scenario, PAPER_TOML};
use std::path::PathBuf;

fn scenarios_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios")
}

fn check_example(name: &str) {
    let text = std::fs::read_to_string(scenarios_dir().join(format!("{name}.toml"))).unwrap();
    let v = Scenario::validated_from_toml(&text).unwrap_or_else(|e| panic!("{name}: {e}"));
    let m = run(&v, &mut NullSink, &mut |_, _| {}).unwrap();
    for r in claims_table(&v, &m) {
        assert_ne!(r.pass, Some(false), "{name}: claim failed: {r:?}");
    }
    for f in &m.followers {
        assert!(
            f.final_hull_distance < 1e-9,
            "{name}: {} ends {} m outside the hull",
            f.name,
            f.final_hull_distance
        );
        assert!(
            f.max_hull_distance_after < 0.02,
            "{name}: {} leaves the hull by {} m after {} s",
            f.name,
            f.max_hull_distance_after,
            m.containment_after
        );
    }
}

#[test]
fn paper_file_is_the_embedded_scenario_byte_for_byte() {
    let on_disk = std::fs::read_to_string(scenarios_dir().join("paper.toml")).unwrap();
    assert_eq!(on_disk, PAPER_TOML);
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
