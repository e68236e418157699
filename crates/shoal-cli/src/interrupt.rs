//! SIGINT and SIGTERM during `shoal run` and `shoal sweep`: a run stops at its next recorded
//! step (a sweep after its runs under way), keeps what it computed under `OUT.interrupted/` and
//! exits with 128 + the signal (130, 143). A second signal while the first is being handled ends
//! the process at once (exit 1).

use std::io;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;

/// The termination signals received so far (the last one).
#[derive(Clone, Default)]
pub struct Signals {
    last: Arc<AtomicUsize>,
}

impl Signals {
    /// Catches SIGINT and SIGTERM from now on (unix; elsewhere nothing is caught).
    pub fn install() -> io::Result<Self> {
        let s = Signals::default();
        #[cfg(unix)]
        {
            use signal_hook::consts::signal::{SIGINT, SIGTERM};
            use signal_hook::flag;
            let seen = Arc::new(AtomicBool::new(false));
            for sig in [SIGINT, SIGTERM] {
                // a second signal, once the first has set `seen`, exits at once
                flag::register_conditional_shutdown(sig, 1, Arc::clone(&seen))?;
                flag::register(sig, Arc::clone(&seen))?;
                flag::register_usize(sig, Arc::clone(&s.last), sig as usize)?;
            }
        }
        Ok(s)
    }

    /// The last termination signal received, if any.
    pub fn received(&self) -> Option<i32> {
        match self.last.load(Ordering::SeqCst) {
            0 => None,
            n => Some(n as i32),
        }
    }
}

/// The signal's name and the exit code of a process it stopped (128 + its number).
pub fn describe(signal: i32) -> (&'static str, u8) {
    let name = match signal {
        2 => "SIGINT",
        15 => "SIGTERM",
        _ => "a signal",
    };
    (name, (128 + signal).clamp(0, 255) as u8)
}

/// A sink that fails its next row once a termination signal has arrived, so that the run stops
/// there (the rows before it are written); otherwise `inner` itself.
pub struct StopOnSignal<S> {
    inner: S,
    signals: Signals,
}

impl<S> StopOnSignal<S> {
    /// `inner`, stopped by `signals`.
    pub fn new(inner: S, signals: Signals) -> Self {
        StopOnSignal { inner, signals }
    }
}

impl<S: shoal_sim::Sink> shoal_sim::Sink for StopOnSignal<S> {
    fn begin(&mut self, followers: &[String], leaders: &[String]) -> io::Result<()> {
        self.inner.begin(followers, leaders)
    }
    fn record(&mut self, step: &shoal_sim::recorder::Recorded) -> io::Result<()> {
        if let Some(sig) = self.signals.received() {
            return Err(io::Error::new(
                io::ErrorKind::Interrupted,
                format!("interrupted by {}", describe(sig).0),
            ));
        }
        self.inner.record(step)
    }
    fn finish(&mut self) -> io::Result<()> {
        self.inner.finish()
    }
}
