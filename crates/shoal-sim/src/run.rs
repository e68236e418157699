//! The in-process run loop.

use crate::fleet::{Diagnostics, Fleet, FollowerSample, StepError};
use crate::handoff::{self, Filler};
use crate::leaders::SharedTimeInputs;
use crate::metrics::{HullStats, MetricsAccumulator, RunMetrics};
use crate::recorder::{Recorded, Sink};

use crate::model::Model;
use shoal_core::hull::distance_to_hull;
use shoal_core::leader::LeaderState;
use std::sync::Arc;
use std::thread::{Scope, ScopedJoinHandle};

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
///
/// The metrics see every step and stay on the stepping thread. The recorded steps (hull
/// queries, the CSV formatting, the writes) can instead go to a worker thread
/// ([`Analysis::with_worker`]): they are a tenth of a small fleet's work, and a recorded step
/// is handed over only every `record_stride` steps, so the hand-over costs nothing next to
/// them. Rows reach the sink in order either way, so the output is the same byte for byte.
/// A large fleet's step loop runs on rayon's pool, and there the metrics' update and the hull
/// distances are spread over the pool's threads (each follower's numbers are its own, the
/// same on any thread).
pub struct Analysis<'s> {
    metrics: MetricsAccumulator,
    stride: u64,
    rows: Rows<'s>,
    /// Per follower: its data is missing (see [`Analysis::set_absent`]); empty while every
    /// follower's is there.
    absent: Vec<bool>,
}

enum Rows<'s> {
    /// Hull distances and the sink's rows on the stepping thread.
    Inline(RowWriter<'s, dyn Sink + 's>),
    /// On a worker thread, fed through a bounded queue of reused buffers.
    Worker(Worker<'s>),
}

/// From this many followers a recorded step's hull distances are computed on rayon's pool
/// (when the caller is on it).
const PARALLEL_HULL_DISTANCES: usize = 256;

/// Turns a recorded step into a row: the hull distances, their statistics, the sink.
struct RowWriter<'s, S: Sink + ?Sized> {
    sink: &'s mut S,
    hull: Vec<f64>,
    leader_xyz: Vec<shoal_core::Vec3>,
    stats: HullStats,
}

impl<S: Sink + ?Sized> RowWriter<'_, S> {
    fn write(
        &mut self,
        t: f64,
        samples: &[FollowerSample],
        leaders: &[LeaderState],
        link_ages: &[f64],
        absent: &[bool],
    ) -> std::io::Result<()> {
        self.leader_xyz.clear();
        self.leader_xyz.extend(
            leaders
                .iter()
                .map(|l| l.phi.fixed_rows::<3>(0).into_owned()),
        );
        let leader_xyz = &self.leader_xyz[..];
        let distance = |(k, (h, s)): (usize, (&mut f64, &FollowerSample))| {
            *h = if absent.get(k).copied().unwrap_or(false) {
                f64::NAN
            } else {
                let p = s.vehicle.eta_earth.fixed_rows::<3>(0).into_owned();
                distance_to_hull(&p, leader_xyz).map_or(f64::NAN, |r| r.distance)
            };
        };
        if crate::fleet::spread_over_the_pool(samples.len(), PARALLEL_HULL_DISTANCES) {
            // ≈ 6 000 instructions each, independent of one another: a large fleet's step loop
            // runs on rayon's pool, whose other threads would wait for this one
            use rayon::prelude::*;
            let hull = self.hull.par_iter_mut().with_min_len(64);
            hull.zip(samples).enumerate().for_each(distance);
        } else {
            self.hull
                .iter_mut()
                .zip(samples)
                .enumerate()
                .for_each(distance);
        }
        self.stats.update(t, &self.hull);
        self.sink.record(&Recorded {
            t,
            followers: samples,
            leaders,
            hull_distance: &self.hull,
            link_ages,
            absent,
        })
    }
}

/// A recorded step on its way to the worker.
struct RowBuffer {
    t: f64,
    samples: Vec<FollowerSample>,
    leaders: Vec<LeaderState>,
    link_ages: Vec<f64>,
    absent: Vec<bool>,
    /// The run completed: no row, finish the sink.
    finish: bool,
}

struct Worker<'s> {
    /// Recorded steps in reused buffers (a [`handoff`] pool: handing a step over never
    /// allocates).
    rows: Filler<RowBuffer>,
    /// `None` once joined.
    handle: Option<ScopedJoinHandle<'s, std::io::Result<HullStats>>>,
}

impl Worker<'_> {
    /// Waits for the worker to end (it ends after the `finish` buffer, on an error, or when
    /// the queue closes) and returns what it returned.
    fn join(&mut self) -> std::io::Result<HullStats> {
        match self.handle.take() {
            Some(h) => h
                .join()
                .map_err(|_| std::io::Error::other("the recorder thread panicked"))?,
            None => Err(std::io::Error::other(
                "the recorder thread has already ended",
            )),
        }
    }

    /// The error that made the worker stop taking rows.
    fn stopped(&mut self) -> std::io::Error {
        match self.join() {
            Err(e) => e,
            Ok(_) => std::io::Error::other("the recorder thread stopped taking rows"),
        }
    }
}

/// Calls `sink.begin` and sets up the metrics and the row writer of a run of `v`.
fn start<'s, S: Sink + ?Sized>(
    v: &Model,
    sink: &'s mut S,
) -> std::io::Result<(MetricsAccumulator, RowWriter<'s, S>)> {
    sink.begin(&v.follower_names(), v.topology.leader_names())?;
    let metrics = MetricsAccumulator::new(v);
    let writer = RowWriter {
        sink,
        hull: vec![0.0; v.topology.followers()],
        leader_xyz: Vec::with_capacity(v.topology.leaders()),
        stats: metrics.hull_stats(),
    };
    Ok((metrics, writer))
}

/// Most recorded steps in flight between the stepping thread and the worker; the worker, once
/// idle, is woken when half of them wait for it (each wake-up is a system call on the
/// stepping thread and two context switches: several µs on a VM).
const ROWS_IN_FLIGHT: usize = 32;
/// The buffers in flight are kept under this (large fleets: fewer rows).
const ROWS_BYTES: usize = 8 << 20;

/// How many recorded steps of `n` followers and `m` leaders may be in flight.
fn rows_in_flight(n: usize, m: usize) -> usize {
    let row = n * std::mem::size_of::<FollowerSample>() + m * std::mem::size_of::<LeaderState>();
    (ROWS_BYTES / row.max(1)).clamp(2, ROWS_IN_FLIGHT)
}

impl<'s> Analysis<'s> {
    /// Starts the analysis of a run of `v` (calls `sink.begin`); everything runs on the
    /// calling thread.
    pub fn new(v: &Model, sink: &'s mut dyn Sink) -> std::io::Result<Self> {
        let (metrics, writer) = start(v, sink)?;
        Ok(Analysis {
            rows: Rows::Inline(writer),
            metrics,
            stride: v.simulation.record_stride,
            absent: Vec::new(),
        })
    }

    /// [`Self::new`] with the recorded steps (hull distances, the sink's rows and writes)
    /// handled by a worker thread of `scope`.
    pub fn with_worker<'e>(
        v: &Model,
        sink: &'s mut (dyn Sink + Send + 'e),
        scope: &'s Scope<'s, 'e>,
    ) -> std::io::Result<Self> {
        let (metrics, mut writer) = start(v, sink)?;
        let (n, m) = (v.topology.followers(), v.topology.leaders());
        let rows = rows_in_flight(n, m);
        let (rows_tx, rows_rx) = handoff::pool(
            (0..rows).map(|_| RowBuffer {
                t: 0.0,
                samples: Vec::with_capacity(n),
                leaders: Vec::with_capacity(m),
                link_ages: Vec::with_capacity(if v.ideal_network() {
                    0
                } else {
                    v.topology.edge_count()
                }),
                absent: Vec::new(),
                finish: false,
            }),
            rows / 2,
        );
        let handle = std::thread::Builder::new()
            .name("shoal-recorder".into())
            .spawn_scoped(scope, move || {
                crate::helper_thread::yield_to_the_stepping_thread();
                while let Some(buf) = rows_rx.recv() {
                    if buf.finish {
                        writer.sink.finish()?;
                        break;
                    }
                    writer.write(
                        buf.t,
                        &buf.samples,
                        &buf.leaders,
                        &buf.link_ages,
                        &buf.absent,
                    )?;
                    rows_rx.give_back(buf);
                }
                // without `finish` the run stopped early: the rows so far are written, the
                // sink is not finished (as on the stepping thread)
                Ok(writer.stats)
            })?;
        Ok(Analysis {
            rows: Rows::Worker(Worker {
                rows: rows_tx,
                handle: Some(handle),
            }),
            metrics,
            stride: v.simulation.record_stride,
            absent: Vec::new(),
        })
    }

    /// Marks follower k's data missing (`true`) at the steps fed from now on, or there again
    /// (`false`): a networked vehicle whose process died and that has not been heard from
    /// since. Its steps while missing count in no metric, its cells in the sink's rows are
    /// empty, and its claims fail, naming the times it was missing (see
    /// [`crate::metrics::FollowerMetrics::missing`]).
    pub fn set_absent(&mut self, k: usize, absent: bool) {
        let n = self.metrics.followers();
        if k >= n {
            return;
        }
        if self.absent.is_empty() {
            if !absent {
                return;
            }
            self.absent = vec![false; n];
        }
        self.absent[k] = absent;
        if self.absent.iter().all(|a| !a) {
            self.absent.clear();
        }
    }

    /// Whether follower k's data is marked missing.
    pub fn is_absent(&self, k: usize) -> bool {
        self.absent.get(k).copied().unwrap_or(false)
    }

    /// Which followers' diagnostics (true Q, ‖γ‖) step n at time t must carry: every
    /// follower's on a recorded step, the observer claim's follower's once its time has come,
    /// none otherwise.
    pub fn diagnostics(&self, n: u64, t: f64) -> Diagnostics {
        if n % self.stride == 0 {
            Diagnostics::All
        } else {
            self.metrics
                .observed_follower(t)
                .map_or(Diagnostics::None, Diagnostics::One)
        }
    }

    /// Step n at time t: every follower's sample and every leader's state, and on a network
    /// other than the ideal one the ages of the messages held (per follower, per in-edge,
    /// flattened; empty otherwise).
    pub fn step(
        &mut self,
        n: u64,
        t: f64,
        samples: &[FollowerSample],
        leaders: &[LeaderState],
        link_ages: &[f64],
    ) -> std::io::Result<()> {
        self.step_after(None, (n, t), samples, leaders, link_ages)
    }

    /// Steps `fleet` at its step n and folds the step in ([`Self::step`]), the messages' ages
    /// of a network other than the ideal one gathered into `link_ages`: one step of [`run`].
    /// The followers the fleet steps in lanes fold their metrics in there, as the step leaves
    /// their outputs, and write their samples only on the steps that read them (recorded
    /// ones, the observer claim's follower's), which spares a large fleet's step a fifth of
    /// its instructions.
    pub fn step_fleet(
        &mut self,
        n: u64,
        fleet: &mut Fleet,
        link_ages: &mut Vec<f64>,
    ) -> Result<(), RunError> {
        let t = fleet.time();
        let diagnostics = self.diagnostics(n, t);
        let fold = if self.absent.is_empty() {
            self.metrics.lane_fold(t)
        } else {
            None
        };
        let lane_saturated = match fold {
            Some(fold) => Some(fleet.step_folding(diagnostics, fold)?),
            None => {
                fleet.step_with(diagnostics)?;
                None
            }
        };
        link_ages.clear();
        if let Some(per_follower) = fleet.link_ages() {
            per_follower.for_each(|a| link_ages.extend_from_slice(a));
        }
        let (samples, leaders) = (fleet.samples(), fleet.leader_states());
        Ok(self.step_after(lane_saturated, (n, t), samples, leaders, link_ages)?)
    }

    /// [`Self::step`] of step n at time t, whose followers `0 .. 4·sets` are already folded
    /// in by a fleet's lane sets with `lane_saturated` saturated channel-samples if it is
    /// `Some` ([`MetricsAccumulator::update_after_lanes`]).
    fn step_after(
        &mut self,
        lane_saturated: Option<u64>,
        (n, t): (u64, f64),
        samples: &[FollowerSample],
        leaders: &[LeaderState],
        link_ages: &[f64],
    ) -> std::io::Result<()> {
        match lane_saturated {
            Some(saturated) => self.metrics.update_after_lanes(t, samples, saturated),
            None if self.absent.is_empty() => self.metrics.update(t, samples),
            None => self.metrics.update_with_absent(t, samples, &self.absent),
        }
        if n % self.stride != 0 {
            return Ok(());
        }
        match &mut self.rows {
            Rows::Inline(writer) => writer.write(t, samples, leaders, link_ages, &self.absent),
            Rows::Worker(w) => {
                // a closed queue means the worker stopped on an error: report it now
                let Some(mut buf) = w.rows.take_empty() else {
                    return Err(w.stopped());
                };
                buf.t = t;
                buf.samples.clear();
                buf.samples.extend_from_slice(samples);
                buf.leaders.clear();
                buf.leaders.extend_from_slice(leaders);
                buf.link_ages.clear();
                buf.link_ages.extend_from_slice(link_ages);
                buf.absent.clear();
                buf.absent.extend_from_slice(&self.absent);
                w.rows.send(buf).map_err(|_| w.stopped())
            }
        }
    }

    /// Ends the run (calls `sink.finish`): the metrics.
    pub fn finish(self) -> std::io::Result<RunMetrics> {
        let stats = match self.rows {
            Rows::Inline(writer) => {
                writer.sink.finish()?;
                writer.stats
            }
            Rows::Worker(mut w) => {
                if let Some(mut buf) = w.rows.take_empty() {
                    buf.finish = true;
                    let _ = w.rows.send(buf);
                }
                // wakes the worker for the last rows, however few
                w.rows.close();
                w.join()?
            }
        };
        Ok(self.metrics.finish(&stats))
    }
}

/// Runs a validated scenario from t = 0 to the horizon (both ends included), feeding every
/// `record_stride`-th step to `sink` (with each follower's distance to the leaders' hull), and
/// calls `progress(step, steps)` about 200 times. A fleet that leaves a core idle
/// ([`Fleet::has_idle_core`]) hands its recorded steps to a worker thread on it; a fleet that
/// steps its followers on rayon's pool ([`Fleet::steps_on_the_pool`]) runs its whole step loop
/// on one of the pool's threads, so that `sink` and `progress` are called from there.
pub fn run(
    v: &Model,
    sink: &mut (dyn Sink + Send),
    progress: &mut (dyn FnMut(u64, u64) + Send),
) -> Result<RunMetrics, RunError> {
    run_sharing(v, sink, progress, None)
}

/// [`run`], reading the leaders' states and the disturbances' time parts from `shared` when it
/// fits the scenario ([`Fleet::share_time_inputs`]): the same results bit for bit.
pub fn run_sharing(
    v: &Model,
    sink: &mut (dyn Sink + Send),
    progress: &mut (dyn FnMut(u64, u64) + Send),
    shared: Option<&Arc<SharedTimeInputs>>,
) -> Result<RunMetrics, RunError> {
    let mut fleet = Fleet::new(v);
    if let Some(table) = shared {
        fleet.share_time_inputs(table);
    }
    if fleet.steps_on_the_pool() && rayon::current_thread_index().is_none() {
        // Stepped from a thread outside the pool, every step's fork-join would hand the
        // followers to the pool and put this thread to sleep until they are done: two futex
        // round trips a step (on a 2-vCPU VM with a one-thread pool, 50–70 µs of kernel time a
        // step, where a 1 000-follower step is ≈ 300 µs of work: docs/performance.md). From one
        // of the pool's own threads the fork-join is rayon's work stealing, and that thread
        // steps a share of the followers itself. `rayon::scope` runs its closure on a thread of
        // the global pool.
        return rayon::scope(|_| step_loop(v, fleet, sink, progress));
    }
    step_loop(v, fleet, sink, progress)
}

/// The steps of [`run_sharing`], on the calling thread.
fn step_loop(
    v: &Model,
    mut fleet: Fleet,
    sink: &mut (dyn Sink + Send),
    progress: &mut (dyn FnMut(u64, u64) + Send),
) -> Result<RunMetrics, RunError> {
    std::thread::scope(|scope| {
        let mut analysis = if fleet.has_idle_core() {
            Analysis::with_worker(v, sink, scope)?
        } else {
            Analysis::new(v, sink)?
        };
        let steps = v.simulation.steps;
        let every = (steps / 200).max(1);
        let mut ages = Vec::with_capacity(v.topology.edge_count());
        for n in 0..=steps {
            analysis.step_fleet(n, &mut fleet, &mut ages)?;
            if n % every == 0 {
                progress(n, steps);
            }
        }
        let mut metrics = analysis.finish()?;
        metrics.links = crate::metrics::link_summaries(v, fleet.link_counts());
        progress(steps, steps);
        Ok(metrics)
    })
}
