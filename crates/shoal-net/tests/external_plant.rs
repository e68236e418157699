//! Agents driving a vehicle they do not simulate: what they do when its measurements are late,
//! missing, malformed or from another vehicle.

mod common;

use common::{names, plan, run_fleet, Net};
use shoal_net::keys::{key, Topic};
use shoal_net::wire::{Envelope, MeasurementMsg, Payload, SCHEMA_VERSION};
use shoal_net::{
    new_incarnation, plant_name, run_plant_with, unix_now, AgentOptions, ClockMode, NetPlan,
    NodeError, PlantDrill,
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

/// Logged in as `user`, publishes on F3's measurement key `n` undecodable messages and `n`
/// well-formed measurements of F4 (another vehicle) with far-off states.
fn junk_on_f3s_measurements(plan: &NetPlan, user: &str, followers: &[String], n: u64) {
    let session = plan.options(user, followers).unwrap().open().unwrap();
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
    // 50 ticks without a measurement: τ held while the newest is at most 2 × max_age old
    // (≈ 5 ticks), then zero
    assert!((3..=8).contains(&counters.held), "{counters:?}");
    assert!((35..=52).contains(&counters.zeroed), "{counters:?}");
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
    let session = plan.options(user, followers).unwrap().open().unwrap();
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
