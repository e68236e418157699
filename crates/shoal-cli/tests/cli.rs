//! The `shoal` binary as a user runs it.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn shoal(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_shoal"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("run shoal")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn run_writes_timeseries_and_summary() {
    let dir = tempfile::tempdir().unwrap();
    let o = shoal(&["run", "-q", "--horizon", "3", "--out", "res"], dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("‖E_c(0)‖ F3"), "{stdout}");
    assert!(stdout.contains("12.113"), "{stdout}");

    let csv = std::fs::read_to_string(dir.path().join("res/timeseries.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    // time + 5 followers × 33 (η 5, ν 5, 2 norms, τ 5, τ_cmd 5, Q 5, ω3 5, ‖γ‖, hull distance) + 4 leaders × 5
    assert_eq!(header.len(), 1 + 5 * 34 + 4 * 5);
    assert_eq!(header[0], "time");
    for col in [
        "F1.x",
        "F1.theta",
        "F1.r",
        "F1.ec_norm",
        "F1.ee_norm",
        "F1.tau_u",
        "F1.tau_cmd_r",
        "F3.q_x",
        "F3.qhat_psi",
        "F5.gamma_norm",
        "L6.x",
        "L9.psi",
    ] {
        assert!(header.contains(&col), "missing column {col}");
    }
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 31, "0, 0.1, …, 3.0 s");
    assert!(rows.iter().all(|r| r.len() == header.len()));
    assert_eq!(rows[10][0], 1.0);
    // first row: F1 at its initial position, E_c(0) of the paper
    let col = |name: &str| header.iter().position(|&h| h == name).unwrap();
    assert_eq!(rows[0][col("F1.x")], -5.0);
    assert!((rows[0][col("F1.ec_norm")] - 2.6056).abs() < 1e-4);
    // applied inputs never exceed 300, commanded ones do at the start
    let tau_cols: Vec<usize> = (0..header.len())
        .filter(|&i| header[i].contains(".tau_") && !header[i].contains("cmd"))
        .collect();
    assert_eq!(tau_cols.len(), 25);
    assert!(rows
        .iter()
        .all(|r| tau_cols.iter().all(|&i| r[i].abs() <= 300.0)));

    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("res/summary.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(summary["scenario"]["name"], "paper");
    assert_eq!(summary["scenario"]["simulation"]["horizon"], 3.0);
    assert!(summary["claims"].as_array().unwrap().len() > 10);
    assert_eq!(summary["metrics"]["followers"][2]["name"], "F3");
    // no staging directory is left behind
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(leftovers, vec!["res".to_string()]);
}

#[test]
fn claims_beyond_the_horizon_are_not_evaluated_and_never_pass() {
    // 20 s of the paper: the containment claims (t ≥ 40 s) have no sample
    let dir = tempfile::tempdir().unwrap();
    let args = [
        "run",
        "-q",
        "--no-figures",
        "--horizon",
        "20",
        "--out",
        "h20",
    ];
    let o = shoal(&args, dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    let line = |needle: &str| {
        stdout
            .lines()
            .find(|l| l.starts_with(needle))
            .unwrap_or_else(|| panic!("no row {needle:?} in\n{stdout}"))
            .to_string()
    };
    let ec_f1 = line("max ‖E_c‖ F1, t ≥ 40 s");
    assert!(ec_f1.contains("not evaluated"), "{ec_f1}");
    assert!(ec_f1.contains("the run ends at 20 s"), "{ec_f1}");
    assert!(!ec_f1.contains("pass"), "{ec_f1}");
    assert!(line("max distance to the leaders' hull").contains("not evaluated"));
    assert!(line("saturated input samples, t ≥ 40 s").contains("not evaluated"));
    // the estimation claim (t ≥ 6 s) is measured
    assert!(line("max ‖E_e‖ F1, t ≥ 6 s").ends_with("pass"));
    // the window 20–20 s has no length: nothing measured
    let window = line("saturated share 20–20 s");
    assert!(
        window.contains('—') && !window.contains("0.0 %"),
        "{window}"
    );
    assert!(header_of(&stdout).contains("expected"), "{stdout}");
    assert!(!stdout.contains("paper says"), "{stdout}");
    // 12 of the 19 claims are measured and pass; the count says so
    let err = stderr(&o);
    assert!(
        err.contains("12 of 19 claims pass (7 not evaluated"),
        "{err}"
    );
    // summary.json: status not_evaluated, no pass, a reason; the empty maxima are null
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("h20/summary.json")).unwrap(),
    )
    .unwrap();
    let claims = summary["claims"].as_array().unwrap();
    let row = claims
        .iter()
        .find(|c| c["quantity"] == "max ‖E_c‖ F1, t ≥ 40 s")
        .unwrap();
    assert_eq!(row["status"], "not_evaluated");
    assert!(row["pass"].is_null());
    assert!(row["note"].as_str().unwrap().contains("20 s"));
    assert_eq!(
        claims
            .iter()
            .filter(|c| c["status"] == "not_evaluated")
            .count(),
        7
    );
    assert!(summary["metrics"]["followers"][0]["max_ec_after"].is_null());
    assert_eq!(summary["metrics"]["samples"]["containment"], 0);
    // --check-claims: a claim not evaluated is not a pass
    let o = shoal(&[&args[..], &["--check-claims"]].concat(), dir.path());
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    // with the whole horizon nothing is left unevaluated (a 45 s run reaches every window)
    let o = shoal(
        &[
            "run",
            "-q",
            "--no-figures",
            "--horizon",
            "45",
            "--out",
            "h45",
            "--check-claims",
        ],
        dir.path(),
    );
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(!out.contains("not evaluated"), "{out}");
    assert!(o.status.success(), "{}", stderr(&o));
}

fn header_of(stdout: &str) -> String {
    stdout.lines().next().unwrap_or_default().to_string()
}

#[test]
fn bad_scenario_exits_2_naming_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let text = shoal_sim::PAPER_TOML.replace("delta2 = 5.0", "delta2 = -5.0");
    std::fs::write(dir.path().join("bad.toml"), text).unwrap();
    let o = shoal(&["run", "-q", "bad.toml", "--out", "res"], dir.path());
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("controller.delta2"), "{}", stderr(&o));
    assert!(!dir.path().join("res").exists());

    let typo = shoal_sim::PAPER_TOML.replace("horizon = 550.0", "horizont = 550.0");
    std::fs::write(dir.path().join("typo.toml"), typo).unwrap();
    let o = shoal(&["run", "-q", "typo.toml"], dir.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("horizont"), "{}", stderr(&o));

    let o = shoal(&["run", "-q", "missing.toml"], dir.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("missing.toml"), "{}", stderr(&o));
}

#[test]
fn diverging_run_exits_1_and_leaves_no_output_under_the_requested_name() {
    // A 0.5 s Euler step on this plant (m/d ≈ 1.7 s, gains H1 = 5) is unstable: the loop blows up.
    let dir = tempfile::tempdir().unwrap();
    let text = shoal_sim::PAPER_TOML
        .replace("dt = 0.001 ", "dt = 0.5 ")
        .replace("record_every = 0.1 ", "record_every = 0.5 ");
    std::fs::write(dir.path().join("unstable.toml"), text).unwrap();
    let o = shoal(&["run", "-q", "unstable.toml", "--out", "res"], dir.path());
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains(" failed at t = "), "{err}");
    assert!(err.contains('F'), "names the follower: {err}");
    assert!(!dir.path().join("res").exists());
    assert!(dir.path().join("res.diverged/timeseries.csv").exists());
}

#[test]
fn unwritable_output_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("file"), "x").unwrap();
    let o = shoal(
        &["run", "-q", "--horizon", "1", "--out", "file/res"],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    // says what it could not do and why (the path's own "file" proves nothing)
    let err = stderr(&o);
    assert!(err.contains("cannot create the output's parent"), "{err}");
    assert!(err.contains("File exists"), "{err}");
    // and leaves nothing behind
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left, ["file"], "{left:?}");
}

#[test]
fn scenario_command_prints_the_embedded_file() {
    let dir = tempfile::tempdir().unwrap();
    let o = shoal(&["scenario"], dir.path());
    assert!(o.status.success());
    assert_eq!(String::from_utf8(o.stdout).unwrap(), shoal_sim::PAPER_TOML);
}

#[test]
fn check_prints_the_graph_and_the_theorem_conditions() {
    let dir = tempfile::tempdir().unwrap();
    let o = shoal(&["check"], dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    for needle in [
        "5 followers, 4 leaders",
        "F3     in-degree 4",
        "W: 0.2500 0.2500 0.2500 0.2500",
        "[ok] Theorem 1: δ2 = 5 > μ = 0.0088",
        "[ok] Theorem 3: λmin(H2) = 1.7 > 3/2",
        "[ok] Theorem 3: λmin(H4) = 1 > ½‖H3‖² + ½ = 0.625",
        "[ok] Assumption 1",
        "δ1·dt = 0.0050",
    ] {
        assert!(out.contains(needle), "missing {needle:?} in\n{out}");
    }
}

#[test]
fn check_warns_on_a_violated_condition_and_fails_with_strict() {
    let dir = tempfile::tempdir().unwrap();
    let text = shoal_sim::PAPER_TOML.replace("h2 = 1.7", "h2 = 1.2");
    std::fs::write(dir.path().join("weak.toml"), text).unwrap();
    let o = shoal(&["check", "weak.toml"], dir.path());
    assert!(o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("[VIOLATED] Theorem 3: λmin(H2) = 1.2 > 3/2")
    );
    assert!(stderr(&o).contains("warning"));
    let o = shoal(&["check", "--strict", "weak.toml"], dir.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("violated"), "{}", stderr(&o));
}

/// The pitch-authority check on a sweep's seed: seed 11 of the shipped paper sweep, whose F1
/// pitches over with the linear virtual control, is a warning naming F1 (exit 2 with
/// `--strict`); with the bounded virtual control F1 is not flagged; the paper passes.
#[test]
fn check_warns_about_a_follower_that_may_pitch_over() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let sweep = "scenarios/paper-sweep.toml";
    let o = shoal(&["check", sweep, "--sweep-seed", "11"], &root);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("sweep seed 11: start offsets up to 4.877 m"),
        "{}",
        stdout(&o)
    );
    assert!(stdout(&o).contains("pitch authority"), "{}", stdout(&o));
    assert!(
        stderr(&o).contains("warning: F1: may pitch over: it starts 4.70 m behind"),
        "{}",
        stderr(&o)
    );
    let o = shoal(&["check", sweep, "--sweep-seed", "11", "--strict"], &root);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("follower(s) short of pitch authority (--strict)"),
        "{}",
        stderr(&o)
    );
    let o = shoal(
        &[
            "check",
            sweep,
            "--sweep-seed",
            "11",
            "--virtual-control",
            "bounded",
        ],
        &root,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains("F1: may pitch over"), "{}", stderr(&o));
    assert!(stdout(&o).contains("(the bound)"), "{}", stdout(&o));
    let o = shoal(&["check", "--strict"], &root);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains("pitch"), "{}", stderr(&o));
}

/// The paper scenario run for `horizon` seconds with the `extra` arguments into `dir/out`: its
/// timeseries.csv as the header and the rows of numbers.
fn paper_timeseries(
    dir: &Path,
    horizon: &str,
    extra: &[&str],
    out: &str,
) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut args = vec![
        "run",
        "-q",
        "--no-figures",
        "--horizon",
        horizon,
        "--out",
        out,
    ];
    args.extend_from_slice(extra);
    let o = shoal(&args, dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(dir.join(out).join("timeseries.csv")).unwrap();
    let mut lines = csv.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    (header, rows)
}

/// The index of column `name`.
fn column(header: &[String], name: &str) -> usize {
    header.iter().position(|h| h == name).unwrap()
}

/// `--estimator-start own_state` reaches every follower's controller: at t = 0 its estimate is
/// where it is, so ‖E_e(0)‖ = ‖x̂1 − η_d‖ equals ‖E_c(0)‖ = ‖η − η_d‖; as printed (x̂ = 0) it
/// does not.
#[test]
fn the_estimator_start_flag_starts_each_estimate_at_its_follower() {
    let dir = tempfile::tempdir().unwrap();
    let first_row = |extra: &[&str], out: &str| -> Vec<(f64, f64)> {
        let (header, rows) = paper_timeseries(dir.path(), "0.1", extra, out);
        let row = &rows[0];
        (1..=5)
            .map(|k| {
                let ec = row[column(&header, &format!("F{k}.ec_norm"))];
                (ec, row[column(&header, &format!("F{k}.ee_norm"))])
            })
            .collect()
    };
    for (ec, ee) in first_row(&["--estimator-start", "own_state"], "own") {
        assert!(ec > 1.0 && ee == ec, "‖E_c(0)‖ {ec}, ‖E_e(0)‖ {ee}");
    }
    for (ec, ee) in first_row(&[], "zero") {
        assert!(
            ec > 1.0 && (ee - ec).abs() > 1.0,
            "‖E_c(0)‖ {ec}, ‖E_e(0)‖ {ee}"
        );
    }
}

/// `--estimator-step implicit` reaches every follower's controller: once its estimate has
/// converged it sits on its desired point (‖E_e‖ below a micrometre from 7 s on), where the
/// explicit step chatters by millimetres.
#[test]
fn the_estimator_step_flag_reaches_every_estimator() {
    let dir = tempfile::tempdir().unwrap();
    let max_ee_after_7_s = |extra: &[&str], out: &str| -> Vec<f64> {
        let (header, rows) = paper_timeseries(dir.path(), "10", extra, out);
        let late: Vec<&Vec<f64>> = rows.iter().filter(|r| r[0] >= 7.0).collect();
        assert!(late.len() >= 20, "{} rows from 7 s on", late.len());
        (1..=5)
            .map(|k| {
                let c = column(&header, &format!("F{k}.ee_norm"));
                late.iter().map(|r| r[c]).fold(0.0, f64::max)
            })
            .collect()
    };
    for ee in max_ee_after_7_s(&["--estimator-step", "implicit"], "implicit") {
        assert!(ee < 1e-6, "max ‖E_e‖ from 7 s on: {ee}");
    }
    for ee in max_ee_after_7_s(&[], "explicit") {
        assert!(ee > 1e-3, "max ‖E_e‖ from 7 s on: {ee}");
    }
}

/// A value of the wrong type is a parse error with its line and column, printed once (the
/// chain of causes does not repeat it), exit 2.
#[test]
fn a_parse_error_is_printed_once_with_its_place() {
    let dir = tempfile::tempdir().unwrap();
    let text = shoal_sim::PAPER_TOML.replace("h1 = 5.0", "h1 = \"fast\"");
    assert_ne!(text, shoal_sim::PAPER_TOML);
    let line = text.lines().position(|l| l.starts_with("h1 =")).unwrap() + 1;
    std::fs::write(dir.path().join("typo.toml"), text).unwrap();
    let o = shoal(&["check", "typo.toml"], dir.path());
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert!(err.contains(&format!("line {line}, column 6")), "{err}");
    assert_eq!(
        err.matches("expected a number or an array of five numbers")
            .count(),
        1,
        "{err}"
    );
}

/// An output the OS refuses mid-run (here a file-size limit: `ulimit -f`, with SIGXFSZ ignored
/// so that the write fails with EFBIG as on a full disk) keeps the partial data in OUT.failed,
/// names the file and the OS error and exits 4; never "diverged", no staging directory left;
/// the same when the figures are the write that fails.
#[cfg(target_os = "linux")]
#[test]
fn an_output_that_cannot_be_written_is_kept_in_out_failed_with_exit_4() {
    let dir = tempfile::tempdir().unwrap();
    let bin = env!("CARGO_BIN_EXE_shoal");
    let limited = |blocks: u32, args: &str| {
        Command::new("sh")
            .arg("-c")
            .arg(format!(
                "trap '' XFSZ; ulimit -f {blocks}; exec {bin} {args}"
            ))
            .current_dir(dir.path())
            .output()
            .unwrap()
    };
    // the paper run's timeseries.csv is megabytes: 400 blocks of 512 bytes stop it
    let o = limited(400, "run -q --no-figures --out res");
    assert_eq!(o.status.code(), Some(4), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("writing res/timeseries.csv failed: File too large"),
        "{err}"
    );
    assert!(
        err.contains("the partial data is kept in res.failed"),
        "{err}"
    );
    assert!(
        !err.contains("diverged") && !err.contains("stopped"),
        "{err}"
    );
    let kept = dir.path().join("res.failed/timeseries.csv");
    assert!(std::fs::metadata(&kept).unwrap().len() > 100_000);
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["res.failed"], "only the kept data remains");
    // a short run whose figures are the write that fails
    let o = limited(80, "run -q --horizon 5 --record-every 1 --out fig");
    assert_eq!(o.status.code(), Some(4), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("writing the figures and report into fig failed"),
        "{}",
        stderr(&o)
    );
    assert!(dir.path().join("fig.failed/summary.json").is_file());
    assert!(!dir.path().join("fig").exists());
    // a sweep's sweep.csv too: exit 4, the file named; `--resume` with nothing to resume runs
    // every seed
    let tiny = include_str!("../../../scenarios/paper-sweep.toml")
        .replace("horizon = 100.0 ", "horizon = 2.0 ")
        .replace("runs = 200", "runs = 40")
        .replace("max_ec_after = 40.0", "max_ec_after = 1.0");
    std::fs::write(dir.path().join("tiny.toml"), tiny).unwrap();
    let o = limited(8, "sweep tiny.toml -q --out sw");
    assert_eq!(o.status.code(), Some(4), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("writing sw/sweep.csv failed: File too large"),
        "{}",
        stderr(&o)
    );
    let o = shoal(
        &["sweep", "tiny.toml", "-q", "--out", "sw", "--resume"],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("nothing to resume"), "{}", stderr(&o));
    let csv = std::fs::read_to_string(dir.path().join("sw/sweep.csv")).unwrap();
    assert_eq!(csv.lines().count(), 41);
}

/// A staging directory left by a killed run (its process gone) is removed by the next run into
/// the same output, which says so; one whose process still runs is left alone.
#[cfg(target_os = "linux")]
#[test]
fn a_killed_runs_staging_directory_is_removed_by_the_next_run() {
    let dir = tempfile::tempdir().unwrap();
    let mut gone = Command::new("true").spawn().unwrap();
    let dead_pid = gone.id();
    gone.wait().unwrap();
    let stale = dir.path().join(format!(".res.partial-{dead_pid}"));
    std::fs::create_dir(&stale).unwrap();
    std::fs::write(stale.join("timeseries.csv"), "half a file").unwrap();
    let live = dir
        .path()
        .join(format!(".res.partial-{}", std::process::id()));
    std::fs::create_dir(&live).unwrap();
    let args: Vec<&str> = "run -q --horizon 1 --no-figures --out res"
        .split(' ')
        .collect();
    let o = shoal(&args, dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        !stale.exists(),
        "the killed run's staging directory is still there"
    );
    assert!(
        stderr(&o).contains(&format!("left by a run (PID {dead_pid}) that was killed")),
        "{}",
        stderr(&o)
    );
    assert!(
        live.exists(),
        "a running process's staging directory was removed"
    );
    assert!(dir.path().join("res/timeseries.csv").is_file());
}

/// SIGINT and SIGTERM stop a run at its next recorded step: exit 130 / 143, what was computed
/// kept in OUT.interrupted (whole rows, ending before the horizon), no staging directory left,
/// nothing under OUT itself.
#[cfg(unix)]
#[test]
fn a_signal_stops_a_run_cleanly_and_keeps_what_it_computed() {
    for (signal, code) in [("INT", 130), ("TERM", 143)] {
        let dir = tempfile::tempdir().unwrap();
        // 20 000 s of the paper fleet: tens of seconds of work, stopped after one
        let child = Command::new(env!("CARGO_BIN_EXE_shoal"))
            .args([
                "run",
                "-q",
                "--no-figures",
                "--horizon",
                "20000",
                "--out",
                "res",
            ])
            .current_dir(dir.path())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(1500));
        let kill = Command::new("kill")
            .args([format!("-{signal}"), child.id().to_string()])
            .status()
            .unwrap();
        assert!(kill.success());
        let o = child.wait_with_output().unwrap();
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(code), "SIG{signal}: {err}");
        assert!(
            err.contains(&format!("interrupted by SIG{signal}")),
            "{err}"
        );
        assert!(err.contains("kept in res.interrupted"), "{err}");
        let csv =
            std::fs::read_to_string(dir.path().join("res.interrupted/timeseries.csv")).unwrap();
        assert!(csv.ends_with('\n'), "a half-written row");
        let rows = csv.lines().count();
        let last_t: f64 = csv
            .lines()
            .last()
            .unwrap()
            .split(',')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        assert!(
            rows > 10 && last_t < 20_000.0,
            "{rows} rows up to t = {last_t}"
        );
        let names: Vec<String> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["res.interrupted"], "SIG{signal}");
    }
}

/// `shoal compare` stopped by SIGTERM: the variants that finished are kept in
/// OUT.interrupted/compare.csv (the others are not run to their end), exit 143, nothing
/// under OUT itself.
#[cfg(unix)]
#[test]
fn a_signal_stops_a_compare_and_keeps_the_variants_it_finished() {
    let dir = tempfile::tempdir().unwrap();
    // eight variants of 3 000 s: tens of seconds of work, stopped after a few
    let child = Command::new(env!("CARGO_BIN_EXE_shoal"))
        .args([
            "compare",
            "--no-figures",
            "--horizon",
            "3000",
            "--out",
            "cmp",
        ])
        .current_dir(dir.path())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(2500));
    let signalled = std::time::Instant::now();
    let kill = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let o = child.wait_with_output().unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(143), "{err}");
    assert!(
        signalled.elapsed() < std::time::Duration::from_secs(5),
        "stopped {:?} after the signal",
        signalled.elapsed()
    );
    assert!(err.contains("interrupted by SIGTERM"), "{err}");
    let csv = std::fs::read_to_string(dir.path().join("cmp.interrupted/compare.csv")).unwrap();
    let mut lines = csv.lines();
    assert!(
        lines.next().unwrap().starts_with("variant,diverged,"),
        "{csv}"
    );
    let rows: Vec<&str> = lines.collect();
    assert!(rows.len() < 8, "every variant finished: {csv}");
    assert!(
        err.contains(&format!("after {} of 8 variants", rows.len())),
        "{err}"
    );
    for r in &rows {
        let name = r.split(',').next().unwrap();
        assert!(shoal_sim::compare::variant(name).is_some(), "{r}");
    }
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["cmp.interrupted"]);
}

/// A sweep stopped by SIGINT keeps the rows it finished in OUT.interrupted (exit 130); `--resume`
/// runs the rest and writes the same sweep.csv and sweep_summary.json, byte for byte, as a sweep
/// that was never stopped, and removes OUT.interrupted; a resume from another sweep is refused.
#[cfg(unix)]
#[test]
fn an_interrupted_sweep_resumes_to_the_uninterrupted_files() {
    let dir = tempfile::tempdir().unwrap();
    let text = include_str!("../../../scenarios/paper-sweep.toml")
        .replace("horizon = 100.0 ", "horizon = 10.0 ")
        .replace("runs = 200", "runs = 1500")
        .replace("max_ec_after = 40.0", "max_ec_after = 5.0");
    std::fs::write(dir.path().join("sw.toml"), &text).unwrap();
    let o = shoal(&["sweep", "sw.toml", "-q", "--out", "full"], dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    let child = Command::new(env!("CARGO_BIN_EXE_shoal"))
        .args(["sweep", "sw.toml", "-q", "--out", "part"])
        .current_dir(dir.path())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1000));
    assert!(Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap()
        .success());
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("interrupted by SIGINT after"),
        "{}",
        stderr(&o)
    );
    let kept = std::fs::read_to_string(dir.path().join("part.interrupted/sweep.csv")).unwrap();
    let done = kept.lines().count() - 1;
    assert!(done > 0 && done < 1500, "{done} rows kept");
    assert!(!dir.path().join("part").exists());
    // another sweep's rows are refused
    let other = text.replace("first_seed = 0", "first_seed = 1");
    std::fs::write(dir.path().join("other.toml"), other).unwrap();
    let o = shoal(
        &["sweep", "other.toml", "-q", "--out", "part", "--resume"],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("holds another sweep"), "{}", stderr(&o));
    let o = shoal(
        &["sweep", "sw.toml", "-q", "--out", "part", "--resume"],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains(&format!("({done} runs done)")),
        "{}",
        stderr(&o)
    );
    for file in ["sweep.csv", "sweep_summary.json"] {
        let read = |d: &str| std::fs::read(dir.path().join(d).join(file)).unwrap();
        assert!(
            read("full") == read("part"),
            "{file} differs from the uninterrupted sweep's"
        );
    }
    assert!(!dir.path().join("part.interrupted").exists());
}

#[test]
fn validation_errors_carry_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let text = shoal_sim::PAPER_TOML.replace("\"F4 <- F3, L8\"", "\"F4 <- F3, L10\"");
    let line = text.lines().position(|l| l.contains("L10")).unwrap() + 1;
    std::fs::write(dir.path().join("edge.toml"), text).unwrap();
    for cmd in ["check", "run"] {
        let o = shoal(
            &[cmd, "edge.toml", "--out", "res"][..if cmd == "check" { 2 } else { 4 }],
            dir.path(),
        );
        assert_eq!(o.status.code(), Some(2), "{cmd}");
        let err = stderr(&o);
        assert!(
            err.contains(&format!("graph.edges[3] (line {line}, column 3)")),
            "{err}"
        );
        assert!(err.contains("unknown vehicle \"L10\""), "{err}");
    }
    assert!(!dir.path().join("res").exists());
}

#[test]
fn shipped_example_scenarios_pass_check_strict() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    for name in ["paper", "large-fleet", "helix", "mismatch"] {
        let f = root.join(format!("{name}.toml"));
        let o = shoal(&["check", "--strict", f.to_str().unwrap()], &root);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
    }
}

#[test]
fn run_writes_figures_and_plot_re_renders_them() {
    let dir = tempfile::tempdir().unwrap();
    let o = shoal(&["run", "-q", "--horizon", "6", "--out", "res"], dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    let res = dir.path().join("res");
    for f in [
        "fig4_trajectories",
        "fig5_containment_error",
        "fig6_estimation_error",
        "fig7_disturbance_observer",
        "fig8_control_inputs",
        "hull_distance",
    ] {
        for ext in ["png", "svg"] {
            let p = res.join(format!("{f}.{ext}"));
            assert!(
                std::fs::metadata(&p)
                    .map(|m| m.len() > 1000)
                    .unwrap_or(false),
                "{}",
                p.display()
            );
        }
    }
    assert!(res.join("fleet.gif").exists());
    let report = std::fs::read_to_string(res.join("report.html")).unwrap();
    assert!(report.contains("fig8_control_inputs"));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(res.join("summary.json")).unwrap()).unwrap();
    assert!(summary["figures_seconds"].as_f64().unwrap() > 0.0);

    // re-render from the saved run, with another observer channel and no animation
    std::fs::remove_file(res.join("fig7_disturbance_observer.svg")).unwrap();
    std::fs::remove_file(res.join("fleet.gif")).unwrap();
    let o = shoal(
        &["plot", "res", "--no-gif", "--observer", "F2:z"],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let svg = std::fs::read_to_string(res.join("fig7_disturbance_observer.svg")).unwrap();
    assert!(svg.contains("F#2 channel z"), "Fig. 7 shows F2's z channel");
    assert!(!res.join("fleet.gif").exists());
    assert!(std::fs::read_dir(&res).unwrap().all(|e| !e
        .unwrap()
        .file_name()
        .to_string_lossy()
        .starts_with(".plot-partial")));

    let o = shoal(&["plot", "res", "--observer", "F9:x"], dir.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("F9"));
    let o = shoal(&["plot", "nowhere"], dir.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("not a shoal run directory"));
}

#[test]
fn no_figures_writes_only_the_data() {
    let dir = tempfile::tempdir().unwrap();
    let o = shoal(
        &[
            "run",
            "-q",
            "--horizon",
            "2",
            "--no-figures",
            "--out",
            "res",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let mut names: Vec<String> = std::fs::read_dir(dir.path().join("res"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, vec!["summary.json", "timeseries.csv"]);
}

#[test]
fn sweep_shards_merge_to_the_unsharded_files() {
    let dir = tempfile::tempdir().unwrap();
    let text = shoal_sim::PAPER_TOML.replace("horizon = 550.0", "horizon = 6.0")
        + "\n[sweep]\nruns = 5\nfirst_seed = 3\ninitial_offset = 1.0\ndisturbance_scale = [0.5, 2.0]\nmass_scale = [0.9, 1.1]\n";
    std::fs::write(dir.path().join("sw.toml"), text).unwrap();
    let run = |args: &[&str]| {
        let o = shoal(args, dir.path());
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    };
    run(&["sweep", "sw.toml", "-q", "--out", "whole"]);
    run(&[
        "sweep",
        "sw.toml",
        "-q",
        "--shard",
        "1/2",
        "--out",
        "s1",
        "--threads",
        "1",
    ]);
    run(&["sweep", "sw.toml", "-q", "--shard", "2/2", "--out", "s2"]);
    run(&["sweep", "merge", "--out", "merged", "s2", "s1"]);
    for f in ["sweep.csv", "sweep_summary.json"] {
        let a = std::fs::read(dir.path().join("whole").join(f)).unwrap();
        let b = std::fs::read(dir.path().join("merged").join(f)).unwrap();
        assert_eq!(a, b, "{f} differs");
    }
    assert_eq!(
        std::fs::read_to_string(dir.path().join("whole/sweep.csv"))
            .unwrap()
            .lines()
            .count(),
        6
    );
    // a missing shard is an input error
    let o = shoal(&["sweep", "merge", "--out", "bad", "s1"], dir.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("shard 2/2 is missing"),
        "{}",
        stderr(&o)
    );
    // a scenario without [sweep] is an input error
    let o = shoal(&["sweep", "-q"], dir.path());
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn a_sweep_seed_runs_as_its_row_of_the_sweep_with_every_output() {
    let dir = tempfile::tempdir().unwrap();
    let shipped = include_str!("../../../scenarios/paper-sweep.toml");
    let text = shipped
        .replace("horizon = 100.0", "horizon = 8.0")
        .replace("runs = 200", "runs = 1")
        .replace("first_seed = 0", "first_seed = 15")
        // a window inside the 8 s: over an empty one the maximum is not evaluated (null)
        .replace("max_ec_after = 40.0", "max_ec_after = 6.0");
    assert_ne!(text, shipped);
    std::fs::write(dir.path().join("sw.toml"), text).unwrap();
    let o = shoal(&["sweep", "sw.toml", "-q", "--out", "sw"], dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(dir.path().join("sw/sweep.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let values: Vec<&str> = csv.lines().nth(1).unwrap().split(',').collect();
    let row = |name: &str| values[header.iter().position(|&h| h == name).unwrap()];
    assert_eq!((row("seed"), row("diverged")), ("15", "false"), "{csv}");

    // seed 15 through `shoal run`: the same metrics, bit for bit, and the outputs of a run
    let o = shoal(
        &[
            "run",
            "sw.toml",
            "--sweep-seed",
            "15",
            "--no-figures",
            "-q",
            "--out",
            "r15",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("sweep seed 15: start offsets up to"),
        "{}",
        stderr(&o)
    );
    assert!(dir.path().join("r15/timeseries.csv").exists());
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("r15/summary.json")).unwrap(),
    )
    .unwrap();
    let m = &summary["metrics"];
    let followers = m["followers"].as_array().unwrap();
    let max_ec = followers
        .iter()
        .map(|f| f["max_ec_after"].as_f64().unwrap())
        .fold(0.0, f64::max);
    let num = |s: &str| s.parse::<f64>().unwrap();
    assert_eq!(
        max_ec.to_bits(),
        num(row("max_ec_after")).to_bits(),
        "max ‖E_c‖ after"
    );
    assert_eq!(
        m["saturated_share"].as_f64().unwrap().to_bits(),
        num(row("saturated_share")).to_bits(),
        "saturated share"
    );

    // a seed whose follower pitches over fails, named: exit 1 and the vehicle and time in the
    // message. Regression pin: 3.777 s is this program's own output for seed 11 (the library's
    // sweep test checks the failure fields against the sweep's rows)
    let o = shoal(
        &[
            "run",
            "sw.toml",
            "--sweep-seed",
            "11",
            "--no-figures",
            "-q",
            "--out",
            "r11",
        ],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("F1 failed at t = 3.777 s"),
        "{}",
        stderr(&o)
    );
    // and a scenario without [sweep] has no seeds: an input error
    let o = shoal(
        &["run", "--sweep-seed", "0", "-q", "--out", "p"],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("[sweep]"), "{}", stderr(&o));
}

#[test]
fn columns_choose_the_csv_groups() {
    let dir = tempfile::tempdir().unwrap();
    let o = shoal(
        &[
            "run",
            "-q",
            "--horizon",
            "1",
            "--no-figures",
            "--columns",
            "eta,errors",
            "--out",
            "res",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(dir.path().join("res/timeseries.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    assert_eq!(header.len(), 1 + 5 * 7);
    assert_eq!(
        &header[..9],
        &[
            "time",
            "F1.x",
            "F1.y",
            "F1.z",
            "F1.theta",
            "F1.psi",
            "F1.ec_norm",
            "F1.ee_norm",
            "F2.x"
        ]
    );
    assert!(csv
        .lines()
        .skip(1)
        .all(|l| l.split(',').count() == header.len()));
    let o = shoal(
        &[
            "run",
            "-q",
            "--horizon",
            "1",
            "--columns",
            "eta",
            "--out",
            "r2",
        ],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--no-figures"));
    let o = shoal(
        &[
            "run",
            "-q",
            "--horizon",
            "1",
            "--no-figures",
            "--columns",
            "speed",
            "--out",
            "r3",
        ],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("unknown column group \"speed\""));
}

#[test]
fn robustness_writes_its_grid_and_limits_and_rejects_bad_axes_before_running() {
    let dir = tempfile::tempdir().unwrap();
    let o = shoal(
        &[
            "robustness",
            "-q",
            "--horizon",
            "50",
            "--cycles",
            "0,7",
            "--losses",
            "0",
            "--latencies",
            "0",
            "--compensation",
            "hold",
            "--no-figures",
            "--out",
            "rob",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(dir.path().join("rob/robustness.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|&h| h == n).unwrap();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 2, "{csv}");
    assert_eq!(rows[0][col("cycle")], "0.0");
    assert_eq!(rows[0][col("verdict")], "inside", "{csv}");
    assert_ne!(rows[1][col("verdict")], "inside", "{csv}");
    let limits: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("rob/robustness_limits.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(limits[0]["longest_cycle"], 0.0, "{limits}");
    assert_eq!(limits[0]["evaluated"], true);

    for (flag, value, says) in [
        ("--losses", "0,1.5", "--losses: 1.5 must be in [0, 1]"),
        ("--cycles", "0,fast", "--cycles: \"fast\" is not a number"),
        ("--latencies", "-1", "--latencies: -1 must be ≥ 0"),
    ] {
        let o = shoal(
            &["robustness", "-q", flag, value, "--out", "bad"],
            dir.path(),
        );
        assert_eq!(o.status.code(), Some(2), "{flag} {value}: {}", stderr(&o));
        assert!(stderr(&o).contains(says), "{flag} {value}: {}", stderr(&o));
        assert!(
            !dir.path().join("bad").exists(),
            "nothing written for {flag}"
        );
    }
}

/// `shoal run` in `dir` with extra environment and, when `one_cpu`, pinned to CPU 0 with taskset
/// (util-linux): the outputs' timeseries.csv and summary metrics.
fn run_pinned(dir: &Path, args: &[&str], env: &[(&str, &str)], one_cpu: bool) -> (String, String) {
    let out = args[args.iter().position(|&a| a == "--out").unwrap() + 1];
    let mut cmd = if one_cpu {
        let mut c = Command::new("taskset");
        c.args(["-c", "0", env!("CARGO_BIN_EXE_shoal")]);
        c
    } else {
        Command::new(env!("CARGO_BIN_EXE_shoal"))
    };
    let o = cmd
        .args(args)
        .envs(env.iter().copied())
        .current_dir(dir)
        .output()
        .expect("taskset (util-linux) and shoal run");
    assert!(o.status.success(), "{args:?} {env:?}: {}", stderr(&o));
    let csv = std::fs::read_to_string(dir.join(out).join("timeseries.csv")).unwrap();
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join(out).join("summary.json")).unwrap())
            .unwrap();
    (csv, summary["metrics"].to_string())
}

/// The threads a run uses change nothing: on one CPU the leaders and the recorded rows are
/// computed inline, on two they are computed on the second core; a fleet above the parallel
/// threshold is stepped by 1 or 2 rayon threads. Every output is the same byte for byte.
#[test]
fn a_run_is_the_same_byte_for_byte_on_one_cpu_or_two_and_any_thread_count() {
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    assert!(
        cpus >= 2,
        "not evaluated: this machine offers {cpus} CPU, the test compares one with two"
    );
    let dir = tempfile::tempdir().unwrap();
    // the paper scenario: inline (one CPU) against the second core's feed and recorder
    let args = |out: &'static str| ["run", "--horizon", "20", "--no-figures", "-q", "--out", out];
    let two = run_pinned(dir.path(), &args("two"), &[], false);
    let one = run_pinned(dir.path(), &args("one"), &[], true);
    assert_eq!(two.0.lines().count(), 202);
    assert!(
        two.0 == one.0,
        "timeseries.csv differs between one CPU and two"
    );
    assert_eq!(
        two.1, one.1,
        "summary metrics differ between one CPU and two"
    );
    // a generated fleet of 300 followers (above the parallel threshold of 256)
    let o = shoal(
        &[
            "gen",
            "fleet",
            "--followers",
            "300",
            "--leaders",
            "5",
            "--seed",
            "4",
            "--horizon",
            "2",
            "-o",
            "big.toml",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let args = |out: &'static str| ["run", "big.toml", "--no-figures", "-q", "--out", out];
    let t1 = run_pinned(
        dir.path(),
        &args("t1"),
        &[("RAYON_NUM_THREADS", "1")],
        false,
    );
    let t2 = run_pinned(
        dir.path(),
        &args("t2"),
        &[("RAYON_NUM_THREADS", "2")],
        false,
    );
    let pinned = run_pinned(dir.path(), &args("p1"), &[], true);
    assert!(t1.0.lines().count() > 10);
    assert!(
        t1.0 == t2.0,
        "timeseries.csv differs between 1 and 2 rayon threads"
    );
    assert!(t1.0 == pinned.0, "timeseries.csv differs on one CPU");
    assert_eq!(t1.1, t2.1);
    assert_eq!(t1.1, pinned.1);
}
