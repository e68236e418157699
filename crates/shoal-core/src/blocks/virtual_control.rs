//! Eqs. (19)–(22): the virtual control law (21) and the tracking errors around it.
//!
//! ```text
//! e1 = x1 − x̂1                          (19)
//! α  = −H1 e1 + x̂̇1                      (21, as printed)   or   α = −H1 e1 + x̂2   (repair)
//! e2 = x2 − α                            (22, as printed)   or   e2 = x2 − α_d    (repair)
//! ```
//! x1 = η and x2 = η̇ = J(η)ν are the follower's own pose and velocity in the earth frame; x̂1,
//! x̂2 and x̂̇1 come from its estimator (9), α_d from the tracking differentiator (24).
//!
//! The printed α contains the estimator's δ1·sgn(·) switching term, which chatters at every
//! step; [`AlphaFeedforward::Xhat2`] feeds the smooth x̂2 forward instead (docs/paper.md).
//!
//! The printed α is linear in e1, so it asks a follower far from its estimate for any speed;
//! [`VirtualControlForm::Bounded`] bounds its feedback part per channel:
//!
//! ```text
//! α = −σ(H1 e1) + (feed-forward),     |σ_i| ≤ v_i = alpha_bound_i
//! σ(s) = s                                         if |s| ≤ v/2
//! σ(s) = sgn(s) · (v/2) · (1 + tanh((|s| − v/2) / (v/2)))   otherwise
//! ```
//! σ is odd, increasing, continuously differentiable (slope 1 on both sides of the knee v/2)
//! and bounded by v. With the Lyapunov function V1 = Σ_i ∫₀^{e1,i} σ_i(H1,i s) / H1,i ds (½‖e1‖²
//! for the linear form), V̇1 = ρᵀ(e2 − σ + x̂2 − x̂̇1) with ρ = H1⁻¹σ(H1 e1): the cross term
//! ρᵀe2 is what (34) must cancel, so the bounded form puts −ρ where (34) has −e1
//! ([`VirtualCommand::e1_law`]). Both σ and ρ are the identity inside the knee, bit for bit.

use crate::blocks::estimator::{EstimateOf, EstimatorRatesOf};
use crate::lane::{Lane, LaneMask, Vec5Of};
use crate::params::{AlphaFeedforward, E2Reference, VirtualControlForm};
use crate::Vec5;

/// Where σ stops being the identity: half the bound.
#[inline]
fn knee<T: Lane>(v: T) -> T {
    T::splat(0.5) * v
}

/// σ of the bounded virtual control for one channel (of one follower or per lane): the
/// identity while |s| ≤ v/2, then a tanh that approaches ±v with slope 1 at the knee. `v > 0`.
#[inline]
pub fn smooth_bound<T: Lane>(s: T, v: T) -> T {
    let knee = knee(v);
    let a = s.abs();
    let inside = a.le(knee);
    if inside.all() {
        s
    } else {
        let bounded = (knee * (T::splat(1.0) + ((a - knee) / knee).tanh())).copysign(s);
        T::select(inside, s, bounded)
    }
}

/// ρ = σ(h·e)/h for one channel, and e itself (not (h·e)/h, which may differ in the last bit)
/// inside the knee.
#[inline]
fn law_term<T: Lane>(e: T, h: T, v: T) -> T {
    let s = h * e;
    let inside = s.abs().le(knee(v));
    if inside.all() {
        e
    } else {
        T::select(inside, e, smooth_bound(s, v) / h)
    }
}

/// The virtual control: its gain H1 and the options of its printed form, for one follower
/// ([`VirtualControl`]) or a lane set. Stateless.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VirtualControlOf<T: Lane> {
    h1: Vec5Of<T>,
    feedforward: AlphaFeedforward,
    e2_reference: E2Reference,
    /// `Some(v)`: the bounded form with `alpha_bound` v; `None`: linear, as printed.
    bound: Option<Vec5Of<T>>,
}

/// One follower's virtual control.
pub type VirtualControl = VirtualControlOf<f64>;

/// e1 and α of one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VirtualCommandOf<T: Lane> {
    /// e1 = x1 − x̂1 (19).
    pub e1: Vec5Of<T>,
    /// α of (21).
    pub alpha: Vec5Of<T>,
    /// What (34) subtracts for e1: e1 itself (linear form), or ρ = H1⁻¹σ(H1 e1) (bounded form).
    pub e1_law: Vec5Of<T>,
}

/// One follower's [`VirtualCommandOf`].
pub type VirtualCommand = VirtualCommandOf<f64>;

impl<T: Lane> VirtualControlOf<T> {
    /// The linear virtual control of (21) with diag(H1) = `h1`.
    pub fn new(h1: Vec5Of<T>, feedforward: AlphaFeedforward, e2_reference: E2Reference) -> Self {
        VirtualControlOf {
            h1,
            feedforward,
            e2_reference,
            bound: None,
        }
    }

    /// The same law in the form `form`; `alpha_bound` (every entry > 0) is used by
    /// [`VirtualControlForm::Bounded`] only.
    pub fn with_form(self, form: VirtualControlForm, alpha_bound: Vec5Of<T>) -> Self {
        VirtualControlOf {
            bound: match form {
                VirtualControlForm::Linear => None,
                VirtualControlForm::Bounded => Some(alpha_bound),
            },
            ..self
        }
    }

    /// (19) and (21): e1 and α from the pose `x1_earth`, this step's estimate and its rates.
    #[inline]
    pub fn command(
        &self,
        x1_earth: &Vec5Of<T>,
        estimate: &EstimateOf<T>,
        rates: &EstimatorRatesOf<T>,
    ) -> VirtualCommandOf<T> {
        let e1 = x1_earth - estimate.xhat1;
        let feedforward = match self.feedforward {
            AlphaFeedforward::Raw => rates.xhat1_dot,
            AlphaFeedforward::Xhat2 => estimate.xhat2,
        };
        match self.bound {
            None => VirtualCommandOf {
                e1,
                alpha: -self.h1.component_mul(&e1) + feedforward,
                e1_law: e1,
            },
            Some(v) => {
                let h1e1 = self.h1.component_mul(&e1);
                VirtualCommandOf {
                    e1,
                    alpha: -h1e1.zip_map(&v, smooth_bound) + feedforward,
                    e1_law: Vec5Of::from_fn(|i, _| law_term(e1[i], self.h1[i], v[i])),
                }
            }
        }
    }

    /// (22): e2 = x2 − α, or x2 − α_d with [`E2Reference::AlphaD`].
    #[inline]
    pub fn velocity_error(
        &self,
        x2_earth: &Vec5Of<T>,
        alpha: &Vec5Of<T>,
        alpha_d: &Vec5Of<T>,
    ) -> Vec5Of<T> {
        match self.e2_reference {
            E2Reference::Alpha => x2_earth - alpha,
            E2Reference::AlphaD => x2_earth - alpha_d,
        }
    }
}

/// Four followers' virtual controls in lanes, lane i from `laws[i]` (they must share one form,
/// feed-forward and e2 reference, as lane 0's say).
pub fn virtual_controls_in_lanes(
    laws: [&VirtualControl; 4],
) -> VirtualControlOf<crate::lane::F64x4> {
    use crate::lane::gather5;
    VirtualControlOf {
        h1: gather5(laws.map(|l| &l.h1)),
        feedforward: laws[0].feedforward,
        e2_reference: laws[0].e2_reference,
        bound: laws[0].bound.map(|_| {
            let b = laws.map(|l| l.bound.unwrap_or_else(|| Vec5::repeat(f64::INFINITY)));
            gather5([&b[0], &b[1], &b[2], &b[3]])
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::blocks::estimator::{Estimate, EstimatorRates};

    /// Four followers' virtual controls (different H1, bounds, poses and estimates: some
    /// channels inside the knee, some past it, in the same lane set) in both forms and with
    /// both feed-forwards: in lanes e1, α, the e1 of (34) and e2 are each follower's own, bit
    /// for bit.
    #[test]
    fn virtual_controls_in_lanes_are_each_followers_own_bit_for_bit() {
        use crate::lane::{gather5, lane5};
        let f = |i: usize, scale: f64| Vec5::from_fn(|r, _| scale * ((5 * i + 2 * r) as f64).sin());
        let g = |v: &[Vec5]| gather5([&v[0], &v[1], &v[2], &v[3]]);
        let x1: Vec<Vec5> = (0..4).map(|i| f(i, 1.5)).collect();
        let x2: Vec<Vec5> = (0..4).map(|i| f(i + 7, 1.0)).collect();
        let alpha_d: Vec<Vec5> = (0..4).map(|i| f(i + 9, 0.7)).collect();
        let est: Vec<Estimate> = (0..4)
            .map(|i| Estimate {
                xhat1: f(i + 1, 0.5),
                xhat2: f(i + 2, 0.3),
            })
            .collect();
        let rates: Vec<EstimatorRates> = (0..4)
            .map(|i| EstimatorRates {
                xhat1_dot: f(i + 3, 5.0),
                xhat2_dot: f(i + 4, 5.0),
            })
            .collect();
        let est4 = EstimateOf {
            xhat1: g(&est.iter().map(|e| e.xhat1).collect::<Vec<_>>()),
            xhat2: g(&est.iter().map(|e| e.xhat2).collect::<Vec<_>>()),
        };
        let rates4 = EstimatorRatesOf {
            xhat1_dot: g(&rates.iter().map(|r| r.xhat1_dot).collect::<Vec<_>>()),
            xhat2_dot: g(&rates.iter().map(|r| r.xhat2_dot).collect::<Vec<_>>()),
        };
        let bits = |v: Vec5| v.map(f64::to_bits);
        let mut outside = 0;
        for form in [VirtualControlForm::Linear, VirtualControlForm::Bounded] {
            for (ff, e2r) in [
                (AlphaFeedforward::Xhat2, E2Reference::Alpha),
                (AlphaFeedforward::Raw, E2Reference::AlphaD),
            ] {
                let laws: Vec<VirtualControl> = (0..4)
                    .map(|i| {
                        VirtualControl::new(Vec5::repeat(2.0 + i as f64), ff, e2r).with_form(
                            form,
                            Vec5::new(0.8, 1.1, 2.0 + i as f64, 0.5, f64::INFINITY),
                        )
                    })
                    .collect();
                let lanes = virtual_controls_in_lanes([&laws[0], &laws[1], &laws[2], &laws[3]]);
                let cmd4 = lanes.command(&g(&x1), &est4, &rates4);
                let e2_4 = lanes.velocity_error(&g(&x2), &cmd4.alpha, &g(&alpha_d));
                for i in 0..4 {
                    let cmd = laws[i].command(&x1[i], &est[i], &rates[i]);
                    assert_eq!(bits(lane5(&cmd4.e1, i)), bits(cmd.e1));
                    assert_eq!(bits(lane5(&cmd4.alpha, i)), bits(cmd.alpha), "{form:?} {i}");
                    assert_eq!(
                        bits(lane5(&cmd4.e1_law, i)),
                        bits(cmd.e1_law),
                        "{form:?} {i}"
                    );
                    let e2 = laws[i].velocity_error(&x2[i], &cmd.alpha, &alpha_d[i]);
                    assert_eq!(bits(lane5(&e2_4, i)), bits(e2));
                    if form == VirtualControlForm::Bounded {
                        outside += (0..5).filter(|&c| cmd.e1_law[c] != cmd.e1[c]).count();
                    }
                }
            }
        }
        assert!(
            outside > 0 && outside < 40,
            "{outside} channels past the knee"
        );
    }

    #[test]
    fn alpha_is_the_h1_feedback_plus_the_chosen_feed_forward() {
        let h1 = Vec5::new(1.0, 2.0, 3.0, 4.0, 5.0);
        let x1 = Vec5::new(1.0, 1.0, 1.0, 1.0, 1.0);
        let est = Estimate {
            xhat1: Vec5::new(0.5, 2.0, 1.0, -1.0, 0.0),
            xhat2: Vec5::new(0.1, 0.2, 0.3, 0.4, 0.5),
        };
        let rates = EstimatorRates {
            xhat1_dot: Vec5::new(-5.0, 5.0, -5.0, 5.0, 0.0),
            xhat2_dot: Vec5::zeros(),
        };
        // e1 = [0.5, -1, 0, 2, 1]; −H1 e1 = [-0.5, 2, 0, -8, -5]
        let repaired = VirtualControl::new(h1, AlphaFeedforward::Xhat2, E2Reference::Alpha)
            .command(&x1, &est, &rates);
        assert_eq!(repaired.e1, Vec5::new(0.5, -1.0, 0.0, 2.0, 1.0));
        let expected = Vec5::new(-0.4, 2.2, 0.3, -7.6, -4.5);
        assert!(
            (repaired.alpha - expected).abs().max() < 1e-15,
            "{}",
            repaired.alpha
        );
        let raw = VirtualControl::new(h1, AlphaFeedforward::Raw, E2Reference::Alpha)
            .command(&x1, &est, &rates);
        assert_eq!(raw.alpha, Vec5::new(-5.5, 7.0, -5.0, -3.0, -5.0));
    }

    #[test]
    fn the_velocity_error_is_taken_against_the_chosen_reference() {
        let x2 = Vec5::repeat(1.0);
        let alpha = Vec5::repeat(0.25);
        let alpha_d = Vec5::repeat(0.75);
        let h1 = Vec5::repeat(5.0);
        let paper = VirtualControl::new(h1, AlphaFeedforward::Xhat2, E2Reference::Alpha);
        assert_eq!(
            paper.velocity_error(&x2, &alpha, &alpha_d),
            Vec5::repeat(0.75)
        );
        let repair = VirtualControl::new(h1, AlphaFeedforward::Xhat2, E2Reference::AlphaD);
        assert_eq!(
            repair.velocity_error(&x2, &alpha, &alpha_d),
            Vec5::repeat(0.25)
        );
    }

    /// σ: the identity up to the knee v/2 (bit for bit), odd, strictly increasing, slope 1 on
    /// both sides of the knee, and below v however large its argument.
    #[test]
    fn the_smooth_bound_is_the_identity_inside_the_knee_and_stays_below_the_bound() {
        let v = 0.8;
        for s in [0.0, 1e-12, 0.1, 0.3999, 0.4, -0.4, -0.2] {
            assert_eq!(smooth_bound(s, v).to_bits(), s.to_bits(), "{s}");
        }
        // analytic values beyond the knee: σ(0.4 + 0.4 artanh(½)) = 0.4 (1 + ½) = 0.6
        let s = 0.4 + 0.4 * 0.5f64.atanh();
        assert!((smooth_bound(s, v) - 0.6).abs() < 1e-15);
        assert!((smooth_bound(-s, v) + 0.6).abs() < 1e-15);
        // strictly increasing and inside (−v, v) where tanh has not rounded to 1
        let mut prev = -v;
        for i in -2_000..=2_000 {
            let s = i as f64 * 1e-3;
            let y = smooth_bound(s, v);
            assert!(y.abs() < v && y > prev, "s = {s}: {y}");
            assert_eq!(smooth_bound(-s, v), -y);
            prev = y;
        }
        // far out, in floating point, it reaches v and never passes it
        for s in [3.0, 10.0, 1e6, 1e300] {
            let y = smooth_bound(s, v);
            assert!(y <= v && y > v - 1e-3, "{s}: {y}");
        }
        // slope 1 just outside the knee
        let h = 1e-7;
        let slope = (smooth_bound(0.4 + 2.0 * h, v) - smooth_bound(0.4 + h, v)) / h;
        assert!((slope - 1.0).abs() < 1e-6, "{slope}");
        // an infinite bound bounds nothing
        assert_eq!(smooth_bound(1e300, f64::INFINITY), 1e300);
    }

    /// The bounded form: |α − x̂2| ≤ v per channel however far the follower is, (34)'s e1 term
    /// is ρ = σ(H1 e1)/H1 (below v/H1), and close to the estimate both equal the linear form's
    /// bit for bit.
    #[test]
    fn the_bounded_form_bounds_the_feedback_and_equals_the_linear_form_near_the_estimate() {
        let h1 = Vec5::new(5.0, 5.0, 2.0, 4.0, 4.0);
        let v = Vec5::new(0.8, 0.8, 0.8, 0.5, f64::INFINITY);
        let est = Estimate {
            xhat1: Vec5::zeros(),
            xhat2: Vec5::new(0.6, 1.5, -0.25, 0.01, 0.02),
        };
        let rates = EstimatorRates {
            xhat1_dot: Vec5::zeros(),
            xhat2_dot: Vec5::zeros(),
        };
        let linear = VirtualControl::new(h1, AlphaFeedforward::Xhat2, E2Reference::Alpha);
        let bounded = linear.with_form(VirtualControlForm::Bounded, v);
        assert_eq!(
            linear.with_form(VirtualControlForm::Linear, v),
            linear,
            "the linear form ignores the bound"
        );
        let far = Vec5::new(30.0, -12.0, 7.0, 1.2, -2.0);
        let cmd = bounded.command(&far, &est, &rates);
        let feedback = est.xhat2 - cmd.alpha;
        for i in 0..4 {
            assert!(feedback[i].abs() <= v[i], "channel {i}: {}", feedback[i]);
            assert!(
                feedback[i].abs() > 0.9 * v[i],
                "channel {i}: {}",
                feedback[i]
            );
            assert!(feedback[i].signum() == far[i].signum(), "channel {i}");
            assert!(cmd.e1_law[i].abs() <= v[i] / h1[i], "channel {i}");
            assert!(
                (cmd.e1_law[i] - feedback[i] / h1[i]).abs() < 1e-12,
                "ρ = σ/H1 on channel {i}"
            );
        }
        // ψ unbounded: the linear law on that channel
        assert_eq!(cmd.alpha[4], -h1[4] * far[4] + est.xhat2[4]);
        assert_eq!(cmd.e1_law[4], far[4]);
        assert_eq!(cmd.e1, far);
        // near the estimate (|H1 e1| ≤ v/2 on every channel) both forms agree exactly
        let near = Vec5::new(0.07, -0.05, 0.19, 0.06, 3.0);
        assert_eq!(
            bounded.command(&near, &est, &rates),
            linear.command(&near, &est, &rates)
        );
        let lin = linear.command(&far, &est, &rates);
        assert_eq!(lin.e1_law, lin.e1);
        // just beyond the knee (|H1 e1| = 0.5 > 0.4 on x): ρ = σ(0.5)/5, below e1 = 0.1
        let beyond = Vec5::new(0.1, 0.0, 0.0, 0.0, 0.0);
        let cmd = bounded.command(&beyond, &est, &rates);
        assert_eq!(cmd.e1_law[0], smooth_bound(0.5, 0.8) / 5.0);
        assert!(cmd.e1_law[0] < 0.0996, "{}", cmd.e1_law[0]);
    }
}
