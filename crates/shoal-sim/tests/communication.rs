//! The communication model in the in-process fleet: the ideal network described explicitly is
//! today's run byte for byte (through the fast path, and through the general one), results
//! depend on the seed and not on the thread count, a link's draws do not depend on the rest of
//! the fleet, what the links counted is what the model says, and the leaders' messages carry
//! their paths' φ̈ for receivers that predict.

use shoal_sim::gen::{random_fleet, FleetSpec};
use shoal_sim::{run, CsvSink, Model, NullSink, RunMetrics, Scenario, PAPER_TOML};

fn paper_with(horizon: f64, communication: &str) -> Model {
    let text = format!("{PAPER_TOML}\n[communication]\n{communication}\n")
        .replace("horizon = 550.0", &format!("horizon = {horizon}"));
    Scenario::validated_from_toml(&text).unwrap_or_else(|e| panic!("{e}"))
}

fn csv_of(v: &Model) -> (String, RunMetrics) {
    let mut sink = CsvSink::new(Vec::new());
    let m = run(v, &mut sink, &mut |_, _| {}).unwrap();
    (String::from_utf8(sink.into_inner()).unwrap(), m)
}

fn paper(horizon: f64) -> Model {
    let mut s = Scenario::paper();
    s.simulation.horizon = horizon;
    s.validate().unwrap()
}

#[test]
fn an_explicit_ideal_network_is_todays_run_byte_for_byte() {
    let (plain, _) = csv_of(&paper(30.0));
    // described explicitly: every step, no delay, no loss
    let ideal = paper_with(
        30.0,
        "seed = 3\nsend = { mode = \"continuous\" }\ndelay = { latency = 0.0, distance = false }\nloss = { model = \"none\" }",
    );
    assert!(
        ideal.ideal_network(),
        "the ideal network takes the fast path"
    );
    assert_eq!(csv_of(&ideal).0, plain);
    // the general path with a model that behaves ideally (an age limit nothing reaches): every
    // message still goes through the links, the inboxes and the substitutes
    let general = paper_with(
        30.0,
        "max_age = 1000.0\nsend = { mode = \"continuous\" }\ndelay = { distance = false }",
    );
    assert!(!general.ideal_network());
    let (csv, m) = csv_of(&general);
    assert_eq!(csv, plain, "the network machinery changed the run");
    // and it counted every message of every link
    assert_eq!(m.links.len(), 13);
    for l in &m.links {
        assert_eq!((l.sent, l.delivered, l.lost), (30_001, 30_001, 0), "{l:?}");
        assert_eq!(l.used_steps, 30_001);
        assert_eq!((l.mean_age, l.max_age), (Some(0.0), 0.0));
    }
}

#[test]
fn a_lossy_tdma_network_depends_on_its_seed_not_on_the_thread_count() {
    // 300 followers: stepped on rayon's pool, where the order of work varies
    let mut s = random_fleet(&FleetSpec {
        followers: 300,
        leaders: 4,
        seed: 2,
        horizon: 1.5,
        mean_in_degree: 2.5,
    });
    let comm = "seed = 5\nsend = { mode = \"tdma\", slot = 0.001 }\nloss = { model = \"bernoulli\", p = 0.3 }\ndelay = { jitter = 0.004 }";
    let text = format!("{}\n[communication]\n{comm}\n", s.to_toml().unwrap());
    s = Scenario::from_toml(&text).unwrap();
    let v = s.validate().unwrap();
    let in_pool = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| csv_of(&v))
    };
    let (one, m1) = in_pool(1);
    let (two, m2) = in_pool(2);
    assert!(one == two, "1 and 2 threads differ");
    assert_eq!(
        serde_json::to_string(&m1.links).unwrap(),
        serde_json::to_string(&m2.links).unwrap()
    );
    let lost: u64 = m1.links.iter().map(|l| l.lost).sum();
    let sent: u64 = m1.links.iter().map(|l| l.sent).sum();
    assert!(sent > 0 && lost > 0, "{sent} sent, {lost} lost");
    // another seed, other draws
    let other = Scenario::from_toml(&text.replace("seed = 5", "seed = 6"))
        .unwrap()
        .validate()
        .unwrap();
    assert!(csv_of(&other).0 != one, "the seed changed nothing");
}

#[test]
fn a_links_draws_do_not_depend_on_the_rest_of_the_fleet() {
    let comm = "seed = 11\nloss = { model = \"bernoulli\", p = 0.4 }";
    let m_paper = run(&paper_with(10.0, comm), &mut NullSink, &mut |_, _| {}).unwrap();
    // a sixth follower listening to L6 only: F3 <- L6 draws the same
    let text = format!("{PAPER_TOML}\n[communication]\n{comm}\n")
        .replace("horizon = 550.0", "horizon = 10.0")
        .replace(
            "[[followers]]\nname = \"F5\"",
            "[[followers]]\nname = \"F6\"\nvehicle = \"auv\"\neta0 = [0.0, 0.0, -10.0, 0.0, 0.0]\n\n[[followers]]\nname = \"F5\"",
        )
        .replace("  \"F5 <- F4, L9\",", "  \"F5 <- F4, L9\",\n  \"F6 <- L6\",");
    let bigger = Scenario::validated_from_toml(&text).unwrap();
    assert_eq!(bigger.followers.len(), 6);
    let m_bigger = run(&bigger, &mut NullSink, &mut |_, _| {}).unwrap();
    let link = |m: &RunMetrics, to: &str, from: &str| {
        m.links
            .iter()
            .find(|l| l.to == to && l.from == from)
            .cloned()
            .unwrap()
    };
    let (a, b) = (link(&m_paper, "F3", "L6"), link(&m_bigger, "F3", "L6"));
    assert_eq!((a.sent, a.lost), (b.sent, b.lost));
    assert!(a.lost > 3000, "{a:?}");
    // the new link has its own stream
    let c = link(&m_bigger, "F6", "L6");
    assert_eq!(c.sent, a.sent);
    assert_ne!(c.lost, a.lost);
}

#[test]
fn the_links_columns_hold_each_in_neighbours_message_age() {
    // TDMA, slot 0.1 s: 7 heard senders (F2, F3, F4 and the four leaders) share a 0.7 s cycle
    let v = paper_with(
        5.0,
        "send = { mode = \"tdma\", slot = 0.1 }\ndelay = { distance = false }",
    );
    let senders: Vec<Vec<String>> = (0..v.topology.followers())
        .map(|k| {
            v.topology
                .in_edges(k)
                .iter()
                .map(|e| v.topology.name(e.from).to_string())
                .collect()
        })
        .collect();
    let mut groups = shoal_sim::recorder::ColumnGroup::DEFAULT.to_vec();
    groups.push(shoal_sim::recorder::ColumnGroup::Links);
    let mut sink = CsvSink::with_columns(Vec::new(), &groups).with_senders(senders);
    let m = run(&v, &mut sink, &mut |_, _| {}).unwrap();
    let text = String::from_utf8(sink.into_inner()).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|&h| h == name).unwrap();
    let (age_f2, age_l6) = (col("F1.age_F2"), col("F1.age_L6"));
    assert!(col("F3.age_L9") > 0);
    for line in lines {
        let row: Vec<&str> = line.split(',').collect();
        let t: f64 = row[0].parse().unwrap();
        for c in [age_f2, age_l6] {
            let age: f64 = row[c].parse().unwrap();
            // nothing before the sender's first slot, then at most one cycle old
            if age.is_nan() {
                assert!(t < 0.7, "no message at t = {t}");
            } else {
                assert!((0.0..0.7 + 1e-9).contains(&age), "age {age} at t = {t}");
            }
        }
    }
    // every leader and follower heard sends once per 0.7 s cycle: 5 s → 8 messages (t = 0 to 4.9)
    for l in &m.links {
        assert!((7..=8).contains(&l.sent), "{l:?}");
        assert!(l.max_age < 0.7 + 1e-9);
    }
}

/// The φ̈ that the leaders' messages carry for receivers that predict: at each leader's sending
/// steps the acceleration of its path, at every other step the one it sent last. Table 2's
/// leaders move as x = 0.6 t + a, y = 280 sin(πt/560) + b, z = −0.25 t + c: ẍ = z̈ = 0 and
/// ÿ = −280 (π/560)² sin(πt/560).
#[test]
fn leaders_accelerations_are_their_paths_at_their_sending_steps_and_held_between() {
    let v = paper_with(
        5.0,
        "compensation = \"predict\"\nsend = { mode = \"tdma\", slot = 0.2 }",
    );
    let (_, send) = v.send_schedules();
    let mut accel = shoal_sim::LeaderAccelerations::new(&v);
    let m = v.leaders.len();
    let mut last = accel.get().to_vec();
    assert_eq!(last.len(), m);
    let omega = std::f64::consts::PI / 560.0;
    let mut sent = vec![0u64; m];
    let steps = v.simulation.steps;
    for n in 0..steps {
        let t = n as f64 * v.simulation.dt;
        accel.update(n, t);
        let now = accel.get();
        for j in 0..m {
            let name = &v.leaders[j].name;
            if send[j].sends_at(n) {
                sent[j] += 1;
                let y = -280.0 * omega * omega * (omega * t).sin();
                assert!(
                    (now[j][1] - y).abs() < 1e-9,
                    "{name} at step {n}: ÿ = {}, the path's {y}",
                    now[j][1]
                );
                assert!(now[j][0].abs() < 1e-9 && now[j][2].abs() < 1e-9, "{name}");
            } else {
                assert_eq!(now[j], last[j], "{name} changed at step {n}, not sending");
            }
        }
        last = now.to_vec();
    }
    // each leader sent, and was silent in between (else nothing was held)
    for (leader, &sent) in v.leaders.iter().zip(&sent) {
        assert!(
            sent > 0 && sent < steps,
            "{} sent at {sent} of {steps} steps: not evaluated",
            leader.name
        );
    }
}
