//! Eq. (35): the anti-windup auxiliary system, with (γᵀ)⁺ = γ/‖γ‖², and its numerically
//! sound form.
//!
//! ```text
//! γ̇ = −H4 γ − (γᵀ)⁺ ( |e2ᵀ B Δτ| + ½ ΔτᵀΔτ ) + Δτ     if ‖γ‖ ≥ b
//! γ̇ = 0                                               otherwise
//! ```
//! As printed, this is inert or explosive: from γ(0) = 0 it never leaves the ball ‖γ‖ < b, so it
//! does nothing; started on the ball, the γ/‖γ‖² term throws ‖γ‖ to ~10⁷ in one Euler step.
//! [`AuxiliaryVariant::Paper`] implements it literally; [`AuxiliaryVariant::Bounded`] is a form
//! that engages on saturation, never jumps across the ball and keeps the proof's inequality
//! (docs/anti-windup.md); [`AuxiliaryVariant::Off`] keeps γ ≡ 0.

use crate::lane::{norm_squared, Lane, LaneMask, Vec5Of};
use crate::params::AuxiliaryVariant;

/// The auxiliary system: its gains, its form and its state, for one follower
/// ([`AuxiliarySystem`]) or a lane set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AuxiliarySystemOf<T: Lane> {
    /// diag(H4).
    h4: Vec5Of<T>,
    /// Radius b of the dead ball.
    b: T,
    variant: AuxiliaryVariant,
    /// γ (η-space, enters (34) through H3 γ).
    pub gamma: Vec5Of<T>,
}

/// One follower's auxiliary system.
pub type AuxiliarySystem = AuxiliarySystemOf<f64>;

impl<T: Lane> AuxiliarySystemOf<T> {
    /// The system with diag(H4) = `h4` and dead-ball radius `b`, at γ = 0.
    pub fn new(h4: Vec5Of<T>, b: T, variant: AuxiliaryVariant) -> Self {
        AuxiliarySystemOf {
            h4,
            b,
            variant,
            gamma: Vec5Of::zeros(),
        }
    }

    /// The γ that enters (34) this step: γ, or 0 when the system is off.
    #[inline]
    pub fn output(&self) -> Vec5Of<T> {
        self.output_at(&self.gamma)
    }

    /// [`Self::output`] at the state `gamma` (this system's gains, that state).
    #[inline]
    pub fn output_at(&self, gamma: &Vec5Of<T>) -> Vec5Of<T> {
        match self.variant {
            AuxiliaryVariant::Paper | AuxiliaryVariant::Bounded => *gamma,
            AuxiliaryVariant::Off => Vec5Of::zeros(),
        }
    }

    /// Advances γ by one step of the chosen form. `delta_tau` is Δτ = τ − τ_s; `e2_b_dtau`
    /// computes e2ᵀ B Δτ, called only where the form needs it (outside the ball, in some lane).
    #[inline]
    pub fn advance(&mut self, delta_tau: &Vec5Of<T>, e2_b_dtau: impl FnOnce() -> T, dt: T) {
        let mut gamma = self.gamma;
        self.advance_at(&mut gamma, delta_tau, e2_b_dtau, dt);
        self.gamma = gamma;
    }

    /// [`Self::advance`] of the state `gamma` (this system's gains, that state: a lane set
    /// keeps its state apart from the gains it shares).
    #[inline]
    pub fn advance_at(
        &self,
        gamma: &mut Vec5Of<T>,
        delta_tau: &Vec5Of<T>,
        e2_b_dtau: impl FnOnce() -> T,
        dt: T,
    ) {
        match self.variant {
            AuxiliaryVariant::Paper => {
                let gamma_dot = self.rate_paper_at(gamma, delta_tau, e2_b_dtau);
                *gamma += gamma_dot * dt;
            }
            AuxiliaryVariant::Bounded => {
                *gamma = self.bounded_step_of(gamma, delta_tau, e2_b_dtau, dt)
            }
            AuxiliaryVariant::Off => {}
        }
    }

    /// γ̇ of (35) as printed.
    #[inline]
    pub fn rate_paper(&self, delta_tau: &Vec5Of<T>, e2_b_dtau: impl FnOnce() -> T) -> Vec5Of<T> {
        self.rate_paper_at(&self.gamma, delta_tau, e2_b_dtau)
    }

    #[inline]
    fn rate_paper_at(
        &self,
        gamma: &Vec5Of<T>,
        delta_tau: &Vec5Of<T>,
        e2_b_dtau: impl FnOnce() -> T,
    ) -> Vec5Of<T> {
        let g2 = norm_squared(gamma);
        let dead = g2.sqrt().lt(self.b).or(g2.eq(T::splat(0.0)));
        if dead.all() {
            return Vec5Of::zeros();
        }
        let rate = -self.h4.component_mul(gamma)
            - gamma * ((e2_b_dtau().abs() + T::splat(0.5) * norm_squared(delta_tau)) / g2)
            + delta_tau;
        rate.map(|r| T::select(dead, T::splat(0.0), r))
    }

    /// One step of the numerically sound form (docs/anti-windup.md). With S = |e2ᵀBΔτ| +
    /// ½‖Δτ‖² ≥ 0:
    ///
    /// 1. the linear part γ ← γ + dt (−H4 γ + Δτ) everywhere (inside the ball this is the whole
    ///    dynamics, so γ responds to saturation from γ = 0 and decays when Δτ = 0);
    /// 2. if γ is then outside the ball, the radial term −S γ/‖γ‖² of (35) is integrated exactly:
    ///    it lowers ‖γ‖² at the rate 2S without turning γ, so ‖γ‖² ← max(‖γ‖² − 2S dt, b²).
    ///
    /// Step 2 keeps the direction of γ and stops on the ball, so γ can never be thrown across
    /// it, and every quantity stays finite for finite Δτ (an infinite S only lands γ on the ball).
    pub fn step_bounded(&mut self, delta_tau: &Vec5Of<T>, e2_b_dtau: impl FnOnce() -> T, dt: T) {
        self.gamma = self.bounded_step_of(&self.gamma, delta_tau, e2_b_dtau, dt);
    }

    /// The γ that [`Self::step_bounded`] moves `gamma` to.
    #[inline]
    fn bounded_step_of(
        &self,
        gamma: &Vec5Of<T>,
        delta_tau: &Vec5Of<T>,
        e2_b_dtau: impl FnOnce() -> T,
        dt: T,
    ) -> Vec5Of<T> {
        let b = self.b;
        let mut g = gamma + (delta_tau - self.h4.component_mul(gamma)) * dt;
        let r2 = norm_squared(&g);
        let outside = T::splat(0.0).lt(b).and((b * b).lt(r2));
        if outside.any() {
            let s = e2_b_dtau().abs() + T::splat(0.5) * norm_squared(delta_tau);
            let target = (r2 - T::splat(2.0) * s * dt).max(b * b);
            let shrink = (target / r2).sqrt();
            let apply = outside.and(shrink.is_finite());
            g = g.map(|gi| T::select(apply, gi * shrink, gi));
        }
        g
    }
}

/// Four followers' auxiliary systems in lanes, lane i from `systems[i]` (gains and γ; they
/// must share one form, lane 0's).
pub fn auxiliary_systems_in_lanes(
    systems: [&AuxiliarySystem; 4],
) -> AuxiliarySystemOf<crate::lane::F64x4> {
    use crate::lane::{gather5, F64x4};
    AuxiliarySystemOf {
        h4: gather5(systems.map(|a| &a.h4)),
        b: F64x4(systems.map(|a| a.b)),
        variant: systems[0].variant,
        gamma: gather5(systems.map(|a| &a.gamma)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Vec5;

    /// Four auxiliary systems of different H4 and b, some lanes inside the ball and some
    /// outside, driven by their own Δτ and e2ᵀBΔτ, in both forms: in lanes each γ is its
    /// system's own at every step, bit for bit.
    #[test]
    fn auxiliary_systems_in_lanes_are_each_systems_own_bit_for_bit() {
        use crate::lane::{gather5, lane5, F64x4};
        for variant in [AuxiliaryVariant::Paper, AuxiliaryVariant::Bounded] {
            let mut alone: Vec<AuxiliarySystem> = (0..4)
                .map(|i| {
                    let mut a = AuxiliarySystem::new(
                        Vec5::repeat(0.6 + 0.4 * i as f64),
                        [0.01, 0.0, 0.05, 0.02][i],
                        variant,
                    );
                    a.gamma = Vec5::repeat([0.0, 0.03, 0.001, 0.5][i]);
                    a
                })
                .collect();
            let mut lanes = AuxiliarySystemOf {
                h4: gather5([&alone[0].h4, &alone[1].h4, &alone[2].h4, &alone[3].h4]),
                b: F64x4([alone[0].b, alone[1].b, alone[2].b, alone[3].b]),
                variant,
                gamma: gather5([
                    &alone[0].gamma,
                    &alone[1].gamma,
                    &alone[2].gamma,
                    &alone[3].gamma,
                ]),
            };
            let bits = |v: Vec5| v.map(f64::to_bits);
            let mut outside = 0;
            for n in 0..300 {
                let t = n as f64 * 1e-3;
                let dtau: Vec<Vec5> = (0..4)
                    .map(|i| {
                        Vec5::from_fn(|r, _| {
                            if (n / 50 + i) % 2 == 0 {
                                40.0 * ((1 + i + r) as f64 * t).sin()
                            } else {
                                0.0
                            }
                        })
                    })
                    .collect();
                let e2bd: [f64; 4] = std::array::from_fn(|i| 3.0 * ((2 + i) as f64 * t).cos());
                lanes.advance(
                    &gather5([&dtau[0], &dtau[1], &dtau[2], &dtau[3]]),
                    || F64x4(e2bd),
                    F64x4::splat(1e-3),
                );
                for (i, a) in alone.iter_mut().enumerate() {
                    a.advance(&dtau[i], || e2bd[i], 1e-3);
                    assert_eq!(
                        bits(lane5(&lanes.gamma, i)),
                        bits(a.gamma),
                        "{variant:?} lane {i}, step {n}"
                    );
                    outside += usize::from(a.gamma.norm() > a.b);
                }
            }
            assert!(
                outside > 0 && outside < 1200,
                "{variant:?}: {outside} lane-steps outside the ball"
            );
        }
    }

    #[test]
    fn bounded_form_engages_from_zero_and_never_crosses_the_ball() {
        let h4 = Vec5::repeat(1.0);
        let b = 0.01;
        let mut aux = AuxiliarySystem::new(h4, b, AuxiliaryVariant::Bounded);
        // saturated: Δτ ≠ 0 moves γ out of 0
        let dtau = Vec5::new(-200.0, 50.0, 0.0, 0.0, 10.0);
        aux.step_bounded(&dtau, || 30.0, 1e-3);
        assert!(aux.gamma.norm() > 0.0, "does not engage");
        // many saturated steps: γ stays on or inside the ball (S ≫ 0 pulls it back) and its
        // direction follows Δτ; never NaN, never across
        for _ in 0..1000 {
            let before = aux.gamma;
            aux.step_bounded(&dtau, || 30.0, 1e-3);
            assert!(aux.gamma.norm() <= b * (1.0 + 1e-12) || aux.gamma.norm() <= before.norm());
            assert!(aux.gamma.dot(&dtau) > 0.0, "γ turned against Δτ");
        }
        // unsaturated: decays inside the ball
        let n0 = aux.gamma.norm();
        for _ in 0..5000 {
            aux.step_bounded(&Vec5::zeros(), || 0.0, 1e-3);
        }
        assert!(aux.gamma.norm() < n0 * 0.01);
        // absurd inputs stay finite
        let mut aux = AuxiliarySystem::new(h4, b, AuxiliaryVariant::Bounded);
        aux.gamma = Vec5::repeat(0.02);
        aux.step_bounded(&Vec5::repeat(1e200), || f64::INFINITY, 1e-3);
        assert!(aux.gamma.iter().all(|v| v.is_finite()), "{:?}", aux.gamma);
    }

    #[test]
    fn paper_form_is_inert_inside_the_ball() {
        let mut aux = AuxiliarySystem::new(Vec5::repeat(1.0), 0.01, AuxiliaryVariant::Paper);
        aux.gamma = Vec5::repeat(0.001);
        let rate = aux.rate_paper(&Vec5::repeat(-100.0), || 50.0);
        assert_eq!(rate, Vec5::zeros());
        assert_eq!(
            AuxiliarySystem::new(Vec5::repeat(1.0), 0.0, AuxiliaryVariant::Paper)
                .rate_paper(&Vec5::repeat(1.0), || 1.0),
            Vec5::zeros(),
            "γ = 0 with b = 0 must not divide by zero"
        );
    }

    #[test]
    fn paper_form_explodes_from_the_ball_under_euler() {
        // On the ball ‖γ‖ = b with a saturated input, one 1 ms Euler step throws ‖γ‖ orders of
        // magnitude out: the (γᵀ)⁺ term scales as 1/b.
        let b = 0.01;
        let mut aux = AuxiliarySystem::new(Vec5::repeat(1.0), b, AuxiliaryVariant::Paper);
        aux.gamma = Vec5::new(b, 0.0, 0.0, 0.0, 0.0);
        let dtau = Vec5::new(-200.0, 0.0, 0.0, 0.0, 0.0);
        aux.advance(&dtau, || 10.0, 1e-3);
        assert!(aux.gamma.norm() > 1e3 * b, "‖γ‖ = {}", aux.gamma.norm());
    }

    /// (35) as printed, computed by hand on the ball's edge (‖γ‖ = b = 3: the form is active
    /// from ‖γ‖ ≥ b on): H4 = diag[1, 2, 3, ½, 1], γ = [1, 2, 0, −2, 0], Δτ = [2, 0, −1, 1, 4]
    /// (½‖Δτ‖² = 11), e2ᵀBΔτ = −7, so S = |−7| + 11 = 18 and S/‖γ‖² = 2.
    #[test]
    fn paper_rate_matches_the_hand_computation_from_the_ball_on() {
        let h4 = Vec5::new(1.0, 2.0, 3.0, 0.5, 1.0);
        let mut aux = AuxiliarySystem::new(h4, 3.0, AuxiliaryVariant::Paper);
        aux.gamma = Vec5::new(1.0, 2.0, 0.0, -2.0, 0.0);
        let dtau = Vec5::new(2.0, 0.0, -1.0, 1.0, 4.0);
        // −H4γ − 2γ + Δτ = −[1, 4, 0, −1, 0] − [2, 4, 0, −4, 0] + [2, 0, −1, 1, 4]
        let want = Vec5::new(-1.0, -8.0, -1.0, 6.0, 4.0);
        assert_eq!(aux.rate_paper(&dtau, || -7.0), want);
        aux.advance(&dtau, || -7.0, 0.5);
        assert_eq!(aux.gamma, Vec5::new(0.5, -2.0, -0.5, 1.0, 2.0));
        // inside the ball the form stands still and never asks for e2ᵀBΔτ
        let mut inside = AuxiliarySystem::new(h4, 3.0, AuxiliaryVariant::Paper);
        inside.gamma = Vec5::new(1.0, 2.0, 0.0, -1.9, 0.0);
        inside.advance(&dtau, || panic!("e2ᵀBΔτ asked for inside the ball"), 0.5);
        assert_eq!(inside.gamma, Vec5::new(1.0, 2.0, 0.0, -1.9, 0.0));
    }

    /// The bounded form against its two stages, with S computed by hand: the linear step
    /// γ + dt(Δτ − H4γ), then ‖γ‖² lowered by 2S·dt without turning γ.
    #[test]
    fn bounded_step_lowers_the_squared_norm_by_two_s_dt() {
        let h4 = Vec5::new(1.0, 2.0, 3.0, 0.5, 1.0);
        let mut aux = AuxiliarySystem::new(h4, 1.0, AuxiliaryVariant::Bounded);
        aux.gamma = Vec5::new(4.0, 4.0, 0.0, -4.0, 2.0);
        let dtau = Vec5::new(2.0, 0.0, -1.0, 1.0, 4.0);
        aux.advance(&dtau, || -7.0, 0.25);
        // linear: γ + ¼([2, 0, −1, 1, 4] − [4, 8, 0, −2, 2]) = [3.5, 2, −¼, −3.25, 2.5], of
        // squared norm 33.125; S = 7 + 11 = 18, so ‖γ‖² = 33.125 − 2·18·¼ = 24.125
        let linear = Vec5::new(3.5, 2.0, -0.25, -3.25, 2.5);
        assert!(
            (aux.gamma.norm_squared() - 24.125).abs() < 1e-12,
            "{}",
            aux.gamma
        );
        let turned = (aux.gamma.normalize() - linear.normalize()).norm();
        assert!(turned < 1e-15, "γ turned by {turned}");
        // a step that would cross the ball stops on it
        aux.advance(&dtau, || 1e6, 0.25);
        assert!(
            (aux.gamma.norm() - 1.0).abs() < 1e-15,
            "{}",
            aux.gamma.norm()
        );
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(2000))]
        /// With c = 1 − dt·λmin(H4) and dt·λmax(H4) ≤ 1, a bounded step from ‖γ‖ = ρ ≤ b ends at
        /// ‖γ'‖² − 2S·dt ≤ ρ²c² + 2dt·c·ρ‖Δτ‖ + (dt² − dt)‖Δτ‖² ≤ ρ²c²/(1 − dt) (the maximum
        /// over ‖Δτ‖, using S ≥ ½‖Δτ‖²), which is ≤ b² when 2λmin(H4) − 1 ≥ λmin(H4)²·dt: under
        /// the proof's condition λmin(H4) > ½ the bounded form never ends a step outside the
        /// ball, whatever Δτ and e2ᵀBΔτ.
        #[test]
        fn bounded_form_never_ends_outside_the_ball_when_h4_exceeds_one_half(
            h4 in proptest::collection::vec(0.5f64..20.0, 5),
            dt in 1e-4f64..2e-2,
            b in 1e-3f64..10.0,
            dir in proptest::collection::vec(-1.0f64..1.0, 5),
            rho in 0.0f64..=1.0,
            dtau in proptest::collection::vec(-1e4f64..1e4, 5),
            dtau_scale in -8i32..4,
            e2_b_dtau in -1e6f64..1e6,
        ) {
            let h4 = Vec5::from_iterator(h4);
            let h = h4.min();
            proptest::prop_assume!(2.0 * h - 1.0 >= h * h * dt && h4.max() * dt <= 1.0);
            let dir = Vec5::from_iterator(dir);
            proptest::prop_assume!(dir.norm() > 1e-3);
            let mut aux = AuxiliarySystem::new(h4, b, AuxiliaryVariant::Bounded);
            aux.gamma = dir.normalize() * (rho * b);
            let dtau = Vec5::from_iterator(dtau) * 10f64.powi(dtau_scale);
            aux.advance(&dtau, || e2_b_dtau, dt);
            proptest::prop_assert!(
                aux.gamma.norm() <= b * (1.0 + 1e-12),
                "‖γ‖ = {} > b = {b}", aux.gamma.norm()
            );
        }
    }

    /// With b = 0 there is no ball: the bounded form is the plain anti-windup filter
    /// γ̇ = −H4γ + Δτ, without the radial term.
    #[test]
    fn bounded_form_without_a_ball_is_the_plain_filter() {
        let mut aux = AuxiliarySystem::new(Vec5::repeat(2.0), 0.0, AuxiliaryVariant::Bounded);
        aux.gamma = Vec5::new(1.0, 0.0, -1.0, 0.0, 0.0);
        aux.advance(&Vec5::new(4.0, 2.0, 0.0, 0.0, -2.0), || 100.0, 0.25);
        // γ + ¼(Δτ − 2γ) = [1, 0, −1, 0, 0] + ¼[2, 2, 2, 0, −2]
        assert_eq!(aux.gamma, Vec5::new(1.5, 0.5, -0.5, 0.0, -0.5));
    }

    /// Below λmin(H4) = ½ the bound fails and the partial radial branch is reached: from
    /// γ = b·e1 with H4 = 0.1·I, Δτ = x·e1 at the worst x = c·b/(1 − dt) (c = 1 − 0.1·dt) and
    /// e2ᵀBΔτ = 0, the step ends at ‖γ‖² = b²c²/(1 − dt) > b², above the ball.
    #[test]
    fn below_one_half_a_bounded_step_can_end_outside_the_ball() {
        let (b, dt) = (2.0, 0.01);
        let c = 1.0 - 0.1 * dt;
        let x = c * b / (1.0 - dt);
        let mut aux = AuxiliarySystem::new(Vec5::repeat(0.1), b, AuxiliaryVariant::Bounded);
        aux.gamma = Vec5::new(b, 0.0, 0.0, 0.0, 0.0);
        aux.advance(&Vec5::new(x, 0.0, 0.0, 0.0, 0.0), || 0.0, dt);
        let want = b * b * c * c / (1.0 - dt);
        assert!(want > b * b);
        assert!(
            (aux.gamma.norm_squared() - want).abs() < 1e-12 * want,
            "‖γ‖² = {} where {want} is expected",
            aux.gamma.norm_squared()
        );
    }
}
