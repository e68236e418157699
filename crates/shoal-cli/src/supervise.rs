//! The processes of `shoal fleet`: started each in a process group of its own (a Ctrl-C in the
//! terminal reaches `shoal fleet` alone, which then ends them in order), watched while the run
//! goes on (a death is an event; in real time, with `--restart N`, the process is started again
//! after a back-off), and ended with SIGTERM, then SIGKILL, when the run is over. A process
//! started by `shoal fleet` ends itself when `shoal fleet` is gone (killed with SIGKILL), so no
//! orphan is left.

use crate::interrupt::Signals;
use shoal_net::{EventKind, Supervision};
use std::ffi::OsString;
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The environment variable that tells a process started by `shoal fleet` its parent's PID: it
/// ends itself once its parent is another (the fleet was killed).
pub const PARENT_PID: &str = "SHOAL_FLEET_PID";

/// In a process started by `shoal fleet`: a thread that ends this process (exit 1) once
/// `shoal fleet` is gone. Does nothing elsewhere.
pub fn exit_with_parent() {
    #[cfg(unix)]
    {
        let Some(parent) = std::env::var(PARENT_PID)
            .ok()
            .and_then(|p| p.parse::<u32>().ok())
        else {
            return;
        };
        if std::os::unix::process::parent_id() != parent {
            std::process::exit(1);
        }
        let _ = std::thread::Builder::new()
            .name("shoal-parent-watch".into())
            .spawn(move || loop {
                std::thread::sleep(Duration::from_millis(200));
                if std::os::unix::process::parent_id() != parent {
                    eprintln!("shoal: shoal fleet (PID {parent}) is gone; ending");
                    std::process::exit(1);
                }
            });
    }
}

/// How to start one process of the fleet (and start it again).
pub struct Spawn {
    /// The process's name (a follower, `leaders`, `F3-plant`).
    pub name: String,
    /// The program.
    pub program: PathBuf,
    /// Its arguments.
    pub args: Vec<OsString>,
    /// Extra environment.
    pub envs: Vec<(String, OsString)>,
    /// Its stderr goes here (appended to on a restart).
    pub log: PathBuf,
}

impl Spawn {
    fn start(&self) -> std::io::Result<Child> {
        let log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&self.log)?;
        let mut cmd = Command::new(&self.program);
        cmd.args(&self.args)
            .envs(self.envs.iter().map(|(k, v)| (k, v)))
            .env(PARENT_PID, std::process::id().to_string())
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(log);
        #[cfg(unix)]
        {
            use std::os::unix::process::CommandExt;
            cmd.process_group(0);
        }
        cmd.spawn()
    }
}

/// One process of the fleet.
struct Proc {
    spawn: Spawn,
    /// `None` once it ended (and until it is started again).
    child: Option<Child>,
    restarts: u32,
    restart_at: Option<Instant>,
}

/// The fleet's processes; what is left of them is ended when this is dropped.
pub struct Processes {
    procs: Mutex<Vec<Proc>>,
}

/// What the supervisor does with a process that died.
#[derive(Clone, Copy)]
pub struct RestartPolicy {
    /// Starts of a process after the first, at most.
    pub max: u32,
    /// Wait before the first restart; doubled for each next one.
    pub backoff: Duration,
    /// The fleet's clock ends at this Unix time: no restart after it (`None`: lock-step, never).
    pub until_unix: Option<f64>,
}

impl Processes {
    /// None yet.
    pub fn new() -> Self {
        Processes {
            procs: Mutex::new(Vec::new()),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Vec<Proc>> {
        self.procs.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Starts a process and logs it.
    pub fn start(&self, spawn: Spawn, supervision: &Supervision) -> std::io::Result<()> {
        let child = spawn.start()?;
        supervision.log(
            &spawn.name,
            EventKind::Started,
            format!("PID {}", child.id()),
        );
        self.lock().push(Proc {
            spawn,
            child: Some(child),
            restarts: 0,
            restart_at: None,
        });
        Ok(())
    }

    /// The last lines of a process's log.
    pub fn tail(&self, name: &str) -> String {
        self.lock()
            .iter()
            .find(|p| p.spawn.name == name)
            .map(|p| tail(&p.spawn.log))
            .unwrap_or_default()
    }

    /// Watches the processes until `done` is set: a process that ends with a failure is a
    /// death (logged; a follower's data is missing from then on); with the policy it is started
    /// again after its back-off. A termination signal asks the collector to stop and ends the
    /// watch.
    pub fn supervise(
        &self,
        supervision: &Supervision,
        policy: RestartPolicy,
        signals: &Signals,
        done: &AtomicBool,
    ) {
        while !done.load(Ordering::SeqCst) {
            if signals.received().is_some() {
                supervision.request_stop();
                return;
            }
            let mut procs = self.lock();
            for p in procs.iter_mut() {
                self.watch(p, supervision, policy);
            }
            drop(procs);
            std::thread::sleep(Duration::from_millis(25));
        }
    }

    fn watch(&self, p: &mut Proc, supervision: &Supervision, policy: RestartPolicy) {
        let name = p.spawn.name.clone();
        if let Some(child) = &mut p.child {
            let Ok(Some(status)) = child.try_wait() else {
                return;
            };
            p.child = None;
            if status.success() {
                return; // its run is over
            }
            let t = supervision
                .sim_time()
                .map_or(String::new(), |t| format!(" at t = {t:.2} s"));
            supervision.process_died(&name, status.to_string());
            let clock_left = policy
                .until_unix
                .is_some_and(|end| shoal_net::unix_now() < end - 1.0);
            if p.restarts < policy.max && clock_left {
                let wait = policy.backoff * 2u32.saturating_pow(p.restarts);
                p.restart_at = Some(Instant::now() + wait);
                eprintln!(
                    "shoal fleet: {name} died ({status}){t}; restarting it in {:.1} s",
                    wait.as_secs_f64()
                );
            } else {
                let why = if policy.until_unix.is_none() {
                    "in lock-step the fleet stops"
                } else if p.restarts < policy.max {
                    "too close to the end to restart it"
                } else if policy.max == 0 {
                    "the fleet goes on without it (--restart N starts it again)"
                } else {
                    "no restart left; the fleet goes on without it"
                };
                eprintln!(
                    "shoal fleet: {name} died ({status}){t}; {why}\n{}",
                    tail(&p.spawn.log)
                );
            }
            return;
        }
        if p.restart_at.is_some_and(|at| Instant::now() >= at) {
            p.restart_at = None;
            p.restarts += 1;
            match p.spawn.start() {
                Ok(child) => {
                    supervision.log(
                        &name,
                        EventKind::Restarted,
                        format!(
                            "attempt {} of {}, PID {}",
                            p.restarts,
                            policy.max,
                            child.id()
                        ),
                    );
                    eprintln!("shoal fleet: {name} started again (PID {})", child.id());
                    p.child = Some(child);
                }
                Err(e) => {
                    supervision.log(&name, EventKind::Restarted, format!("failed: {e}"));
                    eprintln!("shoal fleet: {name} could not be started again: {e}");
                }
            }
        }
    }

    /// After the run: waits up to `grace` for every process to end by itself, logs those that
    /// ended with a failure, and ends the rest. Returns the failed ones with their status.
    pub fn wait_all(&self, grace: Duration, supervision: &Supervision) -> Vec<(String, String)> {
        let deadline = Instant::now() + grace;
        let mut failed = Vec::new();
        let mut procs = self.lock();
        for p in procs.iter_mut() {
            let Some(child) = &mut p.child else { continue };
            let status = loop {
                match child.try_wait() {
                    Ok(Some(s)) => break Some(s),
                    Ok(None) if Instant::now() < deadline => {
                        std::thread::sleep(Duration::from_millis(20))
                    }
                    _ => break None,
                }
            };
            match status {
                Some(s) if !s.success() => {
                    supervision.process_died(&p.spawn.name, s.to_string());
                    failed.push((p.spawn.name.clone(), s.to_string()));
                }
                Some(_) => {}
                None => {
                    let s = terminate(child);
                    supervision.log(
                        &p.spawn.name,
                        EventKind::Stopped,
                        format!("still running after the run; ended ({})", describe(s)),
                    );
                }
            }
            p.child = None;
        }
        failed
    }

    /// Ends every process still running (SIGTERM to its group, SIGKILL after a second).
    pub fn terminate_all(&self) {
        let mut procs = self.lock();
        for p in procs.iter_mut() {
            if let Some(mut c) = p.child.take() {
                terminate(&mut c);
            }
            p.restart_at = None;
        }
    }
}

impl Drop for Processes {
    fn drop(&mut self) {
        self.terminate_all();
    }
}

fn describe(s: Option<ExitStatus>) -> String {
    s.map_or("status unknown".into(), |s| s.to_string())
}

/// Ends a child and its process group: SIGTERM, then SIGKILL if it is still there after a
/// second; waits for it.
fn terminate(child: &mut Child) -> Option<ExitStatus> {
    if let Ok(Some(s)) = child.try_wait() {
        return Some(s);
    }
    #[cfg(unix)]
    {
        use rustix::process::{kill_process_group, Pid, Signal};
        let group = Pid::from_child(child);
        let _ = kill_process_group(group, Signal::TERM);
        let deadline = Instant::now() + Duration::from_secs(1);
        while Instant::now() < deadline {
            if let Ok(Some(s)) = child.try_wait() {
                // anything its shell started in the group goes too
                let _ = kill_process_group(group, Signal::KILL);
                return Some(s);
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let _ = kill_process_group(group, Signal::KILL);
    }
    let _ = child.kill();
    child.wait().ok()
}

/// The last five lines of a log.
pub fn tail(path: &std::path::Path) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(5)..].join("\n")
}
