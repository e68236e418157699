//! Streaming metrics of a run, updated at *every* step (not only recorded ones), and the claims
//! table that compares them with what a scenario expects (for the paper: its claims and the
//! authors' logs).
//!
//! A maximum over a window with no sample in it is NaN (`null` in summary.json), never 0: a
//! claim over an empty window is "not evaluated", with the reason, and never passes.

use crate::fleet::FollowerSample;
use crate::model::Model;
use serde::Serialize;
use shoal_core::Vec5;

mod lanes;
pub(crate) use lanes::LaneMetrics;

/// Per-follower metrics.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FollowerMetrics {
    /// Follower name.
    pub name: String,
    /// ‖E_c(0)‖.
    pub ec0: f64,
    /// max ‖E_c‖ over t ≥ `containment_after` (NaN if the run ended before).
    pub max_ec_after: f64,
    /// max ‖E_e‖ over t ≥ `estimation_after` (NaN if the run ended before).
    pub max_ee_after: f64,
    /// Time from which ‖E_c‖ < settle_tolerance until the end; `None` if it ends above.
    pub settle_time: Option<f64>,
    /// ‖E_c‖ at the last step.
    pub final_ec: f64,
    /// ∫‖E_c‖ dt (IAE).
    pub iae_ec: f64,
    /// ∫‖τ‖ dt, the control effort (applied input).
    pub effort: f64,
    /// max |τ_i| over the run and all channels.
    pub max_abs_tau: f64,
    /// max |τ_i| over t ≥ `containment_after` (NaN if the run ended before).
    pub max_abs_tau_after: f64,
    /// Saturated channel-samples over t ≥ `saturation_free_after`.
    pub saturated_after: u64,
    /// Whether every |τ_i| ≤ τ_max,i at every step.
    pub within_bounds: bool,
    /// Distance to the leaders' convex hull at the last recorded step (m).
    pub final_hull_distance: f64,
    /// max distance to the hull over recorded steps with t ≥ `containment_after` (m; NaN if no
    /// recorded step is that late).
    pub max_hull_distance_after: f64,
    /// The times [from, to] (s, both steps included) at which this follower's data was
    /// missing: a networked vehicle whose process died, until it was heard from again. Every
    /// other metric leaves those steps out; empty for a complete record.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub missing: Vec<[f64; 2]>,
}

impl FollowerMetrics {
    /// The steps missing within [from, to], as text ("10.02–25 s, 30–31.5 s"); `None` if
    /// none is.
    pub fn missing_within(&self, from: f64, to: f64) -> Option<String> {
        let parts: Vec<String> = self
            .missing
            .iter()
            .filter(|[a, b]| *b >= from && *a <= to)
            .map(|[a, b]| format!("{}–{} s", round_ns(*a), round_ns(*b)))
            .collect();
        (!parts.is_empty()).then(|| parts.join(", "))
    }
}

/// A time rounded to the nanosecond (as the CSV writes it), for messages.
fn round_ns(t: f64) -> f64 {
    (t * 1e9).round() / 1e9
}

/// Saturated share of input channel-samples over one window.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SaturationWindow {
    /// Start (s).
    pub from: f64,
    /// End (s).
    pub to: f64,
    /// Saturated channel-samples.
    pub saturated: u64,
    /// All channel-samples.
    pub total: u64,
    /// saturated / total (NaN for a window without samples).
    pub share: f64,
}

/// How many steps fell into each window of the claims: a claim over a window without a step is
/// not evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct WindowSamples {
    /// Steps with t ≥ `containment_after`.
    pub containment: u64,
    /// Recorded steps with t ≥ `containment_after` (the hull distance is measured on them).
    pub containment_recorded: u64,
    /// Steps with t ≥ `estimation_after`.
    pub estimation: u64,
    /// Steps with t ≥ `saturation_free_after`.
    pub saturation_free: u64,
    /// Steps with t ≥ the observer claim's time.
    pub observer: u64,
}

/// What one link of the network carried over a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinkSummary {
    /// The receiver.
    pub to: String,
    /// The sender.
    pub from: String,
    /// Messages sent on it.
    pub sent: u64,
    /// Messages that arrived.
    pub delivered: u64,
    /// Messages lost.
    pub lost: u64,
    /// Arrived after a newer one: not used.
    pub superseded: u64,
    /// Steps at which a message was used.
    pub used_steps: u64,
    /// Steps at which the edge existed but held nothing usable (nothing yet, or too old).
    pub absent_steps: u64,
    /// Steps at which the edge did not exist (a switching graph's phase, out of range).
    pub inactive_steps: u64,
    /// Mean age of the messages used (s); `null` if none was.
    pub mean_age: Option<f64>,
    /// The oldest message used (s).
    pub max_age: f64,
}

/// The per-link summaries of a run's counts (per follower, per in-edge in graph order).
pub fn link_summaries(
    v: &Model,
    counts: Option<Vec<Vec<crate::comm::LinkCounts>>>,
) -> Vec<LinkSummary> {
    let Some(counts) = counts else {
        return Vec::new();
    };
    let topo = &v.topology;
    counts
        .iter()
        .enumerate()
        .flat_map(|(k, links)| {
            links
                .iter()
                .zip(topo.in_edges(k))
                .map(move |(c, e)| LinkSummary {
                    to: topo.follower_names()[k].clone(),
                    from: topo.name(e.from).to_string(),
                    sent: c.sent,
                    delivered: c.delivered,
                    lost: c.lost,
                    superseded: c.superseded,
                    used_steps: c.used_steps,
                    absent_steps: c.absent_steps,
                    inactive_steps: c.inactive_steps,
                    mean_age: c.mean_age(),
                    max_age: c.age_max,
                })
        })
        .collect()
}

/// All metrics of a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunMetrics {
    /// The times the metrics refer to.
    pub containment_after: f64,
    /// See [`FollowerMetrics::max_ee_after`].
    pub estimation_after: f64,
    /// See [`FollowerMetrics::saturated_after`].
    pub saturation_free_after: f64,
    /// See [`FollowerMetrics::settle_time`].
    pub settle_tolerance: f64,
    /// Per follower.
    pub followers: Vec<FollowerMetrics>,
    /// Fleet-wide saturated shares.
    pub saturation: Vec<SaturationWindow>,
    /// Saturated share of all input channel-samples of the run (NaN without a sample).
    pub saturated_share: f64,
    /// max |ω3 − Q| in the observer claim's channel and follower over t ≥ after (`None` without
    /// an observer claim or before its time).
    pub observer_max_error: Option<f64>,
    /// Steps in each window the claims look at.
    pub samples: WindowSamples,
    /// Per link of a network other than the ideal one: what it carried and how old the
    /// messages used were (empty on the ideal network).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub links: Vec<LinkSummary>,
    /// Simulated time at the last step.
    pub t_end: f64,
    /// Steps taken (including t = 0).
    pub steps: u64,
}

impl RunMetrics {
    /// Time from which every follower's ‖E_c‖ stays below the settle tolerance; `None` if one
    /// never settles.
    pub fn fleet_settle_time(&self) -> Option<f64> {
        self.followers
            .iter()
            .map(|f| f.settle_time)
            .try_fold(0.0f64, |a, s| s.map(|s| a.max(s)))
    }

    /// The largest per-follower value of `field`; NaN if any follower's is NaN (a window
    /// without samples).
    pub fn fleet_max(&self, field: impl Fn(&FollowerMetrics) -> f64) -> f64 {
        self.followers.iter().map(field).fold(0.0, |a, b| {
            if a.is_nan() || b.is_nan() {
                f64::NAN
            } else {
                a.max(b)
            }
        })
    }

    /// The sum over followers of `field`.
    pub fn fleet_sum(&self, field: impl Fn(&FollowerMetrics) -> f64) -> f64 {
        self.followers.iter().map(field).sum()
    }
}

/// Accumulates [`RunMetrics`] step by step in O(N) memory.
#[derive(Debug, Clone)]
pub struct MetricsAccumulator {
    m: RunMetrics,
    dt: f64,
    tau_max: shoal_core::Vec5,
    window_starts: Vec<f64>,
    observer: Option<(usize, usize, f64)>,
    last_above: Vec<Option<f64>>,
    /// Per follower: its data was missing at the previous step.
    was_absent: Vec<bool>,
    /// Some entry of `was_absent` is true.
    any_was_absent: bool,
    /// (saturated, all) channel-samples of the whole run.
    saturated_all: (u64, u64),
    /// The metrics of followers 0 .. 4·len (the last set may be a padded one of three), folded
    /// in by the fleet's lane sets (empty when every follower is folded in here).
    lanes: Vec<LaneMetrics>,
}

/// One step's flags and the metrics of a fleet's lane sets, for the sets to fold their
/// followers in as they step ([`MetricsAccumulator::lane_fold`]).
pub(crate) struct LaneFold<'a> {
    /// What the step's fold needs besides its outputs.
    pub(crate) step: StepFlags,
    /// One per lane set, in the fleet's order; the fleet sizes it at its first step.
    pub(crate) sets: &'a mut Vec<LaneMetrics>,
}

/// ‖v‖: the sum of squares from 0 in index order, as nalgebra's `norm` of a 5-vector adds
/// them, without its generic code.
#[inline]
fn norm(v: &Vec5) -> f64 {
    v.iter().fold(0.0, |sum, x| sum + x * x).sqrt()
}

/// What one step of the metrics needs to know besides the samples.
pub(crate) struct StepFlags {
    t: f64,
    /// Some follower's data is missing at this step or was at the previous one.
    tracking_missing: bool,
    first: bool,
    containment: bool,
    estimation: bool,
    saturation_counted: bool,
    dt: f64,
    settle_tolerance: f64,
    tau_max: Vec5,
}

/// Followers folded in by one task of a parallel update.
const FOLLOWERS_PER_TASK: usize = 256;
/// From this many followers a step's metrics are folded in on rayon's pool when the caller is
/// on it: the step loop of such a fleet runs there (the pool's other threads would wait for
/// this one), and the update is ≈ 125 instructions per follower.
const PARALLEL_FOLLOWERS: usize = 1024;

impl StepFlags {
    /// Folds followers `k0 ..` (their samples, metrics, last times above the settle tolerance,
    /// data missing at the previous step) in; (saturated channel-samples, channel-samples).
    fn fold(
        &self,
        k0: usize,
        samples: &[FollowerSample],
        followers: &mut [FollowerMetrics],
        last_above: &mut [Option<f64>],
        was_absent: &mut [bool],
        absent: &[bool],
    ) -> (u64, u64) {
        let (mut n_sat_all, mut channels) = (0, 0);
        let followers = samples
            .iter()
            .zip(followers)
            .zip(last_above)
            .zip(was_absent);
        for (i, (((s, fm), last_above), was_missing)) in followers.enumerate() {
            if self.tracking_missing {
                // missing data: the step joins (or starts) a gap and counts as unsettled
                let missing = absent.get(k0 + i).copied().unwrap_or(false);
                if missing {
                    match fm.missing.last_mut() {
                        Some(gap) if *was_missing => gap[1] = self.t,
                        _ => fm.missing.push([self.t, self.t]),
                    }
                    *last_above = Some(self.t);
                    fm.final_ec = f64::NAN;
                }
                *was_missing = missing;
                if missing {
                    continue;
                }
            }
            channels += 5;
            let ec = norm(&s.ec);
            if self.first {
                fm.ec0 = ec;
            }
            fm.final_ec = ec;
            fm.iae_ec += ec * self.dt;
            let tau = &s.vehicle.tau_applied;
            fm.effort += norm(tau) * self.dt;
            if self.containment {
                fm.max_ec_after = fm.max_ec_after.max(ec);
            }
            if self.estimation {
                fm.max_ee_after = fm.max_ee_after.max(norm(&s.ee));
            }
            if ec >= self.settle_tolerance {
                *last_above = Some(self.t);
            }
            let mut tau_abs = 0.0f64;
            let mut beyond = false;
            for (x, bound) in tau.iter().zip(self.tau_max.iter()) {
                tau_abs = tau_abs.max(x.abs());
                beyond |= x.abs() > *bound;
            }
            fm.max_abs_tau = fm.max_abs_tau.max(tau_abs);
            if self.containment {
                fm.max_abs_tau_after = fm.max_abs_tau_after.max(tau_abs);
            }
            if beyond {
                fm.within_bounds = false;
            }
            let n_sat = s
                .vehicle
                .saturated
                .iter()
                .map(|&b| u64::from(b))
                .sum::<u64>();
            if self.saturation_counted {
                fm.saturated_after += n_sat;
            }
            n_sat_all += n_sat;
        }
        (n_sat_all, channels)
    }
}

impl MetricsAccumulator {
    /// For a scenario's model (its claims give the windows).
    pub fn new(v: &Model) -> Self {
        let cl = &v.claims;
        let names = v.topology.follower_names();
        let observer = cl.observer.map(|o| (o.follower, o.channel, o.after));
        let horizon = v.simulation.horizon;
        let starts = cl.saturation_windows.clone();
        let saturation = starts
            .iter()
            .enumerate()
            .map(|(i, &from)| SaturationWindow {
                from,
                to: starts.get(i + 1).copied().unwrap_or(horizon),
                saturated: 0,
                total: 0,
                share: f64::NAN,
            })
            .collect();
        MetricsAccumulator {
            m: RunMetrics {
                containment_after: cl.containment_after,
                estimation_after: cl.estimation_after,
                saturation_free_after: cl.saturation_free_after,
                settle_tolerance: cl.settle_tolerance,
                followers: names
                    .iter()
                    .map(|n| FollowerMetrics {
                        name: n.clone(),
                        ec0: f64::NAN,
                        max_ec_after: f64::NAN,
                        max_ee_after: f64::NAN,
                        settle_time: None,
                        final_ec: f64::NAN,
                        iae_ec: 0.0,
                        effort: 0.0,
                        max_abs_tau: 0.0,
                        max_abs_tau_after: f64::NAN,
                        saturated_after: 0,
                        within_bounds: true,
                        final_hull_distance: f64::NAN,
                        max_hull_distance_after: f64::NAN,
                        missing: Vec::new(),
                    })
                    .collect(),
                saturation,
                saturated_share: 0.0,
                observer_max_error: None,
                samples: WindowSamples::default(),
                links: Vec::new(),
                t_end: 0.0,
                steps: 0,
            },
            dt: v.simulation.dt,
            tau_max: v.controller.tau_max,
            window_starts: starts,
            observer,
            last_above: vec![None; names.len()],
            was_absent: vec![false; names.len()],
            any_was_absent: false,
            saturated_all: (0, 0),
            lanes: Vec::new(),
        }
    }

    /// How many followers the metrics are of.
    pub fn followers(&self) -> usize {
        self.m.followers.len()
    }

    /// Folds in one step's samples at time t.
    ///
    /// Runs at every step (the loops below compute the numbers nalgebra's generic norms and
    /// maps would, in the same order: test `norm_matches_nalgebra_bit_for_bit`). In a run the
    /// followers the fleet steps in lanes are folded in there instead (`lane_fold`),
    /// by the same operations over the lanes.
    pub fn update(&mut self, t: f64, samples: &[FollowerSample]) {
        self.update_with_absent(t, samples, &[]);
    }

    /// [`Self::update`] with the followers whose data is missing at this step (`absent[k]`;
    /// a shorter slice leaves the rest present): their samples are not read, the step is
    /// added to their [`FollowerMetrics::missing`] times and counts as unsettled.
    pub fn update_with_absent(&mut self, t: f64, samples: &[FollowerSample], absent: &[bool]) {
        self.retire_lanes();
        let step = self.flags(t, !absent.is_empty() || self.any_was_absent);
        self.fold_step(&step, samples, absent, 0, 0);
    }

    /// This step's flags for the lane sets of a fleet to fold their followers' metrics in
    /// ([`LaneMetrics::fold`], into `sets`, one per lane set, which the fleet sizes at the
    /// first step). Lanes start at the first step only, and end at the first step folded in
    /// per follower after them (a follower's data missing, which only the per-follower fold
    /// tracks): the lanes' metrics are then written into the followers' own, and every later
    /// step is folded in per follower (`None`).
    pub(crate) fn lane_fold(&mut self, t: f64) -> Option<LaneFold<'_>> {
        if self.lanes.is_empty() && self.m.steps > 0 {
            return None;
        }
        Some(LaneFold {
            step: self.flags(t, false),
            sets: &mut self.lanes,
        })
    }

    /// [`Self::update`] of a step whose followers `0 .. 4·sets` (or all, when the last lane set
    /// is a padded one of three; the lane sets' of
    /// [`Self::lane_fold`]) are already folded in, with `lane_saturated` saturated
    /// channel-samples: the others are folded in from `samples` (theirs are the only ones read,
    /// and follower k's for the observer claim when [`Self::observed_follower`] names it).
    pub(crate) fn update_after_lanes(
        &mut self,
        t: f64,
        samples: &[FollowerSample],
        lane_saturated: u64,
    ) {
        let step = self.flags(t, false);
        let in_lanes = (4 * self.lanes.len()).min(self.m.followers.len());
        self.fold_step(&step, samples, &[], in_lanes, lane_saturated);
    }

    /// Writes the metrics folded in lanes into the followers' own, from which the
    /// per-follower fold goes on (no step is folded in lanes after: they start at the first).
    fn retire_lanes(&mut self) {
        let lane_followers = self.m.followers.chunks_mut(4);
        let lane_last = self.last_above.chunks_mut(4);
        for ((set, fm), last) in self.lanes.iter().zip(lane_followers).zip(lane_last) {
            set.write_into(fm, last);
        }
        self.lanes.clear();
    }

    /// What a step at t needs to know besides its samples.
    fn flags(&self, t: f64, tracking_missing: bool) -> StepFlags {
        let m = &self.m;
        StepFlags {
            t,
            tracking_missing,
            first: m.steps == 0,
            containment: t >= m.containment_after,
            estimation: t >= m.estimation_after,
            saturation_counted: t >= m.saturation_free_after,
            dt: self.dt,
            settle_tolerance: m.settle_tolerance,
            tau_max: self.tau_max,
        }
    }

    /// Folds the step in: followers `from ..` from `samples`, the ones before it counted as
    /// folded in lanes with `lane_saturated` saturated channel-samples.
    fn fold_step(
        &mut self,
        step: &StepFlags,
        samples: &[FollowerSample],
        absent: &[bool],
        from: usize,
        lane_saturated: u64,
    ) {
        let t = step.t;
        let m = &mut self.m;
        // the window containing t: the last start ≤ t
        let window = self.window_starts.iter().rposition(|&s| s <= t);
        m.samples.containment += u64::from(step.containment);
        m.samples.estimation += u64::from(step.estimation);
        m.samples.saturation_free += u64::from(step.saturation_counted);
        let n = samples.len().min(m.followers.len());
        let from = from.min(n);
        // each follower's metrics are its own (the same whichever thread folds them in), and
        // the counts summed over followers are integers: the same in any order
        let (n_sat_all, channels) =
            if crate::fleet::spread_over_the_pool(n - from, PARALLEL_FOLLOWERS) {
                use rayon::prelude::*;
                let (s, fm, last, was) = (
                    samples[from..n].par_chunks(FOLLOWERS_PER_TASK),
                    m.followers[from..n].par_chunks_mut(FOLLOWERS_PER_TASK),
                    self.last_above[from..n].par_chunks_mut(FOLLOWERS_PER_TASK),
                    self.was_absent[from..n].par_chunks_mut(FOLLOWERS_PER_TASK),
                );
                let fold = |(c, (((s, fm), last), was)): (usize, _)| {
                    step.fold(from + c * FOLLOWERS_PER_TASK, s, fm, last, was, absent)
                };
                (s.zip(fm).zip(last).zip(was).enumerate())
                    .map(fold)
                    .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1))
            } else {
                step.fold(
                    from,
                    &samples[from..n],
                    &mut m.followers[from..n],
                    &mut self.last_above[from..n],
                    &mut self.was_absent[from..n],
                    absent,
                )
            };
        let (n_sat_all, channels) = (n_sat_all + lane_saturated, channels + 5 * from as u64);
        self.any_was_absent = absent.iter().any(|&a| a);
        self.saturated_all.0 += n_sat_all;
        self.saturated_all.1 += channels;
        if let Some(w) = window {
            m.saturation[w].saturated += n_sat_all;
            m.saturation[w].total += channels;
        }
        if let Some((k, ch, after)) = self.observer {
            // a vehicle whose true Q nobody knows (an external plant that does not say) gives
            // no sample: the claim is then not evaluated, rather than passed on nothing
            let here = !absent.get(k).copied().unwrap_or(false);
            if t >= after && here {
                let err = (samples[k].vehicle.qhat[ch] - samples[k].vehicle.q_true[ch]).abs();
                if !err.is_nan() {
                    m.samples.observer += 1;
                    let e = m.observer_max_error.get_or_insert(0.0);
                    *e = e.max(err);
                }
            }
        }
        m.t_end = t;
        m.steps += 1;
    }

    /// The follower whose true composite disturbance Q the observer claim reads at time t,
    /// if any (the others' Q is only recorded).
    pub fn observed_follower(&self, t: f64) -> Option<usize> {
        self.observer
            .and_then(|(k, _, after)| (t >= after).then_some(k))
    }

    /// An empty tracker of the hull distances of the recorded steps, with this run's
    /// containment time (it can be fed on another thread than this accumulator).
    pub fn hull_stats(&self) -> HullStats {
        let n = self.m.followers.len();
        HullStats {
            containment_after: self.m.containment_after,
            last: vec![f64::NAN; n],
            max_after: vec![f64::NAN; n],
            recorded_after: 0,
        }
    }

    /// The final metrics, with the hull distances tracked over the recorded steps.
    pub fn finish(mut self, hull: &HullStats) -> RunMetrics {
        self.retire_lanes();
        for (k, fm) in self.m.followers.iter_mut().enumerate() {
            fm.final_hull_distance = hull.last.get(k).copied().unwrap_or(f64::NAN);
            fm.max_hull_distance_after = hull.max_after.get(k).copied().unwrap_or(f64::NAN);
            fm.settle_time = match self.last_above[k] {
                None => Some(0.0),
                Some(t) if t >= self.m.t_end => None,
                Some(t) => Some(((t + self.dt) * 1e9).round() / 1e9),
            };
        }
        self.m.samples.containment_recorded = hull.recorded_after;
        let (sat, total) = self.saturated_all;
        // 0 / 0 is NaN: no sample, no share
        self.m.saturated_share = sat as f64 / total as f64;
        for w in &mut self.m.saturation {
            w.share = w.saturated as f64 / w.total as f64;
        }
        self.m
    }
}

/// Each follower's distance to the leaders' convex hull over the recorded steps (a hull query
/// costs far more than a control step, so it runs at the recording rate only): the last one
/// and the largest from the containment time on.
#[derive(Debug, Clone, PartialEq)]
pub struct HullStats {
    containment_after: f64,
    last: Vec<f64>,
    max_after: Vec<f64>,
    /// Recorded steps with t ≥ `containment_after`.
    recorded_after: u64,
}

impl HullStats {
    /// Folds in one recorded step's distances (one per follower, in scenario order).
    pub fn update(&mut self, t: f64, distances: &[f64]) {
        let after = t >= self.containment_after;
        self.recorded_after += u64::from(after);
        for ((last, max), &d) in self.last.iter_mut().zip(&mut self.max_after).zip(distances) {
            *last = d;
            if after {
                *max = max.max(d);
            }
        }
    }
}

/// The verdict of one row of the claims table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ClaimStatus {
    /// The run met the claim.
    Pass,
    /// The run did not.
    Fail,
    /// The claim could not be measured: its window holds no sample (the run ended before it,
    /// or no recorded step falls into it). Never a pass.
    NotEvaluated,
    /// An information row, measured but not judged.
    Info,
}

/// One row of the claims table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClaimRow {
    /// What is measured.
    pub quantity: String,
    /// What the scenario expects (for the paper: the paper or the authors' logs).
    pub expected: String,
    /// What this run measured ("—" when not evaluated).
    pub measured: String,
    /// Pass or fail of a judged claim; `None` for information rows and for claims that were
    /// not evaluated.
    pub pass: Option<bool>,
    /// The verdict.
    pub status: ClaimStatus,
    /// Why a row was not evaluated.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

impl ClaimRow {
    fn judged(quantity: String, expected: String, measured: String, pass: bool) -> Self {
        ClaimRow {
            quantity,
            expected,
            measured,
            pass: Some(pass),
            status: if pass {
                ClaimStatus::Pass
            } else {
                ClaimStatus::Fail
            },
            note: None,
        }
    }

    fn info(quantity: String, expected: String, measured: String) -> Self {
        ClaimRow {
            quantity,
            expected,
            measured,
            pass: None,
            status: ClaimStatus::Info,
            note: None,
        }
    }

    /// An information row whose window holds no sample: nothing measured, and why.
    fn unmeasured(quantity: String, expected: String, why: String) -> Self {
        Self::without_sample(quantity, expected, why, ClaimStatus::Info)
    }

    /// A claim whose window holds no sample: not evaluated, and why.
    fn not_evaluated(quantity: String, expected: String, why: String) -> Self {
        Self::without_sample(quantity, expected, why, ClaimStatus::NotEvaluated)
    }

    fn without_sample(
        quantity: String,
        expected: String,
        why: String,
        status: ClaimStatus,
    ) -> Self {
        ClaimRow {
            quantity,
            expected,
            measured: "—".into(),
            pass: None,
            status,
            note: Some(why),
        }
    }
}

/// Counts of a claims table: judged claims that passed, failed, and were not evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ClaimTally {
    /// Claims met.
    pub passed: usize,
    /// Claims not met.
    pub failed: usize,
    /// Claims whose window held no sample.
    pub not_evaluated: usize,
}

impl ClaimTally {
    /// Counts the rows (information rows are not claims).
    pub fn of(rows: &[ClaimRow]) -> Self {
        let count = |s| rows.iter().filter(|r| r.status == s).count();
        ClaimTally {
            passed: count(ClaimStatus::Pass),
            failed: count(ClaimStatus::Fail),
            not_evaluated: count(ClaimStatus::NotEvaluated),
        }
    }

    /// Claims judged or not.
    pub fn claims(&self) -> usize {
        self.passed + self.failed + self.not_evaluated
    }

    /// Every claim evaluated and met.
    pub fn all_passed(&self) -> bool {
        self.failed == 0 && self.not_evaluated == 0
    }
}

/// The claims table of a finished run.
pub fn claims_table(v: &Model, m: &RunMetrics) -> Vec<ClaimRow> {
    let cl = &v.claims;
    let mut rows = Vec::new();
    let ends = format!("the run ends at {} s", m.t_end);
    for (fm, expected) in m.followers.iter().zip(&cl.ec0) {
        if let Some(e) = *expected {
            rows.push(ClaimRow::judged(
                format!("‖E_c(0)‖ {}", fm.name),
                format!("{e} ± {:e}", cl.ec0_tolerance),
                format!("{:.6}", fm.ec0),
                (fm.ec0 - e).abs() <= cl.ec0_tolerance,
            ));
        }
    }
    // a follower whose data is missing fails: first a row saying when, then every claim whose
    // window the gap falls into
    for fm in &m.followers {
        if let Some(when) = fm.missing_within(f64::NEG_INFINITY, f64::INFINITY) {
            rows.push(ClaimRow::judged(
                format!("data of {} at every step", fm.name),
                "every step".into(),
                format!("missing {when}"),
                false,
            ));
        }
    }
    let gap = |fm: &FollowerMetrics, from: f64| {
        fm.missing_within(from, m.t_end)
            .map(|when| format!("{}: no data {when}", fm.name))
    };
    let after = m.containment_after;
    // a claim over the steps from `from` on, of which there were `samples`: judged by
    // `measure` (what was measured, whether it meets the claim), or not evaluated without samples
    let over = |samples: u64,
                from: f64,
                what: &str,
                quantity: String,
                expected: String,
                measure: &dyn Fn() -> (String, bool)| {
        if samples == 0 {
            ClaimRow::not_evaluated(
                quantity,
                expected,
                format!("no {what} at t ≥ {from} s: {ends}"),
            )
        } else {
            let (measured, pass) = measure();
            ClaimRow::judged(quantity, expected, measured, pass)
        }
    };
    // a follower's claim fails on a gap in its data within the window
    let unless_gap = |fm: &FollowerMetrics, from: f64, claim: (String, bool)| match gap(fm, from) {
        Some(g) => (g, false),
        None => claim,
    };
    if let Some(bound) = cl.containment_bound {
        for fm in &m.followers {
            rows.push(over(
                m.samples.containment,
                after,
                "step",
                format!("max ‖E_c‖ {}, t ≥ {after} s", fm.name),
                format!("< {bound}"),
                &|| {
                    unless_gap(
                        fm,
                        after,
                        (format!("{:.5}", fm.max_ec_after), fm.max_ec_after < bound),
                    )
                },
            ));
        }
    }
    if let Some(bound) = cl.hull_bound {
        let worst = m.followers.iter().max_by(|a, b| {
            a.max_hull_distance_after
                .total_cmp(&b.max_hull_distance_after)
        });
        if let Some(w) = worst {
            rows.push(over(
                m.samples.containment_recorded,
                after,
                "recorded step",
                format!("max distance to the leaders' hull, t ≥ {after} s"),
                format!("< {bound} m (inside)"),
                &|| {
                    let gaps: Vec<String> =
                        m.followers.iter().filter_map(|f| gap(f, after)).collect();
                    if !gaps.is_empty() {
                        return (gaps.join("; "), false);
                    }
                    let d = w.max_hull_distance_after;
                    (format!("{d:.2e} m ({})", w.name), d < bound)
                },
            ));
        }
    }
    if let Some(bound) = cl.estimation_bound {
        let after = m.estimation_after;
        for fm in &m.followers {
            rows.push(over(
                m.samples.estimation,
                after,
                "step",
                format!("max ‖E_e‖ {}, t ≥ {after} s", fm.name),
                format!("≤ {bound}"),
                &|| {
                    unless_gap(
                        fm,
                        after,
                        (format!("{:.5}", fm.max_ee_after), fm.max_ee_after <= bound),
                    )
                },
            ));
        }
    }
    let max_tau = m.fleet_max(|f| f.max_abs_tau);
    rows.push(ClaimRow::judged(
        "max |τ|, all followers, whole run".into(),
        format!("≤ τ_max ({})", fmt_vec(&v.controller.tau_max)),
        format!("{max_tau:.2}"),
        m.followers.iter().all(|f| f.within_bounds),
    ));
    if cl.saturation_free_claimed {
        let after = m.saturation_free_after;
        let n: u64 = m.followers.iter().map(|f| f.saturated_after).sum();
        rows.push(over(
            m.samples.saturation_free,
            after,
            "step",
            format!("saturated input samples, t ≥ {after} s"),
            "0".into(),
            &|| (n.to_string(), n == 0),
        ));
    }
    if let Some(o) = &cl.observer {
        let channel = shoal_core::ETA_CHANNELS[o.channel];
        let err = m.observer_max_error.unwrap_or(f64::NAN);
        rows.push(over(
            m.samples.observer,
            o.after,
            "step",
            format!(
                "max |ω3,{channel} − Q_{channel}| {}, t ≥ {} s",
                m.followers[o.follower].name, o.after
            ),
            format!("< {}", o.bound),
            &|| {
                unless_gap(
                    &m.followers[o.follower],
                    o.after,
                    (format!("{err:.5}"), err < o.bound),
                )
            },
        ));
    }
    // information rows
    for (i, w) in m.saturation.iter().enumerate() {
        let reference = cl
            .saturation_share_reference
            .as_ref()
            .map(|r| format!("{:.0} % (reference)", r[i] * 100.0))
            .unwrap_or_else(|| "—".into());
        let quantity = format!("saturated share {}–{} s", w.from, w.to);
        rows.push(if w.total == 0 || w.from >= w.to {
            ClaimRow::unmeasured(
                quantity,
                reference,
                format!(
                    "the window starts at or after the end of the run, {} s",
                    m.t_end
                ),
            )
        } else {
            ClaimRow::info(quantity, reference, format!("{:.1} %", w.share * 100.0))
        });
    }
    let quantity = format!("max |τ|, t ≥ {after} s");
    rows.push(if m.samples.containment == 0 {
        ClaimRow::unmeasured(
            quantity,
            "—".into(),
            format!("no step at t ≥ {after} s: {ends}"),
        )
    } else {
        ClaimRow::info(
            quantity,
            "—".into(),
            format!("{:.1}", m.fleet_max(|f| f.max_abs_tau_after)),
        )
    });
    let settle = m.fleet_settle_time();
    rows.push(ClaimRow::info(
        format!("all ‖E_c‖ < {} from", m.settle_tolerance),
        "—".into(),
        settle.map_or("never".into(), |s| format!("{s:.2} s")),
    ));
    rows
}

fn fmt_vec(v: &shoal_core::Vec5) -> String {
    if v.iter().all(|&x| x == v[0]) {
        format!("{}", v[0])
    } else {
        format!("{:?}", v.as_slice())
    }
}

#[cfg(test)]
mod tests;
