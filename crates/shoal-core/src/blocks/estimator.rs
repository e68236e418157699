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

use crate::lane::{Lane, LaneMask, Vec5Of};
use crate::leader::{LeaderState, LeaderStateOf};
use crate::params::EstimatorStep;
use crate::sign::sgn_vec;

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
#[derive(Debug, Clone, Copy, PartialEq)]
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
    pub fn rates_where<'a>(
        &self,
        leaders: impl Iterator<Item = (T, T::Mask, &'a LeaderStateOf<T>)>,
        followers: impl Iterator<Item = (T, T::Mask, &'a EstimateOf<T>)>,
        dt: T,
    ) -> EstimatorRatesOf<T>
    where
        T: 'a,
    {
        let me = &self.estimate;
        let mut s1 = Vec5Of::<T>::zeros();
        let mut s2 = Vec5Of::<T>::zeros();
        let mut in_weight = T::splat(0.0);
        let add = |sum: &mut Vec5Of<T>, term: Vec5Of<T>, here: T::Mask| {
            *sum = sum.zip_map(&term, |x, t| T::select(here, x + t, x));
        };
        for (a, here, f) in followers {
            add(&mut s1, (me.xhat1 - f.xhat1) * a, here);
            add(&mut s2, (me.xhat2 - f.xhat2) * a, here);
            in_weight = T::select(here, in_weight + a, in_weight);
        }
        for (a, here, l) in leaders {
            add(&mut s1, (me.xhat1 - l.phi) * a, here);
            add(&mut s2, (me.xhat2 - l.phi_dot) * a, here);
            in_weight = T::select(here, in_weight + a, in_weight);
        }
        match self.step {
            EstimatorStep::Explicit => EstimatorRatesOf {
                xhat1_dot: me.xhat2 - sgn_vec(&s1) * self.delta1,
                xhat2_dot: -sgn_vec(&s2) * self.delta2,
            },
            EstimatorStep::Implicit => {
                // s1 one step ahead: every x̂1 and φ carried forward by its own x̂2 or φ̇
                let s1_ahead = s1 + s2 * dt;
                EstimatorRatesOf {
                    xhat1_dot: me.xhat2
                        - sgn_at_step_end(&s1_ahead, in_weight * self.delta1 * dt) * self.delta1,
                    xhat2_dot: -sgn_at_step_end(&s2, in_weight * self.delta2 * dt) * self.delta2,
                }
            }
        }
    }

    /// Explicit Euler update with rates computed at the start of the step.
    #[inline]
    pub fn advance(&mut self, rates: &EstimatorRatesOf<T>, dt: T) {
        self.estimate.xhat1 += rates.xhat1_dot * dt;
        self.estimate.xhat2 += rates.xhat2_dot * dt;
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
        self.rates_where(
            leaders.map(|(a, l)| (a, true, l)),
            followers.map(|(a, f)| (a, true, f)),
            dt,
        )
    }
}

/// Four followers' estimators in lanes, lane i from `estimators[i]` (gains and estimate; they
/// must share one step form, lane 0's).
pub fn estimators_in_lanes(estimators: [&Estimator; 4]) -> EstimatorOf<crate::lane::F64x4> {
    use crate::lane::{gather5, F64x4};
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
        use crate::lane::{assert_lane_is, gather5, F64x4, Mask4};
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
                let slot = |lists: &[Vec<(usize, f64)>; 4],
                            j: usize,
                            of: &dyn Fn(usize) -> (Vec5, Vec5)| {
                    let here = Mask4(std::array::from_fn(|i| j < lists[i].len()));
                    let w = F64x4(std::array::from_fn(|i| {
                        lists[i].get(j).map_or(0.0, |e| e.1)
                    }));
                    let m: Vec<(Vec5, Vec5)> = (0..4)
                        .map(|i| {
                            lists[i]
                                .get(j)
                                .map_or((Vec5::zeros(), Vec5::zeros()), |e| of(e.0))
                        })
                        .collect();
                    let x1 = gather5([&m[0].0, &m[1].0, &m[2].0, &m[3].0]);
                    let x2 = gather5([&m[0].1, &m[1].1, &m[2].1, &m[3].1]);
                    (w, here, x1, x2)
                };
                let fslots: Vec<_> = (0..3)
                    .map(|j| {
                        let (w, h, x1, x2) =
                            slot(&follower_in, j, &|k| (own[k].xhat1, own[k].xhat2));
                        (
                            w,
                            h,
                            EstimateOf {
                                xhat1: x1,
                                xhat2: x2,
                            },
                        )
                    })
                    .collect();
                let lslots: Vec<_> = (0..2)
                    .map(|j| {
                        let (w, h, p, pd) =
                            slot(&leader_in, j, &|k| (leaders[k].phi, leaders[k].phi_dot));
                        (
                            w,
                            h,
                            LeaderStateOf {
                                phi: p,
                                phi_dot: pd,
                            },
                        )
                    })
                    .collect();
                let rates4 = lanes.rates_where(
                    lslots.iter().map(|(w, h, l)| (*w, *h, l)),
                    fslots.iter().map(|(w, h, f)| (*w, *h, f)),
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
