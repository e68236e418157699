//! The 5-DOF vehicle model (eqs. 4–7, docs/paper.md §1), Do–Pan diagonal family:
//!
//! ```text
//! m11 u̇ =  m22 v r − m33 w q − d11 u + τ_u + τ_d,u
//! m22 v̇ = −m11 u r           − d22 v + τ_v + τ_d,v
//! m33 ẇ =  m11 u q           − d33 w + τ_w + τ_d,w
//! m55 q̇ = (m33 − m11) u w    − d55 q − k_θ sin θ + τ_q + τ_d,q
//! m66 ṙ = (m11 − m22) u v    − d66 r + τ_r + τ_d,r
//! ```
//! i.e. M ν̇ + C(ν)ν + D ν + g(η) = τ + τ_d. In the transformed coordinates x1 = η, x2 = η̇ the
//! model reads ẋ2 = Q + B τ with B = J M⁻¹ (eq. 7) and the composite disturbance
//! Q = J̇ν − J M⁻¹ (C(ν)ν + D ν + g(η) − τ_d).
//!
//! docs/paper.md §1 leaves the signs of the pitch row open (Munk term, restoring term): both are
//! parameters (`munk_sign`, and `k_theta` may be negative).

use crate::kinematics::{Attitude, AttitudeOf};
use crate::lane::{F64x4, Lane, Vec5Of};
use crate::Vec5;
use serde::{Deserialize, Serialize};

/// Parameters of one vehicle of the Do–Pan diagonal 5-DOF family.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleParams {
    /// Diagonal of the inertia matrix M, [m11, m22, m33, m55, m66] (kg, kg·m²).
    pub mass: Vec5,
    /// Diagonal of the linear damping matrix D, [d11, d22, d33, d55, d66].
    pub damping: Vec5,
    /// Pitch restoring coefficient k_θ = ρ g ∇ GM_L (N·m); the restoring moment is −k_θ sin θ.
    pub k_theta: f64,
    /// Sign of the Munk moment (m33 − m11) u w in the pitch row (docs/paper.md §1: open), +1 or −1.
    #[serde(default = "one")]
    pub munk_sign: f64,
}

fn one() -> f64 {
    1.0
}

/// Named parameter sets of docs/paper.md §1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// The published Do–Pan family: m = [215, 265, 265, 80, 80].
    DoPan,
    /// Masses fitted to the authors' logged transients: m = [120, 300, 300, 80, 80].
    PaperFit,
}

impl Preset {
    /// Every preset, for listings and tests.
    pub const ALL: [Preset; 2] = [Preset::DoPan, Preset::PaperFit];

    /// The preset's name as written in scenario files.
    pub fn name(self) -> &'static str {
        match self {
            Preset::DoPan => "do_pan",
            Preset::PaperFit => "paper_fit",
        }
    }

    /// The preset's parameters (docs/paper.md §1 table).
    pub fn params(self) -> VehicleParams {
        let mass = match self {
            Preset::DoPan => Vec5::new(215.0, 265.0, 265.0, 80.0, 80.0),
            Preset::PaperFit => Vec5::new(120.0, 300.0, 300.0, 80.0, 80.0),
        };
        VehicleParams {
            mass,
            damping: Vec5::new(70.0, 100.0, 100.0, 50.0, 50.0),
            k_theta: 69.42,
            munk_sign: 1.0,
        }
    }
}

impl VehicleParams {
    /// C(ν)ν + D ν + g(η): everything on the left of (6) but M ν̇.
    #[inline]
    pub fn hydro_and_restoring(&self, eta_earth: &Vec5, nu_body: &Vec5) -> Vec5 {
        self.hydro_and_restoring_sin_theta(eta_earth[3].sin(), nu_body)
    }

    /// [`Self::hydro_and_restoring`] with sin θ already known (from the step's [`Attitude`]).
    #[inline]
    pub fn hydro_and_restoring_sin_theta(&self, sin_theta: f64, nu_body: &Vec5) -> Vec5 {
        self.as_lanes()
            .hydro_and_restoring_sin_theta(sin_theta, nu_body)
    }

    /// The same parameters as the one-lane [`VehicleOf`] the model's equations are written over.
    #[inline]
    pub fn as_lanes(&self) -> VehicleOf<'_, f64> {
        VehicleOf {
            mass: &self.mass,
            damping: &self.damping,
            k_theta: self.k_theta,
            munk_sign: self.munk_sign,
        }
    }

    /// diag(M)⁻¹ componentwise. Every product with M⁻¹ below multiplies by it (a hot loop
    /// caches it: a division costs several multiplications).
    #[inline]
    pub fn inverse_mass(&self) -> Vec5 {
        self.mass.map(|m| 1.0 / m)
    }

    /// ν̇ = M⁻¹ (τ + τ_d − C(ν)ν − Dν − g(η)), eq. (6). `force_body` is τ + τ_d.
    #[inline]
    pub fn nu_dot(&self, eta_earth: &Vec5, nu_body: &Vec5, force_body: &Vec5) -> Vec5 {
        (force_body - self.hydro_and_restoring(eta_earth, nu_body))
            .component_mul(&self.inverse_mass())
    }

    /// [`Self::nu_dot`] at the attitude of η (its sin θ, no trigonometry evaluated again), with
    /// M⁻¹ = [`Self::inverse_mass`] cached by the caller.
    #[inline]
    pub fn nu_dot_at(
        &self,
        att: &Attitude,
        nu_body: &Vec5,
        force_body: &Vec5,
        inverse_mass: &Vec5,
    ) -> Vec5 {
        self.as_lanes()
            .nu_dot_at(att, nu_body, force_body, inverse_mass)
    }

    /// B x = J(η) M⁻¹ x (eq. 7).
    #[inline]
    pub fn b_apply(&self, att: &Attitude, tau_body: &Vec5) -> Vec5 {
        att.apply(&tau_body.component_mul(&self.inverse_mass()))
    }

    /// B⁻¹ y = M J(η)⁻¹ y.
    #[inline]
    pub fn b_inverse_apply(&self, att: &Attitude, y_earth: &Vec5) -> Vec5 {
        b_inverse_apply(&self.mass, att, y_earth)
    }

    /// The composite disturbance Q as the controller must see it (eq. 7, docs/paper.md §1): the part of
    /// ẋ2 that is not B_nominal τ,
    ///
    /// Q = J̇ν + J M_true⁻¹(τ + τ_d − Cν − Dν − g) − J M_nominal⁻¹ τ.
    ///
    /// With `self == nominal` this is the paper's J̇ν − J M⁻¹(Cν + Dν + g − τ_d); a mismatched
    /// nominal model adds J (M_true⁻¹ − M_nominal⁻¹) τ, which is exactly what the observer (26)
    /// then has to estimate. `self` is the true plant.
    pub fn composite_disturbance(
        &self,
        nominal: &VehicleParams,
        att: &Attitude,
        eta_earth: &Vec5,
        nu_body: &Vec5,
        tau_applied: &Vec5,
        tau_disturbance: &Vec5,
    ) -> Vec5 {
        let nu_dot = self.nu_dot(eta_earth, nu_body, &(tau_applied + tau_disturbance));
        composite_disturbance_from_rates(
            att,
            nu_body,
            &nu_dot,
            &nominal.inverse_mass(),
            tau_applied,
        )
    }
}

/// The parameters of eq. (6) for one follower (`T = f64`, borrowed from a [`VehicleParams`]) or
/// for the followers of a lane set (their numbers gathered lane by lane,
/// [`VehicleLanes::gather`]): the model's equations are written once, over it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleOf<'a, T: Lane> {
    /// Diagonal of M.
    pub mass: &'a Vec5Of<T>,
    /// Diagonal of D.
    pub damping: &'a Vec5Of<T>,
    /// k_θ.
    pub k_theta: T,
    /// Sign of the Munk moment.
    pub munk_sign: T,
}

// `inline(always)`: left to LLVM, the one-follower step stopped inlining ν̇ when it became
// generic, and the stepping thread of the paper run executed 11 662 instructions per fleet step
// instead of 11 477 (11 417 with it; scripts/instructions.sh 20 on the test profile's binary).
impl<T: Lane> VehicleOf<'_, T> {
    /// C(ν)ν + D ν + g(η) with sin θ known.
    #[inline(always)]
    pub fn hydro_and_restoring_sin_theta(&self, sin_theta: T, nu_body: &Vec5Of<T>) -> Vec5Of<T> {
        let m = self.mass;
        let d = self.damping;
        let (u, v, w, q, r) = (nu_body[0], nu_body[1], nu_body[2], nu_body[3], nu_body[4]);
        Vec5Of::new(
            -m[1] * v * r + m[2] * w * q + d[0] * u,
            m[0] * u * r + d[1] * v,
            -m[0] * u * q + d[2] * w,
            -self.munk_sign * (m[2] - m[0]) * u * w + d[3] * q + self.k_theta * sin_theta,
            -(m[0] - m[1]) * u * v + d[4] * r,
        )
    }

    /// ν̇ = M⁻¹ (τ + τ_d − C(ν)ν − Dν − g(η)), eq. (6), at the attitude of η, with M⁻¹ cached by
    /// the caller. `force_body` is τ + τ_d.
    #[inline(always)]
    pub fn nu_dot_at(
        &self,
        att: &AttitudeOf<T>,
        nu_body: &Vec5Of<T>,
        force_body: &Vec5Of<T>,
        inverse_mass: &Vec5Of<T>,
    ) -> Vec5Of<T> {
        (force_body - self.hydro_and_restoring_sin_theta(att.sin_cos_theta().0, nu_body))
            .component_mul(inverse_mass)
    }
}

/// B⁻¹ y = M J(η)⁻¹ y for the diagonal M `mass`, of one follower or per lane.
#[inline]
pub fn b_inverse_apply<T: Lane>(
    mass: &Vec5Of<T>,
    att: &AttitudeOf<T>,
    y_earth: &Vec5Of<T>,
) -> Vec5Of<T> {
    att.apply_inverse(y_earth).component_mul(mass)
}

/// Four followers' vehicle parameters, lane by lane (owned; [`Self::as_lanes`] borrows them as
/// the [`VehicleOf`] the equations take).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleLanes {
    mass: Vec5Of<F64x4>,
    damping: Vec5Of<F64x4>,
    k_theta: F64x4,
    munk_sign: F64x4,
}

impl VehicleLanes {
    /// Lane i holds `params[i]`.
    pub fn gather(params: [&VehicleParams; 4]) -> Self {
        use crate::lane::gather5;
        VehicleLanes {
            mass: gather5(params.map(|p| &p.mass)),
            damping: gather5(params.map(|p| &p.damping)),
            k_theta: F64x4(params.map(|p| p.k_theta)),
            munk_sign: F64x4(params.map(|p| p.munk_sign)),
        }
    }

    /// The parameters as the equations take them.
    #[inline]
    pub fn as_lanes(&self) -> VehicleOf<'_, F64x4> {
        VehicleOf {
            mass: &self.mass,
            damping: &self.damping,
            k_theta: self.k_theta,
            munk_sign: self.munk_sign,
        }
    }

    /// diag(M)⁻¹ componentwise, per lane.
    pub fn inverse_mass(&self) -> Vec5Of<F64x4> {
        self.mass.map(|m| F64x4::splat(1.0) / m)
    }
}

/// Q = J̇ν + J ν̇_true − J M_nominal⁻¹ τ from rates already computed (e.g. by the plant's step):
/// the same quantity as [`VehicleParams::composite_disturbance`] without evaluating ν̇ again.
/// `nominal_inverse_mass` is the nominal model's [`VehicleParams::inverse_mass`]. For one
/// follower or per lane of a lane set.
#[inline]
pub fn composite_disturbance_from_rates<T: Lane>(
    att: &AttitudeOf<T>,
    nu_body: &Vec5Of<T>,
    nu_dot_true: &Vec5Of<T>,
    nominal_inverse_mass: &Vec5Of<T>,
    tau_applied: &Vec5Of<T>,
) -> Vec5Of<T> {
    att.j_dot_times(nu_body)
        + att.apply(&(nu_dot_true - tau_applied.component_mul(nominal_inverse_mass)))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every row of (6) by hand, masses and damping all different: M = diag[2, 3, 5, 7, 11],
    /// D = diag[1, 2, 3, 4, 5], k_θ = 6, ν = [1, 2, 3, ½, ¼], sin θ = ½.
    #[test]
    fn every_row_of_the_model_matches_the_hand_computation() {
        let p = VehicleParams {
            mass: Vec5::new(2.0, 3.0, 5.0, 7.0, 11.0),
            damping: Vec5::new(1.0, 2.0, 3.0, 4.0, 5.0),
            k_theta: 6.0,
            munk_sign: 1.0,
        };
        let nu = Vec5::new(1.0, 2.0, 3.0, 0.5, 0.25);
        // −m22 v r + m33 w q + d11 u = −1.5 + 7.5 + 1;  m11 u r + d22 v = 0.5 + 4;
        // −m11 u q + d33 w = −1 + 9;  −(m33 − m11) u w + d55 q + k_θ sin θ = −9 + 2 + 3;
        // −(m11 − m22) u v + d66 r = 2 + 1.25
        let want = Vec5::new(7.0, 4.5, 8.0, -4.0, 3.25);
        assert_eq!(p.hydro_and_restoring_sin_theta(0.5, &nu), want);
        let flipped = VehicleParams {
            munk_sign: -1.0,
            ..p
        };
        assert_eq!(flipped.hydro_and_restoring_sin_theta(0.5, &nu)[3], 14.0);
        let eta = Vec5::new(0.0, 0.0, 0.0, std::f64::consts::FRAC_PI_6, 0.7);
        assert!((p.hydro_and_restoring(&eta, &nu) - want).abs().max() < 1e-14);
        // ν̇ = M⁻¹(τ + τ_d − …) with τ + τ_d = 10 on every channel
        let f = Vec5::repeat(10.0);
        let nu_dot = Vec5::new(1.5, 5.5 / 3.0, 0.4, 2.0, 6.75 / 11.0);
        assert!((p.nu_dot(&eta, &nu, &f) - nu_dot).abs().max() < 1e-14);
        let att = Attitude::of(&eta).unwrap();
        let at = p.nu_dot_at(&att, &nu, &f, &p.inverse_mass());
        assert!((at - nu_dot).abs().max() < 1e-14);
        assert_eq!(
            p.inverse_mass(),
            Vec5::new(0.5, 1.0 / 3.0, 0.2, 1.0 / 7.0, 1.0 / 11.0)
        );
        // B τ = J M⁻¹ τ
        let tau = Vec5::new(2.0, 3.0, 5.0, 7.0, 11.0);
        assert!(
            (p.b_apply(&att, &tau) - att.apply(&Vec5::repeat(1.0)))
                .abs()
                .max()
                < 1e-15
        );
    }

    /// Presets by the names scenario files use; a vehicle table without `munk_sign` has +1.
    #[test]
    fn preset_names_and_the_default_munk_sign() {
        assert_eq!(Preset::DoPan.name(), "do_pan");
        assert_eq!(Preset::PaperFit.name(), "paper_fit");
        for p in Preset::ALL {
            let parsed: Preset = serde_json::from_str(&format!("\"{}\"", p.name())).unwrap();
            assert_eq!(parsed, p);
        }
        let v: VehicleParams = serde_json::from_str(
            r#"{"mass": [1, 1, 1, 1, 1], "damping": [1, 1, 1, 1, 1], "k_theta": 0}"#,
        )
        .unwrap();
        assert_eq!(v.munk_sign, 1.0);
    }

    #[test]
    fn presets_match_spec_table() {
        let p = Preset::PaperFit.params();
        assert_eq!(p.mass, Vec5::new(120.0, 300.0, 300.0, 80.0, 80.0));
        let d = Preset::DoPan.params();
        assert_eq!(d.mass[0], 215.0);
        assert_eq!(d.damping, Vec5::new(70.0, 100.0, 100.0, 50.0, 50.0));
        assert_eq!(d.k_theta, 69.42);
    }

    #[test]
    fn coriolis_terms_do_no_work() {
        // νᵀ C(ν) ν = 0 for the Do–Pan family when the Munk sign is +1: only damping and
        // restoring change the kinetic energy.
        let p = Preset::DoPan.params();
        let eta = Vec5::zeros();
        let nu = Vec5::new(0.7, -0.3, 0.2, 0.1, -0.25);
        let undamped = VehicleParams {
            damping: Vec5::zeros(),
            k_theta: 0.0,
            ..p
        };
        let power = nu.dot(&undamped.hydro_and_restoring(&eta, &nu));
        assert!(power.abs() < 1e-12, "Coriolis power {power}");
    }

    #[test]
    fn b_and_its_inverse_compose_to_identity() {
        let p = Preset::PaperFit.params();
        let att = Attitude::of(&Vec5::new(0.0, 0.0, 0.0, 0.4, 1.1)).unwrap();
        let y = Vec5::new(1.0, -2.0, 0.5, 0.3, -0.7);
        assert!(
            (p.b_apply(&att, &p.b_inverse_apply(&att, &y)) - y)
                .abs()
                .max()
                < 1e-12
        );
    }

    #[test]
    fn composite_disturbance_closes_the_transformed_model() {
        // ẋ2 computed by a finite difference of x2 = J(η)ν along the true dynamics equals
        // Q + B_nominal τ, also when the nominal model is wrong.
        let truth = Preset::DoPan.params();
        let nominal = Preset::PaperFit.params();
        let eta = Vec5::new(1.0, 2.0, -3.0, 0.3, -0.8);
        let nu = Vec5::new(0.6, -0.2, 0.3, 0.05, 0.1);
        let tau = Vec5::new(40.0, -20.0, 10.0, 5.0, -3.0);
        let tau_d = Vec5::new(0.5, -0.2, 0.1, 0.3, 0.0);
        let att = Attitude::of(&eta).unwrap();
        let q = truth.composite_disturbance(&nominal, &att, &eta, &nu, &tau, &tau_d);
        let x2 = |eta: &Vec5, nu: &Vec5| Attitude::of(eta).unwrap().apply(nu);
        let h = 1e-6;
        let nu_dot = truth.nu_dot(&eta, &nu, &(tau + tau_d));
        let eta_dot = att.apply(&nu);
        let fd = (x2(&(eta + eta_dot * h), &(nu + nu_dot * h))
            - x2(&(eta - eta_dot * h), &(nu - nu_dot * h)))
            / (2.0 * h);
        let err = (fd - (q + nominal.b_apply(&att, &tau))).abs().max();
        assert!(err < 1e-6, "ẋ2 − (Q + Bτ) = {err}");
    }
}
