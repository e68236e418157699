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
