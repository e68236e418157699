//! Eq. (9): the distributed estimator of the desired position.
//!
//! ```text
//! x̂̇1 =  x̂2 − δ1 sgn( Σ_i a_ki (x̂1 − x̂1,i) + Σ_j a_kj (x̂1 − φ_j) )
//! x̂̇2 =      − δ2 sgn( Σ_i a_ki (x̂2 − x̂2,i) + Σ_j a_kj (x̂2 − φ̇_j) )
//! ```
//! Only in-neighbours' estimates (followers i) and in-neighbour leaders' φ, φ̇ (leaders j) enter.
//! Theorem 1: with δ1 > 0 and δ2 > μ ≥ ‖φ̈‖, x̂1 → η_d and x̂2 → η̇_d in finite time.
//! x̂1(0) = x̂2(0) = 0.
//!
//! A step takes the sign terms at its start (explicit Euler, as printed) or, with
//! [`EstimatorStep::Implicit`], at its end: with d = Σ a the follower's in-weight and s⁺ the sum
//! one step ahead, sgn(s) becomes sat(s⁺ / (d·δ·dt)), the same step wherever |s⁺| > d·δ·dt and
//! otherwise the step that makes the sum vanish (docs/paper.md, "The estimator's chattering").

#[cfg(test)]
use crate::lane::Mask4;
use crate::lane::{gather5, F64x4, Lane, LaneMask, Vec5Of};
use crate::leader::{LeaderState, LeaderStateOf};
use crate::params::EstimatorStep;
use crate::sign::sgn_vec;
use std::borrow::Borrow;

/// What a follower broadcasts to its out-neighbours: its estimate of its desired position (for
/// one follower, [`Estimate`], or the followers of a lane set).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EstimateOf<T: Lane> {
    /// x̂1, estimate of η_d.
    pub xhat1: Vec5Of<T>,
    /// x̂2, estimate of η̇_d.
    pub xhat2: Vec5Of<T>,
}

/// One follower's estimate, the message it broadcasts.
pub type Estimate = EstimateOf<f64>;

impl<T: Lane> EstimateOf<T> {
    /// Explicit Euler update with rates computed at the start of the step.
    #[inline]
    pub fn advance(&mut self, rates: &EstimatorRatesOf<T>, dt: T) {
        self.xhat1 += rates.xhat1_dot * dt;
        self.xhat2 += rates.xhat2_dot * dt;
    }
}

/// The in-neighbour sums inside (9)'s signs at an estimate x̂, and the in-weight d = Σ a, for
/// one follower ([`InNeighbourSums`]) or per lane of a lane set.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct InNeighbourSumsOf<T: Lane> {
    /// Σ_i a_ki (x̂1 − x̂1,i) + Σ_j a_kj (x̂1 − φ_j).
    pub s1: Vec5Of<T>,
    /// Σ_i a_ki (x̂2 − x̂2,i) + Σ_j a_kj (x̂2 − φ̇_j).
    pub s2: Vec5Of<T>,
    /// d = Σ_i a_ki + Σ_j a_kj.
    pub in_weight: T,
}

/// One follower's [`InNeighbourSumsOf`].
pub type InNeighbourSums = InNeighbourSumsOf<f64>;

impl<T: Lane> InNeighbourSumsOf<T> {
    /// The sums at the estimate `me` over in-neighbour slots (weight, where present, message):
    /// the followers' terms first, then the leaders', each added in slot order to sums that
    /// start at 0 (a lane without an in-neighbour in a slot adds nothing there, not even −0).
    #[inline]
    pub fn of<L, F>(
        me: &EstimateOf<T>,
        leaders: impl Iterator<Item = (T, T::Mask, L)>,
        followers: impl Iterator<Item = (T, T::Mask, F)>,
    ) -> Self
    where
        L: Borrow<LeaderStateOf<T>>,
        F: Borrow<EstimateOf<T>>,
    {
        let mut s1 = Vec5Of::<T>::zeros();
        let mut s2 = Vec5Of::<T>::zeros();
        let mut in_weight = T::splat(0.0);
        let add = |sum: &mut Vec5Of<T>, term: Vec5Of<T>, here: T::Mask| {
            *sum = sum.zip_map(&term, |x, t| T::select(here, x + t, x));
        };
        for (a, here, f) in followers {
            let f = f.borrow();
            add(&mut s1, (me.xhat1 - f.xhat1) * a, here);
            add(&mut s2, (me.xhat2 - f.xhat2) * a, here);
            in_weight = T::select(here, in_weight + a, in_weight);
        }
        for (a, here, l) in leaders {
            let l = l.borrow();
            add(&mut s1, (me.xhat1 - l.phi) * a, here);
            add(&mut s2, (me.xhat2 - l.phi_dot) * a, here);
            in_weight = T::select(here, in_weight + a, in_weight);
        }
        InNeighbourSumsOf { s1, s2, in_weight }
    }
}

impl InNeighbourSums {
    /// One follower's sums at its estimate `me`; `leaders` and `followers` pair each
    /// in-neighbour's weight with its message, in inbox order.
    #[inline]
    pub fn at<'a>(
        me: &Estimate,
        leaders: impl Iterator<Item = (f64, &'a LeaderState)>,
        followers: impl Iterator<Item = (f64, &'a Estimate)>,
    ) -> Self {
        Self::of(
            me,
            leaders.map(|(a, l)| (a, true, l)),
            followers.map(|(a, f)| (a, true, f)),
        )
    }
}

/// Four followers' sums in lanes, lane i from `sums[i]`.
#[inline]
pub fn sums_in_lanes(sums: [&InNeighbourSums; 4]) -> InNeighbourSumsOf<F64x4> {
    InNeighbourSumsOf {
        s1: gather5(sums.map(|s| &s.s1)),
        s2: gather5(sums.map(|s| &s.s2)),
        in_weight: F64x4(sums.map(|s| s.in_weight)),
    }
}

/// The estimator (9): its gains and its state, for one follower ([`Estimator`]) or a lane set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorOf<T: Lane> {
    delta1: T,
    delta2: T,
    step: EstimatorStep,
    /// Current estimate.
    pub estimate: EstimateOf<T>,
}

/// One follower's estimator.
pub type Estimator = EstimatorOf<f64>;

/// The estimator's time derivative at one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EstimatorRatesOf<T: Lane> {
    /// x̂̇1 (contains the δ1 sgn(·) switching term).
    pub xhat1_dot: Vec5Of<T>,
    /// x̂̇2.
    pub xhat2_dot: Vec5Of<T>,
}

/// One follower's [`EstimatorRatesOf`].
pub type EstimatorRates = EstimatorRatesOf<f64>;

impl<T: Lane> EstimatorOf<T> {
    /// An estimator with gains δ1, δ2 at the paper's x̂(0) = 0, stepped as printed
    /// ([`EstimatorStep::Explicit`]).
    pub fn new(delta1: T, delta2: T) -> Self {
        EstimatorOf {
            delta1,
            delta2,
            step: EstimatorStep::Explicit,
            estimate: EstimateOf {
                xhat1: Vec5Of::zeros(),
                xhat2: Vec5Of::zeros(),
            },
        }
    }

    /// The same estimator with its sign terms taken as `step` says.
    pub fn with_step(mut self, step: EstimatorStep) -> Self {
        self.step = step;
        self
    }

    /// Eq. (9) at the current estimate, for a step of `dt`, over in-neighbours that each lane
    /// may or may not have: `leaders` and `followers` give each in-neighbour slot's weight
    /// a_kj, where it is an in-neighbour (a lane without one there, e.g. of a lower in-degree,
    /// leaves its sums untouched, bit for bit) and its message.
    #[inline]
    pub fn rates_where<L, F>(
        &self,
        leaders: impl Iterator<Item = (T, T::Mask, L)>,
        followers: impl Iterator<Item = (T, T::Mask, F)>,
        dt: T,
    ) -> EstimatorRatesOf<T>
    where
        L: Borrow<LeaderStateOf<T>>,
        F: Borrow<EstimateOf<T>>,
    {
        let sums = InNeighbourSumsOf::of(&self.estimate, leaders, followers);
        self.rates_from_sums(&sums, dt)
    }

    /// Eq. (9) at the current estimate from its in-neighbour sums at that estimate (what
    /// [`Self::rates_where`] computes in two halves: a lane set sums each follower's
    /// in-neighbours on its own, where they are, then takes the signs in lanes).
    #[inline]
    pub fn rates_from_sums(&self, sums: &InNeighbourSumsOf<T>, dt: T) -> EstimatorRatesOf<T> {
        self.rates_from_sums_at(&self.estimate, sums, dt)
    }

    /// [`Self::rates_from_sums`] at the estimate `me` (this estimator's gains, that state: a
    /// lane set keeps its state apart from the gains it shares).
    #[inline]
    pub fn rates_from_sums_at(
        &self,
        me: &EstimateOf<T>,
        sums: &InNeighbourSumsOf<T>,
        dt: T,
    ) -> EstimatorRatesOf<T> {
        let (s1, s2, in_weight) = (&sums.s1, &sums.s2, sums.in_weight);
        match self.step {
            EstimatorStep::Explicit => EstimatorRatesOf {
                xhat1_dot: me.xhat2 - sgn_vec(s1) * self.delta1,
                xhat2_dot: -sgn_vec(s2) * self.delta2,
            },
            EstimatorStep::Implicit => {
                // s1 one step ahead: every x̂1 and φ carried forward by its own x̂2 or φ̇
                let s1_ahead = s1 + s2 * dt;
                EstimatorRatesOf {
                    xhat1_dot: me.xhat2
                        - sgn_at_step_end(&s1_ahead, in_weight * self.delta1 * dt) * self.delta1,
                    xhat2_dot: -sgn_at_step_end(s2, in_weight * self.delta2 * dt) * self.delta2,
                }
            }
        }
    }

    /// Explicit Euler update with rates computed at the start of the step.
    #[inline]
    pub fn advance(&mut self, rates: &EstimatorRatesOf<T>, dt: T) {
        self.estimate.advance(rates, dt);
    }
}

impl Estimator {
    /// Eq. (9) at the current estimate, for a step of `dt`. `leaders` and `followers` pair each
    /// in-neighbour's weight a_kj with its message.
    #[inline]
    pub fn rates<'a>(
        &self,
        leaders: impl Iterator<Item = (f64, &'a LeaderState)>,
        followers: impl Iterator<Item = (f64, &'a Estimate)>,
        dt: f64,
    ) -> EstimatorRates {
        let sums = InNeighbourSums::at(&self.estimate, leaders, followers);
        self.rates_from_sums(&sums, dt)
    }
}

/// Four followers' estimators in lanes, lane i from `estimators[i]` (gains and estimate; they
/// must share one step form, lane 0's).
pub fn estimators_in_lanes(estimators: [&Estimator; 4]) -> EstimatorOf<crate::lane::F64x4> {
    EstimatorOf {
        delta1: F64x4(estimators.map(|e| e.delta1)),
        delta2: F64x4(estimators.map(|e| e.delta2)),
        step: estimators[0].step,
        estimate: EstimateOf {
            xhat1: gather5(estimators.map(|e| &e.estimate.xhat1)),
            xhat2: gather5(estimators.map(|e| &e.estimate.xhat2)),
        },
    }
}

/// One kind of in-neighbour (leaders or followers) of the four followers of a lane set, in
/// slots, as [`EstimatorOf::rates_where`] takes them (the lane tests' gather): slot s holds each lane's s-th in-neighbour in its inbox order, its
/// weight a and the index of its sender, or nothing in a lane with fewer in-neighbours (weight 0,
/// absent in the slot's mask: [`EstimatorOf::rates_where`] leaves that lane's sums untouched).
#[cfg(test)]
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct InNeighbourSlots {
    slots: Vec<InSlot>,
}

#[cfg(test)]
#[derive(Debug, Clone, Copy, PartialEq)]
struct InSlot {
    weight: F64x4,
    here: Mask4,
    /// Per lane, whose message: an absent lane reads the slot's first sender (a valid index,
    /// masked out).
    from: [usize; 4],
}

#[cfg(test)]
impl InNeighbourSlots {
    /// Per lane, its in-neighbours of this kind as (sender index, weight), in inbox order.
    pub(crate) fn new(lanes: [&[(usize, f64)]; 4]) -> Self {
        let depth = lanes.iter().map(|l| l.len()).max().unwrap_or(0);
        let slots = (0..depth)
            .map(|s| {
                let first = lanes.iter().find_map(|l| l.get(s)).map_or(0, |e| e.0);
                InSlot {
                    weight: F64x4(lanes.map(|l| l.get(s).map_or(0.0, |e| e.1))),
                    here: Mask4::from_bools(lanes.map(|l| s < l.len())),
                    from: lanes.map(|l| l.get(s).map_or(first, |e| e.0)),
                }
            })
            .collect();
        InNeighbourSlots { slots }
    }

    /// 1 + the largest sender index of any slot (0 without slots): how many messages the
    /// arrays given to [`Self::leaders`] and [`Self::followers`] must hold.
    pub(crate) fn senders_needed(&self) -> usize {
        self.slots
            .iter()
            .flat_map(|s| s.from)
            .max()
            .map_or(0, |i| i + 1)
    }

    /// Every slot's weights, mask and leader messages gathered from `states` (indexed like
    /// the leaders; at least [`Self::senders_needed`] of them), for
    /// [`EstimatorOf::rates_where`].
    #[inline]
    pub(crate) fn leaders<'a>(
        &'a self,
        states: &'a [LeaderState],
    ) -> impl Iterator<Item = (F64x4, Mask4, LeaderStateOf<F64x4>)> + 'a {
        self.slots.iter().map(move |s| {
            let m = s.from.map(|i| &states[i]);
            let l = LeaderStateOf {
                phi: gather5(m.map(|l| &l.phi)),
                phi_dot: gather5(m.map(|l| &l.phi_dot)),
            };
            (s.weight, s.here, l)
        })
    }

    /// The same for follower estimates `estimates` (indexed like the followers).
    #[inline]
    pub(crate) fn followers<'a>(
        &'a self,
        estimates: &'a [Estimate],
    ) -> impl Iterator<Item = (F64x4, Mask4, EstimateOf<F64x4>)> + 'a {
        self.slots.iter().map(move |s| {
            let m = s.from.map(|i| &estimates[i]);
            let f = EstimateOf {
                xhat1: gather5(m.map(|e| &e.xhat1)),
                xhat2: gather5(m.map(|e| &e.xhat2)),
            };
            (s.weight, s.here, f)
        })
    }
}

/// The sign of (9) taken at the step's end, componentwise. A step moves the sum s⁺ by
/// −`reach`·σ (σ the sign term, `reach` = d·δ·dt); where |s⁺| ≤ `reach` the σ ∈ [−1, 1] that
/// makes it vanish is s⁺ / `reach`, elsewhere the sign of s⁺. A non-positive or NaN reach (no
/// in-neighbour, δ = 0) leaves sgn, and a NaN sum stays NaN.
#[inline]
fn sgn_at_step_end<T: Lane>(s_ahead: &Vec5Of<T>, reach: T) -> Vec5Of<T> {
    let positive = T::splat(0.0).lt(reach);
    s_ahead.map(|s| {
        let within = positive.and(s.abs().le(reach));
        if within.all() {
            s / reach
        } else if within.any() {
            T::select(within, s / reach, s.sgn())
        } else {
            s.sgn()
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Vec5;

    /// Four followers of different gains and in-degrees (0 to 3 follower in-neighbours, 1 or 2
    /// leaders), their in-neighbour slots padded where a lane has fewer, stepped in lanes for
    /// 3 000 steps of both forms against leaders that move: each lane's estimate and rates are
    /// its follower's own, bit for bit (the padding adds nothing, not even a −0).
    #[test]
    fn estimators_in_lanes_are_each_followers_own_bit_for_bit() {
        use crate::lane::{assert_lane_is, F64x4};
        let follower_in = [
            vec![],
            vec![(0usize, 0.5)],
            vec![(0, 1.0), (1, 2.0)],
            vec![(1, 0.25), (2, 0.5), (0, 3.0)],
        ];
        let leader_in = [
            vec![(0usize, 1.0)],
            vec![(1, 2.0), (0, 0.5)],
            vec![(1, 1.0)],
            vec![(0, 1.5), (1, 0.75)],
        ];
        for step in [EstimatorStep::Explicit, EstimatorStep::Implicit] {
            let mut alone: Vec<Estimator> = (0..4)
                .map(|i| Estimator::new(2.0 + i as f64, 5.0 - i as f64).with_step(step))
                .collect();
            let mut lanes =
                EstimatorOf::<F64x4>::new(F64x4([2.0, 3.0, 4.0, 5.0]), F64x4([5.0, 4.0, 3.0, 2.0]))
                    .with_step(step);
            let leader_slots = InNeighbourSlots::new(leader_in.each_ref().map(|l| &l[..]));
            let follower_slots = InNeighbourSlots::new(follower_in.each_ref().map(|l| &l[..]));
            assert_eq!(
                (
                    leader_slots.senders_needed(),
                    follower_slots.senders_needed()
                ),
                (2, 3)
            );
            let dt = 1e-3;
            for n in 0..3000 {
                let t = n as f64 * dt;
                let leaders: Vec<LeaderState> = (0..2)
                    .map(|j| LeaderState {
                        phi: Vec5::from_fn(|r, _| (j + r) as f64 + ((1 + j) as f64 * t).sin()),
                        phi_dot: Vec5::from_fn(|_, _| (1 + j) as f64 * ((1 + j) as f64 * t).cos()),
                    })
                    .collect();
                let own: Vec<Estimate> = alone.iter().map(|e| e.estimate).collect();
                // slot j of every lane: its j-th in-neighbour, or nothing
                let rates4 = lanes.rates_where(
                    leader_slots.leaders(&leaders),
                    follower_slots.followers(&own),
                    F64x4::splat(dt),
                );
                lanes.advance(&rates4, F64x4::splat(dt));
                for (i, e) in alone.iter_mut().enumerate() {
                    let rates = e.rates(
                        leader_in[i].iter().map(|&(k, w)| (w, &leaders[k])),
                        follower_in[i].iter().map(|&(k, w)| (w, &own[k])),
                        dt,
                    );
                    e.advance(&rates, dt);
                    let what = format!("{step:?} step {n}");
                    assert_lane_is(&rates4.xhat1_dot, i, &rates.xhat1_dot, &what);
                    assert_lane_is(&rates4.xhat2_dot, i, &rates.xhat2_dot, &what);
                    assert_lane_is(&lanes.estimate.xhat1, i, &e.estimate.xhat1, &what);
                    assert_lane_is(&lanes.estimate.xhat2, i, &e.estimate.xhat2, &what);
                }
            }
        }
    }

    fn v(x: [f64; 5]) -> Vec5 {
        Vec5::from_column_slice(&x)
    }

    /// One step of (9) on a weighted graph, computed by hand: two follower in-neighbours
    /// (weights 3 and 0.25) and two leaders (0.5 and 2), five channels. The numbers are chosen
    /// so that every channel's sign depends on the weights and on which side of each
    /// difference the estimate stands: a weight divided instead of multiplied, a difference
    /// or a sum with its sign turned, δ1 and δ2 exchanged, or the two sums exchanged changes
    /// at least one component of the result.
    #[test]
    fn a_step_on_a_weighted_graph_matches_the_hand_computation() {
        let mut est = Estimator::new(2.0, 5.0);
        est.estimate = Estimate {
            xhat1: v([3.0, -1.0, 2.0, 1.0, -2.0]),
            xhat2: v([1.0, 3.0, 1.0, 3.0, 1.0]),
        };
        let f1 = Estimate {
            xhat1: v([0.0, -1.0, -2.0, 1.0, -2.0]),
            xhat2: v([0.0, -2.0, -1.0, 3.0, 1.0]),
        };
        let f2 = Estimate {
            xhat1: v([-2.0, 3.0, 1.0, -1.0, 1.0]),
            xhat2: v([3.0, 3.0, -2.0, -2.0, 3.0]),
        };
        let l1 = LeaderState {
            phi: v([1.0, 1.0, 3.0, 1.0, 0.0]),
            phi_dot: v([-2.0, 2.0, 0.0, -2.0, -2.0]),
        };
        let l2 = LeaderState {
            phi: v([2.0, 0.0, 3.0, 2.0, 0.0]),
            phi_dot: v([0.0, -1.0, 3.0, -2.0, 2.0]),
        };
        let rates = est.rates(
            [(0.5, &l1), (2.0, &l2)].into_iter(),
            [(3.0, &f1), (0.25, &f2)].into_iter(),
            0.25,
        );
        // Σ a (x̂1 − x̂1,i) + Σ a (x̂1 − φ), channel 0: 3·(3−0) + 0.25·(3+2) + 0.5·(3−1) +
        // 2·(3−2) = 13.25; all channels: [13.25, −4, 9.75, −1.5, −5.75], signs [+ − + − −]
        // x̂̇1 = x̂2 − δ1 sgn(·) = [1−2, 3+2, 1−2, 3+2, 1+2]
        assert_eq!(rates.xhat1_dot, v([-1.0, 5.0, -1.0, 5.0, 3.0]));
        // Σ a (x̂2 − x̂2,i) + Σ a (x̂2 − φ̇): [6, 23.5, 3.25, 13.75, −1], signs [+ + + + −]
        // x̂̇2 = −δ2 sgn(·)
        assert_eq!(rates.xhat2_dot, v([-5.0, -5.0, -5.0, -5.0, 5.0]));

        // explicit Euler over dt = 0.25 (exact in binary)
        est.advance(&rates, 0.25);
        assert_eq!(est.estimate.xhat1, v([2.75, 0.25, 1.75, 2.25, -1.25]));
        assert_eq!(est.estimate.xhat2, v([-0.25, 1.75, -0.25, 1.75, 2.25]));
    }

    /// One implicit step, by hand: δ1 = 0.5, δ2 = 2, dt = 0.25, a leader of weight 1.5 and a
    /// follower of weight 0.5 (d = 2), so that the reach d·δ·dt is 0.25 for x̂1 and 1 for x̂2.
    /// Where the sum one step ahead is within reach the step lands the estimate where the sum,
    /// with every message carried forward by its velocity, vanishes; elsewhere it is the
    /// explicit step.
    #[test]
    fn an_implicit_step_lands_on_the_consensus_it_can_reach() {
        let me = Estimate {
            xhat1: v([0.125, 0.0, -1.0, 1.0, 0.5]),
            xhat2: v([0.5, 0.25, 0.0, 0.0, 0.0]),
        };
        let follower = Estimate {
            xhat1: v([0.0, 0.0, 0.0, 1.5, 0.0]),
            xhat2: Vec5::zeros(),
        };
        let leader = LeaderState {
            phi: v([0.0, 0.0, 0.0, 0.875, 0.0]),
            phi_dot: v([0.0, 0.0, 0.0, 0.25, 0.0]),
        };
        let dt = 0.25;
        let step = |kind: EstimatorStep| {
            let mut est = Estimator::new(0.5, 2.0).with_step(kind);
            est.estimate = me;
            let rates = est.rates(
                [(1.5, &leader)].into_iter(),
                [(0.5, &follower)].into_iter(),
                dt,
            );
            est.advance(&rates, dt);
            (rates, est.estimate)
        };
        let (rates, after) = step(EstimatorStep::Implicit);
        // s1 = [0.25, 0, −2, −0.0625, 1], s2 = [1, 0.5, 0, −0.375, 0]; s1 + dt·s2 =
        // [0.5, 0.125, −2, −0.15625, 1] over reach 0.25 → σ1 = [1, 0.5, −1, −0.625, 1];
        // s2 over reach 1 → σ2 = [1, 0.5, 0, −0.375, 0]
        assert_eq!(rates.xhat1_dot, v([0.0, 0.0, 0.5, 0.3125, -0.5]));
        assert_eq!(rates.xhat2_dot, v([-2.0, -1.0, 0.0, 0.75, 0.0]));
        assert_eq!(after.xhat1, v([0.125, 0.0, -0.875, 1.078125, 0.375]));
        assert_eq!(after.xhat2, v([0.0, 0.0, 0.0, 0.1875, 0.0]));
        // at the step's end, against the messages carried forward, the sums of the channels
        // within reach vanish (x̂1: 1 and 3; x̂2: every channel, 4 at consensus already)
        let ahead = |x: f64, rate: f64| x + dt * rate;
        for j in [1, 3] {
            let s1 = 1.5 * (after.xhat1[j] - ahead(leader.phi[j], leader.phi_dot[j]))
                + 0.5 * (after.xhat1[j] - ahead(follower.xhat1[j], follower.xhat2[j]));
            assert_eq!(s1, 0.0, "x̂1 channel {j}");
        }
        for j in 0..5 {
            let s2 = 1.5 * (after.xhat2[j] - leader.phi_dot[j])
                + 0.5 * (after.xhat2[j] - follower.xhat2[j]);
            assert_eq!(s2, 0.0, "x̂2 channel {j}");
        }
        // the explicit step differs only where the implicit one was within reach
        let (explicit, _) = step(EstimatorStep::Explicit);
        assert_eq!(explicit.xhat1_dot, v([0.0, 0.25, 0.5, 0.5, -0.5]));
        assert_eq!(explicit.xhat2_dot, v([-2.0, -2.0, 0.0, 2.0, 0.0]));
    }

    /// A NaN message stays NaN through the implicit step, and a zero step (no reach) is the
    /// explicit step.
    #[test]
    fn the_implicit_step_propagates_nan_and_falls_back_on_sgn_without_reach() {
        let mut est = Estimator::new(1.0, 2.0).with_step(EstimatorStep::Implicit);
        est.estimate.xhat1 = v([0.125, 0.0, 0.0, 0.0, 0.0]);
        let bad = LeaderState {
            phi: v([f64::NAN, 0.0, 0.0, 0.0, 0.0]),
            phi_dot: v([0.0, f64::NAN, 0.0, 0.0, 0.0]),
        };
        let rates = est.rates([(1.0, &bad)].into_iter(), std::iter::empty(), 0.25);
        assert!(rates.xhat1_dot[0].is_nan() && rates.xhat2_dot[1].is_nan());
        let leader = LeaderState::default();
        let at_zero = est.rates([(1.0, &leader)].into_iter(), std::iter::empty(), 0.0);
        assert_eq!(at_zero.xhat1_dot, v([-1.0, 0.0, 0.0, 0.0, 0.0]));
    }

    /// On consensus — the estimate equal to every neighbour's message — the switching terms
    /// vanish (sgn 0 = 0): x̂̇1 = x̂2, x̂̇2 = 0.
    #[test]
    fn at_consensus_the_switching_terms_vanish() {
        let mut est = Estimator::new(2.0, 5.0);
        let at = Estimate {
            xhat1: v([1.0, -2.0, 0.5, 0.1, 3.0]),
            xhat2: v([0.2, 0.0, -0.3, 0.0, 1.0]),
        };
        est.estimate = at;
        let leader = LeaderState {
            phi: at.xhat1,
            phi_dot: at.xhat2,
        };
        let rates = est.rates([(2.0, &leader)].into_iter(), [(0.5, &at)].into_iter(), 0.1);
        assert_eq!(rates.xhat1_dot, at.xhat2);
        assert_eq!(rates.xhat2_dot, Vec5::zeros());
    }
}
