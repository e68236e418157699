//! One follower's controller: the blocks of the paper's Fig. 2 composed in order,
//! estimator (9) → virtual control (21) → tracking differentiator (24) → disturbance
//! observer (26) → control law (34) → saturation → auxiliary system (35).
//!
//! It sees only what a real AUV sees: its own [`Measurement`], the messages of its
//! in-neighbours (in the order of the in-edge list it was built with) and `dt`. Every block is
//! evaluated from the same step's state and messages, then all are advanced by explicit Euler
//! (SPEC §3): this is exactly the Euler discretisation of the continuous-time closed loop.

use crate::auxiliary::AuxiliarySystem;
use crate::control::{control_law_earth, saturate, saturated_channels};
use crate::differentiator::TrackingDifferentiator;
use crate::error::ensure_finite;
use crate::estimator::{Estimate, Estimator, EstimatorRates};
use crate::gains::{
    AlphaDerivative, AlphaFeedforward, AuxiliaryVariant, ControllerOptions, E2Reference, Gains,
    ObserverVariant, Reference,
};
use crate::kinematics::Attitude;
use crate::leader::LeaderState;
use crate::observer::DisturbanceObserver;
use crate::vehicle::VehicleParams;
use crate::{CoreError, Vec5};

/// A follower's own sensor reading.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Measurement {
    /// η = [x, y, z, θ, ψ] (earth, NED).
    pub eta_earth: Vec5,
    /// ν = [u, v, w, q, r] (body).
    pub nu_body: Vec5,
}

/// Everything the controller computed in one step (the command plus diagnostics).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepOutput {
    /// τ_s of (34), before saturation (body frame).
    pub tau_cmd: Vec5,
    /// τ = sat(τ_s), the input to apply.
    pub tau_applied: Vec5,
    /// Which channels saturated this step.
    pub saturated: [bool; 5],
    /// The estimate x̂1, x̂2 used this step (what was broadcast).
    pub estimate: Estimate,
    /// ω3: the estimate of the composite disturbance Q used this step.
    pub qhat: Vec5,
    /// γ of (35) used this step.
    pub gamma: Vec5,
    /// e1 = x1 − x̂1.
    pub e1: Vec5,
    /// e2 = x2 − α (or − α_d).
    pub e2: Vec5,
    /// J(η) of this step's measurement (a simulator hands it to the plant,
    /// [`crate::plant::Plant::step_with_attitude`]).
    pub attitude: Attitude,
}

/// The constant configuration of one follower's controller.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerConfig {
    /// Gains (Table 3).
    pub gains: Gains,
    /// Variant options (SPEC §5).
    pub options: ControllerOptions,
    /// The *nominal* model the controller believes in (for B = J M⁻¹).
    pub nominal: VehicleParams,
    /// Weights a_kj of the in-neighbour leaders, in inbox order.
    pub leader_weights: Vec<f64>,
    /// Weights a_ki of the in-neighbour followers, in inbox order.
    pub follower_weights: Vec<f64>,
}

/// The controller of follower k: configuration plus the states of every block.
#[derive(Debug, Clone)]
pub struct Controller {
    config: ControllerConfig,
    /// diag(C)^{1/2}, cached.
    sqrt_c: Vec5,
    /// 1 / diag(M_nominal), cached: B x = J (x ∘ inv_mass).
    inv_mass: Vec5,
    estimator: Estimator,
    differentiator: TrackingDifferentiator,
    observer: DisturbanceObserver,
    auxiliary: AuxiliarySystem,
    /// α of the previous step (backward-difference variant).
    alpha_prev: Option<Vec5>,
}

impl Controller {
    /// A controller with the paper's initial conditions: x̂1 = x̂2 = 0, ω1 = ω3 = 0, γ = 0;
    /// the differentiator starts on α(0) at the first step.
    pub fn new(config: ControllerConfig) -> Self {
        Controller {
            sqrt_c: config.gains.c.map(f64::sqrt),
            inv_mass: config.nominal.inverse_mass(),
            config,
            estimator: Estimator::default(),
            differentiator: TrackingDifferentiator::new(),
            observer: DisturbanceObserver::default(),
            auxiliary: AuxiliarySystem::default(),
            alpha_prev: None,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// The message this follower broadcasts at the start of a step.
    pub fn estimate(&self) -> Estimate {
        self.estimator.estimate
    }

    /// Replaces the estimator's state (x̂1, x̂2): a follower that joins a running fleet starts
    /// from its neighbours' messages instead of the paper's x̂(0) = 0, which only suits t = 0.
    pub fn warm_start(&mut self, estimate: Estimate) {
        self.estimator.estimate = estimate;
    }

    /// Read access to the observer state (ω1, ω3).
    pub fn observer(&self) -> &DisturbanceObserver {
        &self.observer
    }

    /// Read access to γ.
    pub fn gamma(&self) -> Vec5 {
        self.auxiliary.gamma
    }

    /// One control step: computes τ from this step's measurement and messages, then advances
    /// every block by `dt`. `leaders[j]` and `followers[i]` are the messages of the in-neighbours
    /// in the order of `config.leader_weights` / `config.follower_weights`.
    pub fn step(
        &mut self,
        meas: &Measurement,
        leaders: &[LeaderState],
        followers: &[Estimate],
        dt: f64,
    ) -> Result<StepOutput, CoreError> {
        self.step_with_reference(meas, leaders, followers, None, dt)
    }

    /// [`Self::step`] with an exact reference (η_d, η̇_d), which the centralised variant
    /// (`Reference::Centralised`) requires instead of its estimator; the distributed variant
    /// ignores it.
    pub fn step_with_reference(
        &mut self,
        meas: &Measurement,
        leaders: &[LeaderState],
        followers: &[Estimate],
        reference: Option<(Vec5, Vec5)>,
        dt: f64,
    ) -> Result<StepOutput, CoreError> {
        let mut out = StepOutput::default();
        self.step_into(
            meas,
            leaders.iter(),
            followers.iter(),
            reference,
            dt,
            &mut out,
        )?;
        Ok(out)
    }

    /// The step itself: reads the in-neighbours' messages from iterators (in the same order as
    /// the weights), so that a simulator hands out references into its shared message arrays
    /// instead of copying every neighbour's message into an inbox, and writes the output into
    /// `out` (a simulator's step buffer) instead of returning 400 bytes through a `Result`.
    /// On an error `out` is left as it was.
    #[inline]
    pub fn step_into<'m>(
        &mut self,
        meas: &Measurement,
        leaders: impl ExactSizeIterator<Item = &'m LeaderState>,
        followers: impl ExactSizeIterator<Item = &'m Estimate>,
        reference: Option<(Vec5, Vec5)>,
        dt: f64,
        out: &mut StepOutput,
    ) -> Result<(), CoreError> {
        let cfg = &self.config;
        let g = &cfg.gains;
        if leaders.len() != cfg.leader_weights.len() {
            return Err(CoreError::InboxMismatch {
                kind: "leader",
                got: leaders.len(),
                expected: cfg.leader_weights.len(),
            });
        }
        if followers.len() != cfg.follower_weights.len() {
            return Err(CoreError::InboxMismatch {
                kind: "follower",
                got: followers.len(),
                expected: cfg.follower_weights.len(),
            });
        }
        ensure_finite("eta_earth", &meas.eta_earth)?;
        ensure_finite("nu_body", &meas.nu_body)?;
        let att = Attitude::of(&meas.eta_earth)?;
        let x1 = meas.eta_earth;
        let x2 = att.apply(&meas.nu_body);

        // (9) distributed estimator, or the exact reference of the centralised baseline
        let rates = match (cfg.options.reference, reference) {
            (Reference::Distributed, _) => self.estimator.rates(
                g.delta1,
                g.delta2,
                cfg.leader_weights.iter().copied().zip(leaders),
                cfg.follower_weights.iter().copied().zip(followers),
            ),
            (Reference::Centralised, Some((eta_d, eta_d_dot))) => {
                self.estimator.estimate = Estimate {
                    xhat1: eta_d,
                    xhat2: eta_d_dot,
                };
                EstimatorRates {
                    xhat1_dot: eta_d_dot,
                    xhat2_dot: Vec5::zeros(),
                }
            }
            (Reference::Centralised, None) => return Err(CoreError::MissingReference),
        };
        let est = self.estimator.estimate;

        // (19)–(22) virtual control
        let e1 = x1 - est.xhat1;
        let feedforward = match cfg.options.alpha_feedforward {
            AlphaFeedforward::Raw => rates.xhat1_dot,
            AlphaFeedforward::Xhat2 => est.xhat2,
        };
        let alpha = -g.h1.component_mul(&e1) + feedforward;

        // (24) tracking differentiator (initialised on α(0)), or a backward difference
        self.differentiator.initialise(&alpha);
        let alpha_t = match cfg.options.alpha_derivative {
            AlphaDerivative::TrackingDifferentiator => self.differentiator.alpha_t,
            AlphaDerivative::BackwardDifference => match self.alpha_prev {
                Some(prev) => (alpha - prev) / dt,
                None => Vec5::zeros(),
            },
        };
        if cfg.options.alpha_derivative == AlphaDerivative::BackwardDifference {
            self.alpha_prev = Some(alpha);
        }
        let e2 = match cfg.options.e2_reference {
            E2Reference::Alpha => x2 - alpha,
            E2Reference::AlphaD => x2 - self.differentiator.alpha_d,
        };

        // (34) control law and saturation
        let omega3 = match cfg.options.observer {
            ObserverVariant::SuperTwisting => self.observer.omega3,
            ObserverVariant::Off => Vec5::zeros(),
        };
        let gamma = match cfg.options.auxiliary {
            AuxiliaryVariant::Paper | AuxiliaryVariant::Bounded => self.auxiliary.gamma,
            AuxiliaryVariant::Off => Vec5::zeros(),
        };
        let bracket = control_law_earth(&g.h2, &g.h3, &e1, &e2, &omega3, &alpha_t, &gamma);
        let tau_cmd = cfg.nominal.b_inverse_apply(&att, &bracket);
        ensure_finite("tau_cmd", &tau_cmd)?;
        let tau_applied = saturate(&tau_cmd, &g.tau_max);
        let delta_tau = tau_applied - tau_cmd;
        let inv_mass = &self.inv_mass;
        let b_tau = att.apply(&tau_applied.component_mul(inv_mass));

        // advance every block from this step's values
        self.estimator.advance(&rates, dt);
        self.differentiator.advance(g.eps_d, &alpha, dt);
        if cfg.options.observer == ObserverVariant::SuperTwisting {
            self.observer
                .advance(g.beta1, g.beta2, &g.c, &self.sqrt_c, &x2, &b_tau, dt);
        }
        // (35) auxiliary system
        let e2_b_dtau = || e2.dot(&att.apply(&delta_tau.component_mul(inv_mass)));
        match cfg.options.auxiliary {
            AuxiliaryVariant::Paper => {
                let gamma_dot = self.auxiliary.rate_paper(&g.h4, g.b, &delta_tau, e2_b_dtau);
                self.auxiliary.advance(&gamma_dot, dt);
            }
            AuxiliaryVariant::Bounded => {
                self.auxiliary
                    .step_bounded(&g.h4, g.b, &delta_tau, e2_b_dtau, dt);
            }
            AuxiliaryVariant::Off => {}
        }
        ensure_finite("gamma", &self.auxiliary.gamma)?;

        // field by field: a struct literal is built on the stack and then copied
        out.tau_cmd = tau_cmd;
        out.tau_applied = tau_applied;
        out.saturated = saturated_channels(&tau_cmd, &g.tau_max);
        out.estimate = est;
        out.qhat = omega3;
        out.gamma = gamma;
        out.e1 = e1;
        out.e2 = e2;
        out.attitude = att;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::Preset;

    fn config(leaders: usize, followers: usize) -> ControllerConfig {
        ControllerConfig {
            gains: Gains::paper(),
            options: ControllerOptions::default(),
            nominal: Preset::PaperFit.params(),
            leader_weights: vec![1.0; leaders],
            follower_weights: vec![1.0; followers],
        }
    }

    #[test]
    fn wrong_inbox_is_an_error() {
        let mut c = Controller::new(config(2, 1));
        let err = c
            .step(
                &Measurement::default(),
                &[LeaderState::default()],
                &[Estimate::default()],
                1e-3,
            )
            .unwrap_err();
        assert_eq!(
            err,
            CoreError::InboxMismatch {
                kind: "leader",
                got: 1,
                expected: 2
            }
        );
    }

    #[test]
    fn nan_measurement_is_an_error() {
        let mut c = Controller::new(config(1, 0));
        let meas = Measurement {
            eta_earth: Vec5::new(f64::NAN, 0.0, 0.0, 0.0, 0.0),
            ..Default::default()
        };
        assert!(matches!(
            c.step(&meas, &[LeaderState::default()], &[], 1e-3),
            Err(CoreError::NonFinite {
                quantity: "eta_earth",
                ..
            })
        ));
    }

    #[test]
    fn applied_input_respects_the_bounds_under_a_huge_error() {
        let mut c = Controller::new(config(1, 0));
        let meas = Measurement {
            eta_earth: Vec5::new(1e4, -1e4, 5e3, 0.2, 3.0),
            nu_body: Vec5::new(5.0, -3.0, 2.0, 0.1, 0.2),
        };
        for _ in 0..100 {
            let out = c.step(&meas, &[LeaderState::default()], &[], 1e-3).unwrap();
            for i in 0..5 {
                assert!(out.tau_applied[i].abs() <= 300.0);
            }
            assert!(out.saturated.iter().any(|&s| s));
        }
    }

    #[test]
    fn single_follower_on_a_static_leader_converges() {
        // One follower, one fixed leader at φ = [3, −2, 4, 0.1, 0.5]: the closed loop must bring
        // η to φ with the plant and the nominal model equal and no disturbance.
        use crate::disturbance::Disturbance;
        use crate::plant::{Integrator, Plant};
        let target = Vec5::new(3.0, -2.0, 4.0, 0.1, 0.5);
        let leader = LeaderState {
            phi: target,
            phi_dot: Vec5::zeros(),
        };
        let mut c = Controller::new(config(1, 0));
        let mut plant = Plant::new(Preset::PaperFit.params(), Vec5::zeros(), Vec5::zeros());
        let dt = 1e-3;
        for n in 0..30_000 {
            let meas = Measurement {
                eta_earth: plant.eta_earth,
                nu_body: plant.nu_body,
            };
            let out = c.step(&meas, &[leader], &[], dt).unwrap();
            plant
                .step(
                    &out.tau_applied,
                    &Disturbance::None,
                    n as f64 * dt,
                    dt,
                    Integrator::Euler,
                )
                .unwrap();
        }
        let err = (plant.eta_earth - target).norm();
        assert!(err < 0.02, "‖η − φ‖ = {err} after 30 s");
    }
}
