//! The in-process run loop.

use crate::fleet::{Fleet, StepError};
use crate::metrics::{MetricsAccumulator, RunMetrics};
use crate::recorder::{Recorded, Sink};
use crate::scenario::Validated;
use shoal_core::hull::distance_to_hull;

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
/// `record_stride`-th step to `sink` (with each follower's distance to the leaders' hull), and calls `progress(step, steps)` about 200 times.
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
    let mut hull = vec![0.0; v.topology.followers()];
    let mut leader_xyz = Vec::with_capacity(v.topology.leaders());
    for n in 0..=v.steps {
        let t = fleet.time();
        fleet.step()?;
        metrics.update(t, fleet.samples());
        if n % v.record_stride == 0 {
            leader_xyz.clear();
            leader_xyz.extend(
                fleet
                    .leader_states()
                    .iter()
                    .map(|l| l.phi.fixed_rows::<3>(0).into_owned()),
            );
            for (h, s) in hull.iter_mut().zip(fleet.samples()) {
                let p = s.eta_earth.fixed_rows::<3>(0).into_owned();
                *h = distance_to_hull(&p, &leader_xyz).map_or(f64::NAN, |r| r.distance);
            }
            let step = Recorded {
                t,
                followers: fleet.samples(),
                leaders: fleet.leader_states(),
                hull_distance: &hull,
            };
            metrics.update_recorded(&step);
            sink.record(&step)?;
        }
        if n % every == 0 {
            progress(n, v.steps);
        }
    }
    sink.finish()?;
    progress(v.steps, v.steps);
    Ok(metrics.finish())
}
