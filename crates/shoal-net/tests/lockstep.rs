//! Lock-step through real Zenoh sessions on loopback equals the in-process simulator.

mod common;

use shoal_net::{run_agent, run_collector, run_leaders, ClockMode, COLLECTOR, LEADERS};
use shoal_sim::{CsvSink, Scenario};

#[test]
fn lockstep_over_zenoh_equals_shoal_run() {
    let mut s = Scenario::paper();
    s.simulation.horizon = 3.0;
    let v = s.validate().unwrap();
    let followers: Vec<String> = v.follower_names();
    let dir = tempfile::tempdir().unwrap();
    let plan = common::plan(
        "lockstep-test",
        &followers,
        &[],
        ClockMode::LockStep { timeout: 20.0 },
        common::Net::Mesh,
        true,
        false,
        dir.path(),
    );
    let mut direct = CsvSink::new(Vec::new());
    let m_direct = shoal_sim::run(&v, &mut direct, &mut |_, _| {}).unwrap();

    let (csv, m_net) = std::thread::scope(|scope| {
        let session = |name: &str| plan.options(name, &followers).unwrap().open().unwrap();
        let collector_session = session(COLLECTOR);
        let leaders_session = session(LEADERS);
        let (vr, pr) = (&v, &plan);
        let leaders = scope.spawn(move || run_leaders(vr, &leaders_session, pr));
        let agents: Vec<_> = followers
            .iter()
            .map(|f| {
                let s = session(f);
                let (v, plan) = (&v, &plan);
                scope.spawn(move || run_agent(v, f, &s, plan, &mut |_| {}))
            })
            .collect();
        let mut sink = CsvSink::new(Vec::new());
        let (metrics, report) =
            run_collector(&v, &collector_session, &plan, &mut sink, &mut |_, _| {}).unwrap();
        leaders.join().unwrap().unwrap();
        for a in agents {
            a.join().unwrap().unwrap();
        }
        assert!(report.missing_reports.is_empty(), "{report:?}");
        for l in &report.links {
            let s = l.stats;
            assert_eq!(
                s.malformed + s.wrong_sender + s.lost + s.out_of_order + s.duplicate,
                0,
                "{l:?}"
            );
        }
        (sink.into_inner(), metrics)
    });
    let direct = String::from_utf8(direct.into_inner()).unwrap();
    let net = String::from_utf8(csv).unwrap();
    assert_eq!(net.lines().count(), direct.lines().count());
    assert_eq!(net, direct, "the networked run's timeseries.csv differs");
    // every metric, bit for bit (Debug prints each f64 exactly, NaN of an empty window included)
    assert_eq!(m_net.steps, 3001);
    assert_eq!(format!("{m_net:?}"), format!("{m_direct:?}"));
}

/// The scenario file `name` of the repository, cut to `horizon` seconds.
fn example(name: &str, horizon: f64) -> shoal_sim::Model {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(format!("{name}.toml"));
    let mut s = Scenario::from_toml(&std::fs::read_to_string(path).unwrap()).unwrap();
    s.simulation.horizon = horizon;
    s.validate().unwrap()
}

/// A CSV sink with the default columns and the messages' ages.
fn sink_with_ages(v: &shoal_sim::Model) -> CsvSink<Vec<u8>> {
    use shoal_sim::recorder::ColumnGroup;
    let mut groups = ColumnGroup::DEFAULT.to_vec();
    groups.insert(groups.len() - 1, ColumnGroup::Links);
    CsvSink::with_columns(Vec::new(), &groups).with_senders(v.in_neighbour_names())
}

/// The scenario file `name` cut to `horizon` seconds, in the upright form: the estimate started
/// at each follower's own state, the virtual control bounded at 1.1 m/s and the estimator's
/// sign terms taken at the step's end.
fn upright_example(name: &str, horizon: f64) -> shoal_sim::Model {
    use shoal_core::params::{EstimatorStart, EstimatorStep, VirtualControlForm};
    let mut v = example(name, horizon);
    let c = &mut v.controller;
    c.estimator_start = EstimatorStart::OwnState;
    c.estimator_step = EstimatorStep::Implicit;
    c.virtual_control = VirtualControlForm::Bounded;
    c.alpha_bound = shoal_core::Vec5::new(1.1, 1.1, 1.1, f64::INFINITY, f64::INFINITY);
    v
}

/// Each networked model, and the lossy acoustic one again in the upright form (whose own-state
/// start and implicit step each agent takes from its own measurement and inbox).
#[test]
fn lockstep_over_zenoh_equals_shoal_run_on_tdma_switching_and_range_limited_networks() {
    for (name, v) in [
        ("acoustic", example("acoustic", 4.0)),
        ("switching", example("switching", 3.0)),
        ("range-limited", example("range-limited", 2.0)),
        ("acoustic-upright", upright_example("acoustic", 4.0)),
    ] {
        assert!(!v.ideal_network(), "{name}");
        let dir = tempfile::tempdir().unwrap();
        let plan = common::plan(
            &format!("lockstep-{name}"),
            &common::names(&v),
            &[],
            ClockMode::LockStep { timeout: 20.0 },
            common::Net::Mesh,
            false,
            false,
            dir.path(),
        );
        let mut direct = sink_with_ages(&v);
        let m_direct = shoal_sim::run(&v, &mut direct, &mut |_, _| {}).unwrap();
        let net = common::run_fleet_into(&v, &plan, sink_with_ages(&v));
        let m_net = net.metrics.unwrap();
        for (f, a) in &net.agents {
            assert!(a.is_ok(), "{name}: {f}: {a:?}");
        }
        let direct = String::from_utf8(direct.into_inner()).unwrap();
        assert!(direct.lines().next().unwrap().contains("age_"), "{name}");
        assert_eq!(net.csv.lines().count(), direct.lines().count(), "{name}");
        assert_eq!(
            net.csv, direct,
            "{name}: the networked run's timeseries.csv differs"
        );
        // what the model did on every edge, as the simulator counted it
        assert_eq!(m_net.links, m_direct.links, "{name}");
        // and every other metric, bit for bit
        assert_eq!(format!("{m_net:?}"), format!("{m_direct:?}"), "{name}");
        let total = |f: fn(&shoal_sim::metrics::LinkSummary) -> u64| -> u64 {
            m_direct.links.iter().map(f).sum()
        };
        // the networks are not ideal in what they did
        match name {
            "acoustic" | "acoustic-upright" => {
                assert!(total(|l| l.lost) > 0 && total(|l| l.sent) < total(|l| l.used_steps))
            }
            _ => assert!(total(|l| l.inactive_steps) > 0, "{name}"),
        }
    }
}

#[test]
fn lockstep_agents_driving_separate_plant_processes_equal_shoal_run() {
    let v = example("acoustic", 3.0);
    let followers = common::names(&v);
    let plants: Vec<String> = followers.iter().map(|f| shoal_net::plant_name(f)).collect();
    let extra: Vec<&str> = plants.iter().map(String::as_str).collect();
    let dir = tempfile::tempdir().unwrap();
    let plan = common::plan(
        "lockstep-plants",
        &followers,
        &extra,
        ClockMode::LockStep { timeout: 20.0 },
        common::Net::Mesh,
        false,
        false,
        dir.path(),
    );
    let mut direct = sink_with_ages(&v);
    shoal_sim::run(&v, &mut direct, &mut |_, _| {}).unwrap();
    let plant_reports = std::sync::Mutex::new(Vec::new());
    let side = |plan: &shoal_net::NetPlan| {
        std::thread::scope(|scope| {
            let handles: Vec<_> = followers
                .iter()
                .zip(&plants)
                .map(|(f, p)| {
                    let session = plan.options(p, &followers).unwrap().open().unwrap();
                    let v = &v;
                    scope.spawn(move || shoal_net::run_plant(v, f, &session, plan))
                })
                .collect();
            for h in handles {
                plant_reports.lock().unwrap().push(h.join().unwrap());
            }
        })
    };
    let external = |_: &str| shoal_net::AgentOptions {
        external_plant: true,
        ..Default::default()
    };
    let net = common::run_fleet_with(&v, &plan, &external, &side, sink_with_ages(&v));
    for (f, a) in &net.agents {
        let a = a.as_ref().unwrap_or_else(|e| panic!("{f}: {e}"));
        // every step on a fresh measurement, through the measurement link
        assert_eq!(a.plant.unwrap().controlled, 0, "lock-step counts no ticks");
        let m = a.links.iter().find(|l| l.from.ends_with("-plant")).unwrap();
        assert_eq!(m.stats.accepted, v.simulation.steps + 2, "{m:?}");
    }
    for r in plant_reports.into_inner().unwrap() {
        let r = r.unwrap();
        assert_eq!(r.steps, v.simulation.steps + 1);
        assert_eq!(r.link.stats.accepted, v.simulation.steps + 1, "{r:?}");
    }
    net.metrics.unwrap();
    let direct = String::from_utf8(direct.into_inner()).unwrap();
    assert_eq!(net.csv.lines().count(), direct.lines().count());
    assert!(
        net.csv == direct,
        "the time series of agents driving plant processes differs from shoal run's"
    );
}
