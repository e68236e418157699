//! A fleet on loopback inside one test process: every participant has its own Zenoh session
//! (peer mode, TCP, no multicast), listening on its own port and connecting to every
//! participant started before it.
#![allow(dead_code)]

use shoal_net::node::{ClockMode, NetPlan, Participant, COLLECTOR, LEADERS, ROUTER};
use shoal_net::session::Role;
use std::collections::BTreeMap;
use std::path::Path;

/// Free loopback ports (bound, then released).
pub fn free_ports(n: usize) -> Vec<u16> {
    let socks: Vec<_> = (0..n)
        .map(|_| std::net::TcpListener::bind("127.0.0.1:0").unwrap())
        .collect();
    socks
        .iter()
        .map(|s| s.local_addr().unwrap().port())
        .collect()
}

/// The participants in start order: collector, leaders, then the followers.
pub fn order(followers: &[String]) -> Vec<String> {
    let mut all = vec![COLLECTOR.to_string(), LEADERS.to_string()];
    all.extend(followers.iter().cloned());
    all
}

/// How the participants are connected.
#[derive(Clone, Copy, PartialEq)]
pub enum Net {
    /// Peers, each listening, each connecting to those started before it.
    Mesh,
    /// Clients of one router (which enforces access control when the plan asks).
    Router,
}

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
    let ports = free_ports(names.len() + 1);
    let ep = |p: u16| format!("tcp/127.0.0.1:{p}");
    let mut participants = BTreeMap::new();
    for (i, name) in names.iter().enumerate() {
        let p = match net {
            Net::Mesh => Participant {
                role: Role::Peer,
                listen: vec![ep(ports[i])],
                connect: ports[..i].iter().map(|&p| ep(p)).collect(),
                password: auth.then(|| format!("pw-{name}")),
            },
            Net::Router => Participant {
                role: Role::Client,
                listen: vec![],
                connect: vec![ep(ports[names.len()])],
                password: auth.then(|| format!("pw-{name}")),
            },
        };
        participants.insert(name.clone(), p);
    }
    if net == Net::Router {
        participants.insert(
            ROUTER.to_string(),
            Participant {
                role: Role::Router,
                listen: vec![ep(ports[names.len()])],
                connect: vec![],
                password: None,
            },
        );
    }
    let dictionary_file = auth.then(|| {
        let path = dir.join("users.txt");
        let text: String = names.iter().map(|n| format!("{n}:pw-{n}\n")).collect();
        std::fs::write(&path, text).unwrap();
        path
    });
    NetPlan {
        fleet: fleet.into(),
        clock,
        multicast_scouting: false,
        dictionary_file,
        access_control: acl,
        zenoh_config: None,
        participants,
    }
}

use shoal_net::agent::{run_agent_with, AgentOptions};
use shoal_net::collector::{run_collector, CollectorReport};
use shoal_net::leader_node::run_leaders;
use shoal_net::node::NodeError;
use shoal_sim::metrics::RunMetrics;
use shoal_sim::recorder::CsvSink;
use shoal_sim::Validated;

/// What a networked run gave.
pub struct Outcome {
    pub csv: String,
    pub metrics: Result<RunMetrics, NodeError>,
    pub report: Option<CollectorReport>,
    pub agents: Vec<(String, Result<shoal_net::agent::AgentReport, NodeError>)>,
}

/// Runs the fleet of `v` under `plan`, every participant on its own session and thread;
/// `drill(name)` gives each agent's fault drill; `side(sessions)` runs alongside (a rogue).
pub fn run_fleet(
    v: &Validated,
    plan: &NetPlan,
    drill: &(dyn Fn(&str) -> AgentOptions + Sync),
    side: &(dyn Fn(&NetPlan) + Sync),
) -> Outcome {
    let followers: Vec<String> = v.follower_names();
    let open = |name: &str| plan.options(name, &followers).unwrap().open().unwrap();
    let _router = plan.participants.contains_key(ROUTER).then(|| open(ROUTER));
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
                    scope.spawn(move || run_agent_with(v, f, &s, plan, d)),
                )
            })
            .collect();
        let side = scope.spawn(move || side(plan));
        let mut sink = CsvSink::new(Vec::new());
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
        }
    })
}

/// `shoal run`'s time series of the same scenario.
pub fn direct_csv(v: &Validated) -> String {
    let mut sink = CsvSink::new(Vec::new());
    shoal_sim::run(v, &mut sink, &mut |_, _| {}).unwrap();
    String::from_utf8(sink.into_inner()).unwrap()
}

/// Followers names.
pub fn names(v: &Validated) -> Vec<String> {
    v.follower_names()
}
