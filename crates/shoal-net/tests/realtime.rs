//! Real-time mode: every process ticks at 100 Hz on the wall clock from a common start.

mod common;

use common::{names, plan, run_fleet, Net};
use shoal_net::{unix_now, AgentOptions, ClockMode, NetPlan};
use shoal_sim::{Model, NullSink, Scenario};

/// Real-time tests run one at a time: two fleets ticking at once on a 2-core machine would
/// measure each other's scheduling, not the protocol.
static WALL_CLOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// The paper scenario at dt = 10 ms, judged over its last 10 s.
fn paper_100hz(horizon: f64) -> Model {
    common::at_100hz(Scenario::paper(), horizon)
}

/// The floor of ‖E_c‖ that dt = 10 ms implies: the in-process run's max over the last 10 s.
fn floor(v: &Model) -> f64 {
    let m = shoal_sim::run(v, &mut NullSink, &mut |_, _| {}).unwrap();
    m.fleet_max(|f| f.max_ec_after)
}

/// At most this many ticks of a run at 100 Hz may find a link with no usable message (none
/// newer than max_age). A loaded machine delays and loses real messages, but each lost one is
/// replaced by the next tick's: what the control loop misses is a tick with nothing usable
/// (1–2 per link on an idle machine; 10 on a link that lost 502 of 3 000 messages to a full
/// send queue). The count of messages accepted would measure the machine's load instead, and so
/// does this count when the machine stalls messages past max_age: 17–32 per link in one run
/// with latency p99 25 ms, which is why the 100 Hz test judges its links by the messages lost.
const UNUSED_TICKS_MAX: u64 = 30;

#[test]
fn realtime_100hz_for_30s_ends_inside_the_hull_below_the_dt_floor() {
    let _one_at_a_time = WALL_CLOCK.lock().unwrap_or_else(|e| e.into_inner());
    let v = paper_100hz(30.0);
    let floor = floor(&v);
    let followers = names(&v);
    let dir = tempfile::tempdir().unwrap();
    let clock = ClockMode::RealTime {
        start_unix: unix_now() + 3.0,
        max_age: 0.05,
    };
    let p = plan(
        "rt",
        &followers,
        &[],
        clock,
        Net::Mesh,
        true,
        false,
        dir.path(),
    );
    let out = run_fleet(&v, &p, &|_| AgentOptions::default(), &|_| {});
    for (name, r) in &out.agents {
        r.as_ref().unwrap_or_else(|e| panic!("{name}: {e}"));
    }
    let m = out.metrics.unwrap();
    let report = out.report.unwrap();
    eprintln!("dt floor of ‖E_c‖ (in-process, last 10 s): {floor:.4}");
    for l in &report.links {
        eprintln!(
            "{:>9} <- {:<4} accepted {:5} late {:4} stale {:3} lost {:3} unused steps {:3}",
            l.to,
            l.from,
            l.stats.accepted,
            l.stats.late,
            l.stats.stale,
            l.stats.lost,
            l.unused_steps
        );
    }
    for f in &m.followers {
        eprintln!(
            "{}: max ‖E_c‖ last 10 s {:.4}, final hull distance {:.2e}",
            f.name, f.max_ec_after, f.final_hull_distance
        );
        assert!(
            f.final_hull_distance < 1e-9,
            "{} outside the hull: {f:?}",
            f.name
        );
        assert!(
            f.max_hull_distance_after < 1e-9,
            "{} left the hull: {f:?}",
            f.name
        );
        // the dt floor, plus what a period of message delay and this shared machine's
        // scheduling stalls add (measured 1.0–2.1 × the floor here, docs/network.md)
        assert!(
            f.max_ec_after < 3.0 * floor,
            "{}: {} ≥ 3 × {floor}",
            f.name,
            f.max_ec_after
        );
    }
    // every link was reported, and nothing was malformed
    assert!(
        report.missing_reports.is_empty(),
        "{:?}",
        report.missing_reports
    );
    assert!(!report.links.is_empty());
    // The links carry the traffic: at most 1 % of a link's messages (one a step) lost. A message
    // the machine delays is late or stale, not lost; what a link loses is what its transport
    // dropped (a send queue too small for the leaders' burst lost 486 of 3 000 on one link, and
    // left only 10 ticks without a usable message). Ticks without a usable message measure the
    // machine: 17–32 on every link of one run with latency p99 25 ms and 0–12 lost.
    let lost_max = v.simulation.steps / 100;
    for l in &report.links {
        assert!(l.stats.malformed == 0, "{l:?}");
        assert!(l.stats.lost <= lost_max, "at most {lost_max} lost: {l:?}");
    }
}

#[test]
fn a_restarted_agent_rejoins_and_a_silent_one_is_reported() {
    let _one_at_a_time = WALL_CLOCK.lock().unwrap_or_else(|e| e.into_inner());
    let v = paper_100hz(20.0);
    let followers = names(&v);
    let dir = tempfile::tempdir().unwrap();
    let p = common::realtime_plan("rt-restart", &followers, &[], dir.path());
    // F3 crashes at t = 6 s and is started again (new process state, new incarnation) at
    // about 8 s; F2 goes silent for good at t = 15 s
    let drill = |name: &str| AgentOptions {
        stop_after: match name {
            "F3" => Some(600),
            "F2" => Some(1500),
            _ => None,
        },
        ..Default::default()
    };
    let restarted = std::sync::Mutex::new(None);
    let side = |plan: &NetPlan| {
        let ClockMode::RealTime { start_unix, .. } = plan.clock else {
            unreachable!()
        };
        let wait = start_unix + 8.0 - unix_now();
        std::thread::sleep(std::time::Duration::from_secs_f64(wait.max(0.0)));
        // the restarted process rejoins with the same plan (its own listen port again)
        let session = plan.options("F3", &names(&v)).unwrap().open().unwrap();
        let r = shoal_net::run_agent(&v, "F3", &session, plan, &mut |_| {});
        *restarted.lock().unwrap() = Some(r);
    };
    let out = run_fleet(&v, &p, &drill, &side);
    let rejoined = restarted.lock().unwrap().take().unwrap().unwrap();
    assert!(
        rejoined.steps > 1000 && rejoined.steps < 1300,
        "{}",
        rejoined.steps
    );
    let report = out.report.unwrap();
    let m = out.metrics.unwrap();
    // F3's listeners saw it restart and accepted its new messages
    for l in report.links.iter().filter(|l| l.from == "F3") {
        assert_eq!(l.stats.restarts, 1, "{l:?}");
        assert_eq!(l.stats.out_of_order + l.stats.duplicate, 0, "{l:?}");
        // without a usable message of F3 from max_age after its last step (600) to its first
        // step back, and then as seldom as on any link
        let away = rejoined.first_step - 601;
        assert!(
            l.unused_steps + 5 >= away && l.unused_steps <= away + UNUSED_TICKS_MAX,
            "away {away} ticks (rejoined at step {}): {l:?}",
            rejoined.first_step
        );
    }
    // the rejoined F3, warm-started from its neighbours, estimates again: ‖E_e‖ at the end is
    // back at the dt floor, and it re-entered the hull
    let last = out.csv.lines().last().unwrap();
    let header: Vec<&str> = out.csv.lines().next().unwrap().split(',').collect();
    let col = |name: &str| {
        let i = header.iter().position(|h| *h == name).unwrap();
        last.split(',').nth(i).unwrap().parse::<f64>().unwrap()
    };
    assert!(
        col("F3.ee_norm") < 0.2,
        "F3's final ‖E_e‖ {}",
        col("F3.ee_norm")
    );
    let f3 = m.followers.iter().find(|f| f.name == "F3").unwrap();
    assert!(f3.final_hull_distance < 1e-9, "{f3:?}");
    // F2's listeners kept running without it from 15 s on, and say so
    for l in report
        .links
        .iter()
        .filter(|l| l.from == "F2" && l.to.starts_with('F'))
    {
        assert!(
            (490..=650).contains(&l.unused_steps),
            "{} ran {} steps without F2",
            l.to,
            l.unused_steps
        );
    }
    let held = report.held_steps.iter().find(|(n, _)| n == "F2").unwrap().1;
    assert!(held >= 490, "F2 held {held} steps");
}

#[test]
fn realtime_100hz_over_the_acoustic_model_keeps_the_fleet_in_the_hull_and_counts_both_layers() {
    let _one_at_a_time = WALL_CLOCK.lock().unwrap_or_else(|e| e.into_inner());
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/acoustic.toml");
    let horizon = 30.0;
    let v = common::at_100hz(
        Scenario::from_toml(&std::fs::read_to_string(path).unwrap()).unwrap(),
        horizon,
    );
    let floor = floor(&v);
    let followers = names(&v);
    let dir = tempfile::tempdir().unwrap();
    let p = common::realtime_plan("rt-acoustic", &followers, &[], dir.path());
    let out = run_fleet(&v, &p, &|_| AgentOptions::default(), &|_| {});
    for (name, r) in &out.agents {
        r.as_ref().unwrap_or_else(|e| panic!("{name}: {e}"));
    }
    let m = out.metrics.unwrap();
    let report = out.report.unwrap();
    eprintln!("in-process max ‖E_c‖ over the last 10 s at dt = 10 ms: {floor:.4}");
    let cycle = 1.4;
    let mut lost = 0;
    for l in report.links.iter().filter(|l| l.to.starts_with('F')) {
        let model = l.model.unwrap_or_else(|| panic!("no model counts: {l:?}"));
        eprintln!(
            "{:>3} <- {:<3} real: accepted {:5} late {:4} stale {:3} unused {:3} | model: sent {:3} delivered {:3} lost {:2} mean age {:.2} s",
            l.to,
            l.from,
            l.stats.accepted,
            l.stats.late,
            l.stats.stale,
            l.unused_steps,
            model.sent,
            model.delivered,
            model.lost,
            model.age_sum / model.used_steps.max(1) as f64
        );
        // one message per TDMA cycle on the common clock (the first cycle may be cut)
        let cycles = horizon / cycle;
        assert!(
            (model.sent as f64 - cycles).abs() <= 2.0,
            "{} <- {}: {} messages in {cycles:.1} cycles",
            l.to,
            l.from,
            model.sent
        );
        // and the real network carried a usable message at almost every tick
        assert!(l.unused_steps <= UNUSED_TICKS_MAX, "{l:?}");
        lost += model.lost;
    }
    assert!(lost > 0, "the bursty loss model dropped nothing");
    for f in &m.followers {
        eprintln!(
            "{}: max ‖E_c‖ last 10 s {:.4}, max hull distance {:.2e}",
            f.name, f.max_ec_after, f.max_hull_distance_after
        );
        // the in-process run of the same model at the same dt sets the floor; the real network
        // adds about a tick to every message's age (measured 0.05–0.10 against a floor of 0.11)
        assert!(
            f.max_ec_after < 2.0 * floor,
            "{}: {} ≥ 2 × {floor}",
            f.name,
            f.max_ec_after
        );
        // and inside the hull to 1 cm, the scenario's claim
        assert!(
            f.max_hull_distance_after < 0.01,
            "{} left the hull: {f:?}",
            f.name
        );
    }
}

#[test]
fn a_neighbour_key_flooded_with_junk_at_over_10x_its_rate_costs_no_tick_and_no_containment() {
    use zenoh::Wait;
    let _one_at_a_time = WALL_CLOCK.lock().unwrap_or_else(|e| e.into_inner());
    let horizon = 20.0;
    let v = paper_100hz(horizon);
    let followers = names(&v);
    let dir = tempfile::tempdir().unwrap();
    let p = common::realtime_plan("rt-flood", &followers, &["flooder"], dir.path());
    let sent = std::sync::atomic::AtomicU64::new(0);
    // up to 2 000 undecodable messages a second (20 every 10 ms) on F3's estimate key, where
    // F3 itself sends 100
    let side = |plan: &NetPlan| {
        let ClockMode::RealTime { start_unix, .. } = plan.clock else {
            unreachable!()
        };
        let session = plan.options("flooder", &followers).unwrap().open().unwrap();
        let k = shoal_net::keys::key(&plan.fleet, shoal_net::keys::Topic::Estimate, "F3").unwrap();
        let publisher = session.declare_publisher(k).wait().unwrap();
        let junk = [&[shoal_net::wire::SCHEMA_VERSION as u8][..], &[0xff; 40]].concat();
        let wait = start_unix - unix_now();
        std::thread::sleep(std::time::Duration::from_secs_f64(wait.max(0.0)));
        while unix_now() < start_unix + horizon - 1.0 {
            for _ in 0..20 {
                let _ = publisher.put(junk.clone()).wait();
                sent.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
    };
    let out = run_fleet(&v, &p, &|_| AgentOptions::default(), &side);
    let sent = sent.into_inner();
    let seconds = horizon - 1.0;
    eprintln!("junk sent: {sent} ({:.0}/s)", sent as f64 / seconds);
    assert!(
        sent as f64 > 10.0 * 100.0 * seconds,
        "only {sent} junk messages"
    );
    let report = out.report.unwrap();
    // The junk reaches F3's listeners only; the other agents tick beside them on the same
    // machine, under the same load (the flooder's puts and Zenoh's routing of them included), so
    // they measure what the machine alone costs a tick in this run. What the flood costs a
    // listener is the difference.
    let listeners = common::hears(&v, "F3");
    assert!(!listeners.is_empty(), "nobody hears F3: nothing to flood");
    let ticks = v.simulation.steps + 1;
    let mut flooded = Vec::new();
    let mut quiet = Vec::new();
    for (name, r) in &out.agents {
        let a = r.as_ref().unwrap_or_else(|e| panic!("{name}: {e}"));
        let late = a.tick_lateness.unwrap();
        let hears_junk = listeners.contains(name);
        eprintln!(
            "{name}{}: tick lateness p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs",
            if hears_junk { " (flooded)" } else { "" },
            late.p50_us,
            late.p99_us,
            late.max_us
        );
        // no tick is skipped
        assert_eq!(late.count, ticks, "{name}: {late:?}");
        if hears_junk { &mut flooded } else { &mut quiet }.push((name.clone(), late));
    }
    assert!(!quiet.is_empty(), "every agent hears F3: no reference");
    let worst =
        |f: fn(&shoal_net::Latency) -> f64| quiet.iter().map(|(_, l)| f(l)).fold(0.0, f64::max);
    let (quiet_p50, quiet_p99) = (worst(|l| l.p50_us), worst(|l| l.p99_us));
    let period_us = v.simulation.dt * 1e6;
    for (name, late) in &flooded {
        // Decoding 20 junk messages takes microseconds. A flood that cost the listener a fifth
        // of its period every tick (a slow decode, a blocking read) would move its median past
        // the first bound; one that stalled it for a period now and then, its 99th percentile
        // past the second.
        assert!(
            late.p50_us < quiet_p50 + 0.2 * period_us,
            "{name}: median tick lateness {late:?}, the agents without junk at most {quiet_p50} µs"
        );
        assert!(
            late.p99_us < quiet_p99 + period_us,
            "{name}: 99th percentile {late:?}, the agents without junk at most {quiet_p99} µs"
        );
    }
    // F3's listeners counted the junk (Zenoh may drop some on the way: counted as arrived)
    for l in report
        .links
        .iter()
        .filter(|l| l.from == "F3" && l.to.starts_with('F'))
    {
        eprintln!(
            "{} <- F3: malformed {}, accepted {}",
            l.to, l.stats.malformed, l.stats.accepted
        );
        assert!(l.stats.malformed as f64 > 0.5 * sent as f64, "{l:?}");
        assert!(l.stats.accepted > 1900, "{l:?}");
    }
    for f in &out.metrics.unwrap().followers {
        assert!(
            f.final_hull_distance < 1e-9,
            "{} outside the hull: {f:?}",
            f.name
        );
    }
}
