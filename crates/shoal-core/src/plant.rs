//! The simulated vehicle: the *true* model of eq. (6) integrated over one step with the input
//! held constant (zero-order hold, as a real actuator loop would apply it).

use crate::disturbance::DisturbanceModel;
use crate::error::ensure_finite;
use crate::kinematics::Attitude;
use crate::vehicle::VehicleParams;
use crate::{CoreError, Vec5};
use serde::{Deserialize, Serialize};

/// How the plant is integrated over one step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[cfg_attr(feature = "clap", value(rename_all = "snake_case"))]
pub enum Integrator {
    /// Explicit Euler, the scheme the paper's results were produced with (docs/paper.md §3).
    #[default]
    Euler,
    /// Classical fourth-order Runge–Kutta, τ held over the step, τ_d evaluated at every stage.
    Rk4,
}

/// The plant's rates at the start of a step (the first stage of any integrator): what the
/// simulator needs to compute the true composite disturbance Q without evaluating them again.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantRates {
    /// J(η) at the start of the step.
    pub attitude: Attitude,
    /// τ_d(t, ν).
    pub tau_disturbance: Vec5,
    /// ν̇ under the applied τ.
    pub nu_dot: Vec5,
}

/// The state of one vehicle: η (earth, NED) and ν (body), and its true parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plant {
    /// The true parameters (private: M⁻¹ is cached from them).
    params: VehicleParams,
    inverse_mass: Vec5,
    /// η = [x, y, z, θ, ψ].
    pub eta_earth: Vec5,
    /// ν = [u, v, w, q, r].
    pub nu_body: Vec5,
}

impl Plant {
    /// A vehicle of parameters `params` at (η, ν).
    pub fn new(params: VehicleParams, eta_earth: Vec5, nu_body: Vec5) -> Self {
        Plant {
            params,
            inverse_mass: params.inverse_mass(),
            eta_earth,
            nu_body,
        }
    }

    /// The true parameters.
    pub fn params(&self) -> &VehicleParams {
        &self.params
    }

    /// (η̇, ν̇) at a state, with τ held and τ_d(t, ν).
    #[inline]
    fn rates(
        &self,
        dist: &dyn DisturbanceModel,
        t: f64,
        eta: &Vec5,
        nu: &Vec5,
        tau: &Vec5,
    ) -> Result<(Vec5, Vec5), CoreError> {
        let att = Attitude::of(eta)?;
        let force = tau + dist.force(t, nu);
        Ok((
            att.apply(nu),
            self.params.nu_dot_at(&att, nu, &force, &self.inverse_mass),
        ))
    }

    /// Advances (η, ν) from t to t + dt under the applied input `tau_applied`, and returns the
    /// rates at the start of the step.
    pub fn step(
        &mut self,
        tau_applied: &Vec5,
        dist: &dyn DisturbanceModel,
        t: f64,
        dt: f64,
        integrator: Integrator,
    ) -> Result<PlantRates, CoreError> {
        let tau_disturbance = dist.force(t, &self.nu_body);
        self.step_with_disturbance(tau_applied, tau_disturbance, dist, t, dt, integrator)
    }

    /// [`Self::step`] with τ_d(t, ν) at the start of the step already evaluated (a simulator
    /// evaluates a shared model's time part once for all vehicles); RK4's later stages still
    /// call `dist`.
    pub fn step_with_disturbance(
        &mut self,
        tau_applied: &Vec5,
        tau_disturbance: Vec5,
        dist: &dyn DisturbanceModel,
        t: f64,
        dt: f64,
        integrator: Integrator,
    ) -> Result<PlantRates, CoreError> {
        self.step_with_attitude(None, tau_applied, tau_disturbance, dist, t, dt, integrator)
    }

    /// [`Self::step_with_disturbance`] reusing an attitude already computed for the current η
    /// (the controller's, [`crate::controller::StepOutput::attitude`]) instead of evaluating
    /// the trigonometry again; an attitude of any other η is ignored and recomputed.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    pub fn step_with_attitude(
        &mut self,
        attitude: Option<&Attitude>,
        tau_applied: &Vec5,
        tau_disturbance: Vec5,
        dist: &dyn DisturbanceModel,
        t: f64,
        dt: f64,
        integrator: Integrator,
    ) -> Result<PlantRates, CoreError> {
        let (eta, nu) = (self.eta_earth, self.nu_body);
        let attitude = match attitude {
            Some(a) if a.is_of(&eta) => *a,
            _ => Attitude::of(&eta)?,
        };
        let nu_dot = self.params.nu_dot_at(
            &attitude,
            &nu,
            &(tau_applied + tau_disturbance),
            &self.inverse_mass,
        );
        let eta_dot = attitude.apply(&nu);
        let (eta_new, nu_new) = match integrator {
            Integrator::Euler => (eta + eta_dot * dt, nu + nu_dot * dt),
            Integrator::Rk4 => {
                let h = dt;
                let (k1e, k1n) = (eta_dot, nu_dot);
                let (k2e, k2n) = self.rates(
                    dist,
                    t + h / 2.0,
                    &(eta + k1e * (h / 2.0)),
                    &(nu + k1n * (h / 2.0)),
                    tau_applied,
                )?;
                let (k3e, k3n) = self.rates(
                    dist,
                    t + h / 2.0,
                    &(eta + k2e * (h / 2.0)),
                    &(nu + k2n * (h / 2.0)),
                    tau_applied,
                )?;
                let (k4e, k4n) =
                    self.rates(dist, t + h, &(eta + k3e * h), &(nu + k3n * h), tau_applied)?;
                (
                    eta + (k1e + k2e * 2.0 + k3e * 2.0 + k4e) * (h / 6.0),
                    nu + (k1n + k2n * 2.0 + k3n * 2.0 + k4n) * (h / 6.0),
                )
            }
        };
        ensure_finite("eta_earth", &eta_new)?;
        ensure_finite("nu_body", &nu_new)?;
        self.eta_earth = eta_new;
        self.nu_body = nu_new;
        Ok(PlantRates {
            attitude,
            tau_disturbance,
            nu_dot,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::disturbance::Disturbance;
    use crate::vehicle::Preset;

    fn surge_only() -> Plant {
        Plant::new(Preset::DoPan.params(), Vec5::zeros(), Vec5::zeros())
    }

    #[test]
    fn surge_step_response_matches_the_analytic_solution() {
        // Pure surge with constant thrust: m u̇ = −d u + τ ⇒ u(t) = τ/d (1 − e^{−d t / m}),
        // x(t) = τ/d (t − m/d (1 − e^{−d t / m})). RK4 must be far closer than Euler.
        let (m, d, f) = (215.0, 70.0, 140.0);
        let tau = Vec5::new(f, 0.0, 0.0, 0.0, 0.0);
        let t_end = 10.0;
        let u_exact = f / d * (1.0 - (-d * t_end / m).exp());
        let x_exact = f / d * (t_end - m / d * (1.0 - (-d * t_end / m).exp()));
        let mut errs = Vec::new();
        for integ in [Integrator::Euler, Integrator::Rk4] {
            let mut p = surge_only();
            let dt = 0.01;
            for n in 0..1000 {
                p.step(&tau, &Disturbance::None, n as f64 * dt, dt, integ)
                    .unwrap();
            }
            let err = (p.nu_body[0] - u_exact).abs() + (p.eta_earth[0] - x_exact).abs();
            assert!(p.nu_body.iter().skip(1).all(|&v| v == 0.0));
            errs.push(err);
        }
        assert!(errs[0] < 1e-2, "Euler error {}", errs[0]);
        assert!(errs[1] < 1e-9, "RK4 error {}", errs[1]);
    }

    /// Global error of a coupled 5-DOF run (constant thrust in every channel, the paper's smooth
    /// time-dependent disturbance, pitch and yaw turning) against a run at dt/64.
    fn global_error(integrator: Integrator, dt: f64) -> f64 {
        let run = |integ: Integrator, h: f64| {
            let mut p = Plant::new(
                Preset::PaperFit.params(),
                Vec5::new(1.0, -2.0, 3.0, 0.1, 0.4),
                Vec5::new(0.5, -0.2, 0.1, 0.02, -0.1),
            );
            let tau = Vec5::new(120.0, -40.0, 30.0, 1.0, -20.0);
            // smooth in t and ν: the paper's cos/sin parts, faster, and no sgn(ν) part (a
            // velocity crossing zero under sgn would cut every integrator to order 1)
            let dist = Disturbance::SignCosSin(crate::disturbance::SignCosSin {
                scale: 1.0,
                sign_amp: Vec5::zeros(),
                cos_amp: Vec5::new(6.0, 2.0, 6.0, 0.5, 0.5),
                cos_period: 0.7,
                sin_amp: Vec5::new(7.0, 3.0, 8.0, 0.5, 0.2),
                sin_period: 0.9,
            });
            let steps = (4.0 / h).round() as usize;
            for n in 0..steps {
                p.step(&tau, &dist, n as f64 * h, h, integ).unwrap();
            }
            (p.eta_earth, p.nu_body)
        };
        let (eta_ref, nu_ref) = run(Integrator::Rk4, dt / 64.0);
        let (eta, nu) = run(integrator, dt);
        (eta - eta_ref).norm() + (nu - nu_ref).norm()
    }

    #[test]
    fn integrators_converge_at_their_order_on_a_coupled_run() {
        // halving dt divides the global error by 2 for Euler (order 1) and by 16 for RK4
        // (order 4); a stage weighted wrongly or evaluated at the wrong time drops the order
        let euler = global_error(Integrator::Euler, 0.02) / global_error(Integrator::Euler, 0.01);
        assert!((1.8..2.2).contains(&euler), "Euler error ratio {euler}");
        let rk4 = global_error(Integrator::Rk4, 0.08) / global_error(Integrator::Rk4, 0.04);
        assert!((13.0..19.0).contains(&rk4), "RK4 error ratio {rk4}");
    }

    #[test]
    fn a_shared_attitude_is_used_only_when_it_is_the_plants_own() {
        let mut start = surge_only();
        start.eta_earth = Vec5::new(1.0, 2.0, 3.0, 0.2, -0.7);
        start.nu_body = Vec5::new(0.5, 0.1, -0.1, 0.02, 0.03);
        let tau = Vec5::new(40.0, -5.0, 3.0, 1.0, -2.0);
        let d = Disturbance::paper();
        let step = |p: &mut Plant, att: Option<Attitude>| {
            let tau_d = d.force(3.0, &p.nu_body);
            match att {
                None => p.step_with_disturbance(&tau, tau_d, &d, 3.0, 1e-3, Integrator::Euler),
                Some(a) => {
                    p.step_with_attitude(Some(&a), &tau, tau_d, &d, 3.0, 1e-3, Integrator::Euler)
                }
            }
            .unwrap()
        };
        let mut plain = start;
        step(&mut plain, None);
        // its own attitude: the same bits
        let mut shared = start;
        step(&mut shared, Some(Attitude::of(&start.eta_earth).unwrap()));
        assert_eq!(shared, plain);
        // the attitude of another η is ignored, not trusted
        let other = Attitude::of(&Vec5::new(0.0, 0.0, 0.0, 1.0, 2.0)).unwrap();
        assert!(!other.is_of(&start.eta_earth));
        let mut wrong = start;
        step(&mut wrong, Some(other));
        assert_eq!(wrong, plain);
    }

    #[test]
    fn pitch_through_90_degrees_is_an_error() {
        let mut p = surge_only();
        p.eta_earth[3] = std::f64::consts::FRAC_PI_2 - 1e-9;
        let err = p
            .step(
                &Vec5::zeros(),
                &Disturbance::None,
                0.0,
                1e-3,
                Integrator::Euler,
            )
            .unwrap_err();
        assert!(matches!(err, CoreError::SingularPitch { .. }));
    }

    #[test]
    fn overflow_is_reported_not_propagated() {
        let mut p = surge_only();
        let err = p
            .step(
                &Vec5::repeat(f64::MAX),
                &Disturbance::None,
                0.0,
                1e3,
                Integrator::Euler,
            )
            .unwrap_err();
        assert!(matches!(err, CoreError::NonFinite { .. }), "{err}");
    }
}
