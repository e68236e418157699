//! Agents driving a vehicle they do not simulate: what they do when its measurements are late,
//! missing, malformed or from another vehicle.

mod common;

use common::{names, plan, run_fleet, Net};
use shoal_net::keys::{key, Topic};
use shoal_net::wire::{Envelope, MeasurementMsg, Payload, SCHEMA_VERSION};
use shoal_net::{
    new_incarnation, plant_name, run_plant_with, unix_now, AgentEvent, AgentOptions, ClockMode,
    NetPlan, NodeError, PlantDrill,
};
use shoal_sim::{Model, Scenario};
use std::time::Duration;
use zenoh::Wait;

/// The fleets of this file run one at a time: a real-time fleet beside another on a 2-core
/// machine would measure the other's load.
static ONE_FLEET: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn paper(dt: f64, horizon: f64) -> Model {
    let mut s = Scenario::paper();
    s.simulation.dt = dt;
    s.simulation.horizon = horizon;
    s.validate().unwrap()
}

/// F3 drives an external plant; the others simulate their own.
fn f3_external(name: &str) -> AgentOptions {
    AgentOptions {
        external_plant: name == "F3",
        ..Default::default()
    }
}

/// A session logged in as `user` that sends every message, even when a loaded machine fills
/// its queue (a real-time session would drop): what the tests count is the receiver's sorting
/// of what arrives, not the transport's.
fn rogue_session(plan: &NetPlan, user: &str, followers: &[String]) -> zenoh::Session {
    let mut options = plan.options(user, followers).unwrap();
    options.block_when_congested = true;
    options.open().unwrap()
}

/// Logged in as `user`, publishes on F3's measurement key `n` undecodable messages and `n`
/// well-formed measurements of F4 (another vehicle) with far-off states.
fn junk_on_f3s_measurements(plan: &NetPlan, user: &str, followers: &[String], n: u64) {
    let session = rogue_session(plan, user, followers);
    let k = key(&plan.fleet, Topic::Measurement, "F3").unwrap();
    let publisher = session.declare_publisher(k).wait().unwrap();
    let incarnation = new_incarnation();
    for seq in 1..=n {
        let _ = publisher
            .put([&[SCHEMA_VERSION as u8][..], b"\x07not a measurement"].concat())
            .wait();
        let env = Envelope {
            version: SCHEMA_VERSION,
            sender: "F4".into(),
            incarnation,
            sent_unix: unix_now(),
            seq,
            payload: Payload::Measurement(MeasurementMsg {
                step: seq,
                t: 0.0,
                eta_earth: [500.0; 5],
                nu_body: [0.0; 5],
                q_true: None,
            }),
        };
        let _ = publisher.put(env.encode().unwrap()).wait();
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn realtime_agent_holds_then_zeroes_tau_without_measurements_and_counts_the_bad_ones() {
    let _one = ONE_FLEET.lock().unwrap_or_else(|e| e.into_inner());
    let v = paper(0.01, 15.0);
    let followers = names(&v);
    let dir = tempfile::tempdir().unwrap();
    let p = common::realtime_plan(
        "rt-external",
        &followers,
        &[&plant_name("F3"), "rogue"],
        dir.path(),
    );
    let plant = std::sync::Mutex::new(None);
    let side = |plan: &NetPlan| {
        std::thread::scope(|scope| {
            // the vehicle's link drops out for 0.5 s at t = 5 s
            let s = plan
                .options(&plant_name("F3"), &followers)
                .unwrap()
                .open()
                .unwrap();
            let drill = PlantDrill {
                silent: Some((500, 550)),
            };
            let v = &v;
            let h = scope.spawn(move || run_plant_with(v, "F3", &s, plan, drill));
            // junk from t = 1 s on, for about a second
            let wait = p_start(plan) + 1.0 - unix_now();
            std::thread::sleep(Duration::from_secs_f64(wait.max(0.0)));
            junk_on_f3s_measurements(plan, "rogue", &followers, 100);
            *plant.lock().unwrap() = Some(h.join().unwrap());
        })
    };
    let out = run_fleet(&v, &p, &f3_external, &side);
    let plant = plant.into_inner().unwrap().unwrap().unwrap();
    let f3 = out
        .agents
        .iter()
        .find(|(n, _)| n == "F3")
        .unwrap()
        .1
        .as_ref()
        .unwrap();
    let counters = f3.plant.unwrap();
    eprintln!(
        "F3's plant counters: {counters:?}; plant zeroed {}",
        plant.zero_tau_steps
    );
    // F3's silences in order: (newest measurement's time, first silent tick, first tick
    // controlled again, ticks held, ticks zeroed); one may be under way at the end. A loaded
    // machine adds short ones of its own, when a measurement comes late
    let mut silences: Vec<(f64, f64, f64, u64, u64)> = Vec::new();
    let mut open: Option<(f64, f64)> = None;
    for (_, e) in out.events.iter().filter(|(n, _)| n == "F3") {
        match *e {
            AgentEvent::MeasurementSilent { last, now, .. } => {
                assert!(open.is_none(), "a silence begins inside another: {e:?}");
                open = Some((last, now));
            }
            AgentEvent::MeasurementBack {
                silent_since,
                now,
                held,
                zeroed,
            } => {
                let (last, began) = open.take().expect("a silence ends that did not begin");
                assert_eq!(last, silent_since);
                silences.push((last, began, now, held, zeroed));
            }
            _ => {}
        }
    }
    eprintln!("F3's silences (since, from, back at, held, zeroed): {silences:?}");
    // each silence, at every tick of it: τ held while the newest measurement is at most
    // 2 × max_age old, then zero; zero from the agent's first tick on if it began silent,
    // before any τ was sent
    let dt = v.simulation.dt;
    let ClockMode::RealTime { max_age, .. } = p.clock else {
        unreachable!("a real-time plan")
    };
    for &(since, began, back, held, zeroed) in &silences {
        let ticks = (began / dt).round() as u64..(back / dt).round() as u64;
        assert_eq!(
            held + zeroed,
            ticks.end - ticks.start,
            "{since} {began} {back}"
        );
        let no_tau_yet = ticks.start == f3.first_step;
        let holding = ticks
            .filter(|&n| !no_tau_yet && n as f64 * dt - since <= 2.0 * max_age)
            .count() as u64;
        assert_eq!(held, holding, "{:?}", (since, began, back, held, zeroed));
    }
    // the drill's: the plant publishes nothing for t in [5.00, 5.50); the newest measurement
    // then is step 499's, and τ is held, then zeroed
    let drill: Vec<_> = silences
        .iter()
        .filter(|&&(since, _, back, _, _)| since < 5.0 && back > 5.0)
        .collect();
    assert_eq!(drill.len(), 1, "one silence spans the drill: {silences:?}");
    let &(since, _, back, held, zeroed) = drill[0];
    assert!(since > 4.98, "{since}");
    assert!(held >= 4 && zeroed >= 1, "{:?}", drill[0]);
    assert!(back < 5.7, "{back}");
    // the counters count the silences and nothing else
    let held_all: u64 = silences.iter().map(|s| s.3).sum();
    let zeroed_all: u64 = silences.iter().map(|s| s.4).sum();
    if open.is_none() {
        assert_eq!((held_all, zeroed_all), (counters.held, counters.zeroed));
    } else {
        assert!(held_all <= counters.held && zeroed_all < counters.zeroed);
    }
    // a tick for each step from the one it began at (0, or later on a machine so loaded
    // that the agent started after the common start) to the last
    assert_eq!(
        counters.controlled + counters.held + counters.zeroed,
        v.simulation.steps + 1 - f3.first_step,
        "{counters:?} from step {}",
        f3.first_step
    );
    assert_eq!(counters.controlled, f3.steps);
    assert!(counters.controlled > 1400, "{counters:?}");
    let link = f3
        .links
        .iter()
        .find(|l| l.from == plant_name("F3"))
        .unwrap();
    eprintln!("F3's measurement link: {:?}", link.stats);
    assert_eq!(link.stats.malformed, 100, "{link:?}");
    assert_eq!(link.stats.wrong_sender, 100, "{link:?}");
    assert_eq!(link.unused_steps, counters.held + counters.zeroed);
    // the far-off junk never reached the controller, and the fleet recovered
    let m = out.metrics.unwrap();
    for f in &m.followers {
        assert!(
            f.final_hull_distance < 1e-9,
            "{} ends outside the hull: {f:?}",
            f.name
        );
    }
}

/// The plan's common start time.
fn p_start(plan: &NetPlan) -> f64 {
    match plan.clock {
        ClockMode::RealTime { start_unix, .. } => start_unix,
        ClockMode::LockStep { .. } => unix_now(),
    }
}

#[test]
fn lockstep_agent_whose_plant_goes_silent_fails_naming_it_and_nobody_hangs() {
    let _one = ONE_FLEET.lock().unwrap_or_else(|e| e.into_inner());
    let v = paper(0.001, 1.0);
    let followers = names(&v);
    let dir = tempfile::tempdir().unwrap();
    let p = plan(
        "ls-external-silent",
        &followers,
        &[&plant_name("F3")],
        ClockMode::LockStep { timeout: 2.0 },
        Net::Mesh,
        false,
        false,
        dir.path(),
    );
    let side = |plan: &NetPlan| {
        let s = plan
            .options(&plant_name("F3"), &followers)
            .unwrap()
            .open()
            .unwrap();
        // silent from step 200 on: the plant waits for a command that never comes
        let drill = PlantDrill {
            silent: Some((200, u64::MAX)),
        };
        let r = run_plant_with(&v, "F3", &s, plan, drill);
        assert!(matches!(r, Err(NodeError::Timeout { .. })), "{r:?}");
    };
    let started = std::time::Instant::now();
    let out = run_fleet(&v, &p, &f3_external, &side);
    let f3 = &out.agents.iter().find(|(n, _)| n == "F3").unwrap().1;
    match f3 {
        Err(NodeError::Timeout { step, silent, .. }) => {
            assert_eq!(*step, 200);
            assert_eq!(silent, &vec![plant_name("F3")]);
            let text = f3.as_ref().unwrap_err().to_string();
            assert!(text.contains("F3-plant"), "{text}");
        }
        other => panic!("F3: {other:?}"),
    }
    assert!(out.metrics.is_err());
    // every process gave up within a few timeouts of each other
    assert!(
        started.elapsed() < Duration::from_secs(30),
        "{:?}",
        started.elapsed()
    );
}

/// Logged in as `user`, publishes on F3's measurement key, for `seconds`, measurements that
/// claim to be F3's (far-off states, a fresh incarnation).
fn forged_f3_measurements(plan: &NetPlan, user: &str, followers: &[String], seconds: f64) {
    let session = rogue_session(plan, user, followers);
    let k = key(&plan.fleet, Topic::Measurement, "F3").unwrap();
    let publisher = session.declare_publisher(k).wait().unwrap();
    let incarnation = new_incarnation();
    let started = std::time::Instant::now();
    let mut seq = 0;
    while started.elapsed().as_secs_f64() < seconds {
        seq += 1;
        let env = Envelope {
            version: SCHEMA_VERSION,
            sender: "F3".into(),
            incarnation,
            sent_unix: unix_now(),
            seq,
            payload: Payload::Measurement(MeasurementMsg {
                step: seq % 2000,
                t: 0.0,
                eta_earth: [500.0, 500.0, 500.0, 0.0, 0.0],
                nu_body: [0.0; 5],
                q_true: None,
            }),
        };
        let _ = publisher.put(env.encode().unwrap()).wait();
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[test]
fn access_control_keeps_forged_measurements_of_a_vehicle_out() {
    let _one = ONE_FLEET.lock().unwrap_or_else(|e| e.into_inner());
    let v = paper(0.001, 1.0);
    let followers = names(&v);
    let dir = tempfile::tempdir().unwrap();
    let run = |acl: bool| {
        let p = plan(
            &format!("acl-plant-{acl}"),
            &followers,
            &[&plant_name("F3")],
            ClockMode::LockStep { timeout: 20.0 },
            Net::Router,
            true,
            acl,
            dir.path(),
        );
        let side = |plan: &NetPlan| {
            std::thread::scope(|scope| {
                let s = plan
                    .options(&plant_name("F3"), &followers)
                    .unwrap()
                    .open()
                    .unwrap();
                let v = &v;
                let h =
                    scope.spawn(move || run_plant_with(v, "F3", &s, plan, PlantDrill::default()));
                // F5's valid credentials, speaking for F3's vehicle
                forged_f3_measurements(plan, "F5", &followers, 1.5);
                let _ = h.join().unwrap();
            })
        };
        run_fleet(&v, &p, &f3_external, &side)
    };
    let guarded = run(true);
    let f3 = guarded.agents.iter().find(|(n, _)| n == "F3").unwrap();
    let f3 = f3.1.as_ref().unwrap_or_else(|e| panic!("F3: {e}"));
    let link = f3
        .links
        .iter()
        .find(|l| l.from == plant_name("F3"))
        .unwrap();
    assert_eq!(link.stats.accepted, v.simulation.steps + 2, "{link:?}");
    assert_eq!(link.stats.restarts + link.stats.out_of_order, 0, "{link:?}");
    assert_eq!(
        guarded.csv,
        common::direct_csv(&v),
        "the guarded run differs from shoal run"
    );
    // without the list the same forgeries reach F3's agent: the list is what kept them out
    let open = run(false);
    let f3 = open.agents.iter().find(|(n, _)| n == "F3").unwrap();
    let intruded = match &f3.1 {
        Ok(a) => a
            .links
            .iter()
            .find(|l| l.from == plant_name("F3"))
            .is_some_and(|l| {
                l.stats.restarts + l.stats.out_of_order > 0
                    || l.stats.accepted > v.simulation.steps + 2
            }),
        // the forged states may also make the vehicle fail
        Err(_) => true,
    };
    assert!(
        intruded || open.csv != common::direct_csv(&v),
        "the forgeries never arrived"
    );
}
