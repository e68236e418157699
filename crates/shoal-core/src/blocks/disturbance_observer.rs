//! Eq. (26): the super-twisting disturbance observer; ω3 estimates the composite disturbance Q
//! of ẋ2 = Q + B τ.
//!
//! ```text
//! ω̇1 = ω2 + B τ,    ω2 = −β1 C^{1/2} sig^{1/2}(ω1 − x2) + ω3,    ω̇3 = −β2 C sgn(ω3 − ω2)
//! ```
//! ω1(0) = ω3(0) = 0. Since ω3 − ω2 = β1 C^{1/2} sig^{1/2}(ω1 − x2), the switching term is
//! sgn(ω1 − x2): a standard super-twisting differentiator of x2, converging in finite time when
//! Q is Lipschitz. With [`ObserverVariant::Off`] the block outputs ω3 ≡ 0 and never moves (the
//! ablation without disturbance compensation).

use crate::lane::{Lane, Vec5Of};
use crate::params::ObserverVariant;
use crate::sign::{sgn_vec, sig_half};

/// The observer (26): its gains and its state, for one follower ([`DisturbanceObserver`]) or
/// for the followers of a lane set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DisturbanceObserverOf<T: Lane> {
    beta1: T,
    beta2: T,
    /// diag(C).
    c: Vec5Of<T>,
    /// diag(C)^{1/2}, computed once.
    sqrt_c: Vec5Of<T>,
    variant: ObserverVariant,
    /// ω1, estimate of x2 = η̇.
    pub omega1: Vec5Of<T>,
    /// ω3, estimate of Q.
    pub omega3: Vec5Of<T>,
}

/// One follower's observer.
pub type DisturbanceObserver = DisturbanceObserverOf<f64>;

impl<T: Lane> DisturbanceObserverOf<T> {
    /// The observer with gains β1, β2 and diag(C) = `c` (per lane), at ω1 = ω3 = 0.
    pub fn new(beta1: T, beta2: T, c: Vec5Of<T>, variant: ObserverVariant) -> Self {
        DisturbanceObserverOf {
            beta1,
            beta2,
            c,
            sqrt_c: c.map(T::sqrt),
            variant,
            omega1: Vec5Of::zeros(),
            omega3: Vec5Of::zeros(),
        }
    }

    /// The estimate of Q that enters (34) this step: ω3, or 0 when the observer is off.
    #[inline]
    pub fn output(&self) -> Vec5Of<T> {
        self.output_at(&self.omega3)
    }

    /// [`Self::output`] at the state ω3 = `omega3` (this block's gains, that state).
    #[inline]
    pub fn output_at(&self, omega3: &Vec5Of<T>) -> Vec5Of<T> {
        match self.variant {
            ObserverVariant::SuperTwisting => *omega3,
            ObserverVariant::Off => Vec5Of::zeros(),
        }
    }

    /// ω2 of (26) at the current state and measurement x2.
    #[inline]
    pub fn omega2(&self, x2_earth: &Vec5Of<T>) -> Vec5Of<T> {
        self.omega2_at(&self.omega1, &self.omega3, x2_earth)
    }

    /// ω2 of (26) at the state ω1, ω3 and measurement x2.
    #[inline]
    fn omega2_at(&self, omega1: &Vec5Of<T>, omega3: &Vec5Of<T>, x2_earth: &Vec5Of<T>) -> Vec5Of<T> {
        -sig_half(&(omega1 - x2_earth)).component_mul(&self.sqrt_c) * self.beta1 + omega3
    }

    /// One explicit Euler step of (26) from the measured x2 and `b_tau` = B τ with the
    /// *applied* (saturated) τ. Does nothing when the observer is off.
    #[inline]
    pub fn advance(&mut self, x2_earth: &Vec5Of<T>, b_tau: &Vec5Of<T>, dt: T) {
        let (mut omega1, mut omega3) = (self.omega1, self.omega3);
        self.advance_at(&mut omega1, &mut omega3, x2_earth, b_tau, dt);
        (self.omega1, self.omega3) = (omega1, omega3);
    }

    /// [`Self::advance`] of the state ω1 = `omega1`, ω3 = `omega3` (this block's gains, that
    /// state: a lane set keeps its state apart from the gains it shares).
    #[inline]
    pub fn advance_at(
        &self,
        omega1: &mut Vec5Of<T>,
        omega3: &mut Vec5Of<T>,
        x2_earth: &Vec5Of<T>,
        b_tau: &Vec5Of<T>,
        dt: T,
    ) {
        if self.variant == ObserverVariant::Off {
            return;
        }
        let omega2 = self.omega2_at(omega1, omega3, x2_earth);
        let omega3_dot = -sgn_vec(&(*omega3 - omega2)).component_mul(&self.c) * self.beta2;
        *omega1 += (omega2 + b_tau) * dt;
        *omega3 += omega3_dot * dt;
    }
}

/// The observers of four followers in lanes, lane i from `observers[i]` (gains and state; they
/// must share one variant, which lane 0's gives).
pub fn observers_in_lanes(
    observers: [&DisturbanceObserver; 4],
) -> DisturbanceObserverOf<crate::lane::F64x4> {
    use crate::lane::{gather5, F64x4};
    DisturbanceObserverOf {
        beta1: F64x4(observers.map(|o| o.beta1)),
        beta2: F64x4(observers.map(|o| o.beta2)),
        c: gather5(observers.map(|o| &o.c)),
        sqrt_c: gather5(observers.map(|o| &o.sqrt_c)),
        variant: observers[0].variant,
        omega1: gather5(observers.map(|o| &o.omega1)),
        omega3: gather5(observers.map(|o| &o.omega3)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Vec5;

    /// Four observers of different gains, each fed its own x2 and B τ, stepped in lanes for
    /// 2 000 steps: each lane is its observer stepped alone, bit for bit.
    #[test]
    fn observers_in_lanes_are_each_observer_alone_bit_for_bit() {
        use crate::lane::{assert_lane_is, gather5, F64x4};
        let mut alone: Vec<DisturbanceObserver> = (0..4)
            .map(|i| {
                let x = i as f64;
                DisturbanceObserver::new(
                    2.0 + x,
                    1.5 * x + 0.5,
                    Vec5::new(5.0, 4.0 + x, 3.0, 2.0 * x + 1.0, 0.7),
                    ObserverVariant::SuperTwisting,
                )
            })
            .collect();
        let mut lanes = observers_in_lanes([&alone[0], &alone[1], &alone[2], &alone[3]]);
        let dt = 1e-3;
        for n in 0..2000 {
            let t = n as f64 * dt;
            let x2: Vec<Vec5> = (0..4)
                .map(|i| Vec5::from_fn(|r, _| ((1 + i + r) as f64 * t).sin() - 0.1 * i as f64))
                .collect();
            let b_tau: Vec<Vec5> = (0..4)
                .map(|i| Vec5::from_fn(|r, _| 0.3 * ((2 + i * r) as f64 * t).cos()))
                .collect();
            lanes.advance(
                &gather5([&x2[0], &x2[1], &x2[2], &x2[3]]),
                &gather5([&b_tau[0], &b_tau[1], &b_tau[2], &b_tau[3]]),
                F64x4::splat(dt),
            );
            for (i, o) in alone.iter_mut().enumerate() {
                o.advance(&x2[i], &b_tau[i], dt);
                let what = format!("step {n}");
                assert_lane_is(&lanes.omega1, i, &o.omega1, &what);
                assert_lane_is(&lanes.omega3, i, &o.omega3, &what);
            }
        }
        assert!(alone.iter().all(|o| o.omega3.norm() > 0.0));
    }

    #[test]
    fn converges_in_finite_time_on_a_smooth_disturbance() {
        // Double integrator ẋ2 = Q(t) + u with a known smooth Q and a known input; the observer
        // must lock onto Q within a few seconds and then stay within the discretisation floor.
        let (dt, beta1, beta2) = (1e-3, 2.0, 2.0);
        let c = Vec5::repeat(5.0);
        let q = |t: f64| {
            Vec5::new(
                0.3 * (0.5 * t).sin(),
                -0.2 + 0.1 * (0.3 * t).cos(),
                0.4,
                0.05 * t.sin(),
                -0.1 * (0.2 * t).sin(),
            )
        };
        let u = |t: f64| Vec5::repeat(0.2 * (0.1 * t).cos());
        let mut x2 = Vec5::new(0.5, -0.3, 0.0, 0.1, 0.2);
        let mut obs = DisturbanceObserver::new(beta1, beta2, c, ObserverVariant::SuperTwisting);
        let mut first_within: Option<f64> = None;
        let mut max_err_late: f64 = 0.0;
        for n in 0..20_000 {
            let t = n as f64 * dt;
            let err = (obs.omega3 - q(t)).abs().max();
            if err < 0.02 && first_within.is_none() {
                first_within = Some(t);
            }
            if t > 8.0 {
                max_err_late = max_err_late.max(err);
            }
            let b_tau = u(t);
            obs.advance(&x2, &b_tau, dt);
            x2 += (q(t) + b_tau) * dt;
        }
        let t_conv = first_within.expect("observer never came within 0.02 of Q");
        assert!(t_conv < 8.0, "took {t_conv} s");
        assert!(max_err_late < 0.02, "error after 8 s: {max_err_late}");
    }

    /// One step of (26) computed by hand, every channel different: diag C = [4, 9, 1, 16,
    /// 1/4] (square roots exact), β1 = 2, β2 = 3, ω1 − x2 = [4, −1, 1/4, 9, −16].
    #[test]
    fn one_step_matches_the_hand_computation() {
        let c = Vec5::new(4.0, 9.0, 1.0, 16.0, 0.25);
        let mut obs = DisturbanceObserver::new(2.0, 3.0, c, ObserverVariant::SuperTwisting);
        let x2 = Vec5::new(0.0, 1.0, 0.0, 1.0, 16.0);
        obs.omega1 = Vec5::new(4.0, 0.0, 0.25, 10.0, 0.0);
        obs.omega3 = Vec5::new(1.0, -1.0, 0.5, 2.0, -3.0);
        // ω2 = −β1 C^½ sig^½(ω1 − x2) + ω3 = −2·[2·2, 3·(−1), 1·½, 4·3, ½·(−4)] + ω3
        assert_eq!(obs.omega2(&x2), Vec5::new(-7.0, 5.0, -0.5, -22.0, 1.0));
        let b_tau = Vec5::new(0.5, 1.0, -1.0, 2.0, 0.0);
        assert_eq!(obs.output(), obs.omega3);
        obs.advance(&x2, &b_tau, 0.5);
        // ω̇1 = ω2 + Bτ = [−6.5, 6, −1.5, −20, 1]
        assert_eq!(obs.omega1, Vec5::new(0.75, 3.0, -0.5, 0.0, 0.5));
        // ω3 − ω2 = [8, −6, 1, 24, −4]: ω̇3 = −β2 C sgn(·) = [−12, 27, −3, −48, ¾]
        assert_eq!(obs.omega3, Vec5::new(-5.0, 12.5, -1.0, -22.0, -2.625));
    }

    /// Switched off, the observer outputs zero and its state never moves.
    #[test]
    fn off_outputs_zero_and_stands_still() {
        let mut obs = DisturbanceObserver::new(2.0, 3.0, Vec5::repeat(4.0), ObserverVariant::Off);
        obs.omega3 = Vec5::repeat(1.5);
        let before = obs;
        obs.advance(&Vec5::repeat(2.0), &Vec5::repeat(-1.0), 0.1);
        assert_eq!(obs, before);
        assert_eq!(obs.output(), Vec5::zeros());
    }
}
