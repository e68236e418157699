//! `shoal fleet` when one of its processes dies, and when it is told to stop: through real OS
//! processes. A killed agent is an event (the others' data complete, the dead vehicle's empty
//! from its death, the claims failed for it, exit code 5); with `--restart` it rejoins; in
//! lock-step the fleet stops at its last step with every vehicle's data up to there; SIGINT and
//! SIGTERM keep what was computed under OUT.interrupted, leave no staging directory and no
//! process behind.

#![cfg(target_os = "linux")]

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Fleets run one at a time (a second fleet's load would change the first's timing).
static ONE_FLEET: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn one_fleet() -> std::sync::MutexGuard<'static, ()> {
    ONE_FLEET.lock().unwrap_or_else(|e| e.into_inner())
}

fn start_fleet(args: &[&str], cwd: &Path) -> Child {
    Command::new(env!("CARGO_BIN_EXE_shoal"))
        .arg("fleet")
        .args(args)
        .current_dir(cwd)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("shoal fleet starts")
}

/// The processes whose parent is `pid`, with their command lines.
fn children_of(pid: u32) -> Vec<(u32, String)> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Some(child) = entry
            .file_name()
            .to_str()
            .and_then(|n| n.parse::<u32>().ok())
        else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{child}/stat")) else {
            continue;
        };
        // pid (comm) state ppid …: the command may hold spaces, the last ')' ends it
        let ppid = stat
            .rsplit_once(')')
            .and_then(|(_, rest)| rest.split_whitespace().nth(1))
            .and_then(|p| p.parse::<u32>().ok());
        if ppid == Some(pid) {
            let cmdline = std::fs::read(format!("/proc/{child}/cmdline")).unwrap_or_default();
            let cmdline = String::from_utf8_lossy(&cmdline).replace('\0', " ");
            out.push((child, cmdline));
        }
    }
    out
}

/// Waits until `pid` has `n` children (the fleet's processes), up to 30 s.
fn wait_for_children(pid: u32, n: usize) -> Vec<(u32, String)> {
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        let c = children_of(pid);
        if c.len() >= n || Instant::now() > deadline {
            return c;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn alive(pid: u32) -> bool {
    // a zombie (exited, not waited for) is not running
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .map(|s| {
            let state = s
                .rsplit_once(')')
                .map(|(_, r)| r.trim_start().chars().next());
            state != Some(Some('Z'))
        })
        .unwrap_or(false)
}

fn signal(pid: u32, sig: &str) {
    let ok = Command::new("kill")
        .args([sig, &pid.to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill {sig} {pid}");
}

/// The PID of the agent of `vehicle` among the fleet's children.
fn agent_of(children: &[(u32, String)], vehicle: &str) -> u32 {
    children
        .iter()
        .find(|(_, c)| c.contains(" agent ") && c.contains(&format!("--vehicle {vehicle} ")))
        .unwrap_or_else(|| panic!("no agent of {vehicle} among {children:?}"))
        .0
}

struct Ended {
    code: Option<i32>,
    stderr: String,
    stdout: String,
}

fn wait(child: Child) -> Ended {
    let o = child.wait_with_output().unwrap();
    Ended {
        code: o.status.code(),
        stderr: String::from_utf8_lossy(&o.stderr).into(),
        stdout: String::from_utf8_lossy(&o.stdout).into(),
    }
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// The events of a summary as (process, event, detail, t).
fn events(s: &serde_json::Value) -> Vec<(String, String, String, Option<f64>)> {
    s["events"]
        .as_array()
        .expect("an events list")
        .iter()
        .map(|e| {
            (
                e["process"].as_str().unwrap().to_string(),
                e["event"].as_str().unwrap().to_string(),
                e["detail"].as_str().unwrap_or("").to_string(),
                e["t_s"].as_f64(),
            )
        })
        .collect()
}

/// timeseries.csv: its header and rows as text cells.
fn csv(dir: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

/// Per row: (time, whether every cell of `vehicle` is empty, whether any is).
fn emptiness(header: &[String], rows: &[Vec<String>], vehicle: &str) -> Vec<(f64, bool, bool)> {
    let prefix = format!("{vehicle}.");
    let cols: Vec<usize> = (0..header.len())
        .filter(|&i| header[i].starts_with(&prefix))
        .collect();
    assert!(!cols.is_empty(), "no columns of {vehicle}");
    rows.iter()
        .map(|r| {
            let t = r[0].parse().unwrap();
            let empty = cols.iter().filter(|&&c| r[c].is_empty()).count();
            (t, empty == cols.len(), empty > 0)
        })
        .collect()
}

/// The time of F3's (only) death in the events, checked against the kill.
fn death_of(ev: &[(String, String, String, Option<f64>)], vehicle: &str) -> f64 {
    let deaths: Vec<_> = ev
        .iter()
        .filter(|e| e.0 == vehicle && e.1 == "died")
        .collect();
    assert_eq!(deaths.len(), 1, "{ev:?}");
    assert!(deaths[0].2.contains("SIGKILL"), "{:?}", deaths[0]);
    deaths[0].3.expect("a simulated time")
}

/// Starts `shoal fleet ARGS --no-figures -q --out out`, kills the agent of `vehicle` with
/// SIGKILL `after` its processes are up, and waits for the fleet: its directory, its processes
/// and how it ended.
fn fleet_with_a_killed_agent(
    args: &[&str],
    vehicle: &str,
    after: Duration,
) -> (tempfile::TempDir, Vec<(u32, String)>, Ended) {
    let dir = tempfile::tempdir().unwrap();
    let fleet = start_fleet(
        &[args, &["--no-figures", "-q", "--out", "out"]].concat(),
        dir.path(),
    );
    let children = wait_for_children(fleet.id(), 6);
    let agent = agent_of(&children, vehicle);
    std::thread::sleep(after);
    signal(agent, "-KILL");
    let ended = wait(fleet);
    assert_eq!(ended.code, Some(5), "{}", ended.stderr);
    assert!(
        ended
            .stderr
            .contains(&format!("{vehicle} died (signal: 9 (SIGKILL))")),
        "{}",
        ended.stderr
    );
    (dir, children, ended)
}

#[test]
fn a_real_time_fleet_goes_on_without_a_killed_agent_and_records_its_death() {
    let _one = one_fleet();
    // the fleet's clock starts about 3.5 s after the processes: F3 dies at t ≈ 5 s
    let (dir, _, ended) = fleet_with_a_killed_agent(
        &["--clock", "real-time", "--dt", "0.01", "--horizon", "14"],
        "F3",
        Duration::from_secs(8),
    );
    assert!(
        ended.stderr.contains("the run is incomplete: F3 died"),
        "{}",
        ended.stderr
    );
    let out = dir.path().join("out");
    let s = summary(&out);
    assert_eq!(s["network"]["complete"], false);
    let ev = events(&s);
    let died = death_of(&ev, "F3");
    assert!((2.0..12.0).contains(&died), "F3 died at t = {died}");
    let lost = ev
        .iter()
        .find(|e| e.0 == "F3" && e.1 == "lost")
        .unwrap_or_else(|| panic!("{ev:?}"));
    let lost_t = lost.3.unwrap();
    assert!(
        lost_t <= died + 0.05 && lost_t > died - 1.0,
        "lost at {lost_t}, died {died}"
    );
    for f in ["leaders", "F1", "F2", "F3", "F4", "F5"] {
        assert!(
            ev.iter().any(|e| e.0 == f && e.1 == "started"),
            "{f}: {ev:?}"
        );
    }
    assert!(!ev.iter().any(|e| e.1 == "restarted"), "{ev:?}");
    // every row is there; F3's cells are empty from its death on, full before; the others' full
    let (header, rows) = csv(&out);
    assert_eq!(rows.len(), 141, "0 to 14 s at 10 Hz");
    for (t, all_empty, any_empty) in emptiness(&header, &rows, "F3") {
        if t < lost_t - 1e-9 {
            assert!(!any_empty, "F3 at t = {t}, before its death at {lost_t}");
        } else {
            assert!(all_empty, "F3 at t = {t}, after its death at {lost_t}");
        }
    }
    for f in ["F1", "F2", "F4", "F5"] {
        assert!(
            emptiness(&header, &rows, f).iter().all(|&(_, _, any)| !any),
            "{f} lost data"
        );
    }
    let f3 = &s["metrics"]["followers"][2];
    assert_eq!(f3["name"], "F3");
    assert_eq!(f3["missing"][0][1], 14.0, "missing to the end: {f3}");
    assert!(s["metrics"]["followers"][0].get("missing").is_none());
    // the claims: F3's data fails, named
    let claim = ended
        .stdout
        .lines()
        .find(|l| l.starts_with("data of F3 at every step"))
        .unwrap_or_else(|| panic!("{}", ended.stdout));
    assert!(claim.contains("FAIL"), "{claim}");
}

#[test]
fn a_killed_agent_restarted_rejoins_and_ends_inside_the_hull() {
    let _one = one_fleet();
    let (dir, _, ended) = fleet_with_a_killed_agent(
        &[
            "--clock",
            "real-time",
            "--dt",
            "0.01",
            "--horizon",
            "24",
            "--restart",
            "1",
        ],
        "F3",
        Duration::from_secs(9),
    );
    assert!(
        ended.stderr.contains("F3 started again"),
        "{}",
        ended.stderr
    );
    let out = dir.path().join("out");
    let s = summary(&out);
    let ev = events(&s);
    let died = death_of(&ev, "F3");
    let kinds: Vec<&str> = ev
        .iter()
        .filter(|e| e.0 == "F3" && e.1 != "started")
        .map(|e| e.1.as_str())
        .collect();
    // the data is lost (at the first step without telemetry) and found again. The log is in
    // the order the events were noticed: the supervisor's (died, restarted) and the
    // collector's (lost, rejoined) each in order, but a collector running behind real time on
    // a loaded machine notices the gap after the supervisor has restarted the process
    let position = |kind: &str| kinds.iter().position(|k| *k == kind);
    assert_eq!(kinds.len(), 4, "{ev:?}");
    let (died_at, restarted_at, lost_at, rejoined_at) = (
        position("died"),
        position("restarted"),
        position("lost"),
        position("rejoined"),
    );
    assert!(
        died_at < restarted_at && lost_at < rejoined_at && died_at.is_some() && lost_at.is_some(),
        "{ev:?}"
    );
    let time_of = |kind: &str| {
        let e = ev.iter().find(|e| e.0 == "F3" && e.1 == kind).unwrap();
        e.3.unwrap_or_else(|| panic!("{kind} without a simulated time: {ev:?}"))
    };
    assert!(time_of("lost") < time_of("rejoined"), "{ev:?}");
    let rejoined = ev.iter().find(|e| e.1 == "rejoined").unwrap().3.unwrap();
    assert!(
        rejoined > died && rejoined < died + 4.0,
        "rejoined at {rejoined}, died at {died}"
    );
    let (header, rows) = csv(&out);
    let f3_cells = emptiness(&header, &rows, "F3");
    let gap: Vec<f64> = f3_cells
        .iter()
        .filter(|&&(_, all, _)| all)
        .map(|&(t, _, _)| t)
        .collect();
    assert!(!gap.is_empty(), "a gap in F3's data");
    assert!(
        gap.iter().all(|&t| t >= died - 1.0 && t < rejoined + 1e-9),
        "{gap:?}"
    );
    assert!(!f3_cells.last().unwrap().2, "F3's data at the end");
    let f3 = &s["metrics"]["followers"][2];
    let hull = f3["final_hull_distance"].as_f64().unwrap();
    assert!(hull < 0.01, "F3 ends {hull} m from the leaders' hull");
    assert_eq!(f3["missing"].as_array().unwrap().len(), 1, "{f3}");
}

#[test]
fn a_killed_agent_stops_a_lock_step_fleet_with_every_vehicle_s_data_to_the_last_step() {
    let _one = one_fleet();
    let started = Instant::now();
    let (dir, children, _) =
        fleet_with_a_killed_agent(&["--horizon", "60"], "F2", Duration::from_secs(5));
    assert!(
        started.elapsed() < Duration::from_secs(30),
        "the fleet ran {:?}: it stopped at the death, not after its 30 s timeout",
        started.elapsed()
    );
    for (pid, cmd) in &children {
        assert!(!alive(*pid), "{cmd} (PID {pid}) is still running");
    }
    let out = dir.path().join("out");
    let s = summary(&out);
    let ev = events(&s);
    let died = death_of(&ev, "F2");
    let stopped = ev
        .iter()
        .find(|e| e.1 == "stopped")
        .unwrap_or_else(|| panic!("{ev:?}"));
    assert!(stopped.2.contains("F2 died"), "{stopped:?}");
    let t_end = s["metrics"]["t_end"].as_f64().unwrap();
    assert!(t_end > 0.5 && t_end < 60.0, "t_end {t_end}");
    assert!(
        (t_end - died).abs() < 0.5,
        "stopped at {t_end}, F2 died at {died}"
    );
    // every vehicle's data, complete, up to the last step
    let (header, rows) = csv(&out);
    let last: f64 = rows.last().unwrap()[0].parse().unwrap();
    assert!(
        t_end - last < 0.1 + 1e-9,
        "last row {last}, last step {t_end}"
    );
    assert_eq!(
        rows.len() as f64,
        (last * 10.0).round() + 1.0,
        "every 0.1 s"
    );
    assert!(rows
        .iter()
        .all(|r| r.len() == header.len() && r.iter().all(|c| !c.is_empty())));
    assert_eq!(s["network"]["complete"], false);
}

/// A signal to a running fleet: OUT.interrupted with what was computed, no staging directory,
/// none of its processes left, exit 128 + the signal.
fn interrupt_fleet(clock: &[&str], sig: &str, code: i32) {
    let _one = one_fleet();
    let dir = tempfile::tempdir().unwrap();
    let fleet = start_fleet(
        &[
            clock,
            &["--horizon", "40", "--no-figures", "-q", "--out", "out"],
        ]
        .concat(),
        dir.path(),
    );
    let children = wait_for_children(fleet.id(), 6);
    assert_eq!(children.len(), 6, "{children:?}");
    std::thread::sleep(Duration::from_secs(7));
    signal(fleet.id(), sig);
    let ended = wait(fleet);
    assert_eq!(ended.code, Some(code), "{}", ended.stderr);
    assert!(ended.stderr.contains("out.interrupted"), "{}", ended.stderr);
    for (pid, cmd) in &children {
        assert!(!alive(*pid), "{cmd} (PID {pid}) is still running");
    }
    let kept = dir.path().join("out.interrupted");
    let s = summary(&kept);
    let t_end = s["metrics"]["t_end"].as_f64().unwrap();
    assert!(t_end > 0.0 && t_end < 40.0, "{t_end}");
    let (_, rows) = csv(&kept);
    assert!(rows.len() > 2, "{} rows", rows.len());
    let ev = events(&s);
    assert!(
        ev.iter()
            .any(|e| e.1 == "stopped" && e.2.contains("interrupted")),
        "{ev:?}"
    );
    assert!(
        !ev.iter().any(|e| e.1 == "died"),
        "the fleet ended its processes: {ev:?}"
    );
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["out.interrupted"], "no staging directory, no out/");
}

#[test]
fn sigterm_stops_a_real_time_fleet_cleanly() {
    interrupt_fleet(&["--clock", "real-time", "--dt", "0.01"], "-TERM", 143);
}

#[test]
fn sigint_stops_a_lock_step_fleet_cleanly() {
    interrupt_fleet(&[], "-INT", 130);
}

#[test]
fn the_processes_of_a_killed_fleet_end_themselves() {
    let _one = one_fleet();
    let dir = tempfile::tempdir().unwrap();
    let fleet = start_fleet(
        &[
            "--clock",
            "real-time",
            "--dt",
            "0.01",
            "--horizon",
            "40",
            "-q",
            "--out",
            "out",
        ],
        dir.path(),
    );
    let children = wait_for_children(fleet.id(), 6);
    assert_eq!(children.len(), 6, "{children:?}");
    std::thread::sleep(Duration::from_secs(2));
    signal(fleet.id(), "-KILL");
    let ended = wait(fleet);
    assert_eq!(ended.code, None, "killed by a signal");
    // each notices within 0.2 s that its parent is gone
    let deadline = Instant::now() + Duration::from_secs(3);
    while children.iter().any(|(pid, _)| alive(*pid)) && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(50));
    }
    for (pid, cmd) in &children {
        assert!(!alive(*pid), "{cmd} (PID {pid}) outlived its fleet");
    }
}

/// A fleet whose timeseries.csv the OS refuses mid-run (a file-size limit, SIGXFSZ ignored, as
/// a full disk): the partial data in OUT.failed, the file and the error named, exit 4, never
/// "diverged", no staging directory, none of its processes left.
#[test]
fn a_fleet_whose_output_cannot_be_written_keeps_it_in_out_failed() {
    let _one = one_fleet();
    let dir = tempfile::tempdir().unwrap();
    // every step recorded: the CSV passes the 1 MiB buffer within seconds
    let scenario = shoal_sim::PAPER_TOML.replace("record_every = 0.1 ", "record_every = 0.001 ");
    assert_ne!(scenario, shoal_sim::PAPER_TOML);
    std::fs::write(dir.path().join("dense.toml"), scenario).unwrap();
    let bin = env!("CARGO_BIN_EXE_shoal");
    let fleet = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "trap '' XFSZ; ulimit -f 600; exec {bin} fleet dense.toml --horizon 20 -q --no-figures --out res"
        ))
        .current_dir(dir.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let children = wait_for_children(fleet.id(), 6);
    let ended = wait(fleet);
    assert_eq!(ended.code, Some(4), "{}", ended.stderr);
    assert!(
        ended
            .stderr
            .contains("writing res/timeseries.csv failed: File too large"),
        "{}",
        ended.stderr
    );
    assert!(
        ended.stderr.contains("kept in res.failed"),
        "{}",
        ended.stderr
    );
    assert!(!ended.stderr.contains("diverged"), "{}", ended.stderr);
    let kept = dir.path().join("res.failed/timeseries.csv");
    assert!(std::fs::metadata(&kept).unwrap().len() > 100_000);
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n != "dense.toml")
        .collect();
    assert_eq!(names, ["res.failed"]);
    assert_eq!(children.len(), 6, "{children:?}");
    for (pid, cmd) in &children {
        assert!(!alive(*pid), "{cmd} (PID {pid}) is still running");
    }
}

#[test]
fn a_killed_leaders_process_restarted_feeds_the_fleet_again() {
    let _one = one_fleet();
    let dir = tempfile::tempdir().unwrap();
    let fleet = start_fleet(
        &[
            "--clock",
            "real-time",
            "--dt",
            "0.01",
            "--horizon",
            "14",
            "--restart",
            "1",
            "--no-figures",
            "-q",
            "--out",
            "out",
        ],
        dir.path(),
    );
    let children = wait_for_children(fleet.id(), 6);
    let leaders = children
        .iter()
        .find(|(_, c)| c.contains(" leaders "))
        .unwrap_or_else(|| panic!("{children:?}"))
        .0;
    std::thread::sleep(Duration::from_secs(8));
    signal(leaders, "-KILL");
    let ended = wait(fleet);
    assert_eq!(ended.code, Some(5), "{}", ended.stderr);
    let out = dir.path().join("out");
    let s = summary(&out);
    let ev = events(&s);
    let kinds: Vec<&str> = ev
        .iter()
        .filter(|e| e.0 == "leaders" && e.1 != "started")
        .map(|e| e.1.as_str())
        .collect();
    assert_eq!(kinds, ["died", "restarted"], "{ev:?}");
    // no follower's data is missing: the leaders are not a vehicle
    assert!(!ev.iter().any(|e| e.1 == "lost"), "{ev:?}");
    let (header, rows) = csv(&out);
    for f in ["F1", "F2", "F3", "F4", "F5"] {
        assert!(
            emptiness(&header, &rows, f).iter().all(|&(_, _, any)| !any),
            "{f}"
        );
    }
    // every agent that listens to a leader saw it come back under a new incarnation
    let links = std::fs::read_to_string(out.join("links.csv")).unwrap();
    let mut lines = links.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| head.iter().position(|h| *h == n).unwrap();
    let from_leaders: Vec<Vec<&str>> = lines
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|r| r[col("from")].starts_with('L'))
        .collect();
    let v = shoal_sim::Scenario::paper().validate().unwrap();
    let leader_edges = v
        .in_neighbour_names()
        .iter()
        .flatten()
        .filter(|n| v.topology.leader_names().contains(n))
        .count();
    assert_eq!(from_leaders.len(), leader_edges, "{links}");
    // and was fed by the new one: the ticks without a usable message of the leader are the
    // ticks the leaders were down, and fewer than half of the ticks after the restart (a
    // leader that stayed silent leaves all of them unused)
    let t_of = |kind: &str| {
        ev.iter()
            .find(|e| e.0 == "leaders" && e.1 == kind)
            .and_then(|e| e.3)
            .unwrap_or_else(|| panic!("no time of the leaders' {kind}: {ev:?}"))
    };
    let (t_died, t_restarted) = (t_of("died"), t_of("restarted"));
    // the run's own step and horizon, as summary.json records them (the --dt and --horizon above)
    let sim = &s["scenario"]["simulation"];
    let (dt, horizon) = (
        sim["dt"].as_f64().unwrap(),
        sim["horizon"].as_f64().unwrap(),
    );
    let down = ((t_restarted - t_died) / dt).ceil() as u64;
    let after = ((horizon - t_restarted) / dt).floor() as u64;
    assert!(
        after >= 200,
        "the leaders came back at t = {t_restarted} s, too late to judge"
    );
    eprintln!("leaders down {t_died}..{t_restarted} s ({down} ticks), {after} ticks after");
    for r in &from_leaders {
        assert_eq!(r[col("restarts")], "1", "{r:?}");
        let unused: u64 = r[col("unused_steps")].parse().unwrap();
        eprintln!(
            "{} <- {}: {unused} ticks unused",
            r[col("to")],
            r[col("from")]
        );
        assert!(
            // the newest message stays usable for max_age (5 ticks) after the death
            unused + 5 >= down && unused < down + after / 2,
            "{unused} ticks unused, down {down} ticks ({t_died}..{t_restarted} s), \
             {after} ticks after: {r:?}"
        );
    }
}

#[test]
fn restart_needs_real_time() {
    let dir = tempfile::tempdir().unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_shoal"))
        .args(["fleet", "--restart", "1", "--horizon", "1", "-q"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--restart needs --clock real-time"), "{err}");
}
