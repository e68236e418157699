//! Faults on a networked fleet: a rogue publisher kept out by access control, malformed
//! messages, a silent neighbour, a restarted agent.

mod common;

use common::{direct_csv, hears, names, plan, run_fleet, Net};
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

/// Mutual TLS in a peer mesh, no router: every process holds a certificate of its own name
/// (made by `scripts/make-certs.sh`) and enforces the access-control list on the common names
/// of the certificates its links presented. A real-time fleet at 100 Hz; a rogue holding F5's
/// valid certificate publishes forged "F3" estimates on links to every process: nobody accepts
/// one (the rogue's incarnation would count as a restart of F3), and every follower ends inside
/// the hull; without the list the same rogue gets through. (Real time, not lock-step: see
/// docs/network.md on Zenoh's TLS links closing under load.)
#[cfg(feature = "tls")]
#[test]
fn a_rogue_with_another_vehicles_certificate_is_kept_out_of_a_tls_mesh() {
    let v = common::at_100hz(Scenario::paper(), 12.0);
    let followers = names(&v);
    let watchers = hears(&v, "F3");
    let dir = tempfile::tempdir().unwrap();
    let certs = dir.path().join("certs");
    let made = std::process::Command::new("bash")
        .arg(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../scripts/make-certs.sh"
        ))
        .arg(&certs)
        .args(["collector", "leaders"])
        .args(&followers)
        .output()
        .unwrap();
    assert!(
        made.status.success(),
        "{}",
        String::from_utf8_lossy(&made.stderr)
    );
    let mesh = |fleet: &str, acl: bool| {
        let clock = ClockMode::RealTime {
            start_unix: shoal_net::unix_now() + 3.0,
            max_age: 0.05,
        };
        plan(
            fleet,
            &followers,
            &[],
            clock,
            Net::Mesh,
            false,
            acl,
            dir.path(),
        )
        .with_tls(certs.clone())
    };
    // the rogue: F5's certificate, no listener of its own, a link to every process
    let f = followers.clone();
    let side = move |p: &NetPlan| {
        let mut rogue_plan = p.clone();
        let everyone: Vec<String> = p
            .participants
            .values()
            .flat_map(|q| q.listen.clone())
            .collect();
        rogue_plan.participants.insert(
            "F5".into(),
            shoal_net::plan::Participant {
                listen: vec![],
                connect: everyone,
                ..Default::default()
            },
        );
        std::thread::sleep(Duration::from_secs(4));
        rogue(&rogue_plan, "F5", &f, 6.0)
    };
    let no_drill = |_: &str| AgentOptions::default();
    let forged = |out: &common::Outcome| -> u64 {
        out.agents
            .iter()
            .filter(|(n, _)| watchers.contains(n))
            .map(|(n, r)| {
                let r = r.as_ref().unwrap_or_else(|e| panic!("{n}: {e}"));
                let l = r.links.iter().find(|l| l.from == "F3").unwrap();
                l.stats.restarts + l.stats.out_of_order
            })
            .sum()
    };

    let guarded = mesh("tls-acl-on", true);
    assert!(guarded
        .participants
        .values()
        .all(|p| p.listen.iter().all(|e| e.starts_with("tls/"))));
    let out = run_fleet(&v, &guarded, &no_drill, &side);
    let metrics = out.metrics.as_ref().unwrap();
    assert_eq!(forged(&out), 0, "a forged estimate got through the list");
    for f in &metrics.followers {
        assert!(
            f.final_hull_distance < 1e-9,
            "{} outside the hull: {f:?}",
            f.name
        );
    }
    for (n, r) in &out.agents {
        let r = r.as_ref().unwrap();
        let accepted: u64 = r.links.iter().map(|l| l.stats.accepted).sum();
        eprintln!("{n}: {accepted} messages accepted over TLS");
        assert!(accepted > 1000, "{n} heard almost nothing: {:?}", r.links);
    }

    // the same rogue, same certificates, without the list: its forgeries arrive
    let open = mesh("tls-acl-off", false);
    let out = run_fleet(&v, &open, &no_drill, &side);
    assert!(forged(&out) > 0, "the rogue was not seen without the list");
}

/// A process whose certificate another authority signed cannot reach a TLS mesh: its puts
/// never arrive, where a process with a certificate of the fleet's authority gets through.
/// (Zenoh opens the stranger's session all the same and retries in the background.)
#[cfg(feature = "tls")]
#[test]
fn a_process_with_a_certificate_of_another_authority_cannot_connect() {
    let dir = tempfile::tempdir().unwrap();
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scripts/make-certs.sh");
    for (sub, names) in [("fleet", &["F1", "F2"][..]), ("other", &["F2"][..])] {
        let made = std::process::Command::new("bash")
            .arg(script)
            .arg(dir.path().join(sub))
            .args(names)
            .output()
            .unwrap();
        assert!(made.status.success());
    }
    let port = shoal_net::loopback::free_loopback_ports(1).unwrap()[0];
    let endpoint = format!("tls/127.0.0.1:{port}");
    let files = |sub: &str, name: &str| shoal_net::session::TlsFiles {
        root_ca_certificate: dir.path().join(sub).join("ca.pem"),
        certificate: dir.path().join(sub).join(format!("{name}.pem")),
        private_key: dir.path().join(sub).join(format!("{name}.key")),
    };
    let listener = shoal_net::session::NetOptions {
        fleet: "tls".into(),
        listen: vec![endpoint.clone()],
        tls: Some(files("fleet", "F1")),
        ..Default::default()
    }
    .open()
    .unwrap();
    let heard = std::sync::Arc::new(std::sync::Mutex::new(Vec::<String>::new()));
    let h = heard.clone();
    let _sub = listener
        .declare_subscriber("shoal/tls/**")
        .callback(move |s| {
            h.lock()
                .unwrap()
                .push(String::from_utf8_lossy(&s.payload().to_bytes()).into())
        })
        .wait()
        .unwrap();
    let speak = |sub: &str, word: &str| {
        let session = shoal_net::session::NetOptions {
            fleet: "tls".into(),
            connect: vec![endpoint.clone()],
            tls: Some(files(sub, "F2")),
            ..Default::default()
        }
        .open();
        // a session that cannot open at all is kept out too
        let Ok(session) = session else { return };
        for _ in 0..20 {
            let _ = session.put("shoal/tls/word", word).wait();
            std::thread::sleep(Duration::from_millis(50));
        }
    };
    speak("other", "stranger");
    speak("fleet", "member");
    std::thread::sleep(Duration::from_millis(200));
    let heard = heard.lock().unwrap();
    assert!(
        heard.iter().any(|w| w == "member"),
        "the member was not heard: {heard:?}"
    );
    assert!(
        !heard.iter().any(|w| w == "stranger"),
        "the stranger was heard"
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
