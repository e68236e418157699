//! The followers' estimators (9) stepped on their own, with the leaders.
//!
//! A follower's estimator hears only its in-neighbours' estimates and the leaders' states,
//! never a vehicle's: x̂(n + 1) is a function of x̂(n) of every follower and of φ, φ̇ at t_n.
//! So the whole network of estimators can be stepped ahead of the vehicles, on the thread that
//! computes the leaders ahead (`LeaderFeed::ahead`), and each vehicle's controller then steps
//! on its own estimator's rates ([`shoal_core::Controller::step_with_estimator_rates`]) instead
//! of summing its in-neighbours' messages itself. The stepping thread is left the vehicles:
//! the in-neighbour sums, the signs of (9) and the broadcast of the estimates (15 % of a paper
//! fleet's step there) go to the second core.
//!
//! The sums, the rates and the Euler step of x̂ are those of the controller's own step,
//! operation for operation (the same functions, each lane of a lane set its follower's), so a
//! run is the same bit for bit either way (tested).

use shoal_core::blocks::estimator::{Estimator, EstimatorRates, EstimatorRatesOf, InNeighbourSums};
use shoal_core::lane::{gather5, F64x4};
use shoal_core::leader::LeaderState;
use shoal_core::Estimate;

/// Every follower's estimator, stepped together (Jacobi: each step's rates from the estimates
/// at its start), writing each step's rates where the fleet reads them: per lane set, in its
/// lanes; then per follower stepped alone.
#[derive(Clone, Debug)]
pub(crate) struct EstimatorNetwork {
    /// Per follower (scenario order), its estimator: gains, step form and x̂(n), the message
    /// of step n.
    estimators: Vec<Estimator>,
    /// Per follower, its in-neighbour leaders and followers as (index, weight), inbox order.
    leader_in: Vec<Box<[(usize, f64)]>>,
    follower_in: Vec<Box<[(usize, f64)]>>,
    /// The rates of the step, per follower (scratch).
    rates: Vec<EstimatorRates>,
    /// Per lane set, the follower of each lane (a padded set's fourth lane repeats its first).
    sets: Vec<[usize; 4]>,
    /// Followers stepped in lane sets: the followers alone are the rest.
    in_lanes: usize,
    dt: f64,
}

/// In-neighbours as (index, weight) in inbox order: `from[i]` with `weights[i]`.
pub(crate) fn edge_list(from: &[usize], weights: &[f64]) -> Box<[(usize, f64)]> {
    from.iter().copied().zip(weights.iter().copied()).collect()
}

/// The sums of (9) of a follower at its estimate `me` over its in-neighbour leaders and
/// followers (edge lists): the leaders' states in `leaders`, follower f's estimate
/// `estimate_of(f)`. What a follower's own step sums, the same operations in the same order.
#[inline(always)]
pub(crate) fn sums_over<'a>(
    me: &Estimate,
    (leader_in, leaders): (&[(usize, f64)], &'a [LeaderState]),
    (follower_in, estimate_of): (&[(usize, f64)], impl Fn(usize) -> &'a Estimate),
) -> InNeighbourSums {
    InNeighbourSums::at(
        me,
        leader_in.iter().map(|&(j, a)| (a, &leaders[j])),
        follower_in.iter().map(|&(f, a)| (a, estimate_of(f))),
    )
}

/// One follower's part of an [`EstimatorNetwork`].
pub(crate) struct EstimatorNode<'a> {
    /// Its estimator: gains, step form and estimate x̂(0).
    pub(crate) estimator: &'a Estimator,
    /// Its in-neighbour leaders and followers (indices) with their weights, inbox order.
    pub(crate) leader_in: (&'a [usize], &'a [f64]),
    pub(crate) follower_in: (&'a [usize], &'a [f64]),
}

impl EstimatorNetwork {
    /// The network of `nodes` (every follower, scenario order), at their estimates, stepped
    /// by `dt`; its rows are each follower's rates alone until [`Self::laid_out`].
    pub(crate) fn new<'a>(nodes: impl Iterator<Item = EstimatorNode<'a>>, dt: f64) -> Self {
        let (mut estimators, mut leader_in, mut follower_in) = (Vec::new(), Vec::new(), Vec::new());
        for node in nodes {
            estimators.push(*node.estimator);
            leader_in.push(edge_list(node.leader_in.0, node.leader_in.1));
            follower_in.push(edge_list(node.follower_in.0, node.follower_in.1));
        }
        let n = estimators.len();
        EstimatorNetwork {
            estimators,
            leader_in,
            follower_in,
            rates: vec![EstimatorRates::default(); n],
            sets: Vec::new(),
            in_lanes: 0,
            dt,
        }
    }

    /// The same network, its rows laid out for the lane sets `sets` (per set, the follower of
    /// each lane) of the followers `0 .. in_lanes`, the followers after them stepped alone.
    pub(crate) fn laid_out(mut self, sets: Vec<[usize; 4]>, in_lanes: usize) -> Self {
        let n = self.estimators.len();
        debug_assert!(sets.iter().flatten().all(|&k| k < in_lanes));
        self.sets = sets;
        self.in_lanes = in_lanes.min(n);
        self
    }

    /// Lane sets per row.
    pub(crate) fn lane_sets(&self) -> usize {
        self.sets.len()
    }

    /// Followers stepped alone, per row.
    pub(crate) fn alone(&self) -> usize {
        self.estimators.len() - self.in_lanes
    }

    /// One step at the leaders' states `leaders` of t_n: writes the rates of (9) at x̂(n)
    /// into `lane_rates` (one per lane set) and `alone` (one per follower stepped alone), and
    /// advances every estimate to x̂(n + 1).
    pub(crate) fn step(
        &mut self,
        leaders: &[LeaderState],
        lane_rates: &mut [EstimatorRatesOf<F64x4>],
        alone: &mut [EstimatorRates],
    ) {
        let dt = self.dt;
        let estimators = &self.estimators;
        for (k, rates) in self.rates.iter_mut().enumerate() {
            let me = &estimators[k];
            let sums = sums_over(
                &me.estimate,
                (&self.leader_in[k], leaders),
                (&self.follower_in[k], |f| &estimators[f].estimate),
            );
            *rates = me.rates_from_sums(&sums, dt);
        }
        let rates = &self.rates;
        for (set, out) in self.sets.iter().zip(lane_rates) {
            let lanes = set.map(|k| &rates[k]);
            out.xhat1_dot = gather5(lanes.map(|r| &r.xhat1_dot));
            out.xhat2_dot = gather5(lanes.map(|r| &r.xhat2_dot));
        }
        alone.copy_from_slice(&rates[self.in_lanes..]);
        for (e, r) in self.estimators.iter_mut().zip(rates) {
            e.advance(r, dt);
        }
    }
}
