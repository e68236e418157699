//! `shoal fleet`: one OS process per vehicle over Zenoh on loopback.

use std::path::Path;
use std::process::{Command, Output};

/// Fleets of this file run one at a time: a real-time fleet beside a lock-step one on a
/// 2-core machine would measure the other's load, not the protocol.
static ONE_FLEET: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn one_fleet() -> std::sync::MutexGuard<'static, ()> {
    ONE_FLEET.lock().unwrap_or_else(|e| e.into_inner())
}

fn shoal(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_shoal"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("shoal runs")
}

/// The command succeeded; otherwise its stderr says why.
fn assert_ok(out: &Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(|x| x.parse::<f64>().unwrap()).collect())
        .collect();
    (header, rows)
}

#[test]
fn a_fleet_says_which_claims_it_could_not_evaluate_and_check_claims_fails() {
    let _one = one_fleet();
    let dir = tempfile::tempdir().unwrap();
    let o = shoal(
        &[
            "fleet",
            "--horizon",
            "20",
            "--no-figures",
            "-q",
            "--out",
            "f20",
            "--check-claims",
        ],
        dir.path(),
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{stderr}");
    let row = stdout
        .lines()
        .find(|l| l.starts_with("max ‖E_c‖ F3, t ≥ 40 s"))
        .unwrap_or_else(|| panic!("{stdout}"));
    assert!(row.contains("not evaluated"), "{row}");
    assert!(
        stderr.contains("12 of 19 claims pass (7 not evaluated"),
        "{stderr}"
    );
    // the outputs are written all the same
    assert!(dir.path().join("f20/summary.json").is_file());
}

#[test]
fn lockstep_fleet_of_processes_equals_shoal_run_over_60_s() {
    let _one = one_fleet();
    let dir = tempfile::tempdir().unwrap();
    let args = ["--horizon", "60", "--no-figures", "-q"];
    let net = shoal(
        &[&["fleet", "--out", "net"][..], &args].concat(),
        dir.path(),
    );
    assert_ok(&net);
    let run = shoal(&[&["run", "--out", "run"][..], &args].concat(), dir.path());
    assert_ok(&run);
    // byte for byte, as docs/network.md says; on a difference, name the first column that differs
    let net_text = std::fs::read_to_string(dir.path().join("net/timeseries.csv")).unwrap();
    let run_text = std::fs::read_to_string(dir.path().join("run/timeseries.csv")).unwrap();
    assert_eq!(
        net_text.lines().count(),
        602,
        "60 s at 10 Hz, both ends, and the header"
    );
    if net_text != run_text {
        let (h, net_rows) = read_csv(&dir.path().join("net/timeseries.csv"));
        let (_, run_rows) = read_csv(&dir.path().join("run/timeseries.csv"));
        for (n, (a, b)) in net_rows.iter().zip(&run_rows).enumerate() {
            for ((x, y), col) in a.iter().zip(b).zip(&h) {
                assert_eq!(
                    x.to_bits(),
                    y.to_bits(),
                    "row {n}, column {col}: {x} vs {y}"
                );
            }
        }
        panic!("timeseries.csv differs in its text, not in its numbers");
    }
    // the network's own report: each of the 13 edges of Fig. 3 delivered every one of the 60 001
    // steps' messages, once, in order, none late, stale, lost or malformed
    let links = std::fs::read_to_string(dir.path().join("net/links.csv")).unwrap();
    let mut lines = links.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|&h| h == name).unwrap();
    let edges = [
        ("F1", "F2"),
        ("F1", "L6"),
        ("F2", "F3"),
        ("F2", "L6"),
        ("F2", "L9"),
        ("F3", "L6"),
        ("F3", "L7"),
        ("F3", "L8"),
        ("F3", "L9"),
        ("F4", "F3"),
        ("F4", "L8"),
        ("F5", "F4"),
        ("F5", "L9"),
    ];
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    for (to, from) in edges {
        let found: Vec<&Vec<&str>> = rows
            .iter()
            .filter(|r| r[col("to")] == to && r[col("from")] == from)
            .collect();
        assert_eq!(found.len(), 1, "{to} <- {from} in\n{links}");
        let r = found[0];
        assert_eq!(r[col("accepted")], "60001", "{to} <- {from}: {links}");
        for bad in [
            "late",
            "stale",
            "lost",
            "malformed",
            "duplicate",
            "out_of_order",
            "restarts",
        ] {
            assert_eq!(r[col(bad)], "0", "{to} <- {from}: {bad} in\n{links}");
        }
    }
    let follower_rows = rows.iter().filter(|r| r[col("to")] != "leaders").count();
    assert_eq!(follower_rows, edges.len(), "{links}");
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("net/summary.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(summary["network"]["clock"], "lock_step");
}

#[test]
fn an_agent_for_an_unknown_vehicle_is_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("net.toml"),
        "fleet = \"x\"\n[clock]\nmode = \"lock_step\"\ntimeout = 1.0\n[participants]\n",
    )
    .unwrap();
    let o = shoal(
        &["agent", "--vehicle", "F9", "--net", "net.toml"],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("F9") && err.contains("F1, F2"), "{err}");
}

#[test]
fn a_broken_network_plan_is_bad_input_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("net.toml"), "fleet = 3\n").unwrap();
    let o = shoal(
        &["agent", "--vehicle", "F1", "--net", "net.toml"],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("net.toml"), "{err}");
}

#[test]
fn lockstep_fleet_of_processes_over_a_lossy_tdma_network_equals_shoal_run() {
    let _one = one_fleet();
    let dir = tempfile::tempdir().unwrap();
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/acoustic.toml");
    let scenario = scenario.to_str().unwrap();
    let args = ["--horizon", "6", "--no-figures", "-q"];
    let net = shoal(
        &[&["fleet", scenario, "--out", "net"][..], &args].concat(),
        dir.path(),
    );
    assert_ok(&net);
    let run = shoal(
        &[&["run", scenario, "--out", "run"][..], &args].concat(),
        dir.path(),
    );
    assert_ok(&run);
    let csv = |d: &str| std::fs::read(dir.path().join(d).join("timeseries.csv")).unwrap();
    let (a, b) = (csv("net"), csv("run"));
    assert!(
        String::from_utf8_lossy(&b)
            .lines()
            .next()
            .unwrap()
            .contains("F1.age_"),
        "the messages' ages are written"
    );
    assert!(a == b, "timeseries.csv of shoal fleet and shoal run differ");
    let summary = |d: &str| -> serde_json::Value {
        serde_json::from_str(
            &std::fs::read_to_string(dir.path().join(d).join("summary.json")).unwrap(),
        )
        .unwrap()
    };
    let (s_net, s_run) = (summary("net"), summary("run"));
    let links = &s_run["metrics"]["links"];
    assert!(links.as_array().is_some_and(|l| l.len() == 13), "{links}");
    assert_eq!(s_net["metrics"]["links"], *links);
    // the model lost messages: the comparison is not of an ideal network
    let lost: u64 = links
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l["lost"].as_u64().unwrap())
        .sum();
    assert!(lost > 0, "{links}");
}

#[test]
fn realtime_fleet_of_processes_at_100hz_ends_inside_the_hull() {
    let _one = one_fleet();
    let dir = tempfile::tempdir().unwrap();
    let out = shoal(
        &[
            "fleet",
            "--clock",
            "real-time",
            "--dt",
            "0.01",
            "--horizon",
            "20",
            "--out",
            "rt",
            "--no-figures",
            "-q",
        ],
        dir.path(),
    );
    assert!(
        out.status.code().is_some_and(|c| c == 0 || c == 3),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("rt/summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["network"]["clock"], "real_time");
    let followers = summary["metrics"]["followers"].as_array().unwrap();
    assert_eq!(followers.len(), 5);
    for f in followers {
        let d = f["final_hull_distance"].as_f64().unwrap();
        assert!(d < 1e-9, "{} ends {d} m outside the hull", f["name"]);
    }
    // every process ran its own steps: 2 001 ticks of telemetry per follower, a few held at most
    let held = summary["network"]["report"]["held_steps"]
        .as_array()
        .unwrap();
    for h in held {
        let steps = h[1].as_u64().unwrap();
        assert!(steps < 100, "{h}: steps analysed without its telemetry");
    }
    let links = std::fs::read_to_string(dir.path().join("rt/links.csv")).unwrap();
    assert!(links.lines().count() > 13, "{links}");
}

#[test]
fn lockstep_agents_driving_shoal_plant_processes_equal_shoal_run() {
    let _one = one_fleet();
    let dir = tempfile::tempdir().unwrap();
    let args = ["--horizon", "5", "--no-figures", "-q"];
    let net = shoal(
        &[
            &["fleet", "--plants", "external", "--out", "net"][..],
            &args,
        ]
        .concat(),
        dir.path(),
    );
    assert_ok(&net);
    let run = shoal(&[&["run", "--out", "run"][..], &args].concat(), dir.path());
    assert_ok(&run);
    let csv = |d: &str| std::fs::read(dir.path().join(d).join("timeseries.csv")).unwrap();
    assert!(
        csv("net") == csv("run"),
        "timeseries.csv of agents driving plant processes and of shoal run differ"
    );
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("net/summary.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(summary["network"]["plants"], "external");
    assert_eq!(summary["network"]["processes"], 11);
    // every agent heard its plant's state at every step and the one after the last,
    let links = std::fs::read_to_string(dir.path().join("net/links.csv")).unwrap();
    let plant_rows: Vec<&str> = links.lines().filter(|l| l.contains("-plant")).collect();
    assert_eq!(plant_rows.len(), 10, "{links}");
    // and every plant every command: one per step
    for row in plant_rows {
        let cells: Vec<&str> = row.split(',').collect();
        let accepted: u64 = cells[2].parse().unwrap();
        let expected = if cells[1].ends_with("-plant") {
            5002
        } else {
            5001
        };
        assert_eq!(accepted, expected, "{row}");
    }
}

/// `--tls DIR` without the certificates of every process says which are missing and how to
/// make them, before any process starts.
#[test]
fn tls_without_certificates_names_the_missing_files() {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_shoal"))
        .args(["fleet", "--horizon", "1", "--no-figures", "-q", "--tls"])
        .arg(dir.path())
        .arg("--out")
        .arg(dir.path().join("r"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("missing ca.pem, collector.pem"), "{err}");
    assert!(err.contains("scripts/make-certs.sh"), "{err}");
    assert!(!dir.path().join("r").exists());
}
