//! Four followers stepped at once, one per lane of [`F64x4`]: the controller's blocks, J(η) and
//! the plant's Euler step are the one-follower code over the lane type (shoal-core's
//! `…Of<T>` types), so every lane's sample and state are its follower's own bit for bit.
//! A set holds its state alone; its gains and models are a table shared by the sets that have
//! the same ([`SetGains`]). What is not arithmetic on the lanes stays per follower: the sums of
//! (9) over its in-neighbours' messages, a disturbance model its set does not share (evaluated
//! at its own ν), the diagnostics it records.

use super::{Follower, FollowerSample, StepContext, StepError};
use crate::estimators::{edge_list, sums_over};
use crate::metrics::{LaneMetrics, StepFlags};
use crate::model::weight_row;
use crate::vehicle::desired_position_in;
use shoal_core::blocks::estimator::{sums_in_lanes, InNeighbourSums};
use shoal_core::controller::{blocks_in_lanes, earth_velocity_in_lanes, ControlBlocksOf};
use shoal_core::controller::{ControlBlocks, ControlStateOf, StepOutputOf};
use shoal_core::disturbance::DisturbanceModel;
use shoal_core::lane::{gather5, lane5, scatter5, F64x4, Lane, LaneFault, LaneMask};
use shoal_core::lane::{LowestLaneFault, OnFault, StopAtFault, Vec5Of};
use shoal_core::plant::PlantLanes;
use shoal_core::vehicle::composite_disturbance_from_rates;
use shoal_core::{Estimate, Vec5};
use std::sync::Arc;

/// Followers `first .. first + 4` (scenario order), stepped in the lanes of one set; or, in a
/// padded set, the three followers `first .. first + 3` and in lane 3 a copy of lane 0 (its
/// follower's gains, models, in-neighbours and state), whose results nothing reads: three
/// followers cost a quarter less in one set than each alone.
pub(super) struct LaneSet {
    /// Per lane, the follower it steps (a padded set's lane 3: lane 0's).
    own: [usize; 4],
    /// How many of its lanes are followers of their own: 4, or 3 in a padded set.
    real: usize,
    /// The blocks' gains and the plants' models, shared by the sets that have the same.
    gains: Arc<SetGains>,
    /// What the blocks change as they step.
    state: ControlStateOf<F64x4>,
    /// The plants' state.
    eta_earth: Vec5Of<F64x4>,
    nu_body: Vec5Of<F64x4>,
    /// Per lane, its in-neighbour leaders and followers as (index, weight), in inbox order.
    leader_in: [Box<[(usize, f64)]>; 4],
    follower_in: [Box<[(usize, f64)]>; 4],
    disturbances: [Arc<dyn DisturbanceModel>; 4],
    /// Per lane, the index of its disturbance model among the fleet's distinct ones.
    dist_groups: [usize; 4],
    /// The four lanes have one model (one group): evaluated over the lanes
    /// (`DisturbanceModel::force_in_lanes`).
    one_model: bool,
    /// Per leader j, the four followers' weights w_kj (their rows of W, for η_d).
    w_columns: Box<[F64x4]>,
    /// A failure of the last step (collected in follower order after a parallel step).
    pub(super) error: Option<StepError>,
}

/// What a lane set reads at every step and never changes: its four followers' gains, options
/// and nominal models (its blocks), their vehicles' models (its plants) and the nominal models'
/// M⁻¹, for the true composite disturbance Q. The blocks' and plants' own state is held at
/// zero and never read: each set's state is its own ([`LaneSet`]). Sets of the same gains and
/// models (a fleet of one vehicle type has one) share one, which a step then reads from the
/// cache instead of a kilobyte of its own per follower.
#[derive(PartialEq)]
pub(super) struct SetGains {
    blocks: ControlBlocksOf<F64x4>,
    plant: PlantLanes,
    nominal_inverse_mass: Vec5Of<F64x4>,
}

/// How many distinct [`SetGains`] a fleet's sets are matched against when they are made: a
/// fleet of more distinct ones (every follower its own gains) shares none beyond these.
pub(super) const SHARED_GAINS: usize = 16;

impl LaneSet {
    /// The set of the four followers `set` (followers `first ..` of the fleet), at their
    /// current state, or of three in a padded set, whose lane 3 is a copy of lane 0. Every
    /// vehicle must be one a lane set can step (on the ideal network, no step of its own:
    /// [`shoal_core::Controller::needs_its_own_step`]); `w` is the fleet's W (row-major, `m`
    /// leaders). Its gains are one of `shared` if that holds the same, and added to it if not
    /// (while it holds fewer than [`SHARED_GAINS`]).
    pub(super) fn new(
        first: usize,
        set: &[Follower],
        (w, m): (&[f64], usize),
        shared: &mut Vec<Arc<SetGains>>,
    ) -> Self {
        let real = set.len();
        debug_assert!(real == 3 || real == 4, "{real} followers in a lane set");
        // per lane, its follower in `set` (a padded set's lane 3 repeats lane 0)
        let of: [usize; 4] = std::array::from_fn(|i| if i < real { i } else { 0 });
        let vehicles = of.map(|i| &set[i].vehicle);
        let dist_groups = of.map(|i| set[i].dist_group);
        let w_rows = of.map(|i| weight_row(w, m, first + i));
        let blocks: [&ControlBlocks; 4] = vehicles.map(|v| v.controller().blocks());
        let mut gains = SetGains {
            blocks: blocks_in_lanes(blocks),
            plant: PlantLanes::gather(vehicles.map(|v| v.plant_sim().plant())),
            nominal_inverse_mass: gather5(vehicles.map(|v| v.plant_sim().nominal_inverse_mass())),
        };
        let state = gains.blocks.state();
        let (eta_earth, nu_body) = (gains.plant.eta_earth, gains.plant.nu_body);
        gains.blocks.set_state(&ControlStateOf::default());
        (gains.plant.eta_earth, gains.plant.nu_body) = Default::default();
        let gains = match shared.iter().find(|g| ***g == gains) {
            Some(same) => same.clone(),
            None => {
                let gains = Arc::new(gains);
                if shared.len() < SHARED_GAINS {
                    shared.push(gains.clone());
                }
                gains
            }
        };
        LaneSet {
            own: of.map(|i| first + i),
            real,
            gains,
            state,
            eta_earth,
            nu_body,
            leader_in: vehicles.map(|v| edge_list(v.leader_in(), v.controller().in_weights().0)),
            follower_in: vehicles
                .map(|v| edge_list(v.follower_in(), v.controller().in_weights().1)),
            disturbances: vehicles.map(|v| v.disturbance().clone()),
            dist_groups,
            one_model: dist_groups.iter().all(|&g| g == dist_groups[0]),
            w_columns: (0..w_rows[0].len())
                .map(|j| F64x4(w_rows.map(|row| row[j])))
                .collect(),
            error: None,
        }
    }

    /// Per lane, the follower it steps (a padded set's lane 3: lane 0's).
    pub(super) fn lanes(&self) -> [usize; 4] {
        self.own
    }

    /// Writes the estimates its followers broadcast at the start of the next step into `out`
    /// (their slots of the fleet's array: four, or a padded set's three).
    #[inline]
    pub(super) fn publish(&self, out: &mut [Estimate]) {
        let est = &self.state.estimate;
        scatter5(&est.xhat1, out.iter_mut().map(|e| &mut e.xhat1));
        scatter5(&est.xhat2, out.iter_mut().map(|e| &mut e.xhat2));
    }

    /// Steps the four followers; a failure is left in `self.error`, naming the lowest lane
    /// that failed, with its first failing check (in the order of one follower's step: its
    /// measurement, its command, its γ, its plant): the follower the fleet names when the same
    /// followers are stepped alone, each stopped at its own first failure. `samples` are the
    /// four followers' samples.
    ///
    /// The step ends at the first failed check ([`StopAtFault`]), which finds the lowest lane
    /// failing that check. A lower lane may still fail a later one, so the checks are then run
    /// for every lane ([`LowestLaneFault`]), only in this rare case: before the blocks
    /// advance (measurement, command), the step again from the same state; after (γ, plant),
    /// the plant's step, which a failing check leaves undone. A failed set's state is what
    /// that left.
    ///
    /// `out` is scratch for the blocks' outputs, every field of which the step writes (one for
    /// many sets: zeroing a new one for each set was a memset of 1.5 KB per step).
    ///
    /// With `metrics`, the step folds its followers' metrics into them (returning their
    /// saturated channel-samples) and writes the samples of the followers the step's
    /// diagnostics name, only; without, it writes all four at every step (and returns 0).
    #[inline]
    pub(super) fn step(
        &mut self,
        samples: &mut [FollowerSample; 4],
        ctx: &StepContext,
        out: &mut StepOutputOf<F64x4>,
        metrics: Option<(&StepFlags, &mut LaneMetrics)>,
    ) -> u64 {
        match self.try_step(samples, ctx, out, &mut StopAtFault, metrics) {
            Ok(saturated) => saturated,
            Err(failed) => {
                self.fail(failed, samples, ctx, out);
                0
            }
        }
    }

    #[cold]
    #[inline(never)]
    fn fail(
        &mut self,
        failed: Failed,
        samples: &mut [FollowerSample; 4],
        ctx: &StepContext,
        out: &mut StepOutputOf<F64x4>,
    ) {
        let fault = match failed {
            Failed::Unchanged(first) => {
                let mut lowest = LowestLaneFault::default();
                let again = self.try_step(samples, ctx, out, &mut lowest, None);
                // (with every fault kept, the step itself goes through)
                debug_assert!(again.is_ok());
                lowest.into_result().err().unwrap_or(first)
            }
            Failed::Advanced(lowest) => lowest,
        };
        ctx.failed.store(true, std::sync::atomic::Ordering::Relaxed);
        self.error = Some(StepError {
            vehicle: ctx.names[self.own[fault.lane]].clone(),
            t: ctx.t,
            cause: fault.error,
        });
    }

    /// The step; a failed check goes to `on_fault`. A fault found once the blocks have
    /// advanced is completed here with the plant's checks of every lane (lanes below it may
    /// fail only there). The metrics are folded in only by a step that went through.
    #[inline(always)]
    fn try_step<P: OnFault>(
        &mut self,
        samples: &mut [FollowerSample; 4],
        ctx: &StepContext,
        out: &mut StepOutputOf<F64x4>,
        on_fault: &mut P,
        metrics: Option<(&StepFlags, &mut LaneMetrics)>,
    ) -> Result<u64, Failed> {
        let dt = F64x4::splat(ctx.dt);
        let gains = &*self.gains;
        let (eta, nu) = (self.eta_earth, self.nu_body);
        // the controller: (9)'s rates, stepped ahead with the leaders or here from the sums
        // over each follower's in-neighbours at its estimate of this step (the one it
        // published), where its messages are, and the signs in lanes; (19)–(35) in lanes
        let (attitude, x2) =
            earth_velocity_in_lanes(&eta, &nu, on_fault).map_err(Failed::Unchanged)?;
        let own_rates;
        let rates = match ctx.rates {
            // (sets of four from follower 0 on: this one is set own[0] / 4)
            Some((sets, _)) => &sets[self.own[0] / 4],
            None => {
                // (a loop, not `array::from_fn`, whose closure is not inlined)
                let mut sums = [InNeighbourSums::default(); 4];
                for (i, sum) in sums.iter_mut().enumerate() {
                    *sum = sums_over(
                        &ctx.estimates[self.own[i]],
                        (&self.leader_in[i], ctx.leader_states),
                        (&self.follower_in[i], |f| &ctx.estimates[f]),
                    );
                }
                let sums = sums_in_lanes(sums.each_ref());
                let estimator = &gains.blocks.estimator;
                own_rates = estimator.rates_from_sums_at(&self.state.estimate, &sums, dt);
                &own_rates
            }
        };
        let x = (&eta, &x2);
        let state = &mut self.state;
        (gains.blocks)
            .step_from_rates_at(state, x, &attitude, rates, dt, out, on_fault)
            .map_err(Failed::Unchanged)?;
        // the plant: each follower's τ_d at t and its ν, then one Euler step of the four
        let tau_d = match self.one_model {
            // one model for the four (built-in, scaled, formulas): its evaluation over the lanes
            true => {
                let time_part = ctx.time_parts[self.dist_groups[0]].as_ref();
                self.disturbances[0].force_in_lanes(time_part, ctx.t, &nu)
            }
            false => {
                let tau_d: [Vec5; 4] = std::array::from_fn(|i| {
                    let nu_i = lane5(&nu, i);
                    let d = &self.disturbances[i];
                    match &ctx.time_parts[self.dist_groups[i]] {
                        Some(tp) => d.force_with_time_part(tp, ctx.t, &nu_i),
                        None => d.force(ctx.t, &nu_i),
                    }
                });
                gather5(tau_d.each_ref())
            }
        };
        let tau = &out.tau_applied;
        let stepped = match self.state.check_gamma() {
            Ok(()) => {
                let mut stop = StopAtFault;
                let state = (&mut self.eta_earth, &mut self.nu_body);
                let att = Some(&out.attitude);
                (gains.plant).step_euler_at(state, att, tau, tau_d, ctx.dt, &mut stop)
            }
            Err(fault) => Err(fault),
        };
        let plant_rates = match stepped {
            Ok(rates) => rates,
            Err(first) => {
                let lowest = self.plant_faults(first, out, tau_d, ctx.dt);
                // (the step failed: no samples)
                return on_fault
                    .check(Err(lowest))
                    .map(|()| 0)
                    .map_err(Failed::Advanced);
            }
        };
        let diagnostics: [bool; 4] = std::array::from_fn(|i| ctx.diagnostics.includes(self.own[i]));
        let q_true = diagnostics.iter().any(|&d| d).then(|| {
            composite_disturbance_from_rates(
                &plant_rates.attitude,
                &nu,
                &plant_rates.nu_dot,
                &gains.nominal_inverse_mass,
                &out.tau_applied,
            )
        });
        // η_d = Σ_j w_kj φ_j (one follower's formula over the lanes), E_c, E_e
        let eta_desired = desired_position_in(&self.w_columns, ctx.leader_states);
        let est = &out.estimate.xhat1;
        let ec = eta - eta_desired;
        let ee = est - eta_desired;
        // with the metrics folded in here, a sample is read only where the diagnostics are
        // (a recorded step: all four; the observer claim's follower: one)
        let (saturated, written) = match metrics {
            Some((step, metrics)) => {
                let tau = &out.tau_applied;
                let saturated = metrics.fold(step, (&ec, &ee, tau), &out.saturated, self.real);
                (saturated, diagnostics)
            }
            None => (0, [true; 4]),
        };
        if written == [true; 4] {
            scatter5(&eta, samples.iter_mut().map(|s| &mut s.vehicle.eta_earth));
            scatter5(&nu, samples.iter_mut().map(|s| &mut s.vehicle.nu_body));
            scatter5(est, samples.iter_mut().map(|s| &mut s.vehicle.xhat1));
            let tau = &out.tau_applied;
            scatter5(tau, samples.iter_mut().map(|s| &mut s.vehicle.tau_applied));
            let tau = &out.tau_cmd;
            scatter5(tau, samples.iter_mut().map(|s| &mut s.vehicle.tau_cmd));
            scatter5(&out.qhat, samples.iter_mut().map(|s| &mut s.vehicle.qhat));
            scatter5(&eta_desired, samples.iter_mut().map(|s| &mut s.eta_desired));
            scatter5(&ec, samples.iter_mut().map(|s| &mut s.ec));
            scatter5(&ee, samples.iter_mut().map(|s| &mut s.ee));
        } else {
            for (i, sample) in samples.iter_mut().enumerate().filter(|(i, _)| written[*i]) {
                let v = &mut sample.vehicle;
                (v.eta_earth, v.nu_body, v.xhat1) = (lane5(&eta, i), lane5(&nu, i), lane5(est, i));
                v.tau_applied = lane5(&out.tau_applied, i);
                (v.tau_cmd, v.qhat) = (lane5(&out.tau_cmd, i), lane5(&out.qhat, i));
                sample.eta_desired = lane5(&eta_desired, i);
                (sample.ec, sample.ee) = (lane5(&ec, i), lane5(&ee, i));
            }
        }
        for (i, sample) in samples.iter_mut().enumerate().filter(|(i, _)| written[*i]) {
            let v = &mut sample.vehicle;
            v.saturated = out.saturated.map(|s| s.lane(i));
            (v.gamma_norm, v.q_true) = match (&q_true, diagnostics[i]) {
                (Some(q), true) => (lane5(&out.gamma, i).norm(), lane5(q, i)),
                _ => (f64::NAN, Vec5::repeat(f64::NAN)),
            };
        }
        Ok(saturated)
    }

    /// `first`, a fault found once the blocks have advanced (γ, or the plant's step, which
    /// it left undone), or a lower lane's first fault in the plant's step.
    #[cold]
    #[inline(never)]
    fn plant_faults(
        &mut self,
        first: LaneFault,
        out: &StepOutputOf<F64x4>,
        tau_d: Vec5Of<F64x4>,
        dt: f64,
    ) -> LaneFault {
        let mut lowest = LowestLaneFault::default();
        let _ = lowest.check(Err(first.clone()));
        let tau = &out.tau_applied;
        let state = (&mut self.eta_earth, &mut self.nu_body);
        let att = Some(&out.attitude);
        let _ = (self.gains.plant).step_euler_at(state, att, tau, tau_d, dt, &mut lowest);
        lowest.into_result().err().unwrap_or(first)
    }
}

/// How a lane set's step failed: before its blocks advanced (the set is as it was), or after
/// (with the lowest lane's first fault, found over every lane).
enum Failed {
    Unchanged(LaneFault),
    Advanced(LaneFault),
}

#[cfg(test)]
mod tests {
    use super::super::Fleet;
    use crate::gen::{random_fleet, FleetSpec};
    use std::sync::Arc;

    /// The distinct gains of a fleet's lane sets, after its first step (which makes them).
    fn distinct_gains(s: &crate::Scenario) -> usize {
        let mut fleet = Fleet::new(&s.validate().unwrap());
        fleet.step().unwrap();
        assert!(!fleet.lane_sets.is_empty(), "no lane set");
        let mut distinct: Vec<&Arc<super::SetGains>> = Vec::new();
        for set in &fleet.lane_sets {
            if !distinct.iter().any(|g| Arc::ptr_eq(g, &set.gains)) {
                distinct.push(&set.gains);
            }
        }
        distinct.len()
    }

    /// A fleet of one vehicle type and one set of gains has one [`super::SetGains`] for all
    /// its sets; one whose true vehicles alternate with period three has one per pattern of
    /// four followers (three), and a set differing from another only in one lane's vehicle
    /// is not given the other's.
    #[test]
    fn sets_of_the_same_gains_and_models_share_one_and_others_do_not() {
        let mut s = random_fleet(&FleetSpec {
            followers: 48,
            leaders: 4,
            seed: 5,
            horizon: 1.0,
            mean_in_degree: 2.0,
        });
        assert_eq!(distinct_gains(&s), 1);
        let paper = s.vehicles.values().next().unwrap().clone();
        let mut heavy = paper.clone();
        heavy.k_theta = Some(25.0);
        s.vehicles.insert("heavy".into(), heavy);
        for (k, f) in s.followers.iter_mut().enumerate() {
            f.true_vehicle = (k % 3 == 1).then(|| "heavy".to_string());
        }
        assert_eq!(distinct_gains(&s), 3);
        s.followers[45].true_vehicle = Some("heavy".into());
        assert_eq!(distinct_gains(&s), 4);
    }

    /// A fleet of more distinct sets than [`super::SHARED_GAINS`] (every follower its own true
    /// vehicle): no set is given another's table, the ones beyond the first sixteen included.
    #[test]
    fn sets_beyond_the_shared_tables_keep_their_own() {
        let mut s = random_fleet(&FleetSpec {
            followers: 4 * (super::SHARED_GAINS + 4),
            leaders: 4,
            seed: 5,
            horizon: 1.0,
            mean_in_degree: 2.0,
        });
        let paper = s.vehicles.values().next().unwrap().clone();
        for (k, f) in s.followers.iter_mut().enumerate() {
            let mut own = paper.clone();
            own.k_theta = Some(20.0 + k as f64);
            s.vehicles.insert(format!("v{k}"), own);
            f.true_vehicle = Some(format!("v{k}"));
        }
        assert_eq!(distinct_gains(&s), super::SHARED_GAINS + 4);
    }
}
