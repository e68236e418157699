//! The simulated vehicle: the *true* model of eq. (6) integrated over one step with the input
//! held constant (zero-order hold, as a real actuator loop would apply it).

use crate::disturbance::DisturbanceModel;
use crate::error::{ensure_finite, ensure_finite_lanes};
use crate::kinematics::{Attitude, AttitudeOf};
use crate::lane::{gather5, lane5, F64x4, Lane, LaneFault, OnFault, StopAtFault, Vec5Of};
use crate::vehicle::{VehicleLanes, VehicleOf, VehicleParams};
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
/// simulator needs to compute the true composite disturbance Q without evaluating them again;
/// for one follower ([`PlantRates`]) or for a lane set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantRatesOf<T: Lane> {
    /// J(η) at the start of the step.
    pub attitude: AttitudeOf<T>,
    /// τ_d(t, ν).
    pub tau_disturbance: Vec5Of<T>,
    /// ν̇ under the applied τ.
    pub nu_dot: Vec5Of<T>,
}

/// The rates of one follower's plant at the start of a step.
pub type PlantRates = PlantRatesOf<f64>;

/// The first stage of a step, written once for one follower and for a lane set: J(η) (the one
/// given if it is η's own), ν̇ under τ + τ_d, and η̇.
#[inline(always)]
#[allow(clippy::type_complexity)]
fn start_of_step<T: Lane>(
    vehicle: VehicleOf<'_, T>,
    inverse_mass: &Vec5Of<T>,
    (eta, nu): (&Vec5Of<T>, &Vec5Of<T>),
    attitude: Option<&AttitudeOf<T>>,
    tau_applied: &Vec5Of<T>,
    tau_disturbance: &Vec5Of<T>,
    on_fault: &mut impl OnFault,
) -> Result<(AttitudeOf<T>, Vec5Of<T>, Vec5Of<T>), LaneFault> {
    let attitude = match attitude {
        Some(a) if a.is_of(eta) => *a,
        _ => AttitudeOf::of_lanes_with(eta, on_fault)?,
    };
    let nu_dot = vehicle.nu_dot_at(
        &attitude,
        nu,
        &(tau_applied + tau_disturbance),
        inverse_mass,
    );
    let eta_dot = attitude.apply(nu);
    Ok((attitude, nu_dot, eta_dot))
}

/// One explicit Euler step of (η, ν) from their rates, checked finite.
#[inline(always)]
#[allow(clippy::type_complexity)]
fn euler_step<T: Lane>(
    (eta, nu): (&Vec5Of<T>, &Vec5Of<T>),
    (eta_dot, nu_dot): (&Vec5Of<T>, &Vec5Of<T>),
    dt: T,
    on_fault: &mut impl OnFault,
) -> Result<(Vec5Of<T>, Vec5Of<T>), LaneFault> {
    let (eta_new, nu_new) = (eta + eta_dot * dt, nu + nu_dot * dt);
    on_fault.check(ensure_finite_lanes("eta_earth", &eta_new))?;
    on_fault.check(ensure_finite_lanes("nu_body", &nu_new))?;
    Ok((eta_new, nu_new))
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
        let (attitude, nu_dot, eta_dot) = start_of_step(
            self.params.as_lanes(),
            &self.inverse_mass,
            (&eta, &nu),
            attitude,
            tau_applied,
            &tau_disturbance,
            &mut StopAtFault,
        )
        .map_err(|f| f.error)?;
        let (eta_new, nu_new) = match integrator {
            Integrator::Euler => euler_step((&eta, &nu), (&eta_dot, &nu_dot), dt, &mut StopAtFault)
                .map_err(|f| f.error)?,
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
                let (eta_new, nu_new) = (
                    eta + (k1e + k2e * 2.0 + k3e * 2.0 + k4e) * (h / 6.0),
                    nu + (k1n + k2n * 2.0 + k3n * 2.0 + k4n) * (h / 6.0),
                );
                ensure_finite("eta_earth", &eta_new)?;
                ensure_finite("nu_body", &nu_new)?;
                (eta_new, nu_new)
            }
        };
        self.eta_earth = eta_new;
        self.nu_body = nu_new;
        Ok(PlantRates {
            attitude,
            tau_disturbance,
            nu_dot,
        })
    }
}

/// Four followers' plants in lanes, stepped by explicit Euler with the operations of
/// [`Plant::step_with_attitude`] (the same code), so that each lane is its follower's
/// one-follower step bit for bit. RK4 steps one follower at a time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantLanes {
    vehicle: VehicleLanes,
    inverse_mass: Vec5Of<F64x4>,
    /// η of each lane.
    pub eta_earth: Vec5Of<F64x4>,
    /// ν of each lane.
    pub nu_body: Vec5Of<F64x4>,
}

impl PlantLanes {
    /// Lane i holds `plants[i]`.
    pub fn gather(plants: [&Plant; 4]) -> Self {
        let vehicle = VehicleLanes::gather(plants.map(|p| &p.params));
        PlantLanes {
            inverse_mass: gather5(plants.map(|p| &p.inverse_mass)),
            vehicle,
            eta_earth: gather5(plants.map(|p| &p.eta_earth)),
            nu_body: gather5(plants.map(|p| &p.nu_body)),
        }
    }

    /// Lane i's (η, ν).
    pub fn lane(&self, i: usize) -> (Vec5, Vec5) {
        (lane5(&self.eta_earth, i), lane5(&self.nu_body, i))
    }

    /// Advances every lane's (η, ν) by one Euler step of `dt` under its applied input and its
    /// τ_d at the start of the step, reusing `attitude` if it is the lanes' own. A failing lane
    /// (its pitch at the singularity, a non-finite state) is named; ended there
    /// ([`StopAtFault`]), the step leaves every lane as it was.
    pub fn step_euler(
        &mut self,
        attitude: Option<&AttitudeOf<F64x4>>,
        tau_applied: &Vec5Of<F64x4>,
        tau_disturbance: Vec5Of<F64x4>,
        dt: f64,
        on_fault: &mut impl OnFault,
    ) -> Result<PlantRatesOf<F64x4>, LaneFault> {
        let (mut eta, mut nu) = (self.eta_earth, self.nu_body);
        let d = tau_disturbance;
        let rates = self.step_euler_at((&mut eta, &mut nu), attitude, tau_applied, d, dt, on_fault);
        (self.eta_earth, self.nu_body) = (eta, nu);
        rates
    }

    /// [`Self::step_euler`] of the state (η, ν) = `state`: these plants' models, that state (a
    /// lane set's, whose plants are shared with the sets of the same models; the plants' own
    /// state is not read).
    pub fn step_euler_at(
        &self,
        state: (&mut Vec5Of<F64x4>, &mut Vec5Of<F64x4>),
        attitude: Option<&AttitudeOf<F64x4>>,
        tau_applied: &Vec5Of<F64x4>,
        tau_disturbance: Vec5Of<F64x4>,
        dt: f64,
        on_fault: &mut impl OnFault,
    ) -> Result<PlantRatesOf<F64x4>, LaneFault> {
        let (eta, nu) = (*state.0, *state.1);
        let (attitude, nu_dot, eta_dot) = start_of_step(
            self.vehicle.as_lanes(),
            &self.inverse_mass,
            (&eta, &nu),
            attitude,
            tau_applied,
            &tau_disturbance,
            on_fault,
        )?;
        let dt = F64x4::splat(dt);
        (*state.0, *state.1) = euler_step((&eta, &nu), (&eta_dot, &nu_dot), dt, on_fault)?;
        Ok(PlantRatesOf {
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

    /// Four different vehicles (both presets, a flipped Munk sign, a negative k_θ) under their
    /// own inputs and the paper's τ_d, stepped in lanes for 3 s: every lane is its follower's
    /// one-follower Euler step bit for bit at every step, with and without a shared attitude.
    #[test]
    fn plants_in_lanes_step_as_each_follower_alone_bit_for_bit() {
        use crate::disturbance::Disturbance;
        let mut flipped = Preset::PaperFit.params();
        flipped.munk_sign = -1.0;
        let mut unstable = Preset::DoPan.params();
        unstable.k_theta = -30.0;
        let params = [
            Preset::PaperFit.params(),
            Preset::DoPan.params(),
            flipped,
            unstable,
        ];
        let mut alone: Vec<Plant> = (0..4)
            .map(|i| {
                let x = i as f64;
                Plant::new(
                    params[i],
                    Vec5::new(x, -2.0 * x, 0.5 + x, 0.1 * x - 0.15, 0.7 * x - 1.0),
                    Vec5::new(0.2 * x, -0.1, 0.3 - 0.2 * x, 0.01 * x, -0.02),
                )
            })
            .collect();
        let mut lanes = PlantLanes::gather([&alone[0], &alone[1], &alone[2], &alone[3]]);
        let dist = Disturbance::paper();
        let dt = 1e-3;
        let bits = |v: Vec5| v.map(f64::to_bits);
        for n in 0..3000 {
            let t = n as f64 * dt;
            let tau: Vec<Vec5> = (0..4)
                .map(|i| Vec5::from_fn(|r, _| 40.0 * ((t * (1 + i + r) as f64).sin())))
                .collect();
            let tau_d: Vec<Vec5> = alone.iter().map(|p| dist.force(t, &p.nu_body)).collect();
            let share = n % 2 == 0;
            let att = share.then(|| AttitudeOf::<F64x4>::of_lanes(&lanes.eta_earth).unwrap());
            let rates = lanes
                .step_euler(
                    att.as_ref(),
                    &gather5([&tau[0], &tau[1], &tau[2], &tau[3]]),
                    gather5([&tau_d[0], &tau_d[1], &tau_d[2], &tau_d[3]]),
                    dt,
                    &mut StopAtFault,
                )
                .unwrap();
            for (i, p) in alone.iter_mut().enumerate() {
                let own = p
                    .step_with_disturbance(&tau[i], tau_d[i], &dist, t, dt, Integrator::Euler)
                    .unwrap();
                let (eta, nu) = lanes.lane(i);
                assert_eq!(bits(eta), bits(p.eta_earth), "lane {i}, step {n}");
                assert_eq!(bits(nu), bits(p.nu_body), "lane {i}, step {n}");
                assert_eq!(bits(lane5(&rates.nu_dot, i)), bits(own.nu_dot), "lane {i}");
            }
        }
    }

    /// Lane 2's η is NaN (its η check fails), lane 0's input is infinite (only its ν check,
    /// the later one, fails): ended at the first failed check, lane 2 is named; with every
    /// lane's checks run, lane 0, the lowest, with its own first fault.
    #[test]
    fn the_lowest_failing_lane_is_found_when_every_lane_finishes() {
        use crate::lane::LowestLaneFault;
        let level = Plant::new(Preset::PaperFit.params(), Vec5::zeros(), Vec5::zeros());
        let mut lost = level;
        lost.eta_earth[0] = f64::NAN;
        let lanes = PlantLanes::gather([&level, &level, &lost, &level]);
        let mut tau = Vec5Of::<F64x4>::zeros();
        tau[0].0[0] = f64::INFINITY;
        let zero = Vec5Of::<F64x4>::zeros();
        let quantity = |e: &CoreError| match e {
            CoreError::NonFinite { quantity, .. } => *quantity,
            other => panic!("{other:?}"),
        };
        let stopped = { lanes }
            .step_euler(None, &tau, zero, 1e-3, &mut StopAtFault)
            .unwrap_err();
        assert_eq!((stopped.lane, quantity(&stopped.error)), (2, "eta_earth"));
        let mut lowest = LowestLaneFault::default();
        { lanes }
            .step_euler(None, &tau, zero, 1e-3, &mut lowest)
            .unwrap();
        let kept = lowest.into_result().unwrap_err();
        assert_eq!((kept.lane, quantity(&kept.error)), (0, "nu_body"));
    }

    /// A lane that pitches past the singularity is named, and no lane moves.
    #[test]
    fn a_failing_lane_is_named_and_no_lane_moves() {
        let level = Plant::new(Preset::PaperFit.params(), Vec5::zeros(), Vec5::zeros());
        let pitched = Plant::new(
            Preset::PaperFit.params(),
            Vec5::new(0.0, 0.0, 0.0, std::f64::consts::FRAC_PI_2 - 1e-4, 0.0),
            Vec5::new(0.0, 0.0, 0.0, 2.0, 0.0),
        );
        let mut lanes = PlantLanes::gather([&level, &level, &pitched, &level]);
        let before = lanes;
        let zero = Vec5Of::<F64x4>::zeros();
        lanes
            .step_euler(None, &zero, zero, 1e-3, &mut StopAtFault)
            .unwrap();
        let err = lanes
            .step_euler(None, &zero, zero, 1e-3, &mut StopAtFault)
            .unwrap_err();
        assert_eq!(err.lane, 2);
        assert!(
            matches!(err.error, CoreError::SingularPitch { .. }),
            "{err:?}"
        );
        assert_ne!(lanes, before);
        let after_one = lanes;
        assert!(lanes
            .step_euler(None, &zero, zero, 1e-3, &mut StopAtFault)
            .is_err());
        assert_eq!(
            lanes, after_one,
            "a failed step leaves the lanes as they were"
        );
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
