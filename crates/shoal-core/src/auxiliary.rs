//! The anti-windup auxiliary system (eq. 35, SPEC §4 and §5.2), with (γᵀ)⁺ = γ/‖γ‖²:
//!
//! ```text
//! γ̇ = −H4 γ − (γᵀ)⁺ ( |e2ᵀ B Δτ| + ½ ΔτᵀΔτ ) + Δτ     if ‖γ‖ ≥ b
//! γ̇ = 0                                               otherwise
//! ```
//! SPEC §5.2: from γ(0) = 0 this never leaves the ball ‖γ‖ < b, so it does nothing; started on
//! the ball the γ/‖γ‖² term throws ‖γ‖ to ~10⁷ in one Euler step. Implemented literally here;
//! a sound variant is future work (issue 6).

use crate::Vec5;

/// State of the auxiliary system.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AuxiliarySystem {
    /// γ (η-space, enters (34) through H3 γ).
    pub gamma: Vec5,
}

impl AuxiliarySystem {
    /// γ̇ of (35) as printed. `delta_tau` is Δτ = τ − τ_s; `e2_b_dtau` computes e2ᵀ B Δτ, called
    /// only outside the ball (inside, γ̇ = 0 and the product is not needed).
    #[inline]
    pub fn rate_paper(
        &self,
        h4: &Vec5,
        b: f64,
        delta_tau: &Vec5,
        e2_b_dtau: impl FnOnce() -> f64,
    ) -> Vec5 {
        let g2 = self.gamma.norm_squared();
        if g2.sqrt() < b || g2 == 0.0 {
            return Vec5::zeros();
        }
        -h4.component_mul(&self.gamma)
            - self.gamma * ((e2_b_dtau().abs() + 0.5 * delta_tau.norm_squared()) / g2)
            + delta_tau
    }

    /// Explicit Euler update.
    #[inline]
    pub fn advance(&mut self, gamma_dot: &Vec5, dt: f64) {
        self.gamma += gamma_dot * dt;
    }

    /// One step of the numerically sound variant (docs/anti-windup.md). With S = |e2ᵀBΔτ| +
    /// ½‖Δτ‖² ≥ 0:
    ///
    /// 1. the linear part γ ← γ + dt (−H4 γ + Δτ) everywhere (inside the ball this is the whole
    ///    dynamics, so γ responds to saturation from γ = 0 and decays when Δτ = 0);
    /// 2. if γ is then outside the ball, the radial term −S γ/‖γ‖² of (35) is integrated exactly:
    ///    it lowers ‖γ‖² at the rate 2S without turning γ, so ‖γ‖² ← max(‖γ‖² − 2S dt, b²).
    ///
    /// Step 2 keeps the direction of γ and stops on the ball, so γ can never be thrown across
    /// it, and every quantity stays finite for finite Δτ (an infinite S only lands γ on the ball).
    pub fn step_bounded(
        &mut self,
        h4: &Vec5,
        b: f64,
        delta_tau: &Vec5,
        e2_b_dtau: impl FnOnce() -> f64,
        dt: f64,
    ) {
        let mut g = self.gamma + (delta_tau - h4.component_mul(&self.gamma)) * dt;
        let r2 = g.norm_squared();
        if b > 0.0 && r2 > b * b {
            let s = e2_b_dtau().abs() + 0.5 * delta_tau.norm_squared();
            let target = (r2 - 2.0 * s * dt).max(b * b);
            let shrink = (target / r2).sqrt();
            if shrink.is_finite() {
                g *= shrink;
            }
        }
        self.gamma = g;
    }

    /// γ̇ of (35) in continuous time outside the ball (for checking the proof's inequality).
    pub fn rate_outside(&self, h4: &Vec5, delta_tau: &Vec5, e2_b_dtau: f64) -> Vec5 {
        let g2 = self.gamma.norm_squared();
        -h4.component_mul(&self.gamma)
            - self.gamma * ((e2_b_dtau.abs() + 0.5 * delta_tau.norm_squared()) / g2)
            + delta_tau
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounded_form_engages_from_zero_and_never_crosses_the_ball() {
        let h4 = Vec5::repeat(1.0);
        let b = 0.01;
        let mut aux = AuxiliarySystem::default();
        // saturated: Δτ ≠ 0 moves γ out of 0
        let dtau = Vec5::new(-200.0, 50.0, 0.0, 0.0, 10.0);
        aux.step_bounded(&h4, b, &dtau, || 30.0, 1e-3);
        assert!(aux.gamma.norm() > 0.0, "does not engage");
        // many saturated steps: γ stays on or inside the ball (S ≫ 0 pulls it back) and its
        // direction follows Δτ; never NaN, never across
        for _ in 0..1000 {
            let before = aux.gamma;
            aux.step_bounded(&h4, b, &dtau, || 30.0, 1e-3);
            assert!(aux.gamma.norm() <= b * (1.0 + 1e-12) || aux.gamma.norm() <= before.norm());
            assert!(aux.gamma.dot(&dtau) > 0.0, "γ turned against Δτ");
        }
        // unsaturated: decays inside the ball
        let n0 = aux.gamma.norm();
        for _ in 0..5000 {
            aux.step_bounded(&h4, b, &Vec5::zeros(), || 0.0, 1e-3);
        }
        assert!(aux.gamma.norm() < n0 * 0.01);
        // absurd inputs stay finite
        let mut aux = AuxiliarySystem {
            gamma: Vec5::repeat(0.02),
        };
        aux.step_bounded(&h4, b, &Vec5::repeat(1e200), || f64::INFINITY, 1e-3);
        assert!(aux.gamma.iter().all(|v| v.is_finite()), "{:?}", aux.gamma);
    }

    #[test]
    fn paper_form_is_inert_inside_the_ball() {
        let aux = AuxiliarySystem {
            gamma: Vec5::repeat(0.001),
        };
        let rate = aux.rate_paper(&Vec5::repeat(1.0), 0.01, &Vec5::repeat(-100.0), || 50.0);
        assert_eq!(rate, Vec5::zeros());
        assert_eq!(
            AuxiliarySystem::default().rate_paper(
                &Vec5::repeat(1.0),
                0.0,
                &Vec5::repeat(1.0),
                || 1.0
            ),
            Vec5::zeros(),
            "γ = 0 with b = 0 must not divide by zero"
        );
    }

    #[test]
    fn paper_form_explodes_from_the_ball_under_euler() {
        // SPEC §5.2: on the ball ‖γ‖ = b with a saturated input, one 1 ms Euler step throws
        // ‖γ‖ orders of magnitude out: the (γᵀ)⁺ term scales as 1/b.
        let b = 0.01;
        let mut aux = AuxiliarySystem {
            gamma: Vec5::new(b, 0.0, 0.0, 0.0, 0.0),
        };
        let dtau = Vec5::new(-200.0, 0.0, 0.0, 0.0, 0.0);
        let rate = aux.rate_paper(&Vec5::repeat(1.0), b, &dtau, || 10.0);
        aux.advance(&rate, 1e-3);
        assert!(aux.gamma.norm() > 1e3 * b, "‖γ‖ = {}", aux.gamma.norm());
    }
}
