//! The parallel fleet step equals the serial one bit for bit.

use shoal_sim::fleet::{Fleet, LeaderFeedChoice};
use shoal_sim::gen::{random_fleet, FleetSpec};

#[test]
fn parallel_fleet_step_is_bit_identical_to_serial() {
    let s = random_fleet(&FleetSpec {
        followers: 3 * Fleet::PARALLEL_THRESHOLD,
        leaders: 5,
        seed: 11,
        horizon: 10.0,
        mean_in_degree: 2.5,
    });
    let v = s.validate().unwrap();
    let mut serial = Fleet::new(&v);
    serial.set_parallel(false);
    let mut parallel = Fleet::new(&v);
    parallel.set_parallel(true);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(4)
        .build()
        .unwrap();
    for n in 0..1500 {
        serial.step().unwrap();
        pool.install(|| parallel.step().unwrap());
        if n % 100 == 0 || n == 1499 {
            for (a, b) in serial.samples().iter().zip(parallel.samples()) {
                for (x, y) in a
                    .vehicle
                    .eta_earth
                    .iter()
                    .chain(a.vehicle.nu_body.iter())
                    .chain(a.vehicle.tau_applied.iter())
                    .chain(a.vehicle.qhat.iter())
                    .chain(a.ee.iter())
                    .zip(
                        b.vehicle
                            .eta_earth
                            .iter()
                            .chain(b.vehicle.nu_body.iter())
                            .chain(b.vehicle.tau_applied.iter())
                            .chain(b.vehicle.qhat.iter())
                            .chain(b.ee.iter()),
                    )
                {
                    assert_eq!(x.to_bits(), y.to_bits(), "step {n}");
                }
            }
        }
    }
}

/// The leaders' states and the disturbances' time parts are computed ahead on a producer
/// thread when the machine has a second core (`Fleet::has_idle_core`), otherwise inline, and
/// with them, ahead, the followers' estimators (9) where these can be stepped on their own.
/// Both feeds, forced here so that the test compares the two on any machine, must give the
/// same states and samples (whose q_true holds the time parts), bit for bit, across the
/// producer's chunk boundaries (every 1 000 to 2 048 steps here): for a lane set and a
/// follower alone (the paper), a padded set (7), a set and two alone (6), every follower alone
/// (lanes off), and the estimator's variants (the implicit step, the own-state start).
#[test]
fn time_inputs_and_estimators_computed_ahead_equal_inline_bit_for_bit() {
    use shoal_core::params::{EstimatorStart, EstimatorStep};
    let generated = |followers| {
        random_fleet(&FleetSpec {
            followers,
            leaders: 6,
            seed: 3,
            horizon: 10.0,
            mean_in_degree: 2.0,
        })
    };
    let mut variants = shoal_sim::Scenario::paper();
    variants.controller.estimator_step = EstimatorStep::Implicit;
    variants.controller.estimator_start = EstimatorStart::OwnState;
    let fleets = [
        ("paper", shoal_sim::Scenario::paper(), true),
        ("paper, lanes off", shoal_sim::Scenario::paper(), false),
        ("paper, implicit, own-state start", variants, true),
        ("7 generated", generated(7), true),
        ("6 generated", generated(6), true),
    ];
    for (name, s, lanes) in fleets {
        let v = s.validate().unwrap();
        let mut inline = Fleet::new(&v);
        inline.set_leader_feed(LeaderFeedChoice::Inline);
        let mut ahead = Fleet::new(&v);
        // forced: on a one-core machine the fleet would choose inline and compare inline with
        // inline
        ahead.set_leader_feed(LeaderFeedChoice::Ahead);
        inline.set_lanes(lanes);
        ahead.set_lanes(lanes);
        for n in 0..4500 {
            inline.step().unwrap();
            ahead.step().unwrap();
            if n == 0 {
                assert!(ahead.leaders_computed_ahead() && !inline.leaders_computed_ahead());
                assert!(ahead.estimators_stepped_ahead(), "{name}");
                assert!(!inline.estimators_stepped_ahead(), "{name}");
                assert_eq!(ahead.followers_in_lanes() > 0, lanes, "{name}");
            }
            for (a, b) in inline.leader_states().iter().zip(ahead.leader_states()) {
                for (x, y) in a
                    .phi
                    .iter()
                    .chain(a.phi_dot.iter())
                    .zip(b.phi.iter().chain(b.phi_dot.iter()))
                {
                    assert_eq!(x.to_bits(), y.to_bits(), "{name}: leader state at step {n}");
                }
            }
            let bits = |s: &shoal_sim::FollowerSample| {
                let v = &s.vehicle;
                [
                    v.eta_earth,
                    v.nu_body,
                    v.xhat1,
                    v.tau_applied,
                    v.qhat,
                    s.ec,
                    s.ee,
                ]
                .map(|x| x.map(f64::to_bits))
            };
            for (k, (a, b)) in inline.samples().iter().zip(ahead.samples()).enumerate() {
                assert_eq!(
                    bits(a),
                    bits(b),
                    "{name}: follower {k}'s sample at step {n}"
                );
            }
        }
    }
}

/// The estimators are not stepped ahead where a follower's controller needs more than its
/// estimator's rates: the centralised reference (its estimate is the exact reference), a
/// network other than the ideal one (each follower hears what its inbox delivers).
#[test]
fn estimators_stay_with_their_followers_where_they_cannot_run_on_their_own() {
    let mut centralised = shoal_sim::Scenario::paper();
    centralised.controller.reference = shoal_core::params::Reference::Centralised;
    let lossy = format!(
        "{}\n[communication]\nseed = 11\nloss = {{ model = \"bernoulli\", p = 0.4 }}\n",
        shoal_sim::PAPER_TOML
    );
    let lossy = shoal_sim::Scenario::from_toml(&lossy).unwrap_or_else(|e| panic!("{e}"));
    for (name, s) in [("centralised", centralised), ("lossy", lossy)] {
        let mut fleet = Fleet::new(&s.validate().unwrap_or_else(|e| panic!("{e}")));
        fleet.set_leader_feed(LeaderFeedChoice::Ahead);
        fleet.step().unwrap();
        assert!(fleet.leaders_computed_ahead(), "{name}");
        assert!(!fleet.estimators_stepped_ahead(), "{name}");
    }
}

/// A leader that fails mid-run (its horizontal speed vanishes at t = 1.5 s, so its heading is
/// undefined) stops both feeds at the same step with the same error naming it.
#[test]
fn a_failing_leader_stops_both_feeds_at_the_same_step() {
    let text = shoal_sim::PAPER_TOML.replacen(
        "x = { rate = 0.6 }\ny = { amplitude = 280.0, period = 1120.0 }\nz = { offset = 11.0, rate = -0.25 }",
        "x = \"t - t^2/3\"\ny = \"0\"\nz = \"0\"",
        1,
    );
    assert_ne!(text, shoal_sim::PAPER_TOML, "the L6 path was not replaced");
    let v = match shoal_sim::Scenario::validated_from_toml(&text) {
        Ok(v) => v,
        Err(e) => panic!("{e}\n{text}"),
    };
    let mut errors = Vec::new();
    for feed in [LeaderFeedChoice::Inline, LeaderFeedChoice::Ahead] {
        let mut fleet = Fleet::new(&v);
        fleet.set_leader_feed(feed);
        let mut failed = None;
        for n in 0..3000 {
            if let Err(e) = fleet.step() {
                failed = Some((n, e));
                break;
            }
        }
        assert_eq!(
            fleet.leaders_computed_ahead(),
            feed == LeaderFeedChoice::Ahead
        );
        errors.push(failed.expect("the leader must fail"));
    }
    assert_eq!(errors[0], errors[1]);
    let (n, e) = &errors[0];
    assert_eq!(e.vehicle, "L6");
    assert!((1400..=1600).contains(n), "failed at step {n}: {e}");
}

/// A generated fleet of `followers` over 0.05 s: enough to see where its steps run.
fn short_fleet(followers: usize) -> shoal_sim::Scenario {
    random_fleet(&FleetSpec {
        followers,
        leaders: 4,
        seed: 3,
        horizon: 0.05,
        mean_in_degree: 2.0,
    })
}

/// Where the step loop runs. A fleet that steps its followers on rayon's pool runs its whole loop
/// on one of the pool's threads, so that each step's fork-join is rayon's work stealing instead of
/// a hand-over of the followers to the pool and a sleep of the calling thread until they are done
/// (two futex round trips a step); `sink` and `progress` are called from there. A small fleet
/// runs on the calling thread, its recorded steps on a helper thread, neither of them the pool's.
#[test]
fn a_fleet_stepped_on_the_pool_runs_its_step_loop_on_a_pool_thread() {
    use shoal_sim::recorder::{Recorded, Sink};
    struct Where(Vec<Option<usize>>);
    impl Sink for Where {
        fn begin(&mut self, _: &[String], _: &[String]) -> std::io::Result<()> {
            Ok(())
        }
        fn record(&mut self, _: &Recorded) -> std::io::Result<()> {
            self.0.push(rayon::current_thread_index());
            Ok(())
        }
        fn finish(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }
    for (followers, on_pool) in [(Fleet::PARALLEL_THRESHOLD, true), (8, false)] {
        let mut s = short_fleet(followers);
        s.simulation.record_every = 0.01;
        let v = s.validate().unwrap();
        assert_eq!(Fleet::new(&v).steps_on_the_pool(), on_pool, "{followers}");
        let mut sink = Where(Vec::new());
        let mut progress = Vec::new();
        shoal_sim::run(&v, &mut sink, &mut |_, _| {
            progress.push(rayon::current_thread_index())
        })
        .unwrap();
        assert!(
            sink.0.len() >= 5,
            "{} rows recorded: not evaluated",
            sink.0.len()
        );
        assert!(!progress.is_empty(), "no progress call: not evaluated");
        for (what, threads) in [("sink", &sink.0), ("progress", &progress)] {
            assert!(
                threads.iter().all(|t| t.is_some() == on_pool),
                "{followers} followers: {what} called on {threads:?}"
            );
        }
    }
}

/// A follower whose step fails stops the fleet's step with its name and time: the first in
/// follower order when several fail, on the serial and on the parallel step alike; the same
/// fleet without them steps.
#[test]
fn a_failing_follower_is_named_first_in_order_on_the_serial_and_the_parallel_step() {
    use shoal_core::CoreError;
    for n in [8, 2 * Fleet::PARALLEL_THRESHOLD] {
        let s = random_fleet(&FleetSpec {
            followers: n,
            leaders: 4,
            seed: 5,
            horizon: 1.0,
            mean_in_degree: 2.0,
        });
        let mut v = s.validate().unwrap();
        // two followers start pitched up to 90°: their controllers' first step is singular
        let (first, second) = (n / 2, n - 1);
        for k in [second, first] {
            v.followers[k].eta0[3] = std::f64::consts::FRAC_PI_2;
        }
        for parallel in [false, true] {
            let mut fleet = Fleet::new(&v);
            fleet.set_parallel(parallel);
            let err = rayon::scope(|_| fleet.step()).unwrap_err();
            assert_eq!(err.vehicle, v.followers[first].name, "{n} followers");
            assert_eq!(err.t, 0.0);
            assert!(
                matches!(err.cause, CoreError::SingularPitch { .. }),
                "{:?}",
                err.cause
            );
        }
        // without them every follower steps
        let healthy = s.validate().unwrap();
        let mut fleet = Fleet::new(&healthy);
        for _ in 0..3 {
            rayon::scope(|_| fleet.step()).unwrap();
        }
    }
}

/// `set_parallel` decides: a fleet at the threshold steps its followers on the pool only while
/// parallel stepping is on, and below the threshold never.
#[test]
fn set_parallel_turns_stepping_on_the_pool_off_and_on() {
    for (followers, can) in [(Fleet::PARALLEL_THRESHOLD, true), (8, false)] {
        let s = short_fleet(followers);
        let mut fleet = Fleet::new(&s.validate().unwrap());
        assert_eq!(fleet.steps_on_the_pool(), can, "{followers}: the default");
        fleet.set_parallel(false);
        assert!(!fleet.steps_on_the_pool(), "{followers}: turned off");
        fleet.set_parallel(true);
        assert_eq!(
            fleet.steps_on_the_pool(),
            can,
            "{followers}: turned on again"
        );
    }
}

/// Where a fleet's helpers run (the results are the same either way; this is which threads do
/// the work): a small fleet with parallel stepping on, stepped outside any pool, has an idle
/// core exactly when the machine has a second one; inside a pool's job (a sweep's run), with
/// parallel stepping off, or at the threshold (its followers keep every core busy) it has none.
#[test]
fn a_small_fleet_outside_a_pool_has_an_idle_core_when_the_machine_has_two() {
    let fleet_of = |followers| {
        let s = short_fleet(followers);
        Fleet::new(&s.validate().unwrap())
    };
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut small = fleet_of(8);
    assert_eq!(small.has_idle_core(), cores >= 2, "{cores} cores");
    assert!(
        !rayon::scope(|_| small.has_idle_core()),
        "inside a pool's job"
    );
    small.set_parallel(false);
    assert!(!small.has_idle_core(), "parallel stepping off");
    assert!(
        !fleet_of(Fleet::PARALLEL_THRESHOLD).has_idle_core(),
        "at the threshold"
    );
}
