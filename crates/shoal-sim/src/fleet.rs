//! Fleet assembly and the synchronous step of the in-process simulator.
//!
//! Each step (t_n = n·dt): every leader publishes φ, φ̇; every follower publishes its estimate;
//! then every follower's [`Controller`](shoal_core::Controller) steps on *its own* measurement and *its in-neighbours'*
//! messages of that same step (Jacobi-style), and every plant is integrated over dt. That is the
//! explicit-Euler discretisation of the paper's closed loop (ARCHITECTURE.md at the repository's
//! root shows the data flow). Followers are stepped four at a time in SIMD lanes where they can
//! be (`fleet/lanes.rs`, [`Fleet::set_lanes`]), with the same result bit for bit. A small fleet
//! with a second core steps its followers' estimators with the leaders, ahead on that core, and
//! each controller steps on its estimator's rates ([`Fleet::estimators_stepped_ahead`]): the
//! same messages, summed elsewhere. The simulator alone knows W and η_d = (W ⊗ I5) φ_L, and
//! uses them only to measure E_c and E_e.

use crate::active_graph::ActiveGraph;
use crate::comm::{LinkCounts, NetworkStep, SendSchedule};
use crate::estimators::{EstimatorNetwork, EstimatorNode};
use crate::leaders::{LeaderFeed, SharedFeed, SharedTimeInputs, TimeInputs};
use crate::metrics::{LaneFold, LaneMetrics};
use crate::model::{weight_row, Model};
use crate::vehicle::{desired, desired_position, VehicleSim, VehicleStep};
use shoal_core::blocks::estimator::{EstimatorRates, EstimatorRatesOf};
use shoal_core::controller::StepOutputOf;
use shoal_core::lane::F64x4;
use shoal_core::leader::{leader_state, Leader, LeaderState, Path};
use shoal_core::plant::Integrator;
use shoal_core::Estimate;
use shoal_core::{CoreError, Vec3, Vec5};
use std::sync::Arc;

mod lanes;
use lanes::LaneSet;

/// A run that had to stop: which vehicle, when, and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{vehicle} failed at t = {t:.3} s: {cause}")]
pub struct StepError {
    /// The vehicle's name.
    pub vehicle: String,
    /// Simulated time of the failing step.
    pub t: f64,
    /// What went wrong.
    pub cause: CoreError,
}

/// What one follower did in one step: the columns of `timeseries.csv`. The vehicle's own
/// part is its [`VehicleStep`]; η_d and the errors are what only the whole fleet knows.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FollowerSample {
    /// η, ν, x̂1, τ, τ_s, saturation, Q, ω3, ‖γ‖ at t_n, as the vehicle reported them.
    pub vehicle: VehicleStep,
    /// η_d = (W ⊗ I5) φ_L at t_n (simulator's knowledge, for metrics only).
    pub eta_desired: Vec5,
    /// E_c = x1 − η_d.
    pub ec: Vec5,
    /// E_e = x̂1 − η_d.
    pub ee: Vec5,
}

impl FollowerSample {
    /// A vehicle's step completed with what only the whole fleet knows: η_d.
    pub fn new(step: &VehicleStep, eta_desired: Vec5) -> Self {
        let mut sample = FollowerSample {
            vehicle: *step,
            ..Default::default()
        };
        sample.set_desired(eta_desired);
        sample
    }

    /// Sets η_d and the errors E_c, E_e that follow from it and the vehicle's step.
    #[inline]
    pub fn set_desired(&mut self, eta_desired: Vec5) {
        self.eta_desired = eta_desired;
        self.ec = self.vehicle.eta_earth - eta_desired;
        self.ee = self.vehicle.xhat1 - eta_desired;
    }
}

struct Follower {
    vehicle: VehicleSim,
    /// Index of this follower's disturbance model among the fleet's distinct models.
    dist_group: usize,
    /// A failure of the last step (collected in follower order after a parallel step).
    error: Option<StepError>,
}

/// Where a [`Fleet`] computes its leaders' states and its disturbances' time parts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LeaderFeedChoice {
    /// Ahead on a second thread when the machine has an idle core ([`Fleet::has_idle_core`]),
    /// inline otherwise.
    #[default]
    Auto,
    /// On the stepping thread, one step at a time.
    Inline,
    /// Ahead on a producer thread, in chunks, even on one core.
    Ahead,
}

/// The whole fleet of one run.
pub struct Fleet {
    leader_names: Vec<String>,
    /// The leader states and disturbance time parts: inline, or computed ahead on a second
    /// core for small fleets ([`LeaderFeed`]).
    leaders: LeaderFeed,
    /// Follower names, scenario order.
    names: Vec<String>,
    /// Followers 0 .. `in_lanes`, four to a set (the last of a fleet of 4k + 3 a padded set of
    /// three), stepped in lanes ([`Self::set_lanes`]).
    lane_sets: Vec<LaneSet>,
    /// How many followers the lane sets step.
    in_lanes: usize,
    /// The lane sets' scratch for their blocks' outputs, stepped on the calling thread (every
    /// field is written by each set's step; on the pool each task has its own).
    lane_out: StepOutputOf<shoal_core::lane::F64x4>,
    /// The followers stepped one at a time: those after the lane sets' (all of them when the
    /// fleet does not step in lanes).
    followers: Vec<Follower>,
    /// Whether followers are to be stepped in lanes where they can be (chosen at the first
    /// step).
    lanes: bool,
    /// W (N×M), row-major: row k is what follower k's η_d needs, contiguous in memory.
    w: Vec<f64>,
    integrator: Integrator,
    dt: f64,
    /// Centralised-reference baseline: every controller is given η_d, η̇_d.
    centralised: bool,
    parallel: bool,
    /// Where the leaders are computed: chosen at the first step, or forced.
    leader_feed: LeaderFeedChoice,
    /// Per step, the time parts of the distinct disturbance models (`Follower::dist_group`),
    /// when the feed computes them here (a feed reading a chunk or a table leaves them there:
    /// [`LeaderFeed::current`]).
    time_parts: Vec<Option<Vec5>>,
    step_index: u64,
    /// Per step, the leader states, when the feed computes them here (as `time_parts`).
    leader_states: Vec<LeaderState>,
    estimates: Vec<Estimate>,
    samples: Vec<FollowerSample>,
    /// The network and the active graph, when they are not the ideal ones.
    network: Option<Box<FleetNetwork>>,
}

/// What a fleet on a network other than the ideal one keeps besides its followers' inboxes:
/// the senders' schedules, the followers' positions of the step, the leaders' φ̈ (for
/// receivers that predict), and the active graph.
struct FleetNetwork {
    follower_send: Vec<SendSchedule>,
    leader_send: Vec<SendSchedule>,
    positions: Vec<Vec3>,
    leader_accel: LeaderAccelerations,
    graph: ActiveGraph,
}

impl FleetNetwork {
    fn new(v: &Model, w: Vec<f64>) -> Self {
        let (follower_send, leader_send) = v.send_schedules();
        FleetNetwork {
            follower_send,
            leader_send,
            positions: vec![Vec3::zeros(); v.followers.len()],
            leader_accel: LeaderAccelerations::new(v),
            graph: ActiveGraph::new(&v.topology, v.schedule.clone(), v.range, w),
        }
    }
}

/// The leaders' φ̈ that their messages carry for receivers that predict (none otherwise):
/// at each leader's sending steps, the central difference of its exact φ̇ over ±1 ms. The
/// in-process fleet and the networked leaders use this one computation.
#[derive(Clone)]
pub struct LeaderAccelerations {
    /// The leaders' paths, when some receiver predicts their states.
    paths: Option<Vec<Arc<dyn Path>>>,
    send: Vec<SendSchedule>,
    accel: Vec<Vec5>,
}

impl LeaderAccelerations {
    /// For the leaders of `v`: empty unless its receivers predict.
    pub fn new(v: &Model) -> Self {
        let predict = v
            .communication
            .as_ref()
            .is_some_and(|c| c.receiver.compensation == crate::comm::Compensation::Predict);
        let m = v.leaders.len();
        LeaderAccelerations {
            paths: predict.then(|| v.leaders.iter().map(|l| l.path.clone()).collect()),
            send: v.send_schedules().1,
            accel: vec![Vec5::zeros(); if predict { m } else { 0 }],
        }
    }

    /// φ̈ of every leader sending at step n, time t (a leader not sending keeps its last).
    pub fn update(&mut self, n: u64, t: f64) {
        let Some(paths) = &self.paths else {
            return;
        };
        let h = 1e-3;
        for ((accel, path), send) in self.accel.iter_mut().zip(paths).zip(&self.send) {
            if !send.sends_at(n) {
                continue;
            }
            let rate = |t: f64| leader_state(&path.sample(t), t, None).map(|s| s.phi_dot);
            if let (Ok(after), Ok(before)) = (rate(t + h), rate(t - h)) {
                let mut a = (after - before) / (2.0 * h);
                // ψ̇ needs no unwrapping, but a heading through ±180° between the samples would
                // make its difference meaningless: keep the last acceleration then
                if a.iter().all(|x| x.is_finite()) {
                    std::mem::swap(accel, &mut a);
                }
            }
        }
    }

    /// Per leader, φ̈ as last updated; empty when nobody predicts.
    pub fn get(&self) -> &[Vec5] {
        &self.accel
    }
}

impl Fleet {
    /// Builds the fleet of a scenario's model with the paper's initial conditions.
    pub fn new(v: &Model) -> Self {
        let topo = &v.topology;
        let w = v.weights_row_major();
        let network = (!v.ideal_network()).then(|| Box::new(FleetNetwork::new(v, w.clone())));
        let followers = (0..v.followers.len())
            .map(|k| Follower {
                vehicle: VehicleSim::new(v, k),
                dist_group: 0, // set below
                error: None,
            })
            .collect::<Vec<_>>();
        let mut followers = followers;
        // followers sharing one disturbance model (the usual case) share its time part
        let (dist_groups, index) =
            crate::model::distinct_models(followers.iter().map(|f| f.vehicle.disturbance()));
        for (f, k) in followers.iter_mut().zip(index) {
            f.dist_group = k;
        }
        let n = followers.len();
        let m = v.leaders.len();
        Fleet {
            leader_names: topo.leader_names().to_vec(),
            names: v.followers.iter().map(|f| f.name.clone()).collect(),
            lane_sets: Vec::new(),
            in_lanes: 0,
            lane_out: StepOutputOf::default(),
            lanes: true,
            time_parts: vec![None; dist_groups.len()],
            leaders: LeaderFeed::Inline(TimeInputs::new(
                v.leaders
                    .iter()
                    .map(|l| Leader::new(l.path.clone()))
                    .collect(),
                dist_groups,
            )),
            followers,
            w,
            integrator: v.simulation.integrator,
            dt: v.simulation.dt,
            centralised: v.controller.reference == shoal_core::params::Reference::Centralised,
            parallel: true,
            leader_feed: LeaderFeedChoice::Auto,
            step_index: 0,
            leader_states: vec![LeaderState::default(); m],
            estimates: vec![Estimate::default(); n],
            samples: vec![FollowerSample::default(); n],
            network,
        }
    }

    /// Per follower, what each of its in-edges counted (graph order), on a network other than
    /// the ideal one.
    pub fn link_counts(&self) -> Option<Vec<Vec<LinkCounts>>> {
        self.network.as_ref()?;
        Some(
            self.followers
                .iter()
                .map(|f| {
                    f.vehicle
                        .inbox()
                        .map_or_else(Vec::new, |i| i.counts().copied().collect())
                })
                .collect(),
        )
    }

    /// Per follower, per in-edge (graph order): the age (s) of the newest message held at the
    /// last step, NaN before the first; `None` on the ideal network.
    pub fn link_ages(&self) -> Option<impl Iterator<Item = &[f64]>> {
        self.network.as_ref()?;
        Some(
            self.followers
                .iter()
                .map(|f| f.vehicle.inbox().map_or(&[][..], |i| i.ages())),
        )
    }

    /// Follower names.
    pub fn follower_names(&self) -> impl Iterator<Item = &str> {
        self.names.iter().map(String::as_str)
    }

    /// Leader names.
    pub fn leader_names(&self) -> &[String] {
        &self.leader_names
    }

    /// Time of the next step.
    pub fn time(&self) -> f64 {
        self.step_index as f64 * self.dt
    }

    /// The samples of the last step, per follower.
    pub fn samples(&self) -> &[FollowerSample] {
        // (a padded lane set's fourth lane writes one more, after them)
        &self.samples[..self.names.len()]
    }

    /// The leader states of the last step.
    pub fn leader_states(&self) -> &[LeaderState] {
        let own = (&self.leader_states[..], &self.time_parts[..]);
        self.leaders.current(own).states
    }

    /// Steps followers on rayon's pool when there are at least this many (and parallel stepping
    /// is on): below it a step is too short to pay for the fork-join.
    pub const PARALLEL_THRESHOLD: usize = 256;

    /// Turns parallel follower stepping on or off (on by default). Results are bit-identical
    /// either way: every follower reads the same step's messages and writes only its own state.
    pub fn set_parallel(&mut self, on: bool) {
        self.parallel = on;
    }

    /// True when this fleet steps its followers on rayon's pool: parallel stepping is on and it
    /// has at least [`Self::PARALLEL_THRESHOLD`] followers. Such a fleet is best stepped from
    /// one of the pool's threads (inside `rayon::scope`, `ThreadPool::install` or a parallel
    /// job), as [`crate::run::run`] does: from any other thread every step hands the followers
    /// over to the pool and sleeps until they are done.
    pub fn steps_on_the_pool(&self) -> bool {
        self.parallel && self.names.len() >= Self::PARALLEL_THRESHOLD
    }

    /// True when this fleet leaves a core idle: parallel stepping is on but the fleet is too
    /// small for it, the machine has a second core, and the run is not itself a task of a
    /// parallel job (a sweep or a comparison, which keeps every core busy already). The leaders
    /// (computed ahead) and, in [`crate::run::run`], the recorded steps (hull distances, CSV)
    /// then use that core.
    pub fn has_idle_core(&self) -> bool {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let small = self.names.len() < Self::PARALLEL_THRESHOLD;
        let in_pool = rayon::current_thread_index().is_some();
        self.parallel && small && cores >= 2 && !in_pool
    }

    /// Turns the stepping of followers in lanes on or off (on by default); call it before the
    /// first step, at which the fleet forms its lane sets (later it changes nothing). With it, a fleet on the ideal network, integrated by explicit Euler,
    /// with the distributed reference, steps its followers four at a time in the lanes of one
    /// set (the rest: three in a padded set, whose fourth lane repeats the first; one or two
    /// one at a time); otherwise, or with it off, every
    /// follower is stepped alone. The results are bit-identical either way: a lane's
    /// arithmetic is its follower's, operation for operation (shoal-core's `lane` module).
    pub fn set_lanes(&mut self, on: bool) {
        self.lanes = on;
    }

    /// How many followers are stepped in lanes (known from the first step on).
    pub fn followers_in_lanes(&self) -> usize {
        self.in_lanes
    }

    /// The followers left over after the sets of four that go into a padded set: three (one
    /// set costs less than three followers stepped alone, not less than one or two).
    const PADDED: usize = 3;

    /// At the first step: gathers followers into lane sets of four, in scenario order, and
    /// the last three (of a fleet of 4k + 3) into a padded set, when lanes are on and every
    /// follower can be stepped in them.
    fn choose_lanes(&mut self) {
        let eligible = self.lanes
            && self.network.is_none()
            && self.integrator == Integrator::Euler
            && self
                .followers
                .iter()
                .all(|f| !f.vehicle.controller().needs_its_own_step());
        if !eligible || !self.lane_sets.is_empty() {
            return;
        }
        let n = self.followers.len();
        let in_lanes = match n % 4 {
            Self::PADDED => n,
            rest => n - rest,
        };
        let (w, m) = (&self.w, self.leader_states.len());
        let mut shared = Vec::new();
        self.lane_sets = self.followers[..in_lanes]
            .chunks(4)
            .enumerate()
            .map(|(j, set)| LaneSet::new(4 * j, set, (w, m), &mut shared))
            .collect();
        self.followers.drain(..in_lanes);
        self.in_lanes = in_lanes;
        if in_lanes % 4 == Self::PADDED {
            // the padded set's fourth sample, which nothing reads
            self.samples.push(FollowerSample::default());
        }
    }

    /// Forces where the leaders' states and the disturbances' time parts are computed, or leaves
    /// it to the fleet ([`LeaderFeedChoice::Auto`], the default). Effective from the first step
    /// on; the results are bit-identical either way.
    pub fn set_leader_feed(&mut self, choice: LeaderFeedChoice) {
        self.leader_feed = choice;
    }

    /// True when the leaders are being computed ahead on another thread (known from the first
    /// step on).
    pub fn leaders_computed_ahead(&self) -> bool {
        matches!(self.leaders, LeaderFeed::Ahead(_))
    }

    /// True when the followers' estimators (9) are stepped with the leaders, ahead on their
    /// thread, and each follower's controller steps on its estimator's rates (known from the
    /// first step on): with the leaders computed ahead, on the ideal network, with the
    /// distributed reference and every follower's estimate started. An estimator hears only
    /// its in-neighbours' estimates and the leaders, never a vehicle, so the network of them
    /// can run ahead of the vehicles; the results are the same bit for bit.
    pub fn estimators_stepped_ahead(&self) -> bool {
        self.leaders.steps_estimators()
    }

    /// The leaders' states and the disturbances' time parts of steps 0 ..= `steps` of this
    /// fleet, computed now (at most `max_bytes` of them), for other fleets of the same leaders,
    /// dt and disturbance groups to read instead of computing them ([`Self::share_time_inputs`]).
    /// Call it before the first step; `None` after it.
    pub fn shared_time_inputs(&self, steps: u64, max_bytes: usize) -> Option<SharedTimeInputs> {
        match &self.leaders {
            LeaderFeed::Inline(inputs) if self.step_index == 0 => Some(SharedTimeInputs::new(
                inputs.clone(),
                self.dt,
                steps,
                max_bytes,
            )),
            _ => None,
        }
    }

    /// Reads the leaders' states and the disturbances' time parts from `table` instead of
    /// computing them, if it fits this fleet (the same leaders, dt and disturbance groups: its
    /// first row is checked bit for bit) and the fleet has not stepped yet; returns whether it
    /// does. The results are the same bit for bit.
    pub fn share_time_inputs(&mut self, table: &Arc<SharedTimeInputs>) -> bool {
        let fits = match &self.leaders {
            LeaderFeed::Inline(inputs) => self.step_index == 0 && table.fits(inputs, self.dt),
            _ => false,
        };
        if fits {
            self.leaders = LeaderFeed::Shared(Box::new(SharedFeed::new(table.clone())));
        }
        fits
    }

    /// Whether the fleet reads a [`SharedTimeInputs`] table.
    pub fn reads_shared_time_inputs(&self) -> bool {
        matches!(self.leaders, LeaderFeed::Shared(_))
    }

    /// Before the first step: whether a fleet too small for parallel follower stepping, with
    /// parallelism on, a second core and not itself running inside a parallel job, is to
    /// compute its leaders ahead on that core (unless [`Self::set_leader_feed`] forced the
    /// choice).
    fn leaders_ahead(&self) -> bool {
        match self.leader_feed {
            LeaderFeedChoice::Auto => self.has_idle_core(),
            LeaderFeedChoice::Inline => false,
            LeaderFeedChoice::Ahead => true,
        }
    }

    /// Before the first step and the lane sets: the followers' estimators as one network
    /// ([`Self::estimators_stepped_ahead`]), when they can be stepped on their own.
    fn estimator_network(&self) -> Option<EstimatorNetwork> {
        let on_their_own = self.network.is_none()
            && !self.centralised
            && self
                .followers
                .iter()
                .all(|f| !f.vehicle.controller().needs_its_own_step());
        on_their_own.then(|| {
            let nodes = self.followers.iter().map(|f| {
                let (v, c) = (&f.vehicle, f.vehicle.controller());
                let (leader_weights, follower_weights) = c.in_weights();
                EstimatorNode {
                    estimator: &c.blocks().estimator,
                    leader_in: (v.leader_in(), leader_weights),
                    follower_in: (v.follower_in(), follower_weights),
                }
            });
            EstimatorNetwork::new(nodes, self.dt)
        })
    }

    /// At the first step, after the lane sets are made: the leaders (and with `estimators`,
    /// the followers' estimators, their rows laid out for the lane sets) computed ahead on a
    /// producer thread, if `ahead`.
    fn choose_leader_feed(&mut self, ahead: bool, estimators: Option<EstimatorNetwork>) {
        if ahead {
            let none = LeaderFeed::Inline(TimeInputs::default());
            let feed = std::mem::replace(&mut self.leaders, none);
            let sets = self.lane_sets.iter().map(LaneSet::lanes).collect();
            let estimators = estimators.map(|net| net.laid_out(sets, self.in_lanes));
            self.leaders = match feed {
                LeaderFeed::Inline(inputs) => LeaderFeed::ahead(inputs, self.dt, estimators),
                // (already chosen, by a first step that failed, or a sweep's shared table)
                feed => feed,
            };
        }
    }

    /// One synchronous step at t_n: computes every follower's sample at t_n, then advances.
    pub fn step(&mut self) -> Result<(), StepError> {
        self.step_with(Diagnostics::All)
    }

    /// [`Self::step`] computing the samples' true composite disturbance Q and ‖γ‖ only for the
    /// followers `diagnostics` names (the others' hold NaN): no step needs them, only what is
    /// recorded or measured from them ([`crate::run::Analysis::diagnostics`] says which).
    pub fn step_with(&mut self, diagnostics: Diagnostics) -> Result<(), StepError> {
        self.step_inner(diagnostics, None).map(|_| ())
    }

    /// [`Self::step_with`], the followers in lane sets folding their metrics into `fold` (its
    /// sets, one per lane set, sized here at the first step) as they step: of their samples
    /// only those of the followers `diagnostics` names are written (the others hold an earlier
    /// step's). Returns their saturated channel-samples.
    pub(crate) fn step_folding(
        &mut self,
        diagnostics: Diagnostics,
        fold: LaneFold<'_>,
    ) -> Result<u64, StepError> {
        self.step_inner(diagnostics, Some(fold))
    }

    fn step_inner(
        &mut self,
        diagnostics: Diagnostics,
        fold: Option<LaneFold<'_>>,
    ) -> Result<u64, StepError> {
        let t = self.time();
        if self.step_index == 0 {
            let ahead = self.leaders_ahead();
            let estimators = ahead.then(|| self.estimator_network()).flatten();
            self.choose_lanes();
            self.choose_leader_feed(ahead, estimators);
        }
        self.leaders
            .next(t, &mut self.leader_states, &mut self.time_parts)
            .map_err(|(j, cause)| StepError {
                vehicle: self.leader_names[j].clone(),
                t,
                cause,
            })?;
        let row = self
            .leaders
            .current((&self.leader_states, &self.time_parts));
        let (leader_states, time_parts) = (row.states, row.time_parts);
        let in_lanes = self.followers_in_lanes();
        // (stepped ahead, the estimators hand every follower its rates: nobody reads these)
        if row.rates.is_none() {
            for (set, out) in self.lane_sets.iter().zip(self.estimates.chunks_mut(4)) {
                set.publish(out);
            }
            for (f, e) in self.followers.iter().zip(&mut self.estimates[in_lanes..]) {
                *e = f.vehicle.estimate();
            }
        }
        let n = self.step_index;
        if let Some(net) = &mut self.network {
            for (p, f) in net.positions.iter_mut().zip(&self.followers) {
                *p = f.vehicle.position();
            }
            net.graph.update(n, leader_states, &net.positions);
            net.leader_accel.update(n, t);
        }
        let network = self.network.as_ref().map(|net| NetworkStep {
            n,
            dt: self.dt,
            follower_send: &net.follower_send,
            leader_send: &net.leader_send,
            leaders: leader_states,
            leader_accel: net.leader_accel.get(),
            estimates: &self.estimates,
            positions: &net.positions,
            active: net.graph.active(),
            leader_stamps: &[],
            follower_stamps: &[],
        });
        let failed = std::sync::atomic::AtomicBool::new(false);
        let ctx = StepContext {
            failed: &failed,
            time_parts,
            t,
            dt: self.dt,
            leader_states,
            estimates: &self.estimates,
            rates: row.rates,
            in_lanes,
            w: self
                .network
                .as_ref()
                .map_or(&self.w[..], |net| net.graph.w()),
            centralised: self.centralised,
            integrator: self.integrator,
            diagnostics,
            network: network.as_ref(),
            names: &self.names,
        };
        let on_the_pool = self.steps_on_the_pool();
        // (the sets' samples: four each, a padded set's fourth after the fleet's)
        let (lane_samples, own_samples) = self.samples.split_at_mut(4 * self.lane_sets.len());
        let fold = fold.map(|LaneFold { step, sets }| {
            if sets.len() != self.lane_sets.len() {
                debug_assert_eq!(n, 0, "lane metrics sized after the first step");
                sets.resize_with(self.lane_sets.len(), LaneMetrics::default);
            }
            (step, sets)
        });
        let mut lane_saturated = 0;
        if on_the_pool {
            use rayon::prelude::*;
            let sets = self.lane_sets.par_iter_mut();
            let sets = sets.zip(lane_samples.par_chunks_exact_mut(4));
            match fold {
                Some((step, metrics)) => {
                    lane_saturated = sets
                        .zip(metrics.par_iter_mut())
                        .map_init(StepOutputOf::default, |out, ((set, samples), m)| {
                            four(samples).map_or(0, |s| set.step(s, &ctx, out, Some((&step, m))))
                        })
                        .sum();
                }
                None => sets.for_each_init(StepOutputOf::default, |out, (set, samples)| {
                    if let Some(samples) = four(samples) {
                        set.step(samples, &ctx, out, None);
                    }
                }),
            }
            self.followers
                .par_iter_mut()
                .zip(own_samples.par_iter_mut())
                .enumerate()
                .for_each(|(j, (f, sample))| f.step(in_lanes + j, sample, &ctx));
        } else {
            let out = &mut self.lane_out;
            let sets = self.lane_sets.iter_mut();
            let sets = sets.zip(lane_samples.chunks_exact_mut(4));
            match fold {
                Some((step, metrics)) => {
                    for ((set, samples), m) in sets.zip(metrics.iter_mut()) {
                        if let Some(samples) = four(samples) {
                            lane_saturated += set.step(samples, &ctx, out, Some((&step, m)));
                        }
                    }
                }
                None => {
                    for (set, samples) in sets {
                        if let Some(samples) = four(samples) {
                            set.step(samples, &ctx, out, None);
                        }
                    }
                }
            }
            for (j, (f, sample)) in self.followers.iter_mut().zip(own_samples).enumerate() {
                f.step(in_lanes + j, sample, &ctx);
            }
        }
        // the first failure in follower order, whatever the thread count (looked for only when
        // there is one: the scan would read a cache line of every follower at every step)
        if failed.into_inner() {
            let in_sets = self.lane_sets.iter_mut().find_map(|s| s.error.take());
            if let Some(e) =
                in_sets.or_else(|| self.followers.iter_mut().find_map(|f| f.error.take()))
            {
                return Err(e);
            }
        }
        self.step_index += 1;
        Ok(lane_saturated)
    }
}

/// Whether work over `n` followers, from `from` of them, is spread over rayon's pool: only when
/// the caller runs on the pool, as a large fleet's step loop does ([`crate::run::run`]), whose
/// other threads would otherwise wait for it. (Off the pool the work stays one loop: a small
/// fleet's helper threads already use the other cores.)
pub(crate) fn spread_over_the_pool(n: usize, from: usize) -> bool {
    n >= from && rayon::current_thread_index().is_some()
}

/// A lane set's four samples as an array (whose writes need no length check per lane), from
/// `chunks_exact_mut(4)`: never `None`.
#[inline(always)]
fn four(samples: &mut [FollowerSample]) -> Option<&mut [FollowerSample; 4]> {
    samples.try_into().ok()
}

/// What every follower reads during one step (the same for all: Jacobi-style).
struct StepContext<'a> {
    /// Set by a follower whose step fails.
    failed: &'a std::sync::atomic::AtomicBool,
    t: f64,
    dt: f64,
    leader_states: &'a [LeaderState],
    estimates: &'a [Estimate],
    /// The followers' estimator rates, when their estimators are stepped ahead (per lane set,
    /// then per follower alone); `estimates` are then not read.
    rates: Option<(&'a [EstimatorRatesOf<F64x4>], &'a [EstimatorRates])>,
    /// Followers in lane sets (the first follower stepped alone).
    in_lanes: usize,
    time_parts: &'a [Option<Vec5>],
    w: &'a [f64],
    centralised: bool,
    integrator: Integrator,
    diagnostics: Diagnostics,
    network: Option<&'a NetworkStep<'a>>,
    /// Follower names, scenario order (a failing step names its vehicle).
    names: &'a [String],
}

impl StepContext<'_> {
    /// Follower k's row of W (what its η_d needs).
    #[inline]
    fn w_row(&self, k: usize) -> &[f64] {
        weight_row(self.w, self.leader_states.len(), k)
    }
}

/// Which followers' samples of a step carry the diagnostics nothing in the step needs: the
/// true composite disturbance Q and ‖γ‖.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Diagnostics {
    /// Every follower's (what [`Fleet::step`] computes).
    All,
    /// Only this follower's (index in scenario order).
    One(usize),
    /// No follower's.
    None,
}

impl Diagnostics {
    /// Whether follower `k`'s sample carries them.
    #[inline]
    pub fn includes(self, k: usize) -> bool {
        match self {
            Diagnostics::All => true,
            Diagnostics::One(i) => i == k,
            Diagnostics::None => false,
        }
    }
}

impl Follower {
    /// Steps this follower; a failure is left in `self.error`.
    fn step(&mut self, k: usize, sample: &mut FollowerSample, ctx: &StepContext) {
        if let Err(cause) = self.try_step(k, sample, ctx) {
            ctx.failed.store(true, std::sync::atomic::Ordering::Relaxed);
            self.error = Some(StepError {
                vehicle: self.vehicle.name().to_string(),
                t: ctx.t,
                cause,
            });
        }
    }

    fn try_step(
        &mut self,
        k: usize,
        sample: &mut FollowerSample,
        ctx: &StepContext,
    ) -> Result<(), CoreError> {
        let w_row = ctx.w_row(k);
        let reference = ctx.centralised.then(|| desired(w_row, ctx.leader_states));
        let time_part = ctx.time_parts[self.dist_group].as_ref();
        let diagnostics = ctx.diagnostics.includes(k);
        match ctx.rates {
            // its estimator stepped ahead: its rates (on the ideal network, distributed)
            Some((_, alone)) => self.vehicle.step_with_estimator_rates_into(
                ctx.t,
                ctx.dt,
                ctx.integrator,
                &alone[k - ctx.in_lanes],
                time_part,
                diagnostics,
                &mut sample.vehicle,
            )?,
            // the in-neighbours' messages are read in place from this step's shared arrays
            None => self.vehicle.step_into(
                ctx.t,
                ctx.dt,
                ctx.integrator,
                ctx.leader_states,
                ctx.estimates,
                time_part,
                reference,
                diagnostics,
                ctx.network,
                &mut sample.vehicle,
            )?,
        }
        sample.set_desired(match reference {
            Some((eta_desired, _)) => eta_desired,
            None => desired_position(w_row, ctx.leader_states),
        });
        Ok(())
    }
}
