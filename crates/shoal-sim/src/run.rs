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

/// What follows every step of a run, wherever the steps come from (the in-process fleet, or
/// a collector of networked vehicles' telemetry): the metrics, and every `record_stride`-th
/// step each follower's distance to the leaders' hull and a row for the sink.
pub struct Analysis<'s> {
    metrics: MetricsAccumulator,
    stride: u64,
    hull: Vec<f64>,
    leader_xyz: Vec<shoal_core::Vec3>,
    sink: &'s mut dyn Sink,
}

impl<'s> Analysis<'s> {
    /// Starts the analysis of a run of `v` (calls `sink.begin`).
    pub fn new(v: &Validated, sink: &'s mut dyn Sink) -> std::io::Result<Self> {
        let followers: Vec<String> = v.follower_names();
        sink.begin(&followers, v.topology.leader_names())?;
        Ok(Analysis {
            metrics: MetricsAccumulator::new(v),
            stride: v.record_stride,
            hull: vec![0.0; v.topology.followers()],
            leader_xyz: Vec::with_capacity(v.topology.leaders()),
            sink,
        })
    }

    /// Step n at time t: every follower's sample and every leader's state.
    pub fn step(
        &mut self,
        n: u64,
        t: f64,
        samples: &[crate::fleet::FollowerSample],
        leaders: &[shoal_core::leader::LeaderState],
    ) -> std::io::Result<()> {
        self.metrics.update(t, samples);
        if n % self.stride == 0 {
            self.leader_xyz.clear();
            self.leader_xyz.extend(
                leaders
                    .iter()
                    .map(|l| l.phi.fixed_rows::<3>(0).into_owned()),
            );
            for (h, s) in self.hull.iter_mut().zip(samples) {
                let p = s.vehicle.eta_earth.fixed_rows::<3>(0).into_owned();
                *h = distance_to_hull(&p, &self.leader_xyz).map_or(f64::NAN, |r| r.distance);
            }
            let step = Recorded {
                t,
                followers: samples,
                leaders,
                hull_distance: &self.hull,
            };
            self.metrics.update_recorded(&step);
            self.sink.record(&step)?;
        }
        Ok(())
    }

    /// Ends the run (calls `sink.finish`): the metrics.
    pub fn finish(self) -> std::io::Result<RunMetrics> {
        self.sink.finish()?;
        Ok(self.metrics.finish())
    }
}

/// Runs a validated scenario from t = 0 to the horizon (both ends included), feeding every
/// `record_stride`-th step to `sink` (with each follower's distance to the leaders' hull), and
/// calls `progress(step, steps)` about 200 times.
pub fn run(
    v: &Validated,
    sink: &mut dyn Sink,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<RunMetrics, RunError> {
    let mut fleet = Fleet::new(v);
    let mut analysis = Analysis::new(v, sink)?;
    let every = (v.steps / 200).max(1);
    for n in 0..=v.steps {
        let t = fleet.time();
        fleet.step()?;
        analysis.step(n, t, fleet.samples(), fleet.leader_states())?;
        if n % every == 0 {
            progress(n, v.steps);
        }
    }
    let metrics = analysis.finish()?;
    progress(v.steps, v.steps);
    Ok(metrics)
}
