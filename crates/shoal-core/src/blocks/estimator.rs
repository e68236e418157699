//! Eq. (9): the distributed estimator of the desired position.
//!
//! ```text
//! x̂̇1 =  x̂2 − δ1 sgn( Σ_i a_ki (x̂1 − x̂1,i) + Σ_j a_kj (x̂1 − φ_j) )
//! x̂̇2 =      − δ2 sgn( Σ_i a_ki (x̂2 − x̂2,i) + Σ_j a_kj (x̂2 − φ̇_j) )
//! ```
//! Only in-neighbours' estimates (followers i) and in-neighbour leaders' φ, φ̇ (leaders j) enter.
//! Theorem 1: with δ1 > 0 and δ2 > μ ≥ ‖φ̈‖, x̂1 → η_d and x̂2 → η̇_d in finite time.
//! x̂1(0) = x̂2(0) = 0.

use crate::leader::LeaderState;
use crate::sign::sgn_vec;
use crate::Vec5;

/// What a follower broadcasts to its out-neighbours: its estimate of its desired position.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Estimate {
    /// x̂1, estimate of η_d.
    pub xhat1: Vec5,
    /// x̂2, estimate of η̇_d.
    pub xhat2: Vec5,
}

/// The estimator (9): its gains and its state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimator {
    delta1: f64,
    delta2: f64,
    /// Current estimate.
    pub estimate: Estimate,
}

/// The estimator's time derivative at one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorRates {
    /// x̂̇1 (contains the δ1 sgn(·) switching term).
    pub xhat1_dot: Vec5,
    /// x̂̇2.
    pub xhat2_dot: Vec5,
}

impl Estimator {
    /// An estimator with gains δ1, δ2 at the paper's x̂(0) = 0.
    pub fn new(delta1: f64, delta2: f64) -> Self {
        Estimator {
            delta1,
            delta2,
            estimate: Estimate::default(),
        }
    }

    /// Eq. (9) at the current estimate. `leaders` and `followers` pair each in-neighbour's
    /// weight a_kj with its message.
    #[inline]
    pub fn rates<'a>(
        &self,
        leaders: impl Iterator<Item = (f64, &'a LeaderState)>,
        followers: impl Iterator<Item = (f64, &'a Estimate)>,
    ) -> EstimatorRates {
        let me = &self.estimate;
        let mut s1 = Vec5::zeros();
        let mut s2 = Vec5::zeros();
        for (a, f) in followers {
            s1 += (me.xhat1 - f.xhat1) * a;
            s2 += (me.xhat2 - f.xhat2) * a;
        }
        for (a, l) in leaders {
            s1 += (me.xhat1 - l.phi) * a;
            s2 += (me.xhat2 - l.phi_dot) * a;
        }
        EstimatorRates {
            xhat1_dot: me.xhat2 - sgn_vec(&s1) * self.delta1,
            xhat2_dot: -sgn_vec(&s2) * self.delta2,
        }
    }

    /// Explicit Euler update with rates computed at the start of the step.
    #[inline]
    pub fn advance(&mut self, rates: &EstimatorRates, dt: f64) {
        self.estimate.xhat1 += rates.xhat1_dot * dt;
        self.estimate.xhat2 += rates.xhat2_dot * dt;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let rates = est.rates([(2.0, &leader)].into_iter(), [(0.5, &at)].into_iter());
        assert_eq!(rates.xhat1_dot, at.xhat2);
        assert_eq!(rates.xhat2_dot, Vec5::zeros());
    }
}
