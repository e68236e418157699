//! Eq. (34): the saturated control law, and the saturation of (3).
//!
//! ```text
//! τ_s = B⁻¹ (−H2 e2 − e1 − ω3 + α_t + H3 γ),     τ = sat(τ_s),     Δτ = τ − τ_s
//! sat(τ_s,i) = τ_max,i sgn(τ_s,i) if |τ_s,i| > τ_max,i, τ_s,i otherwise
//! ```
//! B = J(η) M⁻¹ with the controller's *nominal* M: what the controller believes; what the true
//! plant does differently ends up in the composite disturbance Q that the observer (26)
//! estimates.

use crate::kinematics::AttitudeOf;
use crate::lane::{Lane, Vec5Of};
use crate::vehicle::{b_inverse_apply, VehicleParams};
use crate::Vec5;

/// sat(·) of (3), componentwise, for one follower or a lane set. A NaN component stays NaN
/// (callers check finiteness first).
#[inline]
pub fn saturate<T: Lane>(tau_cmd: &Vec5Of<T>, tau_max: &Vec5Of<T>) -> Vec5Of<T> {
    tau_cmd.zip_map(tau_max, |t, m| T::select(m.lt(t.abs()), m.copysign(t), t))
}

/// Which channels saturate: |τ_s,i| > τ_max,i (per lane).
#[inline]
pub fn saturated_channels<T: Lane>(tau_cmd: &Vec5Of<T>, tau_max: &Vec5Of<T>) -> [T::Mask; 5] {
    std::array::from_fn(|i| tau_max[i].lt(tau_cmd[i].abs()))
}

/// What (34) combines, all in η-space, for one follower ([`LawInputs`]) or a lane set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawInputsOf<T: Lane> {
    /// e1 = x1 − x̂1 (19), or the bounded virtual control's ρ = H1⁻¹σ(H1 e1) in its place
    /// ([`crate::blocks::virtual_control`]).
    pub e1: Vec5Of<T>,
    /// e2 of (22).
    pub e2: Vec5Of<T>,
    /// ω3, the observer's estimate of Q (26).
    pub omega3: Vec5Of<T>,
    /// α̇ (α_t of the differentiator (24)).
    pub alpha_dot: Vec5Of<T>,
    /// γ of the auxiliary system (35).
    pub gamma: Vec5Of<T>,
}

/// One follower's [`LawInputsOf`].
pub type LawInputs = LawInputsOf<f64>;

/// The control law (34) with its gains H2, H3 and the bounds τ_max of (3), for one follower
/// ([`ControlLaw`]) or a lane set. Stateless.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlLawOf<T: Lane> {
    h2: Vec5Of<T>,
    h3: Vec5Of<T>,
    tau_max: Vec5Of<T>,
}

/// One follower's control law.
pub type ControlLaw = ControlLawOf<f64>;

impl<T: Lane> ControlLawOf<T> {
    /// The law with diag(H2) = `h2`, diag(H3) = `h3` and the bounds `tau_max`.
    pub fn new(h2: Vec5Of<T>, h3: Vec5Of<T>, tau_max: Vec5Of<T>) -> Self {
        ControlLawOf { h2, h3, tau_max }
    }

    /// The bounds τ_max.
    pub fn tau_max(&self) -> &Vec5Of<T> {
        &self.tau_max
    }

    /// The bracket of (34) in η-space: −H2 e2 − e1 − ω3 + α_t + H3 γ. Multiply by B⁻¹ for τ_s.
    #[inline]
    pub fn bracket_earth(&self, x: &LawInputsOf<T>) -> Vec5Of<T> {
        -self.h2.component_mul(&x.e2) - x.e1 - x.omega3
            + x.alpha_dot
            + self.h3.component_mul(&x.gamma)
    }

    /// τ_s of (34) in the body frame, B⁻¹ = M J⁻¹ with the *nominal* diag(M) `nominal_mass`
    /// at attitude `att`.
    #[inline]
    pub fn command_body_with_mass(
        &self,
        nominal_mass: &Vec5Of<T>,
        att: &AttitudeOf<T>,
        x: &LawInputsOf<T>,
    ) -> Vec5Of<T> {
        b_inverse_apply(nominal_mass, att, &self.bracket_earth(x))
    }

    /// sat(τ_s) of (3).
    #[inline]
    pub fn saturate(&self, tau_cmd: &Vec5Of<T>) -> Vec5Of<T> {
        saturate(tau_cmd, &self.tau_max)
    }

    /// Which channels of τ_s saturate.
    #[inline]
    pub fn saturated_channels(&self, tau_cmd: &Vec5Of<T>) -> [T::Mask; 5] {
        saturated_channels(tau_cmd, &self.tau_max)
    }
}

impl ControlLaw {
    /// τ_s of (34) in the body frame, B⁻¹ = M J⁻¹ of the `nominal` model at attitude `att`.
    #[inline]
    pub fn command_body(
        &self,
        nominal: &VehicleParams,
        att: &crate::kinematics::Attitude,
        x: &LawInputs,
    ) -> Vec5 {
        self.command_body_with_mass(&nominal.mass, att, x)
    }
}

/// Four followers' control laws in lanes, lane i from `laws[i]`.
pub fn control_laws_in_lanes(laws: [&ControlLaw; 4]) -> ControlLawOf<crate::lane::F64x4> {
    use crate::lane::gather5;
    ControlLawOf {
        h2: gather5(laws.map(|l| &l.h2)),
        h3: gather5(laws.map(|l| &l.h3)),
        tau_max: gather5(laws.map(|l| &l.tau_max)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Four laws of different gains, bounds, nominal models and attitudes, at inputs that put
    /// some channels past their bound and some inside: in lanes, τ_s, sat(τ_s) and the
    /// saturated channels are each follower's own, bit for bit.
    #[test]
    fn control_laws_in_lanes_are_each_followers_own_bit_for_bit() {
        use crate::kinematics::{Attitude, AttitudeOf};
        use crate::lane::{gather5, lane5, F64x4, LaneMask, Mask4};
        use crate::vehicle::Preset;
        let f = |i: usize, scale: f64| Vec5::from_fn(|r, _| scale * ((3 * i + r) as f64).sin());
        let laws: Vec<ControlLaw> = (0..4)
            .map(|i| {
                ControlLaw::new(
                    Vec5::repeat(1.7 + i as f64),
                    Vec5::repeat(0.5),
                    Vec5::repeat(50.0 + 100.0 * i as f64),
                )
            })
            .collect();
        let nominal = [
            Preset::PaperFit.params(),
            Preset::DoPan.params(),
            Preset::PaperFit.params(),
            Preset::DoPan.params(),
        ];
        let etas: Vec<Vec5> = (0..4).map(|i| f(i, 1.2)).collect();
        let inputs: Vec<LawInputs> = (0..4)
            .map(|i| LawInputs {
                e1: f(i, 3.0),
                e2: f(i + 1, 2.0),
                omega3: f(i + 2, 0.5),
                alpha_dot: f(i + 3, 1.0),
                gamma: f(i + 4, 0.1),
            })
            .collect();
        let g = |v: [&Vec5; 4]| gather5(v);
        let lanes = control_laws_in_lanes([&laws[0], &laws[1], &laws[2], &laws[3]]);
        let att4 =
            AttitudeOf::<F64x4>::of_lanes(&g([&etas[0], &etas[1], &etas[2], &etas[3]])).unwrap();
        let mass4 = g([
            &nominal[0].mass,
            &nominal[1].mass,
            &nominal[2].mass,
            &nominal[3].mass,
        ]);
        let pick = |h: fn(&LawInputs) -> &Vec5| {
            g([h(&inputs[0]), h(&inputs[1]), h(&inputs[2]), h(&inputs[3])])
        };
        let x4 = LawInputsOf {
            e1: pick(|x| &x.e1),
            e2: pick(|x| &x.e2),
            omega3: pick(|x| &x.omega3),
            alpha_dot: pick(|x| &x.alpha_dot),
            gamma: pick(|x| &x.gamma),
        };
        let cmd4 = lanes.command_body_with_mass(&mass4, &att4, &x4);
        let sat4 = lanes.saturate(&cmd4);
        let channels4: [Mask4; 5] = lanes.saturated_channels(&cmd4);
        let bits = |v: Vec5| v.map(f64::to_bits);
        let mut saturated = 0;
        for i in 0..4 {
            let att = Attitude::of(&etas[i]).unwrap();
            let cmd = laws[i].command_body(&nominal[i], &att, &inputs[i]);
            assert_eq!(bits(lane5(&cmd4, i)), bits(cmd), "lane {i}");
            assert_eq!(
                bits(lane5(&sat4, i)),
                bits(laws[i].saturate(&cmd)),
                "lane {i}"
            );
            let channels = laws[i].saturated_channels(&cmd);
            assert_eq!(
                channels,
                std::array::from_fn(|c| channels4[c].lane(i)),
                "lane {i}"
            );
            saturated += channels.iter().filter(|s| **s).count();
        }
        assert!(
            saturated > 0 && saturated < 20,
            "{saturated} of 20 channels saturated"
        );
    }

    #[test]
    fn saturation_never_exceeds_the_bound_and_is_identity_inside() {
        let tau_max = Vec5::new(300.0, 300.0, 150.0, 50.0, 1.0);
        // a deterministic sweep over magnitudes from 1e-6 to 1e6 and both signs
        let mut x = 0.123_456_789_f64;
        for _ in 0..10_000 {
            x = (x * 3.987_654_321).fract();
            let mag = 10f64.powf(12.0 * x - 6.0);
            let cmd = Vec5::new(mag, -mag, mag * 0.5, -mag * 2.0, mag * (x - 0.5));
            let tau = saturate(&cmd, &tau_max);
            let sat = saturated_channels(&cmd, &tau_max);
            for i in 0..5 {
                assert!(
                    tau[i].abs() <= tau_max[i],
                    "channel {i}: |{}| > {}",
                    tau[i],
                    tau_max[i]
                );
                assert_eq!(tau[i].signum(), cmd[i].signum());
                if sat[i] {
                    assert_eq!(tau[i].abs(), tau_max[i]);
                } else {
                    assert_eq!(tau[i], cmd[i]);
                }
            }
        }
        assert_eq!(saturate(&Vec5::repeat(f64::INFINITY), &tau_max), tau_max);
    }

    /// The bracket of (34) by hand, every input and gain different: H2 = diag[1, 2, 3, 4, 5],
    /// H3 = diag[½, 1, 2, 4, 8].
    #[test]
    fn bracket_matches_the_hand_computation() {
        let law = ControlLaw::new(
            Vec5::new(1.0, 2.0, 3.0, 4.0, 5.0),
            Vec5::new(0.5, 1.0, 2.0, 4.0, 8.0),
            Vec5::repeat(10.0),
        );
        let x = LawInputs {
            e1: Vec5::new(1.0, -1.0, 2.0, 0.0, 0.5),
            e2: Vec5::new(1.0, 1.0, -1.0, 0.5, 0.0),
            omega3: Vec5::new(0.25, 0.0, 1.0, -2.0, 1.0),
            alpha_dot: Vec5::new(4.0, 3.0, 2.0, 1.0, 0.0),
            gamma: Vec5::new(2.0, -1.0, 0.5, 0.25, 1.0),
        };
        // −H2e2 = [−1, −2, 3, −2, 0]; −e1 = [−1, 1, −2, 0, −½]; −ω3 = [−¼, 0, −1, 2, −1];
        // α_t = [4, 3, 2, 1, 0]; H3γ = [1, −1, 1, 1, 8]
        assert_eq!(law.bracket_earth(&x), Vec5::new(2.75, 1.0, 3.0, 2.0, 6.5));
        assert_eq!(law.tau_max(), &Vec5::repeat(10.0));
    }

    /// A command exactly at the bound is not saturated: sat is the identity there and Δτ = 0.
    #[test]
    fn a_command_at_the_bound_is_not_saturated() {
        let tau_max = Vec5::new(300.0, 300.0, 150.0, 50.0, 1.0);
        let cmd = Vec5::new(300.0, -300.0, 150.1, -49.0, 1.0);
        assert_eq!(
            saturated_channels(&cmd, &tau_max),
            [false, false, true, false, false]
        );
        assert_eq!(
            saturate(&cmd, &tau_max),
            Vec5::new(300.0, -300.0, 150.0, -49.0, 1.0)
        );
        // the law's own methods use its bounds
        let law = ControlLaw::new(Vec5::repeat(1.0), Vec5::repeat(1.0), tau_max);
        assert_eq!(
            law.saturated_channels(&cmd),
            [false, false, true, false, false]
        );
        assert_eq!(law.saturate(&cmd), saturate(&cmd, &tau_max));
    }
}
