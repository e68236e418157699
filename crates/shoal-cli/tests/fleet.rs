//! `shoal fleet`: one OS process per vehicle over Zenoh on loopback.

use std::path::Path;
use std::process::{Command, Output};

fn shoal(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_shoal"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("shoal runs")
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
    let dir = tempfile::tempdir().unwrap();
    let args = ["--horizon", "60", "--no-figures", "-q"];
    let net = shoal(
        &[&["fleet", "--out", "net"][..], &args].concat(),
        dir.path(),
    );
    assert!(
        net.status.success(),
        "{}",
        String::from_utf8_lossy(&net.stderr)
    );
    let run = shoal(&[&["run", "--out", "run"][..], &args].concat(), dir.path());
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let (h_net, net_rows) = read_csv(&dir.path().join("net/timeseries.csv"));
    let (h_run, run_rows) = read_csv(&dir.path().join("run/timeseries.csv"));
    assert_eq!(h_net, h_run);
    assert_eq!(net_rows.len(), run_rows.len());
    assert_eq!(net_rows.len(), 601, "60 s at 10 Hz, both ends");
    let mut worst: f64 = 0.0;
    for (a, b) in net_rows.iter().zip(&run_rows) {
        for ((x, y), col) in a.iter().zip(b).zip(&h_net) {
            let d = (x - y).abs();
            assert!(d <= 1e-9, "column {col}: {x} vs {y}");
            worst = worst.max(d);
        }
    }
    eprintln!("largest difference over every column: {worst:e}");
    // the network's own report: every link of the lock-step run delivered every step
    let links = std::fs::read_to_string(dir.path().join("net/links.csv")).unwrap();
    assert!(links.lines().count() > 5, "{links}");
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
