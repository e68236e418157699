//! External disturbances τ_d acting on the body (eq. 6).
//!
//! The paper's (docs/paper.md §3): τ_d,i = a_i sgn(ν_i) + b_i cos(t/60) + c_i sin(t/70), with
//! a = [0.5, 0.3, 0.2, 0.6, 0.4], b = [0.6, 0.2, 0.6, 0.5, 0.5], c = [0.7, 0.3, 0.8, 0.5, 0.2].

use crate::lane::{gather5, lane5, F64x4, Lane, Vec5Of};
use crate::sign::sgn;
use crate::Vec5;
use serde::{Deserialize, Serialize};

/// τ_d,i = scale · (a_i sgn(ν_i) + b_i cos(t / T_cos) + c_i sin(t / T_sin)).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SignCosSin {
    /// Overall factor (1 for the paper).
    #[serde(default = "one")]
    pub scale: f64,
    /// a: amplitudes of the sgn(ν) (Coulomb-like) part.
    pub sign_amp: Vec5,
    /// b: amplitudes of cos(t / cos_period).
    pub cos_amp: Vec5,
    /// Divisor of t inside cos (60 s in the paper).
    pub cos_period: f64,
    /// c: amplitudes of sin(t / sin_period).
    pub sin_amp: Vec5,
    /// Divisor of t inside sin (70 s in the paper).
    pub sin_period: f64,
}

fn one() -> f64 {
    1.0
}

/// Anything that produces a body-frame disturbance τ_d(t, ν): the built-in models below, or a
/// model defined elsewhere (e.g. formulas from a scenario file).
pub trait DisturbanceModel: Send + Sync + std::fmt::Debug {
    /// τ_d(t, ν) in the body frame.
    fn force(&self, t: f64, nu_body: &Vec5) -> Vec5;

    /// The part of τ_d that depends on t alone, if the model can split it off, so that a
    /// simulator stepping many vehicles that share the model evaluates it once per step.
    fn time_part(&self, _t: f64) -> Option<Vec5> {
        None
    }

    /// τ_d(t, ν) given `time_part(t)` (called only when [`Self::time_part`] returned `Some`).
    fn force_with_time_part(&self, _time_part: &Vec5, t: f64, nu_body: &Vec5) -> Vec5 {
        self.force(t, nu_body)
    }

    /// The built-in model this is, if it is one (a lane set whose followers share it evaluates
    /// it over the lanes).
    fn builtin(&self) -> Option<&Disturbance> {
        None
    }

    /// τ_d of the four followers of a lane set that share this model, lane i at lane i's ν:
    /// [`Self::force_with_time_part`] given `Some(time_part(t))`, [`Self::force`] given `None`,
    /// of each lane, bit for bit. By default each lane is evaluated alone ([`each_lane`]); a
    /// model that can evaluate its four followers at once overrides it.
    fn force_in_lanes(
        &self,
        time_part: Option<&Vec5>,
        t: f64,
        nu_body: &Vec5Of<F64x4>,
    ) -> Vec5Of<F64x4> {
        each_lane(self, time_part, t, nu_body)
    }
}

/// [`DisturbanceModel::force_in_lanes`] lane by lane: `model`'s one-follower evaluation of
/// each lane's ν.
pub fn each_lane<M: DisturbanceModel + ?Sized>(
    model: &M,
    time_part: Option<&Vec5>,
    t: f64,
    nu_body: &Vec5Of<F64x4>,
) -> Vec5Of<F64x4> {
    let tau_d: [Vec5; 4] = std::array::from_fn(|i| {
        let nu_i = lane5(nu_body, i);
        match time_part {
            Some(tp) => model.force_with_time_part(tp, t, &nu_i),
            None => model.force(t, &nu_i),
        }
    });
    gather5(tau_d.each_ref())
}

impl DisturbanceModel for Disturbance {
    #[inline]
    fn force(&self, t: f64, nu_body: &Vec5) -> Vec5 {
        Disturbance::force(self, t, nu_body)
    }

    fn time_part(&self, t: f64) -> Option<Vec5> {
        match self {
            Disturbance::None => Some(Vec5::zeros()),
            Disturbance::SignCosSin(d) => {
                let c = (t / d.cos_period).cos();
                let s = (t / d.sin_period).sin();
                Some((d.cos_amp * c + d.sin_amp * s) * d.scale)
            }
        }
    }

    #[inline]
    fn force_with_time_part(&self, time_part: &Vec5, _t: f64, nu_body: &Vec5) -> Vec5 {
        self.force_with_time_part_in(time_part, nu_body)
    }

    fn builtin(&self) -> Option<&Disturbance> {
        Some(self)
    }

    fn force_in_lanes(
        &self,
        time_part: Option<&Vec5>,
        t: f64,
        nu_body: &Vec5Of<F64x4>,
    ) -> Vec5Of<F64x4> {
        match time_part {
            Some(tp) => self.force_with_time_part_in(tp, nu_body),
            None => each_lane(self, None, t, nu_body),
        }
    }
}

impl Disturbance {
    /// τ_d(t, ν) given its time part, of one follower (`f64`) or of the followers of a lane set
    /// that share this model: time part + (a ∘ sgn(ν)) · scale, channel by channel.
    #[inline]
    pub fn force_with_time_part_in<T: Lane>(
        &self,
        time_part: &Vec5,
        nu_body: &Vec5Of<T>,
    ) -> Vec5Of<T> {
        match self {
            Disturbance::None => Vec5Of::repeat(T::splat(0.0)),
            Disturbance::SignCosSin(d) => {
                let at = |i: usize| {
                    T::splat(time_part[i])
                        + T::splat(d.sign_amp[i]) * nu_body[i].sgn() * T::splat(d.scale)
                };
                Vec5Of::new(at(0), at(1), at(2), at(3), at(4))
            }
        }
    }
}

/// The disturbance acting on a plant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum Disturbance {
    /// τ_d ≡ 0.
    None,
    /// The sgn/cos/sin family of the paper.
    SignCosSin(SignCosSin),
}

impl Disturbance {
    /// The paper's τ_d (docs/paper.md §3).
    pub fn paper() -> Self {
        Disturbance::SignCosSin(SignCosSin {
            scale: 1.0,
            sign_amp: Vec5::new(0.5, 0.3, 0.2, 0.6, 0.4),
            cos_amp: Vec5::new(0.6, 0.2, 0.6, 0.5, 0.5),
            cos_period: 60.0,
            sin_amp: Vec5::new(0.7, 0.3, 0.8, 0.5, 0.2),
            sin_period: 70.0,
        })
    }

    /// τ_d(t, ν) in the body frame.
    #[inline]
    pub fn force(&self, t: f64, nu_body: &Vec5) -> Vec5 {
        match self {
            Disturbance::None => Vec5::zeros(),
            Disturbance::SignCosSin(d) => {
                let c = (t / d.cos_period).cos();
                let s = (t / d.sin_period).sin();
                Vec5::from_fn(|i, _| {
                    d.scale
                        * (d.sign_amp[i] * sgn(nu_body[i]) + d.cos_amp[i] * c + d.sin_amp[i] * s)
                })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_disturbance_at_rest_and_in_motion() {
        let d = Disturbance::paper();
        // at t = 0, ν = 0: sgn(0) = 0 and only the cosine part remains
        assert_eq!(
            d.force(0.0, &Vec5::zeros()),
            Vec5::new(0.6, 0.2, 0.6, 0.5, 0.5)
        );
        let nu = Vec5::new(1.0, -1.0, 1.0, -1.0, 1.0);
        let f = d.force(0.0, &nu);
        assert!((f - Vec5::new(1.1, -0.1, 0.8, -0.1, 0.9)).abs().max() < 1e-15);
        assert_eq!(Disturbance::None.force(3.0, &nu), Vec5::zeros());
    }

    #[test]
    fn time_part_split_gives_the_same_force() {
        let d = Disturbance::paper();
        for (t, nu) in [
            (0.0, Vec5::zeros()),
            (123.4, Vec5::new(0.3, -0.1, 0.0, 2.0, -1.0)),
        ] {
            let tp = DisturbanceModel::time_part(&d, t).unwrap();
            let split = d.force_with_time_part(&tp, t, &nu);
            assert!((split - Disturbance::force(&d, t, &nu)).abs().max() < 1e-15);
        }
    }

    /// At t = 10 s with T_cos = 30/π and T_sin = 60/π, cos(t/T_cos) = cos(π/3) = ½ and
    /// sin(t/T_sin) = sin(π/6) = ½, so with scale 2: τ_d = 2 (a sgn ν + ½ b + ½ c).
    fn scaled_model() -> (Disturbance, f64, Vec5, Vec5) {
        let d = Disturbance::SignCosSin(SignCosSin {
            scale: 2.0,
            sign_amp: Vec5::new(1.0, 2.0, 3.0, 4.0, 5.0),
            cos_amp: Vec5::new(2.0, 0.0, -2.0, 4.0, 1.0),
            cos_period: 30.0 / std::f64::consts::PI,
            sin_amp: Vec5::new(0.0, 6.0, 2.0, -2.0, 1.0),
            sin_period: 60.0 / std::f64::consts::PI,
        });
        let nu = Vec5::new(0.5, -3.0, 0.0, 1.0, -0.1);
        // 2 (a sgn ν) = 2 [1, −2, 0, 4, −5]; 2 · ½ (b + c) = [2, 6, 0, 2, 2]
        let want = Vec5::new(4.0, 2.0, 0.0, 10.0, -8.0);
        (d, 10.0, nu, want)
    }

    #[test]
    fn a_scaled_model_matches_the_hand_computation_every_way_it_is_evaluated() {
        let (d, t, nu, want) = scaled_model();
        let close = |v: Vec5| (v - want).abs().max() < 1e-12;
        assert!(close(Disturbance::force(&d, t, &nu)), "{}", d.force(t, &nu));
        assert!(close(DisturbanceModel::force(&d, t, &nu)));
        let tp = DisturbanceModel::time_part(&d, t).unwrap();
        // the time part alone: 2 · ½ (b + c)
        assert!(
            (tp - Vec5::new(2.0, 6.0, 0.0, 2.0, 2.0)).abs().max() < 1e-12,
            "{tp}"
        );
        assert!(close(d.force_with_time_part(&tp, t, &nu)));
        // the model without any part
        assert_eq!(
            DisturbanceModel::time_part(&Disturbance::None, t),
            Some(Vec5::zeros())
        );
        assert_eq!(
            Disturbance::None.force_with_time_part(&Vec5::repeat(1.0), t, &nu),
            Vec5::zeros()
        );
    }

    #[test]
    fn a_scaled_disturbance_scales_every_evaluation_and_shares_the_time_part() {
        let (d, t, nu, want) = scaled_model();
        let scaled = ScaledDisturbance {
            factor: 3.0,
            inner: std::sync::Arc::new(d),
        };
        let close = |v: Vec5| (v - want * 3.0).abs().max() < 1e-11;
        assert!(close(scaled.force(t, &nu)), "{}", scaled.force(t, &nu));
        // the time part is the inner model's, shared by every vehicle; the factor is applied
        // with the vehicle's own part
        let tp = scaled.time_part(t).unwrap();
        assert_eq!(Some(tp), DisturbanceModel::time_part(&d, t));
        assert!(close(scaled.force_with_time_part(&tp, t, &nu)));
    }

    /// A model that gives only τ_d(t, ν) has no time part, and its split evaluation is its force.
    #[test]
    fn a_model_without_a_time_part_is_evaluated_whole() {
        #[derive(Debug)]
        struct Ramp;
        impl DisturbanceModel for Ramp {
            fn force(&self, t: f64, nu_body: &Vec5) -> Vec5 {
                nu_body * t
            }
        }
        let nu = Vec5::new(1.0, 2.0, 3.0, 4.0, 5.0);
        assert_eq!(Ramp.time_part(2.0), None);
        assert_eq!(
            Ramp.force_with_time_part(&Vec5::repeat(9.0), 2.0, &nu),
            nu * 2.0
        );
    }

    /// A scenario's sgn/cos/sin model without `scale` is the unscaled one.
    #[test]
    fn scale_defaults_to_one() {
        let d: Disturbance = serde_json::from_str(
            r#"{"model": "sign_cos_sin", "sign_amp": [1, 1, 1, 1, 1], "cos_amp": [0, 0, 0, 0, 0],
                "cos_period": 60, "sin_amp": [0, 0, 0, 0, 0], "sin_period": 70}"#,
        )
        .unwrap();
        let Disturbance::SignCosSin(p) = d else {
            panic!("{d:?}")
        };
        assert_eq!(p.scale, 1.0);
    }
}

/// Another model scaled by a constant factor (Monte Carlo studies draw the factor).
#[derive(Debug, Clone)]
pub struct ScaledDisturbance {
    /// The factor.
    pub factor: f64,
    /// The model it scales.
    pub inner: std::sync::Arc<dyn DisturbanceModel>,
}

impl DisturbanceModel for ScaledDisturbance {
    #[inline]
    fn force(&self, t: f64, nu_body: &Vec5) -> Vec5 {
        self.inner.force(t, nu_body) * self.factor
    }

    fn time_part(&self, t: f64) -> Option<Vec5> {
        self.inner.time_part(t)
    }

    fn force_with_time_part(&self, time_part: &Vec5, t: f64, nu_body: &Vec5) -> Vec5 {
        self.inner.force_with_time_part(time_part, t, nu_body) * self.factor
    }

    /// The inner model's lanes, each scaled as [`Self::force_with_time_part`] scales it.
    fn force_in_lanes(
        &self,
        time_part: Option<&Vec5>,
        t: f64,
        nu_body: &Vec5Of<F64x4>,
    ) -> Vec5Of<F64x4> {
        let factor = F64x4::splat(self.factor);
        (self.inner.force_in_lanes(time_part, t, nu_body)).map(|x| x * factor)
    }
}
