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
    assert_eq!(m_net.t_end, m_direct.t_end);
}
