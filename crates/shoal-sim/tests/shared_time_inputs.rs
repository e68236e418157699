//! A sweep computes its leaders' states and its disturbances' time parts once and every run
//! reads them: the rows must be the ones each run computes on its own, bit for bit, also past
//! the end of a table that holds fewer steps than the run, and a table must be refused by a
//! fleet it does not fit.

use shoal_sim::fleet::LeaderFeedChoice;
use shoal_sim::sweep::{
    rows_to_csv, run_one, run_one_sharing, run_seeds, seed_scenario, shared_time_inputs,
    validate_spec,
};
use shoal_sim::{Fleet, Scenario};
use std::sync::Arc;

/// A shipped scenario with another horizon.
fn shipped(file: &str, horizon: f64) -> Scenario {
    let path = format!("{}/../../scenarios/{file}", env!("CARGO_MANIFEST_DIR"));
    let mut s = Scenario::from_toml(&std::fs::read_to_string(path).unwrap()).unwrap();
    s.simulation.horizon = horizon;
    s
}

fn paper_sweep(horizon: f64) -> Scenario {
    shipped("paper-sweep.toml", horizon)
}

/// Every sample and leader state of two fleets, step by step, bit for bit.
fn assert_same_steps(a: &mut Fleet, b: &mut Fleet, steps: u64) {
    for n in 0..=steps {
        let (ra, rb) = (a.step(), b.step());
        assert_eq!(ra, rb, "step {n}");
        if ra.is_err() {
            return;
        }
        assert_eq!(
            format!("{:?}", a.leader_states()),
            format!("{:?}", b.leader_states()),
            "leaders at step {n}"
        );
        for (k, (sa, sb)) in a.samples().iter().zip(b.samples()).enumerate() {
            assert_eq!(
                format!("{sa:?}"),
                format!("{sb:?}"),
                "follower {k} at step {n}"
            );
        }
    }
}

#[test]
fn shared_rows_equal_the_runs_own_including_the_runs_that_fail() {
    // seeds 10–15 include runs that pitch over before 10 s
    let mut s = paper_sweep(10.0);
    let spec = s.sweep.as_mut().unwrap();
    spec.runs = 6;
    spec.first_seed = 10;
    let spec = validate_spec(&s).unwrap();
    let seeds: Vec<u64> = (10..16).collect();
    let own: Vec<_> = seeds
        .iter()
        .map(|&k| run_one(&s, &spec, k).unwrap())
        .collect();
    assert!(
        own.iter().any(|r| r.diverged) && own.iter().any(|r| !r.diverged),
        "the seeds must include failing and finishing runs"
    );
    let table = Arc::new(shared_time_inputs(&s, &spec, 10).unwrap().unwrap());
    assert_eq!(table.steps(), 10_001, "the whole run fits the table");
    let shared: Vec<_> = seeds
        .iter()
        .map(|&k| run_one_sharing(&s, &spec, k, Some(&table)).unwrap())
        .collect();
    assert_eq!(rows_to_csv(&shared).unwrap(), rows_to_csv(&own).unwrap());
    // and what run_seeds does (it builds the table itself)
    let swept = run_seeds(&s, &spec, &seeds, &|| false, &|_, _| {}).unwrap();
    assert_eq!(rows_to_csv(&swept).unwrap(), rows_to_csv(&own).unwrap());
}

#[test]
fn every_seed_of_a_sweep_reads_the_table_of_the_first() {
    let s = paper_sweep(1.0);
    let spec = validate_spec(&s).unwrap();
    let table = Arc::new(shared_time_inputs(&s, &spec, 0).unwrap().unwrap());
    for seed in 0..20 {
        let (_, v, _) = seed_scenario(&s, &spec, seed).unwrap();
        let mut fleet = Fleet::new(&v);
        assert!(fleet.share_time_inputs(&table), "seed {seed}");
        assert!(fleet.reads_shared_time_inputs());
    }
}

#[test]
fn a_run_longer_than_the_table_goes_on_from_the_leaders_state_at_its_end() {
    // the helix's leaders turn through ±180° (ψ unwrapped) before the table ends at 200 s:
    // a run that went on with fresh leaders after it would jump by 2π
    let v = shipped("helix.toml", 230.0).validate().unwrap();
    let steps = v.simulation.steps;
    let mut own = Fleet::new(&v);
    let mut sharing = Fleet::new(&v);
    let probe = Fleet::new(&v);
    // room for 200 s of rows
    let row_bytes = v.leaders.len() * 80 + 48;
    let table = probe
        .shared_time_inputs(steps, 200_001 * row_bytes)
        .unwrap();
    assert_eq!(table.steps(), 200_001);
    let table = Arc::new(table);
    assert!(sharing.share_time_inputs(&table));
    assert_same_steps(&mut own, &mut sharing, steps);
    let unwrapped = own
        .leader_states()
        .iter()
        .any(|l| l.phi[4].abs() > std::f64::consts::PI);
    assert!(
        unwrapped,
        "no leader's heading was unwrapped: the test proves nothing"
    );
}

#[test]
fn a_table_of_other_leaders_is_refused_and_changes_nothing() {
    let helix = shipped("helix.toml", 2.0).validate().unwrap();
    let table = Arc::new(
        Fleet::new(&helix)
            .shared_time_inputs(helix.simulation.steps, 1 << 20)
            .unwrap(),
    );
    let mut paper = Scenario::paper();
    paper.simulation.horizon = 2.0;
    let v = paper.validate().unwrap();
    let mut refused = Fleet::new(&v);
    assert!(!refused.share_time_inputs(&table));
    assert!(!refused.reads_shared_time_inputs());
    // another dt is refused too
    let mut finer = shipped("helix.toml", 2.0);
    finer.simulation.dt = 0.0005;
    let finer = finer.validate().unwrap();
    assert!(!Fleet::new(&finer).share_time_inputs(&table));
    let mut own = Fleet::new(&v);
    assert_same_steps(&mut own, &mut refused, v.simulation.steps);
}

/// A table is made only by a fleet that has not stepped yet (its leaders at step 0): after one
/// step, whether its leaders are computed inline or ahead, it makes none.
#[test]
fn a_fleet_that_has_stepped_makes_no_table() {
    let mut s = Scenario::paper();
    s.simulation.horizon = 1.0;
    let v = s.validate().unwrap();
    let steps = v.simulation.steps;
    for feed in [LeaderFeedChoice::Inline, LeaderFeedChoice::Ahead] {
        let mut fleet = Fleet::new(&v);
        fleet.set_leader_feed(feed);
        assert!(
            fleet.shared_time_inputs(steps, 1 << 20).is_some(),
            "{feed:?}"
        );
        fleet.step().unwrap();
        assert!(
            fleet.shared_time_inputs(steps, 1 << 20).is_none(),
            "{feed:?}"
        );
    }
}
