//! Eq. (34): the saturated control law, and the saturation of (3).
//!
//! ```text
//! τ_s = B⁻¹ (−H2 e2 − e1 − ω3 + α_t + H3 γ),     τ = sat(τ_s),     Δτ = τ − τ_s
//! sat(τ_s,i) = τ_max,i sgn(τ_s,i) if |τ_s,i| > τ_max,i, τ_s,i otherwise
//! ```
//! B = J(η) M⁻¹ with the controller's *nominal* M: what the controller believes; what the true
//! plant does differently ends up in the composite disturbance Q that the observer (26)
//! estimates.

use crate::kinematics::Attitude;
use crate::vehicle::VehicleParams;
use crate::Vec5;

/// sat(·) of (3), componentwise. A NaN component stays NaN (callers check finiteness first).
#[inline]
pub fn saturate(tau_cmd: &Vec5, tau_max: &Vec5) -> Vec5 {
    tau_cmd.zip_map(tau_max, |t, m| if t.abs() > m { m.copysign(t) } else { t })
}

/// Which channels saturate: |τ_s,i| > τ_max,i.
#[inline]
pub fn saturated_channels(tau_cmd: &Vec5, tau_max: &Vec5) -> [bool; 5] {
    std::array::from_fn(|i| tau_cmd[i].abs() > tau_max[i])
}

/// What (34) combines, all in η-space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawInputs {
    /// e1 = x1 − x̂1 (19), or the bounded virtual control's ρ = H1⁻¹σ(H1 e1) in its place
    /// ([`crate::blocks::virtual_control`]).
    pub e1: Vec5,
    /// e2 of (22).
    pub e2: Vec5,
    /// ω3, the observer's estimate of Q (26).
    pub omega3: Vec5,
    /// α̇ (α_t of the differentiator (24)).
    pub alpha_dot: Vec5,
    /// γ of the auxiliary system (35).
    pub gamma: Vec5,
}

/// The control law (34) with its gains H2, H3 and the bounds τ_max of (3). Stateless.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlLaw {
    h2: Vec5,
    h3: Vec5,
    tau_max: Vec5,
}

impl ControlLaw {
    /// The law with diag(H2) = `h2`, diag(H3) = `h3` and the bounds `tau_max`.
    pub fn new(h2: Vec5, h3: Vec5, tau_max: Vec5) -> Self {
        ControlLaw { h2, h3, tau_max }
    }

    /// The bounds τ_max.
    pub fn tau_max(&self) -> &Vec5 {
        &self.tau_max
    }

    /// The bracket of (34) in η-space: −H2 e2 − e1 − ω3 + α_t + H3 γ. Multiply by B⁻¹ for τ_s.
    #[inline]
    pub fn bracket_earth(&self, x: &LawInputs) -> Vec5 {
        -self.h2.component_mul(&x.e2) - x.e1 - x.omega3
            + x.alpha_dot
            + self.h3.component_mul(&x.gamma)
    }

    /// τ_s of (34) in the body frame, B⁻¹ = M J⁻¹ of the `nominal` model at attitude `att`.
    #[inline]
    pub fn command_body(&self, nominal: &VehicleParams, att: &Attitude, x: &LawInputs) -> Vec5 {
        nominal.b_inverse_apply(att, &self.bracket_earth(x))
    }

    /// sat(τ_s) of (3).
    #[inline]
    pub fn saturate(&self, tau_cmd: &Vec5) -> Vec5 {
        saturate(tau_cmd, &self.tau_max)
    }

    /// Which channels of τ_s saturate.
    #[inline]
    pub fn saturated_channels(&self, tau_cmd: &Vec5) -> [bool; 5] {
        saturated_channels(tau_cmd, &self.tau_max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
