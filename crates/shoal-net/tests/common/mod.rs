//! A fleet on loopback inside one test process: every participant has its own Zenoh session
//! (peer mode, TCP, no multicast), listening on its own port and connecting to every
//! participant started before it.
#![allow(dead_code)]

use shoal_net::{ClockMode, NetPlan, COLLECTOR, LEADERS, ROUTER};
use std::path::Path;

/// The participants in start order: collector, leaders, then the followers.
pub fn order(followers: &[String]) -> Vec<String> {
    let mut all = vec![COLLECTOR.to_string(), LEADERS.to_string()];
    all.extend(followers.iter().cloned());
    all
}

pub use shoal_net::loopback::Layout as Net;

/// A plan for `followers` (plus `extra` names, e.g. a rogue) with passwords `pw-NAME` in a
/// dictionary under `dir` when `auth`; access control when `acl` (router only).
#[allow(clippy::too_many_arguments)]
pub fn plan(
    fleet: &str,
    followers: &[String],
    extra: &[&str],
    clock: ClockMode,
    net: Net,
    auth: bool,
    acl: bool,
    dir: &Path,
) -> NetPlan {
    let mut names = order(followers);
    names.extend(extra.iter().map(|s| s.to_string()));
    let passwords: Vec<String> = names.iter().map(|n| format!("pw-{n}")).collect();
    let dictionary_file = auth.then(|| {
        let path = dir.join("users.txt");
        let text: String = names.iter().map(|n| format!("{n}:pw-{n}\n")).collect();
        std::fs::write(&path, text).unwrap();
        path
    });
    NetPlan::loopback(
        fleet,
        &names,
        auth.then_some(passwords.as_slice()),
        dictionary_file,
        clock,
        net,
        acl,
    )
    .unwrap()
}

/// A real-time plan on a peer mesh without authentication, t = 0 three seconds from now,
/// messages usable up to 50 ms old.
pub fn realtime_plan(fleet: &str, followers: &[String], extra: &[&str], dir: &Path) -> NetPlan {
    let clock = ClockMode::RealTime {
        start_unix: shoal_net::unix_now() + 3.0,
        max_age: 0.05,
    };
    plan(fleet, followers, extra, clock, Net::Mesh, false, false, dir)
}

/// `s` at dt = 10 ms for `horizon` seconds, its claims judged over the last 10 s.
pub fn at_100hz(mut s: shoal_sim::Scenario, horizon: f64) -> Model {
    s.simulation.dt = 0.01;
    s.simulation.horizon = horizon;
    s.claims.containment_after = Some(horizon - 10.0);
    s.claims.estimation_after = Some(horizon - 10.0);
    s.validate().unwrap()
}

use shoal_net::{
    run_agent_with, run_collector, run_leaders, AgentEvent, AgentOptions, AgentReport,
    CollectorReport, NodeError,
};
use shoal_sim::{CsvSink, Model, RunMetrics};

/// What a networked run gave.
pub struct Outcome {
    pub csv: String,
    pub metrics: Result<RunMetrics, NodeError>,
    pub report: Option<CollectorReport>,
    pub agents: Vec<(String, Result<AgentReport, NodeError>)>,
    /// What the agents reported on the way, by agent, in the order each heard it.
    pub events: Vec<(String, AgentEvent)>,
}

/// Runs the fleet of `v` under `plan`, every participant on its own session and thread;
/// `drill(name)` gives each agent's fault drill; `side(sessions)` runs alongside (a rogue).
pub fn run_fleet(
    v: &Model,
    plan: &NetPlan,
    drill: &(dyn Fn(&str) -> AgentOptions + Sync),
    side: &(dyn Fn(&NetPlan) + Sync),
) -> Outcome {
    run_fleet_with(v, plan, drill, side, CsvSink::new(Vec::new()))
}

/// [`run_fleet`] without drills, writing the time series with `sink`.
pub fn run_fleet_into(v: &Model, plan: &NetPlan, sink: CsvSink<Vec<u8>>) -> Outcome {
    run_fleet_with(v, plan, &|_| AgentOptions::default(), &|_| {}, sink)
}

/// [`run_fleet`] writing the time series with `sink`.
pub fn run_fleet_with(
    v: &Model,
    plan: &NetPlan,
    drill: &(dyn Fn(&str) -> AgentOptions + Sync),
    side: &(dyn Fn(&NetPlan) + Sync),
    mut sink: CsvSink<Vec<u8>>,
) -> Outcome {
    let followers: Vec<String> = v.follower_names();
    let open = |name: &str| plan.options(name, &followers).unwrap().open().unwrap();
    let _router = plan.participants.contains_key(ROUTER).then(|| open(ROUTER));
    let events = std::sync::Mutex::new(Vec::new());
    let events = &events;
    std::thread::scope(|scope| {
        let collector_session = open(COLLECTOR);
        let leaders_session = open(LEADERS);
        let leaders = scope.spawn(move || run_leaders(v, &leaders_session, plan));
        let agents: Vec<_> = followers
            .iter()
            .map(|f| {
                let s = open(f);
                let d = drill(f);
                (
                    f.clone(),
                    scope.spawn(move || {
                        run_agent_with(v, f, &s, plan, d, &mut |e| {
                            events
                                .lock()
                                .unwrap_or_else(|e| e.into_inner())
                                .push((f.clone(), e))
                        })
                    }),
                )
            })
            .collect();
        let side = scope.spawn(move || side(plan));
        let result = run_collector(v, &collector_session, plan, &mut sink, &mut |_, _| {});
        let _ = leaders.join().unwrap();
        let agents = agents
            .into_iter()
            .map(|(f, h)| (f, h.join().unwrap()))
            .collect();
        side.join().unwrap();
        let (metrics, report) = match result {
            Ok((m, r)) => (Ok(m), Some(r)),
            Err(e) => (Err(e), None),
        };
        Outcome {
            csv: String::from_utf8(sink.into_inner()).unwrap(),
            metrics,
            report,
            agents,
            events: std::mem::take(&mut *events.lock().unwrap_or_else(|e| e.into_inner())),
        }
    })
}

/// `shoal run`'s time series of the same scenario.
pub fn direct_csv(v: &Model) -> String {
    let mut sink = CsvSink::new(Vec::new());
    shoal_sim::run(v, &mut sink, &mut |_, _| {}).unwrap();
    String::from_utf8(sink.into_inner()).unwrap()
}

/// Followers names.
pub fn names(v: &Model) -> Vec<String> {
    v.follower_names()
}

/// The followers that hear follower `from` (its out-neighbours).
pub fn hears(v: &Model, from: &str) -> Vec<String> {
    let i = v.follower_index(from).unwrap();
    (0..v.topology.followers())
        .filter(|&k| {
            v.topology
                .in_edges(k)
                .iter()
                .any(|e| e.from == shoal_core::topology::Node::Follower(i))
        })
        .map(|k| v.followers[k].name.clone())
        .collect()
}
