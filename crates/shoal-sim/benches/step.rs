//! Benchmarks of the hot paths. Run: `cargo bench -p shoal-sim --bench step`.
//! Throughput numbers are reported per follower-step where that is the unit.

// criterion_group!/criterion_main! generate undocumented functions
#![allow(missing_docs)]

use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use shoal_core::controller::{Controller, ControllerConfig, Measurement, StepOutput};
use shoal_core::disturbance::Disturbance;
use shoal_core::leader::{leader_state, Path, SinePath};
use shoal_core::params::ControllerParams;
use shoal_core::plant::{Integrator, Plant};
use shoal_core::vehicle::Preset;
use shoal_core::Estimate;
use shoal_core::Vec5;
use shoal_sim::fleet::Fleet;
use shoal_sim::gen::{random_fleet, FleetSpec};
use shoal_sim::recorder::{CsvSink, NullSink};
use shoal_sim::{run, Scenario};
use std::time::Duration;

fn controller() -> Controller {
    Controller::new(ControllerConfig {
        params: ControllerParams::paper(),
        nominal: Preset::PaperFit.params(),
        leader_weights: vec![1.0, 1.0],
        follower_weights: vec![1.0],
    })
}

/// What `controller()` hears: the first two paper leaders at t = 3 s and one follower's
/// estimate.
fn inbox() -> (Vec<shoal_core::LeaderState>, [Estimate; 1]) {
    let leaders = SinePath::paper_leaders();
    let l = leaders[..2]
        .iter()
        .map(|p| leader_state(&p.sample(3.0), 3.0, None).unwrap())
        .collect();
    let est = [Estimate {
        xhat1: Vec5::new(1.0, 2.0, 3.0, 0.1, 0.2),
        xhat2: Vec5::new(0.5, 0.1, -0.2, 0.0, 0.01),
    }];
    (l, est)
}

fn single(c: &mut Criterion) {
    let (l, est) = inbox();
    let meas = Measurement {
        eta_earth: Vec5::new(-5.0, -2.0, 0.5, 0.05, 0.3),
        nu_body: Vec5::new(0.4, 0.1, -0.1, 0.01, 0.02),
    };
    let mut g = c.benchmark_group("single");
    g.throughput(Throughput::Elements(1));
    let mut ctl = controller();
    g.bench_function("controller_step", |b| {
        b.iter(|| black_box(ctl.step(black_box(&meas), &l, &est, 1e-3).unwrap()))
    });
    let dist = Disturbance::paper();
    for (name, integ) in [
        ("plant_step_euler", Integrator::Euler),
        ("plant_step_rk4", Integrator::Rk4),
    ] {
        let mut plant = Plant::new(Preset::PaperFit.params(), meas.eta_earth, meas.nu_body);
        let tau = Vec5::new(10.0, -5.0, 3.0, 1.0, -1.0);
        g.bench_function(name, |b| {
            b.iter(|| {
                plant
                    .step(black_box(&tau), &dist, 3.0, 1e-3, integ)
                    .unwrap();
                plant.eta_earth = meas.eta_earth;
                plant.nu_body = meas.nu_body;
            })
        });
    }
    // one follower-step as the simulator does it: controller + plant (Euler), the plant reusing
    // the controller's J(η)
    let mut ctl = controller();
    let mut plant = Plant::new(Preset::PaperFit.params(), meas.eta_earth, meas.nu_body);
    let mut out = StepOutput::default();
    g.bench_function("follower_step_euler", |b| {
        b.iter(|| {
            let m = Measurement {
                eta_earth: plant.eta_earth,
                nu_body: plant.nu_body,
            };
            ctl.step_into(&m, l.iter(), est.iter(), None, 1e-3, &mut out)
                .unwrap();
            let tau_d = dist.force(3.0, &m.nu_body);
            plant
                .step_with_attitude(
                    Some(&out.attitude),
                    &out.tau_applied,
                    tau_d,
                    &dist,
                    3.0,
                    1e-3,
                    Integrator::Euler,
                )
                .unwrap();
        })
    });
    g.finish();
}

/// Four followers' plants (Euler) one after the other and in the four lanes of one
/// `PlantLanes` (the same numbers bit for bit): throughput per follower-step.
fn lanes(c: &mut Criterion) {
    use shoal_core::lane::{gather5, F64x4, LowestLaneFault, StopAtFault, Vec5Of};
    use shoal_core::plant::PlantLanes;
    let start = |i: usize| {
        let x = i as f64;
        (
            Vec5::new(-5.0 + x, -2.0, 0.5, 0.05 * x, 0.3 - 0.1 * x),
            Vec5::new(0.4, 0.1 * x, -0.1, 0.01, 0.02),
        )
    };
    let plants: Vec<Plant> = (0..4)
        .map(|i| {
            let (eta, nu) = start(i);
            Plant::new(Preset::PaperFit.params(), eta, nu)
        })
        .collect();
    let tau: Vec<Vec5> = (0..4)
        .map(|i| Vec5::new(10.0, -5.0, 3.0 + i as f64, 1.0, -1.0))
        .collect();
    let dist = Disturbance::paper();
    let tau_d: Vec<Vec5> = plants.iter().map(|p| dist.force(3.0, &p.nu_body)).collect();
    let mut g = c.benchmark_group("lanes");
    g.throughput(Throughput::Elements(4));
    let mut one_by_one = plants.clone();
    g.bench_function("plant_euler_one_at_a_time", |b| {
        b.iter(|| {
            for (i, p) in one_by_one.iter_mut().enumerate() {
                p.step_with_disturbance(
                    black_box(&tau[i]),
                    tau_d[i],
                    &dist,
                    3.0,
                    1e-3,
                    Integrator::Euler,
                )
                .unwrap();
                (p.eta_earth, p.nu_body) = start(i);
            }
        })
    });
    let mut in_lanes = PlantLanes::gather([&plants[0], &plants[1], &plants[2], &plants[3]]);
    let (eta0, nu0) = (in_lanes.eta_earth, in_lanes.nu_body);
    let tau4: Vec5Of<F64x4> = gather5([&tau[0], &tau[1], &tau[2], &tau[3]]);
    let tau_d4 = gather5([&tau_d[0], &tau_d[1], &tau_d[2], &tau_d[3]]);
    g.bench_function("plant_euler_in_lanes", |b| {
        b.iter(|| {
            in_lanes
                .step_euler(None, black_box(&tau4), tau_d4, 1e-3, &mut StopAtFault)
                .unwrap();
            (in_lanes.eta_earth, in_lanes.nu_body) = (eta0, nu0);
        })
    });
    // one follower-step as the simulator does it (controller with two leaders and one follower
    // in-neighbour, then the Euler plant reusing its J(η)): four one after the other, and four
    // in lanes (the estimator's sums over the gathered messages, the blocks, the plant)
    {
        use shoal_core::blocks::estimator::{EstimateOf, InNeighbourSumsOf};
        use shoal_core::controller::{blocks_in_lanes, StepOutputOf};
        use shoal_core::kinematics::AttitudeOf;
        use shoal_core::lane::Lane;
        use shoal_core::lane::Mask4;
        use shoal_core::leader::LeaderStateOf;
        let (l, est) = inbox();
        let mut ctls: Vec<Controller> = (0..4).map(|_| controller()).collect();
        let mut alone = plants.clone();
        let mut out = StepOutput::default();
        g.bench_function("follower_step_one_at_a_time", |b| {
            b.iter(|| {
                for (i, (ctl, plant)) in ctls.iter_mut().zip(alone.iter_mut()).enumerate() {
                    let m = Measurement {
                        eta_earth: plant.eta_earth,
                        nu_body: plant.nu_body,
                    };
                    ctl.step_into(&m, l.iter(), est.iter(), None, 1e-3, &mut out)
                        .unwrap();
                    plant
                        .step_with_attitude(
                            Some(&out.attitude),
                            &out.tau_applied,
                            tau_d[i],
                            &dist,
                            3.0,
                            1e-3,
                            Integrator::Euler,
                        )
                        .unwrap();
                    (plant.eta_earth, plant.nu_body) = start(i);
                }
            })
        });
        let ctls: Vec<Controller> = (0..4).map(|_| controller()).collect();
        // as a lane set holds them: the blocks' gains (shared) apart from their state
        let blocks = blocks_in_lanes([
            ctls[0].blocks(),
            ctls[1].blocks(),
            ctls[2].blocks(),
            ctls[3].blocks(),
        ]);
        let mut state = blocks.state();
        let all = Mask4::from_bools([true; 4]);
        let lanes_of = |v: &Vec5| gather5([v, v, v, v]);
        let l4: Vec<(F64x4, Mask4, LeaderStateOf<F64x4>)> = l
            .iter()
            .map(|s| {
                let phi = lanes_of(&s.phi);
                let phi_dot = lanes_of(&s.phi_dot);
                (F64x4::splat(1.0), all, LeaderStateOf { phi, phi_dot })
            })
            .collect();
        let f4 = [(
            F64x4::splat(1.0),
            all,
            EstimateOf {
                xhat1: lanes_of(&est[0].xhat1),
                xhat2: lanes_of(&est[0].xhat2),
            },
        )];
        let plants4 = PlantLanes::gather([&plants[0], &plants[1], &plants[2], &plants[3]]);
        let (eta0, nu0) = (plants4.eta_earth, plants4.nu_body);
        let (mut eta, mut nu) = (eta0, nu0);
        let tau_d4 = gather5([&tau_d[0], &tau_d[1], &tau_d[2], &tau_d[3]]);
        let mut out4 = StepOutputOf::<F64x4>::default();
        let dt4 = F64x4::splat(1e-3);
        g.bench_function("follower_step_in_lanes", |b| {
            b.iter(|| {
                // the fleet's check policy: every lane finishes the step
                let mut faults = LowestLaneFault::default();
                let att = AttitudeOf::of_lanes_with(&eta, &mut faults).unwrap();
                let x2 = att.apply(&nu);
                let sums = InNeighbourSumsOf::of(
                    &state.estimate,
                    l4.iter().map(|(w, h, s)| (*w, *h, s)),
                    f4.iter().map(|(w, h, s)| (*w, *h, s)),
                );
                let rates = (blocks.estimator).rates_from_sums_at(&state.estimate, &sums, dt4);
                let x = (&eta, &x2);
                blocks
                    .step_from_rates_at(&mut state, x, &att, &rates, dt4, &mut out4, &mut faults)
                    .unwrap();
                let tau = &out4.tau_applied;
                let att = Some(&out4.attitude);
                plants4
                    .step_euler_at((&mut eta, &mut nu), att, tau, tau_d4, 1e-3, &mut faults)
                    .unwrap();
                faults.into_result().unwrap();
                (eta, nu) = (eta0, nu0);
            })
        });
    }
    // J(η) alone: its two sin/cos pairs are called once per lane, the rest is one instruction
    // for the four
    use shoal_core::kinematics::{Attitude, AttitudeOf};
    let etas: Vec<Vec5> = (0..4).map(|i| start(i).0).collect();
    g.bench_function("attitude_one_at_a_time", |b| {
        b.iter(|| {
            for e in &etas {
                black_box(Attitude::of(black_box(e)).unwrap());
            }
        })
    });
    let eta4 = gather5([&etas[0], &etas[1], &etas[2], &etas[3]]);
    g.bench_function("attitude_in_lanes", |b| {
        b.iter(|| black_box(AttitudeOf::<F64x4>::of_lanes(black_box(&eta4)).unwrap()))
    });
    g.finish();
}

fn fleet_steps(c: &mut Criterion) {
    let mut g = c.benchmark_group("fleet_step");
    g.measurement_time(Duration::from_secs(4));
    for n in [5usize, 100, 1_000, 10_000] {
        let s = if n == 5 {
            Scenario::paper()
        } else {
            random_fleet(&FleetSpec {
                followers: n,
                leaders: 6,
                seed: 7,
                horizon: 1000.0,
                mean_in_degree: 2.5,
            })
        };
        let v = s.validate().unwrap();
        g.throughput(Throughput::Elements(n as u64));
        // the followers in lanes (the default), and one at a time
        for (name, lanes) in [("lanes", true), ("one_at_a_time", false)] {
            let mut fleet = Fleet::new(&v);
            fleet.set_lanes(lanes);
            g.bench_with_input(BenchmarkId::new(name, n), &n, |b, _| {
                if fleet.steps_on_the_pool() {
                    // as `shoal_sim::run` steps such a fleet: from one of the pool's threads
                    rayon::scope(|_| b.iter(|| fleet.step().unwrap()))
                } else {
                    b.iter(|| fleet.step().unwrap())
                }
            });
            // (a filtered-out benchmark has not stepped its fleet)
            if fleet.time() > 0.0 {
                assert_eq!(fleet.followers_in_lanes() > 0, lanes);
            }
        }
    }
    g.finish();
}

/// A fleet over a network, against the same fleet over the ideal one: 1 000 generated followers
/// (`ideal`), the same over a lossy TDMA channel with delay, jitter and prediction (`tdma_lossy`),
/// and the paper's five with an explicit ideal `[communication]` section (`paper_ideal_section`,
/// the fast path) and through the network machinery (`paper_general_path`).
fn network(c: &mut Criterion) {
    let mut g = c.benchmark_group("network");
    g.measurement_time(Duration::from_secs(4));
    let base = random_fleet(&FleetSpec {
        followers: 1_000,
        leaders: 6,
        seed: 7,
        horizon: 1000.0,
        mean_in_degree: 2.5,
    });
    let with = |s: &Scenario, section: &str| {
        let text = format!("{}\n[communication]\n{section}\n", s.to_toml().unwrap());
        Scenario::from_toml(&text).unwrap().validate().unwrap()
    };
    let lossy = "seed = 1\ncompensation = \"predict\"\nsend = { mode = \"tdma\", slot = 0.002 }\n\
                 delay = { latency = 0.1, payload_bits = 640, bit_rate = 13900.0, jitter = 0.05 }\n\
                 loss = { model = \"gilbert_elliott\", p_good_to_bad = 0.05, p_bad_to_good = 0.5 }";
    let cases = [
        ("1000/ideal", base.validate().unwrap(), 1_000u64),
        ("1000/tdma_lossy", with(&base, lossy), 1_000),
        (
            "5/paper_ideal_section",
            with(
                &Scenario::paper(),
                "send = { mode = \"continuous\" }\ndelay = { distance = false }",
            ),
            5,
        ),
        (
            "5/paper_general_path",
            with(
                &Scenario::paper(),
                "max_age = 1000.0\ndelay = { distance = false }",
            ),
            5,
        ),
        ("5/paper", Scenario::paper().validate().unwrap(), 5),
    ];
    for (name, v, n) in cases {
        let mut fleet = Fleet::new(&v);
        g.throughput(Throughput::Elements(n));
        g.bench_function(name, |b| b.iter(|| fleet.step().unwrap()));
    }
    g.finish();
}

/// The paper's disturbance as the built-in model and as the same formula: one follower's force
/// (its time part given, as the fleet hands it over), and a 16-follower generated fleet's step.
fn formula(c: &mut Criterion) {
    use shoal_core::disturbance::DisturbanceModel;
    use shoal_sim::expr::FormulaDisturbance;
    use shoal_sim::scenario::DisturbanceSpec;
    let channels = [
        "0.5*sgn(u) + 0.6*cos(t/60) + 0.7*sin(t/70)",
        "0.3*sgn(v) + 0.2*cos(t/60) + 0.3*sin(t/70)",
        "0.2*sgn(w) + 0.6*cos(t/60) + 0.8*sin(t/70)",
        "0.6*sgn(q) + 0.5*cos(t/60) + 0.5*sin(t/70)",
        "0.4*sgn(r) + 0.5*cos(t/60) + 0.2*sin(t/70)",
    ];
    let mut g = c.benchmark_group("formula");
    let nu = Vec5::new(0.4, -0.1, 0.2, 0.01, -0.02);
    let models: [(&str, Box<dyn DisturbanceModel>); 2] = [
        ("force_builtin", Box::new(Disturbance::paper())),
        (
            "force_formula",
            Box::new(FormulaDisturbance::new(channels).unwrap()),
        ),
    ];
    for (name, d) in &models {
        let tp = d.time_part(3.0).unwrap();
        g.bench_function(*name, |b| {
            b.iter(|| black_box(d.force_with_time_part(black_box(&tp), 3.0, black_box(&nu))))
        });
    }
    let builtin = random_fleet(&FleetSpec {
        followers: 16,
        leaders: 4,
        seed: 1,
        horizon: 400.0,
        mean_in_degree: 2.5,
    });
    let mut with_formula = builtin.clone();
    let [u, v, w, q, r] = channels.map(str::to_string);
    with_formula.disturbance = DisturbanceSpec::Formula { u, v, w, q, r };
    g.throughput(Throughput::Elements(16));
    for (name, s) in [
        ("fleet16_builtin", builtin),
        ("fleet16_formula", with_formula),
    ] {
        let v = s.validate().unwrap();
        let mut fleet = Fleet::new(&v);
        fleet.set_leader_feed(shoal_sim::fleet::LeaderFeedChoice::Inline);
        g.bench_function(name, |b| b.iter(|| fleet.step().unwrap()));
    }
    g.finish();
}

fn end_to_end(c: &mut Criterion) {
    let mut g = c.benchmark_group("paper_550s");
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(15));
    let v = Scenario::paper().validate().unwrap();
    g.throughput(Throughput::Elements(5 * (v.simulation.steps + 1)));
    g.bench_function("no_recording", |b| {
        b.iter(|| run(&v, &mut NullSink, &mut |_, _| {}).unwrap())
    });
    g.bench_function("csv_10hz", |b| {
        b.iter(|| {
            let mut sink = CsvSink::new(std::io::BufWriter::new(std::io::sink()));
            run(&v, &mut sink, &mut |_, _| {}).unwrap()
        })
    });
    g.finish();
}

criterion_group!(
    benches,
    single,
    lanes,
    fleet_steps,
    network,
    formula,
    end_to_end
);
criterion_main!(benches);
