//! Faults on a networked fleet: a rogue publisher kept out by access control, malformed
//! messages, a silent neighbour, a restarted agent.

mod common;

use common::{direct_csv, names, plan, run_fleet, Net};
use shoal_net::keys::{key, Topic};
use shoal_net::wire::{Envelope, EstimateMsg, Payload, SCHEMA_VERSION};
use shoal_net::{new_incarnation, AgentOptions, ClockMode, NetPlan, NodeError};
use shoal_sim::{Model, Scenario};
use std::time::Duration;
use zenoh::Wait;

fn paper(horizon: f64) -> Model {
    let mut s = Scenario::paper();
    s.simulation.horizon = horizon;
    s.validate().unwrap()
}

/// F3's out-neighbours in the paper's graph.
fn hears(v: &Model, from: &str) -> Vec<String> {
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

/// A process logged in as `user` (valid credentials) that publishes, on F3's estimate key,
/// envelopes claiming to come from F3 — with far-off estimates — for `seconds`.
fn rogue(plan: &NetPlan, user: &str, followers: &[String], seconds: f64) {
    let session = plan.options(user, followers).unwrap().open().unwrap();
    let k = key(&plan.fleet, Topic::Estimate, "F3").unwrap();
    let publisher = session.declare_publisher(k).wait().unwrap();
    let incarnation = new_incarnation();
    let started = std::time::Instant::now();
    let mut seq = 1_000_000;
    while started.elapsed().as_secs_f64() < seconds {
        for step in 0..50 {
            seq += 1;
            let env = Envelope {
                version: SCHEMA_VERSION,
                sender: "F3".into(),
                incarnation,
                sent_unix: 0.0,
                seq,
                payload: Payload::Estimate(EstimateMsg {
                    step: seq - 1_000_000 + step,
                    t: 0.0,
                    xhat1: [500.0; 5],
                    xhat2: [50.0; 5],
                    position: [500.0; 3],
                }),
            };
            let _ = publisher.put(env.encode().unwrap()).wait();
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn a_rogue_publisher_is_kept_out_by_access_control() {
    let v = paper(2.0);
    let followers = names(&v);
    let watchers = hears(&v, "F3");
    assert!(!watchers.is_empty());
    let dir = tempfile::tempdir().unwrap();
    let lockstep = ClockMode::LockStep { timeout: 20.0 };
    let f = followers.clone();
    let side = move |p: &NetPlan| rogue(p, "F5", &f, 2.5);
    let no_drill = |_: &str| AgentOptions::default();

    // with access control at the router: the rogue's puts never reach anyone
    let guarded = plan(
        "acl-on",
        &followers,
        &[],
        lockstep,
        Net::Router,
        true,
        true,
        dir.path(),
    );
    let out = run_fleet(&v, &guarded, &no_drill, &side);
    out.metrics.as_ref().unwrap();
    assert_eq!(
        out.csv,
        direct_csv(&v),
        "the guarded run differs from shoal run"
    );
    let report = out.report.unwrap();
    for w in &watchers {
        let l = report
            .links
            .iter()
            .find(|l| &l.to == w && l.from == "F3")
            .unwrap();
        assert_eq!(l.stats.accepted, v.simulation.steps + 1, "{l:?}");
        assert_eq!(
            l.stats.restarts + l.stats.out_of_order + l.stats.lost,
            0,
            "{l:?}"
        );
    }

    // the same rogue without access control reaches F3's listeners: the ACL is what stopped it
    let open = plan(
        "acl-off",
        &followers,
        &[],
        lockstep,
        Net::Router,
        true,
        false,
        dir.path(),
    );
    let out = run_fleet(&v, &open, &no_drill, &side);
    let intruded = match &out.report {
        Some(r) => r
            .links
            .iter()
            .filter(|l| l.from == "F3")
            .any(|l| l.stats.restarts + l.stats.out_of_order + l.stats.lost > 0),
        None => true, // the rogue's messages wrecked the lock-step
    };
    assert!(
        intruded || out.csv != direct_csv(&v),
        "the rogue was not seen without ACL"
    );
}

#[test]
fn malformed_messages_are_dropped_and_counted() {
    let v = paper(4.0);
    let followers = names(&v);
    let watchers = hears(&v, "F3");
    let dir = tempfile::tempdir().unwrap();
    let p = plan(
        "junk",
        &followers,
        &["junk"],
        ClockMode::LockStep { timeout: 20.0 },
        Net::Mesh,
        true,
        false,
        dir.path(),
    );
    let f = followers.clone();
    let side = move |p: &NetPlan| {
        let session = p.options("junk", &f).unwrap().open().unwrap();
        let k = key(&p.fleet, Topic::Estimate, "F3").unwrap();
        let publisher = session.declare_publisher(k).wait().unwrap();
        std::thread::sleep(Duration::from_millis(100));
        for i in 0..300u32 {
            let bytes: Vec<u8> = match i % 3 {
                0 => vec![SCHEMA_VERSION as u8, 0xff, 0xfe, (i % 251) as u8], // garbage
                1 => vec![9, 1, 2, 3],                                        // a future version
                _ => vec![0u8; 70_000],                                       // oversized
            };
            let _ = publisher.put(bytes).wait();
            std::thread::sleep(Duration::from_millis(1));
        }
    };
    let out = run_fleet(&v, &p, &|_| AgentOptions::default(), &side);
    out.metrics.as_ref().unwrap();
    assert_eq!(out.csv, direct_csv(&v), "junk changed the run");
    let report = out.report.unwrap();
    let mut dropped = 0;
    for w in &watchers {
        let l = report
            .links
            .iter()
            .find(|l| &l.to == w && l.from == "F3")
            .unwrap();
        assert_eq!(l.stats.accepted, v.simulation.steps + 1, "{l:?}");
        dropped += l.stats.malformed + l.stats.wrong_version + l.stats.oversized;
    }
    assert!(dropped > 0, "no junk was seen: {:?}", report.links);
}

#[test]
fn a_silent_neighbour_in_lock_step_is_named_in_a_timeout() {
    let v = paper(2.0);
    let followers = names(&v);
    let watchers = hears(&v, "F2");
    let dir = tempfile::tempdir().unwrap();
    let p = plan(
        "silent",
        &followers,
        &[],
        ClockMode::LockStep { timeout: 2.0 },
        Net::Mesh,
        false,
        false,
        dir.path(),
    );
    let drill = |name: &str| AgentOptions {
        stop_after: (name == "F2").then_some(500),
        ..Default::default()
    };
    let out = run_fleet(&v, &p, &drill, &|_| {});
    for (name, r) in &out.agents {
        if watchers.contains(name) {
            match r {
                Err(NodeError::Timeout { step, silent, .. }) => {
                    assert!(silent.contains(&"F2".to_string()), "{name}: {silent:?}");
                    assert!((500..=510).contains(step), "{name} stopped at {step}");
                    let text = r.as_ref().unwrap_err().to_string();
                    assert!(text.contains("F2"), "{text}");
                }
                other => panic!("{name}: {other:?}"),
            }
        }
    }
    match &out.metrics {
        Err(NodeError::Timeout { .. }) => {}
        other => panic!("the collector should time out: {other:?}"),
    }
}
