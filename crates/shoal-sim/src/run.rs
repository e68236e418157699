//! The in-process run loop.

use crate::fleet::{Fleet, StepError};
use crate::metrics::{MetricsAccumulator, RunMetrics};
use crate::recorder::Sink;
use crate::scenario::Validated;

/// Why a run stopped early.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// A vehicle failed (non-finite state, pitch singularity, …).
    #[error(transparent)]
    Step(#[from] StepError),
    /// The recorder could not write.
    #[error("writing the time series failed: {0}")]
    Io(#[from] std::io::Error),
}

/// Runs a validated scenario from t = 0 to the horizon (both ends included), feeding every
/// `record_stride`-th step to `sink`, and calls `progress(step, steps)` about 200 times.
pub fn run(
    v: &Validated,
    sink: &mut dyn Sink,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<RunMetrics, RunError> {
    let mut fleet = Fleet::new(v);
    let followers: Vec<String> = fleet.follower_names().map(String::from).collect();
    sink.begin(&followers, fleet.leader_names())?;
    let mut metrics = MetricsAccumulator::new(v);
    let every = (v.steps / 200).max(1);
    for n in 0..=v.steps {
        let t = fleet.time();
        fleet.step()?;
        metrics.update(t, fleet.samples());
        if n % v.record_stride == 0 {
            sink.record(t, fleet.samples(), fleet.leader_states())?;
        }
        if n % every == 0 {
            progress(n, v.steps);
        }
    }
    sink.finish()?;
    progress(v.steps, v.steps);
    Ok(metrics.finish())
}
