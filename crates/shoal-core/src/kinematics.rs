//! Kinematics of the 5-DOF AUV (eq. 5, docs/paper.md §1): η̇ = J(η) ν with J = blkdiag(J1, J2).
//!
//! ```text
//! J1 = [ cθcψ  −sψ  sθcψ ;  cθsψ  cψ  sθsψ ;  −sθ  0  cθ ]      J2 = [ 1  0 ; 0  1/cθ ]
//! ```
//! J1 is a rotation (orthogonal); J2 is singular at θ = ±90°, reported as
//! [`CoreError::SingularPitch`].

use crate::lane::{Lane, LaneFault, LaneMask, OnFault, StopAtFault, Vec5Of};
use crate::{CoreError, Mat5, Vec5};
use nalgebra::Matrix3;

/// Smallest cos θ accepted before J2 is declared singular: |θ| within ~1e-6 rad of 90°, or past
/// it. A step of a fast-pitching vehicle (θ̇ = 1 rad/s, dt = 1 ms: 1e-3 rad) jumps over the thin
/// band around ±90° where |cos θ| < 1e-6, so a vehicle whose cos θ turned negative (pitched over,
/// outside the chart (−90°, 90°) of the 5-DOF model's Euler angles) is stopped too: carried on,
/// such a vehicle would go on with ψ̇ = r / cos θ flipped and spin its heading by hundreds of
/// radians.
pub const MIN_COS_PITCH: f64 = 1e-6;

/// The trigonometric state of J(η): everything J, J⁻¹ and J̇ need, computed once per step
/// (private, so that the cached values cannot disagree with each other), for one follower
/// ([`Attitude`]) or for the followers of a lane set (`T` a [`Lane`] type).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeOf<T: Lane> {
    /// cos θ
    c_theta: T,
    /// sin θ
    s_theta: T,
    /// cos ψ
    c_psi: T,
    /// sin ψ
    s_psi: T,
    /// 1 / cos θ, cached: J2's (2, 2) entry, used by every J ν and J̇ ν (a division costs
    /// several multiplications).
    inv_c_theta: T,
    /// The (θ, ψ) this attitude was computed from, so that a caller handed an attitude can
    /// check it belongs to its own η ([`Self::is_of`]).
    angles: (T, T),
}

/// The attitude of one follower.
pub type Attitude = AttitudeOf<f64>;

impl<T: Lane> Default for AttitudeOf<T> {
    /// The level attitude θ = ψ = 0 (J = I), the same as `Attitude::of` of a zero η.
    fn default() -> Self {
        let (zero, one) = (T::splat(0.0), T::splat(1.0));
        AttitudeOf {
            c_theta: one,
            s_theta: zero,
            c_psi: one,
            s_psi: zero,
            inv_c_theta: one,
            angles: (zero, zero),
        }
    }
}

impl Attitude {
    /// Builds the attitude of η = [x, y, z, θ, ψ]; errors at the pitch singularity or on NaN.
    #[inline]
    pub fn of(eta_earth: &Vec5) -> Result<Self, CoreError> {
        Self::of_lanes(eta_earth).map_err(|f| f.error)
    }
}

impl<T: Lane> AttitudeOf<T> {
    /// Builds the attitude of each lane's η = [x, y, z, θ, ψ]. A NaN or infinite angle, or a
    /// pitch at the singularity, is an error naming the first lane that has one (a non-finite
    /// angle before a singular pitch within a lane, as [`Attitude::of`] checks them).
    #[inline(always)]
    pub fn of_lanes(eta_earth: &Vec5Of<T>) -> Result<Self, LaneFault> {
        Self::of_lanes_with(eta_earth, &mut StopAtFault)
    }

    /// [`Self::of_lanes`], a failed check handled by `on_fault` (which may let the lanes go on).
    #[inline(always)]
    pub fn of_lanes_with(
        eta_earth: &Vec5Of<T>,
        on_fault: &mut impl OnFault,
    ) -> Result<Self, LaneFault> {
        let (theta, psi) = (eta_earth[3], eta_earth[4]);
        let non_finite = theta.is_finite().not().or(psi.is_finite().not());
        if let Some(lane) = non_finite.first() {
            on_fault.check(Err(non_finite_angle(theta, psi, lane)))?;
        }
        let (s_theta, c_theta) = theta.sin_cos();
        if let Some(lane) = c_theta.lt(T::splat(MIN_COS_PITCH)).first() {
            on_fault.check(Err(LaneFault {
                lane,
                error: CoreError::SingularPitch {
                    theta: theta.lane(lane),
                },
            }))?;
        }
        let (s_psi, c_psi) = psi.sin_cos();
        Ok(AttitudeOf {
            c_theta,
            s_theta,
            c_psi,
            s_psi,
            inv_c_theta: T::splat(1.0) / c_theta,
            angles: (theta, psi),
        })
    }

    /// (sin θ, cos θ).
    #[inline]
    pub fn sin_cos_theta(&self) -> (T, T) {
        (self.s_theta, self.c_theta)
    }

    /// (sin ψ, cos ψ).
    #[inline]
    pub fn sin_cos_psi(&self) -> (T, T) {
        (self.s_psi, self.c_psi)
    }

    /// True when this attitude was computed from exactly this η's (θ, ψ), in every lane: a
    /// shared attitude (the controller's, handed to the plant) is only reused when it is the
    /// right one.
    #[inline]
    pub fn is_of(&self, eta_earth: &Vec5Of<T>) -> bool {
        self.angles.0.bits_eq(eta_earth[3]) && self.angles.1.bits_eq(eta_earth[4])
    }

    /// J(η) ν: the earth-frame rates η̇ of body velocities ν (eq. 5).
    #[inline]
    pub fn apply(&self, nu_body: &Vec5Of<T>) -> Vec5Of<T> {
        let (ct, st, cp, sp) = (self.c_theta, self.s_theta, self.c_psi, self.s_psi);
        let (u, v, w) = (nu_body[0], nu_body[1], nu_body[2]);
        Vec5Of::new(
            ct * cp * u - sp * v + st * cp * w,
            ct * sp * u + cp * v + st * sp * w,
            -st * u + ct * w,
            nu_body[3],
            nu_body[4] * self.inv_c_theta,
        )
    }

    /// J(η)⁻¹ x = blkdiag(J1ᵀ, diag(1, cos θ)) x.
    #[inline]
    pub fn apply_inverse(&self, x_earth: &Vec5Of<T>) -> Vec5Of<T> {
        let (ct, st, cp, sp) = (self.c_theta, self.s_theta, self.c_psi, self.s_psi);
        let (a, b, c) = (x_earth[0], x_earth[1], x_earth[2]);
        Vec5Of::new(
            ct * cp * a + ct * sp * b - st * c,
            -sp * a + cp * b,
            st * cp * a + st * sp * b + ct * c,
            x_earth[3],
            x_earth[4] * self.c_theta,
        )
    }

    /// J̇(η, ν) ν, the velocity-dependent part of the earth-frame acceleration.
    #[inline]
    pub fn j_dot_times(&self, nu_body: &Vec5Of<T>) -> Vec5Of<T> {
        // Written out: same as `self.j_dot(nu) * nu` without building the matrix.
        let (ct, st, cp, sp) = (self.c_theta, self.s_theta, self.c_psi, self.s_psi);
        let (u, v, w, q, r) = (nu_body[0], nu_body[1], nu_body[2], nu_body[3], nu_body[4]);
        let td = q;
        let pd = r * self.inv_c_theta;
        Vec5Of::new(
            td * (-st * cp * u + ct * cp * w) + pd * (-ct * sp * u - cp * v - st * sp * w),
            td * (-st * sp * u + ct * sp * w) + pd * (ct * cp * u - sp * v + st * cp * w),
            td * (-ct * u - st * w),
            T::splat(0.0),
            st * self.inv_c_theta * self.inv_c_theta * td * r,
        )
    }
}

/// The error of a non-finite θ or ψ in `lane`, naming the angle that is (θ first).
#[cold]
fn non_finite_angle<T: Lane>(theta: T, psi: T, lane: usize) -> LaneFault {
    let (theta, psi) = (theta.lane(lane), psi.lane(lane));
    LaneFault {
        lane,
        error: CoreError::NonFinite {
            quantity: "attitude (theta, psi)",
            value: if theta.is_finite() { psi } else { theta },
        },
    }
}

impl Attitude {
    /// J1(η), the body-to-earth rotation with roll φ ≡ 0.
    pub fn j1(&self) -> Matrix3<f64> {
        let (ct, st, cp, sp) = (self.c_theta, self.s_theta, self.c_psi, self.s_psi);
        Matrix3::new(ct * cp, -sp, st * cp, ct * sp, cp, st * sp, -st, 0.0, ct)
    }

    /// The full J(η) as a 5×5 matrix (for tests and diagnostics; hot code uses [`Self::apply`]).
    pub fn j(&self) -> Mat5 {
        let mut j = Mat5::zeros();
        j.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.j1());
        j[(3, 3)] = 1.0;
        j[(4, 4)] = self.inv_c_theta;
        j
    }

    /// J̇(η, ν) as a 5×5 matrix, with θ̇ = q and ψ̇ = r / cos θ from (5).
    pub fn j_dot(&self, nu_body: &Vec5) -> Mat5 {
        let (ct, st, cp, sp) = (self.c_theta, self.s_theta, self.c_psi, self.s_psi);
        let theta_dot = nu_body[3];
        let psi_dot = nu_body[4] * self.inv_c_theta;
        let d_theta = Matrix3::new(
            -st * cp,
            0.0,
            ct * cp,
            -st * sp,
            0.0,
            ct * sp,
            -ct,
            0.0,
            -st,
        );
        let d_psi = Matrix3::new(
            -ct * sp,
            -cp,
            -st * sp,
            ct * cp,
            -sp,
            st * cp,
            0.0,
            0.0,
            0.0,
        );
        let mut jd = Mat5::zeros();
        jd.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(d_theta * theta_dot + d_psi * psi_dot));
        jd[(4, 4)] = st * self.inv_c_theta * self.inv_c_theta * theta_dot;
        jd
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn eta(theta: f64, psi: f64) -> Vec5 {
        Vec5::new(1.0, -2.0, 3.0, theta, psi)
    }

    /// J at θ = π/6, ψ = π/3 by hand: sθ = ½, cθ = √3/2, sψ = √3/2, cψ = ½.
    #[test]
    fn j_matches_the_hand_computation() {
        let r3 = 3f64.sqrt();
        let a = Attitude::of(&eta(
            std::f64::consts::FRAC_PI_6,
            std::f64::consts::FRAC_PI_3,
        ))
        .unwrap();
        let close = |x: (f64, f64), y: (f64, f64)| (x.0 - y.0).abs() + (x.1 - y.1).abs() < 1e-15;
        assert!(close(a.sin_cos_theta(), (0.5, r3 / 2.0)));
        assert!(close(a.sin_cos_psi(), (r3 / 2.0, 0.5)));
        #[rustfmt::skip]
        let j1 = Matrix3::new(
            r3 / 4.0, -r3 / 2.0, 0.25,
            0.75,      0.5,      r3 / 4.0,
            -0.5,      0.0,      r3 / 2.0,
        );
        assert!((a.j1() - j1).abs().max() < 1e-15, "{}", a.j1());
        let j = a.j();
        assert!((j[(3, 3)] - 1.0).abs() + (j[(4, 4)] - 2.0 / r3).abs() < 1e-15);
        // ν = [1, 2, 3, 4, 5]: η̇ = [J1 (1, 2, 3), 4, 5 / cθ]
        let nu = Vec5::new(1.0, 2.0, 3.0, 4.0, 5.0);
        let want = Vec5::new(
            r3 / 4.0 - r3 + 0.75,
            0.75 + 1.0 + 3.0 * r3 / 4.0,
            -0.5 + 1.5 * r3,
            4.0,
            10.0 / r3,
        );
        assert!(
            (a.apply(&nu) - want).abs().max() < 1e-14,
            "{}",
            a.apply(&nu)
        );
    }

    /// An attitude belongs to exactly the (θ, ψ) it was computed from, bit for bit; position
    /// does not matter.
    #[test]
    fn an_attitude_is_of_its_own_angles_only() {
        let e = eta(0.3, -1.2);
        let a = Attitude::of(&e).unwrap();
        assert!(a.is_of(&e));
        let mut moved = e;
        moved[0] += 5.0;
        assert!(a.is_of(&moved), "position is not part of the attitude");
        for k in [3, 4] {
            let mut other = e;
            other[k] = f64::from_bits(other[k].to_bits() + 1);
            assert!(!a.is_of(&other), "component {k} one ulp away");
        }
        assert!(Attitude::default().is_of(&Vec5::zeros()));
    }

    #[test]
    fn j1_is_orthogonal_with_unit_determinant() {
        for &(th, ps) in &[
            (0.0, 0.0),
            (0.3, -1.2),
            (-1.4, 2.9),
            (1.2, 3.1),
            (-0.7, -3.0),
        ] {
            let a = Attitude::of(&eta(th, ps)).unwrap();
            let j1 = a.j1();
            let err = (j1.transpose() * j1 - Matrix3::identity()).abs().max();
            assert!(err < 1e-14, "J1ᵀJ1 − I = {err} at θ={th}, ψ={ps}");
            assert!((j1.determinant() - 1.0).abs() < 1e-14);
        }
    }

    #[test]
    fn apply_and_inverse_match_the_matrix() {
        let a = Attitude::of(&eta(0.4, -2.1)).unwrap();
        let nu = Vec5::new(0.3, -0.2, 0.5, 0.1, -0.4);
        assert!((a.j() * nu - a.apply(&nu)).abs().max() < 1e-14);
        assert!((a.apply_inverse(&a.apply(&nu)) - nu).abs().max() < 1e-14);
        let inv = a.j().try_inverse().unwrap();
        assert!((inv * nu - a.apply_inverse(&nu)).abs().max() < 1e-13);
    }

    #[test]
    fn j_dot_equals_a_finite_difference_of_j_along_the_motion() {
        // Move η along η̇ = J(η)ν for a short time h and compare (J(η+) − J(η−)) / 2h with J̇.
        let nu = Vec5::new(1.1, -0.4, 0.6, 0.35, -0.7);
        for &(th, ps) in &[(0.2, 0.5), (-0.9, 2.4), (1.3, -3.0)] {
            let e0 = eta(th, ps);
            let a0 = Attitude::of(&e0).unwrap();
            let eta_dot = a0.apply(&nu);
            let h = 1e-6;
            let jp = Attitude::of(&(e0 + eta_dot * h)).unwrap().j();
            let jm = Attitude::of(&(e0 - eta_dot * h)).unwrap().j();
            let fd = (jp - jm) / (2.0 * h);
            let jd = a0.j_dot(&nu);
            let err = (fd - jd).abs().max();
            assert!(err < 1e-6, "J̇ vs finite difference: {err} at θ={th}");
            let err_vec = (jd * nu - a0.j_dot_times(&nu)).abs().max();
            assert!(err_vec < 1e-13, "j_dot_times differs from J̇ν by {err_vec}");
        }
    }

    /// Four followers' attitudes in lanes are each follower's own, bit for bit, in J ν, J⁻¹ x
    /// and J̇ ν; a failing lane is named, the first one if several fail.
    #[test]
    fn attitudes_in_lanes_are_each_followers_own_bit_for_bit() {
        use crate::lane::{gather5, lane5, F64x4};
        let etas = [eta(0.3, -1.2), eta(-1.4, 2.9), eta(1.2, 3.1), eta(0.0, 0.0)];
        let nus = [
            Vec5::new(1.1, -0.4, 0.6, 0.35, -0.7),
            Vec5::new(-0.2, 0.9, 0.1, -0.05, 0.3),
            Vec5::new(2.5, 0.0, -1.0, 0.2, 0.1),
            Vec5::new(0.3, 0.2, 0.1, 0.0, -0.01),
        ];
        let eta4 = gather5([&etas[0], &etas[1], &etas[2], &etas[3]]);
        let nu4 = gather5([&nus[0], &nus[1], &nus[2], &nus[3]]);
        let a4 = AttitudeOf::<F64x4>::of_lanes(&eta4).unwrap();
        assert!(a4.is_of(&eta4));
        let bits = |v: Vec5| v.map(f64::to_bits);
        for i in 0..4 {
            let a = Attitude::of(&etas[i]).unwrap();
            assert_eq!(
                bits(lane5(&a4.apply(&nu4), i)),
                bits(a.apply(&nus[i])),
                "lane {i}"
            );
            assert_eq!(
                bits(lane5(&a4.apply_inverse(&nu4), i)),
                bits(a.apply_inverse(&nus[i])),
                "lane {i}"
            );
            assert_eq!(
                bits(lane5(&a4.j_dot_times(&nu4), i)),
                bits(a.j_dot_times(&nus[i])),
                "lane {i}"
            );
        }
        let mut bad = etas;
        bad[2][3] = std::f64::consts::FRAC_PI_2;
        bad[3][4] = f64::NAN;
        let f = AttitudeOf::<F64x4>::of_lanes(&gather5([&bad[0], &bad[1], &bad[2], &bad[3]]))
            .unwrap_err();
        assert_eq!(
            f.lane, 3,
            "a non-finite angle is found before a singular pitch"
        );
        assert!(matches!(f.error, CoreError::NonFinite { .. }));
        bad[3] = etas[3];
        let f = AttitudeOf::<F64x4>::of_lanes(&gather5([&bad[0], &bad[1], &bad[2], &bad[3]]))
            .unwrap_err();
        assert_eq!(f.lane, 2);
        assert!(matches!(f.error, CoreError::SingularPitch { theta } if theta == bad[2][3]));
    }

    #[test]
    fn pitch_singularity_is_an_error_not_a_nan() {
        let e = Attitude::of(&eta(std::f64::consts::FRAC_PI_2, 0.0)).unwrap_err();
        assert!(matches!(e, CoreError::SingularPitch { .. }));
        assert!(e.to_string().contains("90"));
        assert!(Attitude::of(&eta(-std::f64::consts::FRAC_PI_2, 1.0)).is_err());
        // a step jumped over the band around ±90°: pitched over, also the singularity
        for theta in [1.5718, -1.5718, 2.5, -3.0, std::f64::consts::PI] {
            assert!(
                matches!(
                    Attitude::of(&eta(theta, 0.0)),
                    Err(CoreError::SingularPitch { .. })
                ),
                "θ = {theta}"
            );
        }
        assert!(
            Attitude::of(&eta(std::f64::consts::FRAC_PI_2 - 1e-4, 0.0)).is_ok(),
            "just below 90°"
        );
        assert!(matches!(
            Attitude::of(&eta(f64::NAN, 0.0)),
            Err(CoreError::NonFinite { .. })
        ));
    }
}
