//! What a supervisor of a fleet's processes (`shoal fleet`) and the collector tell each other,
//! and the log of what happened to the processes.
//!
//! The supervisor watches the processes: it marks a follower whose process died as down, and
//! says that some process died. The collector, from then on, records that follower's data as
//! missing (empty cells, left out of the metrics, its claims failed) until its telemetry comes
//! again (a restarted agent rejoining); in lock-step, where every process waits on every other,
//! it ends the run at the last step it completed. Both write their events into one log, with
//! wall-clock and simulated times, for `summary.json`.

use crate::mailbox::unix_now;
use serde::Serialize;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// What happened to a process of the fleet, or to a follower's data.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// The process was started.
    Started,
    /// The process ended before the run did (its exit status in `detail`).
    Died,
    /// The process was started again after it died (attempt in `detail`).
    Restarted,
    /// The follower's data is missing from this step on (its process died).
    Lost,
    /// The follower's telemetry came again: its data from this step on.
    Rejoined,
    /// The run ended before its horizon (why in `detail`).
    Stopped,
}

/// One entry of the log.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FleetEvent {
    /// Seconds since the supervision started (wall clock).
    pub wall_s: f64,
    /// Simulated time (s): in real time the fleet's clock, in lock-step the last step the
    /// collector completed; `None` before the fleet's clock started.
    pub t_s: Option<f64>,
    /// The process or follower.
    pub process: String,
    /// What happened.
    pub event: EventKind,
    /// An exit status, an attempt, a reason.
    #[serde(skip_serializing_if = "String::is_empty")]
    pub detail: String,
}

/// Shared by the supervisor and the collector of one run (`Sync`: one thread each).
#[derive(Debug)]
pub struct Supervision {
    followers: Vec<String>,
    /// Per follower: its process died and it has not been heard from since.
    down: Vec<AtomicBool>,
    /// Some process of the fleet died (lock-step cannot go on).
    died: AtomicBool,
    /// The run is to stop now (a termination signal).
    stop: AtomicBool,
    /// The simulated time of the last step the collector completed (f64 bits; NaN: none yet).
    t_collected: AtomicU64,
    /// Real time: the Unix time of t = 0.
    start_unix: Option<f64>,
    started: Instant,
    events: Mutex<Vec<FleetEvent>>,
}

impl Supervision {
    /// For a fleet of these followers; `start_unix` is the Unix time of t = 0 in real time
    /// (`None` in lock-step).
    pub fn new(followers: &[String], start_unix: Option<f64>) -> Self {
        Supervision {
            followers: followers.to_vec(),
            down: followers.iter().map(|_| AtomicBool::new(false)).collect(),
            died: AtomicBool::new(false),
            stop: AtomicBool::new(false),
            t_collected: AtomicU64::new(f64::NAN.to_bits()),
            start_unix,
            started: Instant::now(),
            events: Mutex::new(Vec::new()),
        }
    }

    /// The simulated time now: the fleet's clock in real time, the last step collected in
    /// lock-step.
    pub fn sim_time(&self) -> Option<f64> {
        match self.start_unix {
            Some(s) => {
                let t = unix_now() - s;
                (t >= 0.0).then_some(t)
            }
            None => {
                let t = f64::from_bits(self.t_collected.load(Ordering::SeqCst));
                (!t.is_nan()).then_some(t)
            }
        }
    }

    /// Logs an event of `process` now.
    pub fn log(&self, process: &str, event: EventKind, detail: impl Into<String>) {
        self.log_at(process, event, detail, self.sim_time());
    }

    /// Logs an event at simulated time `t`.
    pub fn log_at(
        &self,
        process: &str,
        event: EventKind,
        detail: impl Into<String>,
        t: Option<f64>,
    ) {
        let e = FleetEvent {
            wall_s: self.started.elapsed().as_secs_f64(),
            t_s: t.map(|t| (t * 1e6).round() / 1e6),
            process: process.to_string(),
            event,
            detail: detail.into(),
        };
        if let Ok(mut log) = self.events.lock() {
            log.push(e);
        }
    }

    /// The log so far, in order.
    pub fn events(&self) -> Vec<FleetEvent> {
        self.events.lock().map(|l| l.clone()).unwrap_or_default()
    }

    /// The process `name` died: logs it; a follower's data is missing from now on.
    pub fn process_died(&self, name: &str, status: impl Into<String>) {
        self.died.store(true, Ordering::SeqCst);
        if let Some(k) = self.followers.iter().position(|f| f == name) {
            self.down[k].store(true, Ordering::SeqCst);
        }
        self.log(name, EventKind::Died, status);
    }

    /// Whether any process died.
    pub fn any_died(&self) -> bool {
        self.died.load(Ordering::SeqCst)
    }

    /// Whether follower k's process died and it has not been heard from since.
    pub fn is_down(&self, k: usize) -> bool {
        self.down.get(k).is_some_and(|d| d.load(Ordering::SeqCst))
    }

    /// Follower k was heard from again.
    pub fn heard_from(&self, k: usize) {
        if let Some(d) = self.down.get(k) {
            d.store(false, Ordering::SeqCst);
        }
    }

    /// Asks the collector to end the run at its next step (a termination signal).
    pub fn request_stop(&self) {
        self.stop.store(true, Ordering::SeqCst);
    }

    /// Whether the run is to end now.
    pub fn stop_requested(&self) -> bool {
        self.stop.load(Ordering::SeqCst)
    }

    /// The collector completed the step at time t.
    pub fn collected(&self, t: f64) {
        self.t_collected.store(t.to_bits(), Ordering::SeqCst);
    }

    /// The processes that died, each once, in the order of their first death.
    pub fn died(&self) -> Vec<String> {
        let mut names: Vec<String> = Vec::new();
        for e in self.events() {
            if e.event == EventKind::Died && !names.contains(&e.process) {
                names.push(e.process);
            }
        }
        names
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dead_follower_is_down_until_heard_from_and_every_event_is_logged_in_order() {
        let names = vec!["F1".to_string(), "F2".to_string()];
        let s = Supervision::new(&names, None);
        assert_eq!(s.sim_time(), None, "no step collected yet");
        s.collected(1.5);
        assert_eq!(s.sim_time(), Some(1.5));
        assert!(!s.any_died() && !s.is_down(0) && !s.is_down(1));
        s.process_died("leaders", "signal: 9 (SIGKILL)");
        assert!(
            s.any_died() && !s.is_down(0) && !s.is_down(1),
            "not a follower"
        );
        s.process_died("F2", "exit status: 1");
        assert!(s.is_down(1) && !s.is_down(0));
        s.process_died("F2", "exit status: 1");
        assert_eq!(s.died(), ["leaders", "F2"], "each once, in order");
        s.heard_from(1);
        assert!(!s.is_down(1) && s.any_died(), "a death stays on record");
        assert!(!s.is_down(7), "unknown follower");
        let log = s.events();
        assert_eq!(log.len(), 3);
        assert_eq!(
            (log[0].process.as_str(), &log[0].event),
            ("leaders", &EventKind::Died)
        );
        assert_eq!(log[1].detail, "exit status: 1");
        assert_eq!(log[1].t_s, Some(1.5));
        assert!(log[0].wall_s <= log[1].wall_s);
        let json = serde_json::to_value(&log[1]).unwrap();
        assert_eq!(json["event"], "died");
        assert!(!s.stop_requested());
        s.request_stop();
        assert!(s.stop_requested());
    }

    #[test]
    fn in_real_time_the_simulated_time_is_the_fleet_clock() {
        let s = Supervision::new(&[], Some(unix_now() - 10.0));
        let t = s.sim_time().unwrap();
        assert!((10.0..11.0).contains(&t), "{t}");
        let later = Supervision::new(&[], Some(unix_now() + 100.0));
        assert_eq!(later.sim_time(), None, "before t = 0");
    }
}
