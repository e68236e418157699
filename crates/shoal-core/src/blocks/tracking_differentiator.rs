//! Eq. (24): the linear tracking differentiator, and the backward difference it replaces in the
//! ablation without it.
//!
//! ```text
//! α̇_d = α_t,     α̇_t = −ε_d² (α_d − α) − 2 ε_d α_t,     α_d(0) = α(0), α_t(0) = 0
//! ```
//! A critically damped second-order filter: α_d tracks α, α_t tracks α̇ with a lag of about
//! 2/ε_d, and α_t replaces the analytic derivative of the virtual control in (34).
//!
//! With [`AlphaDerivative::BackwardDifference`] the α̇ of (34) is (α_n − α_{n−1})/dt instead
//! (0 at the first step), which feeds the estimator's chattering straight into τ_s; the filter
//! still runs, for an e2 taken against α_d.

use crate::lane::{Lane, Vec5Of};
use crate::params::AlphaDerivative;

/// The tracking differentiator (24): its bandwidth and its state, for one follower
/// ([`TrackingDifferentiator`]) or for the followers of a lane set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackingDifferentiatorOf<T: Lane> {
    eps_d: T,
    /// α_d, the filtered α.
    pub alpha_d: Vec5Of<T>,
    /// α_t, the estimate of α̇.
    pub alpha_t: Vec5Of<T>,
    initialised: bool,
}

/// One follower's tracking differentiator.
pub type TrackingDifferentiator = TrackingDifferentiatorOf<f64>;

impl<T: Lane> TrackingDifferentiatorOf<T> {
    /// A differentiator of bandwidth ε_d (per lane) that initialises itself from the first α it
    /// sees.
    pub fn new(eps_d: T) -> Self {
        TrackingDifferentiatorOf {
            eps_d,
            alpha_d: Vec5Of::zeros(),
            alpha_t: Vec5Of::zeros(),
            initialised: false,
        }
    }

    /// Sets α_d = α and α_t = 0 on the first call (the paper's initial condition); no-op after.
    #[inline]
    pub fn initialise(&mut self, alpha: &Vec5Of<T>) {
        let mut state = self.state();
        state.initialise(alpha);
        self.set_state(&state);
    }

    /// One explicit Euler step of (24) driven by `alpha`.
    #[inline]
    pub fn advance(&mut self, alpha: &Vec5Of<T>, dt: T) {
        let mut state = self.state();
        self.advance_at(&mut state, alpha, dt);
        self.set_state(&state);
    }

    /// [`Self::advance`] of the filter's part of `state` (this filter's bandwidth, that state).
    #[inline]
    fn advance_at(&self, state: &mut DifferentiatorStateOf<T>, alpha: &Vec5Of<T>, dt: T) {
        state.initialise(alpha);
        let eps_d = self.eps_d;
        let alpha_t_dot =
            -(state.alpha_d - alpha) * (eps_d * eps_d) - state.alpha_t * (T::splat(2.0) * eps_d);
        state.alpha_d += state.alpha_t * dt;
        state.alpha_t += alpha_t_dot * dt;
    }

    #[inline]
    fn state(&self) -> DifferentiatorStateOf<T> {
        DifferentiatorStateOf {
            alpha_d: self.alpha_d,
            alpha_t: self.alpha_t,
            initialised: self.initialised,
            alpha_prev: None,
        }
    }

    #[inline]
    fn set_state(&mut self, state: &DifferentiatorStateOf<T>) {
        (self.alpha_d, self.alpha_t) = (state.alpha_d, state.alpha_t);
        self.initialised = state.initialised;
    }
}

/// What a differentiator block changes as it steps (its bandwidth and source are the rest):
/// the filter's α_d, α_t and whether it has started, and the previous α of the backward
/// difference.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DifferentiatorStateOf<T: Lane> {
    alpha_d: Vec5Of<T>,
    alpha_t: Vec5Of<T>,
    initialised: bool,
    alpha_prev: Option<Vec5Of<T>>,
}

impl<T: Lane> DifferentiatorStateOf<T> {
    /// α_d = α, α_t = 0 if the filter has not started.
    #[inline]
    fn initialise(&mut self, alpha: &Vec5Of<T>) {
        if !self.initialised {
            self.alpha_d = *alpha;
            self.alpha_t = Vec5Of::zeros();
            self.initialised = true;
        }
    }
}

/// What the differentiator block hands on in one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlphaRatesOf<T: Lane> {
    /// α_d, the filtered α (for an e2 taken against it).
    pub alpha_d: Vec5Of<T>,
    /// The α̇ that enters (34): α_t of (24), or the backward difference.
    pub alpha_dot: Vec5Of<T>,
}

/// One follower's [`AlphaRatesOf`].
pub type AlphaRates = AlphaRatesOf<f64>;

/// The source of α̇ for (34): the filter (24) with its bandwidth, and, in the ablation, the
/// previous α of a backward difference; for one follower ([`Differentiator`]) or a lane set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DifferentiatorOf<T: Lane> {
    source: AlphaDerivative,
    filter: TrackingDifferentiatorOf<T>,
    /// α of the previous step (backward difference).
    alpha_prev: Option<Vec5Of<T>>,
}

/// One follower's differentiator block.
pub type Differentiator = DifferentiatorOf<f64>;

impl<T: Lane> DifferentiatorOf<T> {
    /// The block with bandwidth ε_d, taking α̇ from `source`.
    pub fn new(eps_d: T, source: AlphaDerivative) -> Self {
        DifferentiatorOf {
            source,
            filter: TrackingDifferentiatorOf::new(eps_d),
            alpha_prev: None,
        }
    }

    /// The filter's state.
    pub fn filter(&self) -> &TrackingDifferentiatorOf<T> {
        &self.filter
    }

    /// What the block changes as it steps.
    #[inline]
    pub fn state(&self) -> DifferentiatorStateOf<T> {
        DifferentiatorStateOf {
            alpha_prev: self.alpha_prev,
            ..self.filter.state()
        }
    }

    /// Puts `state` (of [`Self::state`]) in.
    #[inline]
    pub fn set_state(&mut self, state: &DifferentiatorStateOf<T>) {
        self.filter.set_state(state);
        self.alpha_prev = state.alpha_prev;
    }

    /// α_d and α̇ at this step's α (the filter starts on the first α it sees).
    #[inline]
    pub fn rates(&mut self, alpha: &Vec5Of<T>, dt: T) -> AlphaRatesOf<T> {
        let mut state = self.state();
        let rates = self.rates_at(&mut state, alpha, dt);
        self.set_state(&state);
        rates
    }

    /// [`Self::rates`] at `state` (this block's bandwidth and source, that state: a lane set
    /// keeps its state apart from the gains it shares).
    #[inline]
    pub fn rates_at(
        &self,
        state: &mut DifferentiatorStateOf<T>,
        alpha: &Vec5Of<T>,
        dt: T,
    ) -> AlphaRatesOf<T> {
        state.initialise(alpha);
        let alpha_dot = match self.source {
            AlphaDerivative::TrackingDifferentiator => state.alpha_t,
            AlphaDerivative::BackwardDifference => match state.alpha_prev {
                Some(prev) => (alpha - prev) / dt,
                None => Vec5Of::zeros(),
            },
        };
        AlphaRatesOf {
            alpha_d: state.alpha_d,
            alpha_dot,
        }
    }

    /// Advances the filter by one step driven by `alpha` (and remembers α for the backward
    /// difference).
    #[inline]
    pub fn advance(&mut self, alpha: &Vec5Of<T>, dt: T) {
        let mut state = self.state();
        self.advance_at(&mut state, alpha, dt);
        self.set_state(&state);
    }

    /// [`Self::advance`] of `state`.
    #[inline]
    pub fn advance_at(&self, state: &mut DifferentiatorStateOf<T>, alpha: &Vec5Of<T>, dt: T) {
        if self.source == AlphaDerivative::BackwardDifference {
            state.alpha_prev = Some(*alpha);
        }
        self.filter.advance_at(state, alpha, dt);
    }
}

/// Four followers' differentiator blocks in lanes, lane i from `blocks[i]` (bandwidth and
/// state; they must share one source and be at the same step, as lane 0's says).
pub fn differentiators_in_lanes(
    blocks: [&Differentiator; 4],
) -> DifferentiatorOf<crate::lane::F64x4> {
    use crate::lane::{gather5, F64x4};
    DifferentiatorOf {
        source: blocks[0].source,
        filter: TrackingDifferentiatorOf {
            eps_d: F64x4(blocks.map(|b| b.filter.eps_d)),
            alpha_d: gather5(blocks.map(|b| &b.filter.alpha_d)),
            alpha_t: gather5(blocks.map(|b| &b.filter.alpha_t)),
            initialised: blocks[0].filter.initialised,
        },
        alpha_prev: blocks[0].alpha_prev.map(|_| {
            let prev = blocks.map(|b| b.alpha_prev.unwrap_or_default());
            gather5([&prev[0], &prev[1], &prev[2], &prev[3]])
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Vec5;

    /// Four differentiator blocks of different bandwidths, each driven by its own α, stepped in
    /// lanes for 2 000 steps with either source: each lane is its block stepped alone, bit for
    /// bit, in α_d, α_t and the α̇ handed on.
    #[test]
    fn differentiators_in_lanes_are_each_block_alone_bit_for_bit() {
        use crate::lane::{gather5, lane5, F64x4};
        for source in [
            AlphaDerivative::TrackingDifferentiator,
            AlphaDerivative::BackwardDifference,
        ] {
            let mut alone: Vec<Differentiator> = (0..4)
                .map(|i| Differentiator::new(8.0 + 3.0 * i as f64, source))
                .collect();
            let mut lanes = differentiators_in_lanes([&alone[0], &alone[1], &alone[2], &alone[3]]);
            let dt = 1e-3;
            let bits = |v: Vec5| v.map(f64::to_bits);
            for n in 0..2000 {
                let t = n as f64 * dt;
                let alpha: Vec<Vec5> = (0..4)
                    .map(|i| Vec5::from_fn(|r, _| ((1 + i + r) as f64 * t).sin() + i as f64))
                    .collect();
                let alpha4 = gather5([&alpha[0], &alpha[1], &alpha[2], &alpha[3]]);
                let rates4 = lanes.rates(&alpha4, F64x4::splat(dt));
                lanes.advance(&alpha4, F64x4::splat(dt));
                for (i, d) in alone.iter_mut().enumerate() {
                    let rates = d.rates(&alpha[i], dt);
                    d.advance(&alpha[i], dt);
                    assert_eq!(bits(lane5(&rates4.alpha_dot, i)), bits(rates.alpha_dot));
                    assert_eq!(bits(lane5(&rates4.alpha_d, i)), bits(rates.alpha_d));
                    let f = lanes.filter();
                    assert_eq!(bits(lane5(&f.alpha_d, i)), bits(d.filter().alpha_d), "{n}");
                    assert_eq!(bits(lane5(&f.alpha_t, i)), bits(d.filter().alpha_t), "{n}");
                }
            }
        }
    }

    #[test]
    fn tracks_the_derivative_of_a_sinusoid() {
        // α = sin(ω t) with ω = 0.5 rad/s: after the transient, α_t ≈ ω cos(ω t). The filter
        // 1/(1 + s/ε)² has gain ≈ 1 − (ω/ε)² and phase lag 2ω/ε, so the error stays near
        // ω·2ω/ε ≈ 0.06 for ε = 8; require < 0.07 and that α_d follows α to < 0.13.
        let (omega, eps, dt) = (0.5, 8.0, 1e-3);
        let mut td = TrackingDifferentiator::new(eps);
        let mut max_err_t: f64 = 0.0;
        let mut max_err_d: f64 = 0.0;
        for n in 0..30_000 {
            let t = n as f64 * dt;
            let alpha = Vec5::repeat((omega * t).sin());
            if t > 5.0 {
                max_err_t = max_err_t.max((td.alpha_t[0] - omega * (omega * t).cos()).abs());
                max_err_d = max_err_d.max((td.alpha_d[0] - alpha[0]).abs());
            }
            td.advance(&alpha, dt);
        }
        assert!(max_err_t < 0.07, "α_t error {max_err_t}");
        assert!(max_err_d < 0.13, "α_d error {max_err_d}");
        // and it does get better with a faster filter
        let mut td = TrackingDifferentiator::new(40.0);
        let mut err_fast: f64 = 0.0;
        for n in 0..30_000 {
            let t = n as f64 * dt;
            if t > 5.0 {
                err_fast = err_fast.max((td.alpha_t[0] - omega * (omega * t).cos()).abs());
            }
            td.advance(&Vec5::repeat((omega * t).sin()), dt);
        }
        assert!(err_fast < max_err_t / 3.0, "ε = 40 gives {err_fast}");
    }

    #[test]
    fn starts_on_its_input_with_zero_rate() {
        let mut td = TrackingDifferentiator::new(8.0);
        let a0 = Vec5::new(1.0, 2.0, 3.0, 4.0, 5.0);
        td.initialise(&a0);
        assert_eq!(td.alpha_d, a0);
        assert_eq!(td.alpha_t, Vec5::zeros());
        td.initialise(&Vec5::zeros());
        assert_eq!(td.alpha_d, a0, "initialise is a no-op after the first call");
    }

    /// Two Euler steps of (24) by hand, ε_d = 2 and dt = ½ (ε_d·dt = 1, where the discrete
    /// filter settles on a constant input in two steps): from α_d = [1, 2, 3, 4, 5], α_t = 0,
    /// driven by α = [3, 2, 1, 4, 9].
    #[test]
    fn two_steps_match_the_hand_computation() {
        let mut td = TrackingDifferentiator::new(2.0);
        td.initialise(&Vec5::new(1.0, 2.0, 3.0, 4.0, 5.0));
        let alpha = Vec5::new(3.0, 2.0, 1.0, 4.0, 9.0);
        // α̇_t = −4 (α_d − α) − 4 α_t = [8, 0, −8, 0, 16]; α_d moves with the old α_t = 0
        td.advance(&alpha, 0.5);
        assert_eq!(td.alpha_d, Vec5::new(1.0, 2.0, 3.0, 4.0, 5.0));
        assert_eq!(td.alpha_t, Vec5::new(4.0, 0.0, -4.0, 0.0, 8.0));
        // α̇_t = [8, 0, −8, 0, 16] − 4·[4, 0, −4, 0, 8] = −[8, 0, −8, 0, 16]
        td.advance(&alpha, 0.5);
        assert_eq!(td.alpha_d, alpha);
        assert_eq!(td.alpha_t, Vec5::zeros());
    }

    /// A step of (24) by hand with ε_d = 4 (ε_d² = 16 and 2ε_d = 8 tell every gain apart) and a
    /// rate already moving: α_d = 0, α_t = [1, −2, 0, ½, 3], α = [1, 0, −1, 2, ½], dt = ⅛.
    #[test]
    fn a_step_with_a_moving_rate_matches_the_hand_computation() {
        let mut td = TrackingDifferentiator::new(4.0);
        td.initialise(&Vec5::zeros());
        td.alpha_t = Vec5::new(1.0, -2.0, 0.0, 0.5, 3.0);
        td.advance(&Vec5::new(1.0, 0.0, -1.0, 2.0, 0.5), 0.125);
        // α̇_t = −16 (0 − α) − 8 α_t = [16, 0, −16, 32, 8] − [8, −16, 0, 4, 24]
        //      = [8, 16, −16, 28, −16]; α_d moves with the old α_t
        assert_eq!(td.alpha_d, Vec5::new(0.125, -0.25, 0.0, 0.0625, 0.375));
        assert_eq!(td.alpha_t, Vec5::new(2.0, 0.0, -2.0, 4.0, 1.0));
    }

    /// The α̇ that enters (34): the filter's α_t, or (α_n − α_{n−1})/dt (0 at the first step)
    /// in the ablation, whose filter still runs for α_d.
    #[test]
    fn the_derivative_comes_from_the_chosen_source() {
        let a0 = Vec5::repeat(1.0);
        let a1 = Vec5::new(1.5, 1.0, 0.0, 2.0, -1.0);
        let a2 = Vec5::new(2.0, 1.0, 0.0, 2.0, -3.0);
        for source in [
            AlphaDerivative::TrackingDifferentiator,
            AlphaDerivative::BackwardDifference,
        ] {
            let mut d = Differentiator::new(2.0, source);
            // each step as the controller runs it: rates from α_n, then advance
            assert_eq!(d.rates(&a0, 0.5).alpha_dot, Vec5::zeros());
            d.advance(&a0, 0.5);
            d.rates(&a1, 0.5);
            d.advance(&a1, 0.5);
            let filter_rate = d.filter().alpha_t;
            assert_ne!(filter_rate, Vec5::zeros(), "the filter did not run");
            let r = d.rates(&a2, 0.5);
            assert_eq!(r.alpha_d, d.filter().alpha_d);
            let want = match source {
                AlphaDerivative::TrackingDifferentiator => filter_rate,
                // (α_2 − α_1)/dt
                AlphaDerivative::BackwardDifference => Vec5::new(1.0, 0.0, 0.0, 0.0, -4.0),
            };
            assert_eq!(r.alpha_dot, want);
        }
    }
}
