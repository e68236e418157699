//! One follower's controller: the blocks of the paper's Fig. 2 wired in order, estimator (9) →
//! virtual control (21) → tracking differentiator (24) → disturbance observer (26) → control
//! law (34) → saturation (3) → auxiliary system (35).
//!
//! It sees only what a real AUV sees: its own [`Measurement`], the messages of its in-neighbours
//! (in the order of the in-edge list it was built with) and `dt`. Every block is evaluated from
//! the same step's state and messages, then all are advanced by explicit Euler: exactly the
//! Euler discretisation of the continuous-time closed loop.

use crate::blocks::anti_windup::{AuxiliarySystem, AuxiliarySystemOf};
use crate::blocks::control_law::{ControlLaw, ControlLawOf, LawInputsOf};
use crate::blocks::disturbance_observer::{DisturbanceObserver, DisturbanceObserverOf};
use crate::blocks::estimator::{
    Estimate, EstimateOf, Estimator, EstimatorOf, EstimatorRates, EstimatorRatesOf,
};
use crate::blocks::tracking_differentiator::{
    Differentiator, DifferentiatorOf, DifferentiatorStateOf,
};
use crate::blocks::virtual_control::{VirtualCommandOf, VirtualControl, VirtualControlOf};
use crate::error::ensure_finite_lanes;
use crate::kinematics::{Attitude, AttitudeOf};
use crate::lane::{Lane, LaneFault, OnFault, StopAtFault, Vec5Of};
use crate::leader::LeaderState;
use crate::params::{ControllerParams, EstimatorStart, Reference};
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

/// Everything the controller computed in one step (the command plus diagnostics), for one
/// follower ([`StepOutput`]) or the followers of a lane set.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepOutputOf<T: Lane> {
    /// τ_s of (34), before saturation (body frame).
    pub tau_cmd: Vec5Of<T>,
    /// τ = sat(τ_s), the input to apply.
    pub tau_applied: Vec5Of<T>,
    /// Which channels saturated this step.
    pub saturated: [T::Mask; 5],
    /// The estimate x̂1, x̂2 used this step (what was broadcast).
    pub estimate: EstimateOf<T>,
    /// ω3: the estimate of the composite disturbance Q used this step.
    pub qhat: Vec5Of<T>,
    /// γ of (35) used this step.
    pub gamma: Vec5Of<T>,
    /// e1 = x1 − x̂1.
    pub e1: Vec5Of<T>,
    /// e2 = x2 − α (or − α_d).
    pub e2: Vec5Of<T>,
    /// α of (21) this step.
    pub alpha: Vec5Of<T>,
    /// J(η) of this step's measurement (a simulator hands it to the plant,
    /// [`crate::plant::Plant::step_with_attitude`]).
    pub attitude: AttitudeOf<T>,
}

/// Everything one follower's controller computed in one step.
pub type StepOutput = StepOutputOf<f64>;

/// The blocks of Fig. 2 with their gains and states, for one follower ([`ControlBlocks`]) or
/// for the followers of a lane set: what a step evaluates and advances once the estimator's
/// rates are known ([`Self::step_from_rates`]). A lane set's blocks share their variant
/// options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlBlocksOf<T: Lane> {
    /// The estimator (9), whose rates a step is given.
    pub estimator: EstimatorOf<T>,
    virtual_control: VirtualControlOf<T>,
    differentiator: DifferentiatorOf<T>,
    observer: DisturbanceObserverOf<T>,
    control_law: ControlLawOf<T>,
    auxiliary: AuxiliarySystemOf<T>,
    /// diag(M_nominal): B⁻¹ y = M J⁻¹ y.
    nominal_mass: Vec5Of<T>,
    /// 1 / diag(M_nominal), cached: B x = J (x ∘ inv_mass).
    inv_mass: Vec5Of<T>,
}

/// One follower's blocks.
pub type ControlBlocks = ControlBlocksOf<f64>;

/// What a [`ControlBlocksOf`] changes as it steps: the estimate x̂ of (9), the
/// differentiator's state (24), the observer's ω1, ω3 (26) and the auxiliary system's γ (35).
/// The gains, options and nominal model are the rest, the same at every step: a lane set
/// keeps its state apart from the blocks it shares with the sets of the same gains
/// ([`ControlBlocksOf::step_from_rates_at`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControlStateOf<T: Lane> {
    /// x̂1, x̂2 of (9): what the followers broadcast.
    pub estimate: EstimateOf<T>,
    differentiator: DifferentiatorStateOf<T>,
    omega1: Vec5Of<T>,
    omega3: Vec5Of<T>,
    gamma: Vec5Of<T>,
}

impl<T: Lane> ControlStateOf<T> {
    /// The check that follows [`ControlBlocksOf::step_from_rates_at`]: the auxiliary system's
    /// new γ is finite.
    #[inline]
    pub fn check_gamma(&self) -> Result<(), LaneFault> {
        ensure_finite_lanes("gamma", &self.gamma)
    }
}

impl<T: Lane> ControlBlocksOf<T> {
    /// What the blocks change as they step.
    #[inline]
    pub fn state(&self) -> ControlStateOf<T> {
        ControlStateOf {
            estimate: self.estimator.estimate,
            differentiator: self.differentiator.state(),
            omega1: self.observer.omega1,
            omega3: self.observer.omega3,
            gamma: self.auxiliary.gamma,
        }
    }

    /// Puts `state` (of [`Self::state`]) in.
    #[inline]
    pub fn set_state(&mut self, state: &ControlStateOf<T>) {
        self.estimator.estimate = state.estimate;
        self.differentiator.set_state(&state.differentiator);
        self.observer.omega1 = state.omega1;
        self.observer.omega3 = state.omega3;
        self.auxiliary.gamma = state.gamma;
    }

    /// One step of (19)–(35) and (3) from the pose x1 = η, the velocity x2 = η̇, J(η) and the
    /// estimator's rates at the current estimate: writes `out` and advances every block by
    /// explicit Euler. A non-finite τ_s goes to `on_fault`; ended there ([`StopAtFault`]), it
    /// leaves `out` and every block as they were. The new γ is checked after, by
    /// [`Self::check_gamma`].
    #[inline]
    pub fn step_from_rates(
        &mut self,
        x: (&Vec5Of<T>, &Vec5Of<T>),
        att: &AttitudeOf<T>,
        rates: &EstimatorRatesOf<T>,
        dt: T,
        out: &mut StepOutputOf<T>,
        on_fault: &mut impl OnFault,
    ) -> Result<(), LaneFault> {
        let mut state = self.state();
        let stepped = self.step_from_rates_at(&mut state, x, att, rates, dt, out, on_fault);
        self.set_state(&state);
        stepped
    }

    /// The check that follows [`Self::step_from_rates`]: the auxiliary system's new γ is
    /// finite (the blocks have advanced and `out` holds the step's outputs either way).
    #[inline]
    pub fn check_gamma(&self) -> Result<(), LaneFault> {
        ensure_finite_lanes("gamma", &self.auxiliary.gamma)
    }

    /// [`Self::step_from_rates`] of `state`: these blocks' gains and options, that state (a
    /// lane set's, whose blocks are shared with the sets of the same gains; the blocks' own
    /// state is not read). The new γ is checked after, by [`ControlStateOf::check_gamma`].
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn step_from_rates_at(
        &self,
        state: &mut ControlStateOf<T>,
        (x1, x2): (&Vec5Of<T>, &Vec5Of<T>),
        att: &AttitudeOf<T>,
        rates: &EstimatorRatesOf<T>,
        dt: T,
        out: &mut StepOutputOf<T>,
        on_fault: &mut impl OnFault,
    ) -> Result<(), LaneFault> {
        let est = state.estimate;
        // (19)–(22) virtual control, (24) its derivative
        let VirtualCommandOf { e1, alpha, e1_law } = self.virtual_control.command(x1, &est, rates);
        let alpha_rates = (self.differentiator).rates_at(&mut state.differentiator, &alpha, dt);
        let e2 = self
            .virtual_control
            .velocity_error(x2, &alpha, &alpha_rates.alpha_d);
        // (34) control law with (26)'s ω3 and (35)'s γ, and (3) saturation
        let omega3 = self.observer.output_at(&state.omega3);
        let gamma = self.auxiliary.output_at(&state.gamma);
        let law = LawInputsOf {
            e1: e1_law,
            e2,
            omega3,
            alpha_dot: alpha_rates.alpha_dot,
            gamma,
        };
        let tau_cmd = self
            .control_law
            .command_body_with_mass(&self.nominal_mass, att, &law);
        on_fault.check(ensure_finite_lanes("tau_cmd", &tau_cmd))?;
        let tau_applied = self.control_law.saturate(&tau_cmd);
        let delta_tau = tau_applied - tau_cmd;
        let inv_mass = &self.inv_mass;
        let b_tau = att.apply(&tau_applied.component_mul(inv_mass));

        // advance every block from this step's values
        state.estimate.advance(rates, dt);
        (self.differentiator).advance_at(&mut state.differentiator, &alpha, dt);
        let omega = (&mut state.omega1, &mut state.omega3);
        self.observer.advance_at(omega.0, omega.1, x2, &b_tau, dt);
        let e2_b_dtau = || e2.dot(&att.apply(&delta_tau.component_mul(inv_mass)));
        (self.auxiliary).advance_at(&mut state.gamma, &delta_tau, e2_b_dtau, dt);

        // field by field: a struct literal is built on the stack and then copied
        out.tau_cmd = tau_cmd;
        out.tau_applied = tau_applied;
        out.saturated = self.control_law.saturated_channels(&tau_cmd);
        out.estimate = est;
        out.qhat = omega3;
        out.gamma = gamma;
        out.e1 = e1;
        out.e2 = e2;
        out.alpha = alpha;
        out.attitude = *att;
        Ok(())
    }
}

/// Four followers' blocks in lanes, lane i from `blocks[i]` (gains, nominal models and states;
/// their variant options must be the same, as lane 0's say).
pub fn blocks_in_lanes(blocks: [&ControlBlocks; 4]) -> ControlBlocksOf<crate::lane::F64x4> {
    use crate::blocks::anti_windup::auxiliary_systems_in_lanes;
    use crate::blocks::control_law::control_laws_in_lanes;
    use crate::blocks::disturbance_observer::observers_in_lanes;
    use crate::blocks::estimator::estimators_in_lanes;
    use crate::blocks::tracking_differentiator::differentiators_in_lanes;
    use crate::blocks::virtual_control::virtual_controls_in_lanes;
    use crate::lane::gather5;
    ControlBlocksOf {
        estimator: estimators_in_lanes(blocks.map(|b| &b.estimator)),
        virtual_control: virtual_controls_in_lanes(blocks.map(|b| &b.virtual_control)),
        differentiator: differentiators_in_lanes(blocks.map(|b| &b.differentiator)),
        observer: observers_in_lanes(blocks.map(|b| &b.observer)),
        control_law: control_laws_in_lanes(blocks.map(|b| &b.control_law)),
        auxiliary: auxiliary_systems_in_lanes(blocks.map(|b| &b.auxiliary)),
        nominal_mass: gather5(blocks.map(|b| &b.nominal_mass)),
        inv_mass: gather5(blocks.map(|b| &b.inv_mass)),
    }
}

/// The constant configuration of one follower's controller.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerConfig {
    /// Gains (Table 3) and variant options.
    pub params: ControllerParams,
    /// The *nominal* model the controller believes in (for B = J M⁻¹).
    pub nominal: VehicleParams,
    /// Weights a_kj of the in-neighbour leaders, in inbox order.
    pub leader_weights: Vec<f64>,
    /// Weights a_ki of the in-neighbour followers, in inbox order.
    pub follower_weights: Vec<f64>,
}

/// The controller of follower k: the blocks with their gains and states, and who it hears.
#[derive(Debug, Clone)]
pub struct Controller {
    blocks: ControlBlocks,
    reference: Reference,
    /// The estimator is still to be started at the follower's own state
    /// ([`EstimatorStart::OwnState`], before its first broadcast or at its first step).
    start_at_own_state: bool,
    leader_weights: Vec<f64>,
    follower_weights: Vec<f64>,
}

impl Controller {
    /// A controller with the paper's initial conditions: x̂1 = x̂2 = 0 (or, with
    /// [`EstimatorStart::OwnState`], the follower's own η and η̇: [`Self::start_from`]),
    /// ω1 = ω3 = 0, γ = 0; the differentiator starts on α(0) at the first step.
    pub fn new(config: ControllerConfig) -> Self {
        let p = &config.params;
        Controller {
            blocks: ControlBlocks {
                estimator: Estimator::new(p.delta1, p.delta2).with_step(p.estimator_step),
                virtual_control: VirtualControl::new(p.h1, p.alpha_feedforward, p.e2_reference)
                    .with_form(p.virtual_control, p.alpha_bound),
                differentiator: Differentiator::new(p.eps_d, p.alpha_derivative),
                observer: DisturbanceObserver::new(p.beta1, p.beta2, p.c, p.observer),
                control_law: ControlLaw::new(p.h2, p.h3, p.tau_max),
                auxiliary: AuxiliarySystem::new(p.h4, p.b, p.auxiliary),
                nominal_mass: config.nominal.mass,
                inv_mass: config.nominal.inverse_mass(),
            },
            reference: p.reference,
            start_at_own_state: p.estimator_start == EstimatorStart::OwnState,
            leader_weights: config.leader_weights,
            follower_weights: config.follower_weights,
        }
    }

    /// The message this follower broadcasts at the start of a step.
    pub fn estimate(&self) -> Estimate {
        self.blocks.estimator.estimate
    }

    /// Replaces the estimator's state (x̂1, x̂2): a follower that joins a running fleet starts
    /// from its neighbours' messages instead of the paper's x̂(0) = 0, which only suits t = 0.
    /// It takes the place of [`EstimatorStart::OwnState`]'s start.
    pub fn warm_start(&mut self, estimate: Estimate) {
        self.blocks.estimator.estimate = estimate;
        self.start_at_own_state = false;
    }

    /// With [`EstimatorStart::OwnState`], starts the estimator at the follower's own state in
    /// `meas`: x̂1 = η, x̂2 = η̇ = J(η)ν, so that its first broadcast is where it is. Call it
    /// before the first broadcast; without the call the first step does it (after a first
    /// broadcast of x̂ = 0). Nothing happens with [`EstimatorStart::Zero`], after a
    /// [`Self::warm_start`] or once done.
    pub fn start_from(&mut self, meas: &Measurement) -> Result<(), CoreError> {
        if self.start_at_own_state {
            let (_, x2) = earth_velocity(meas)?;
            self.start_at_own_state_with(&meas.eta_earth, &x2);
        }
        Ok(())
    }

    #[inline]
    fn start_at_own_state_with(&mut self, x1_earth: &Vec5, x2_earth: &Vec5) {
        self.blocks.estimator.estimate = Estimate {
            xhat1: *x1_earth,
            xhat2: *x2_earth,
        };
        self.start_at_own_state = false;
    }

    /// Its blocks (gains and states), as a lane set gathers them ([`blocks_in_lanes`]).
    pub fn blocks(&self) -> &ControlBlocks {
        &self.blocks
    }

    /// What a lane set cannot step for it: the centralised reference, or an own-state start
    /// not made yet ([`Self::start_from`] failed or was not called). Its steps are then made
    /// one follower at a time, by [`Self::step_into`].
    pub fn needs_its_own_step(&self) -> bool {
        self.reference == Reference::Centralised || self.start_at_own_state
    }

    /// The weights a_kj of its in-neighbour leaders and a_ki of its in-neighbour followers, in
    /// inbox order.
    pub fn in_weights(&self) -> (&[f64], &[f64]) {
        (&self.leader_weights, &self.follower_weights)
    }

    /// Read access to the observer (ω1, ω3).
    pub fn observer(&self) -> &DisturbanceObserver {
        &self.blocks.observer
    }

    /// Read access to γ.
    pub fn gamma(&self) -> Vec5 {
        self.blocks.auxiliary.gamma
    }

    /// One control step: computes τ from this step's measurement and messages, then advances
    /// every block by `dt`. `leaders[j]` and `followers[i]` are the messages of the in-neighbours
    /// in the order of `config.leader_weights` / `config.follower_weights`.
    ///
    /// ```
    /// use shoal_core::controller::{Controller, ControllerConfig, Measurement};
    /// use shoal_core::leader::LeaderState;
    /// use shoal_core::params::ControllerParams;
    /// use shoal_core::vehicle::Preset;
    /// use shoal_core::Vec5;
    ///
    /// // a follower hearing one leader (weight 1) and no other follower
    /// let mut ctl = Controller::new(ControllerConfig {
    ///     params: ControllerParams::paper(),
    ///     nominal: Preset::PaperFit.params(),
    ///     leader_weights: vec![1.0],
    ///     follower_weights: vec![],
    /// });
    /// let leader = LeaderState { phi: Vec5::new(10.0, 0.0, 0.0, 0.0, 0.0), phi_dot: Vec5::zeros() };
    /// let out = ctl.step(&Measurement::default(), &[leader], &[], 1e-3)?;
    /// // saturated at the start: 10 m away, every channel within ±τ_max = 300
    /// assert!(out.tau_applied.iter().all(|t| t.abs() <= 300.0));
    /// # Ok::<(), shoal_core::CoreError>(())
    /// ```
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
        if leaders.len() != self.leader_weights.len() {
            return Err(CoreError::InboxMismatch {
                kind: "leader",
                got: leaders.len(),
                expected: self.leader_weights.len(),
            });
        }
        if followers.len() != self.follower_weights.len() {
            return Err(CoreError::InboxMismatch {
                kind: "follower",
                got: followers.len(),
                expected: self.follower_weights.len(),
            });
        }
        // (9) distributed estimator, or the exact reference of the centralised baseline
        self.step_on(meas, dt, out, |c| match (c.reference, reference) {
            (Reference::Distributed, _) => Ok(c.blocks.estimator.rates(
                c.leader_weights.iter().copied().zip(leaders),
                c.follower_weights.iter().copied().zip(followers),
                dt,
            )),
            (Reference::Centralised, Some((eta_d, eta_d_dot))) => {
                c.blocks.estimator.estimate = Estimate {
                    xhat1: eta_d,
                    xhat2: eta_d_dot,
                };
                Ok(EstimatorRates {
                    xhat1_dot: eta_d_dot,
                    xhat2_dot: Vec5::zeros(),
                })
            }
            (Reference::Centralised, None) => Err(CoreError::MissingReference),
        })
    }

    /// The step of [`Self::step_into`] and [`Self::step_with_estimator_rates`]: the
    /// measurement checked, an own-state start not made yet made, then the blocks on the
    /// estimator's rates that `rates` gives (at the estimate as it then is).
    #[inline]
    fn step_on(
        &mut self,
        meas: &Measurement,
        dt: f64,
        out: &mut StepOutput,
        rates: impl FnOnce(&mut Self) -> Result<EstimatorRates, CoreError>,
    ) -> Result<(), CoreError> {
        let (att, x2) = earth_velocity(meas)?;
        let x1 = meas.eta_earth;
        if self.start_at_own_state {
            self.start_at_own_state_with(&x1, &x2);
        }
        let rates = rates(self)?;
        self.blocks
            .step_from_rates((&x1, &x2), &att, &rates, dt, out, &mut StopAtFault)
            .and_then(|()| self.blocks.check_gamma())
            .map_err(|f| f.error)
    }

    /// [`Self::step_into`] with the estimator's rates (9) given instead of the messages they
    /// are computed from: a simulator that steps every follower's estimator on its own (the
    /// estimators hear only one another and the leaders, never a vehicle) computes them
    /// elsewhere, with [`Estimator::rates`] at this controller's estimate, and the step is
    /// then the same bit for bit. The distributed reference only: the centralised variant
    /// returns [`CoreError::MissingReference`]. An own-state start not made yet is made first,
    /// as by `step_into`; the rates must be those at the started estimate. On an error `out`
    /// is left as it was.
    #[inline]
    pub fn step_with_estimator_rates(
        &mut self,
        meas: &Measurement,
        rates: &EstimatorRates,
        dt: f64,
        out: &mut StepOutput,
    ) -> Result<(), CoreError> {
        if self.reference == Reference::Centralised {
            return Err(CoreError::MissingReference);
        }
        self.step_on(meas, dt, out, |_| Ok(*rates))
    }
}

/// A measurement checked (finite, away from θ = ±90°), with its J(η) and x2 = η̇ = J(η)ν.
#[inline]
fn earth_velocity(meas: &Measurement) -> Result<(Attitude, Vec5), CoreError> {
    earth_velocity_in_lanes(&meas.eta_earth, &meas.nu_body, &mut StopAtFault).map_err(|f| f.error)
}

/// The measurements (η, ν) of each lane checked as one follower's controller checks its own
/// (η finite, then ν finite, then θ away from ±90°: the first failing lane is named), with
/// J(η) and x2 = η̇ = J(η)ν: what a lane set's step computes before
/// [`ControlBlocksOf::step_from_rates`]. A failed check goes to `on_fault`.
#[inline(always)]
pub fn earth_velocity_in_lanes<T: Lane>(
    eta_earth: &Vec5Of<T>,
    nu_body: &Vec5Of<T>,
    on_fault: &mut impl OnFault,
) -> Result<(AttitudeOf<T>, Vec5Of<T>), LaneFault> {
    on_fault.check(ensure_finite_lanes("eta_earth", eta_earth))?;
    on_fault.check(ensure_finite_lanes("nu_body", nu_body))?;
    let att = AttitudeOf::of_lanes_with(eta_earth, on_fault)?;
    let x2 = att.apply(nu_body);
    Ok((att, x2))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::Preset;

    /// Four followers' controllers of different gains, nominal models and in-degrees, in both
    /// virtual-control forms and both auxiliary forms, each fed its own measurement and its
    /// neighbours' messages for 2 000 steps: their blocks stepped in lanes (the estimator's sums
    /// over padded in-neighbour slots, J(η) in lanes) give each follower's own output and
    /// state, bit for bit.
    #[test]
    fn controllers_in_lanes_are_each_followers_own_bit_for_bit() {
        use crate::blocks::estimator::InNeighbourSlots;
        use crate::lane::{assert_lane_is, gather5, F64x4, LaneMask};
        use crate::params::{AuxiliaryVariant, VirtualControlForm};
        let g = |v: [&Vec5; 4]| gather5(v);
        for (form, aux) in [
            (VirtualControlForm::Linear, AuxiliaryVariant::Paper),
            (VirtualControlForm::Bounded, AuxiliaryVariant::Bounded),
        ] {
            let leader_in: [Vec<f64>; 4] = [vec![1.0], vec![2.0, 0.5], vec![1.0], vec![]];
            let follower_in: [Vec<(usize, f64)>; 4] = [
                vec![],
                vec![(0, 1.0)],
                vec![(0, 0.5), (1, 2.0)],
                vec![(2, 1.0)],
            ];
            let mut alone: Vec<Controller> = (0..4)
                .map(|i| {
                    let mut params = ControllerParams::paper();
                    params.virtual_control = form;
                    params.auxiliary = aux;
                    params.h2 = Vec5::repeat(1.7 + 0.2 * i as f64);
                    params.tau_max = Vec5::repeat(100.0 + 80.0 * i as f64);
                    Controller::new(ControllerConfig {
                        params,
                        nominal: [Preset::PaperFit, Preset::DoPan][i % 2].params(),
                        leader_weights: leader_in[i].clone(),
                        follower_weights: follower_in[i].iter().map(|e| e.1).collect(),
                    })
                })
                .collect();
            let mut lanes = blocks_in_lanes(std::array::from_fn(|i| alone[i].blocks()));
            let leader_lists: [Vec<(usize, f64)>; 4] =
                std::array::from_fn(|i| leader_in[i].iter().copied().enumerate().collect());
            let leader_slots = InNeighbourSlots::new(leader_lists.each_ref().map(|l| &l[..]));
            let follower_slots = InNeighbourSlots::new(follower_in.each_ref().map(|l| &l[..]));
            let mut out4 = StepOutputOf::<F64x4>::default();
            let dt = 1e-3;
            for n in 0..2000 {
                let t = n as f64 * dt;
                let leaders: Vec<LeaderState> = (0..2)
                    .map(|j| LeaderState {
                        phi: Vec5::from_fn(|r, _| (3 * j + r) as f64 + (t + j as f64).sin()),
                        phi_dot: Vec5::from_fn(|_, _| (t + j as f64).cos()),
                    })
                    .collect();
                let meas: Vec<Measurement> = (0..4)
                    .map(|i| Measurement {
                        eta_earth: Vec5::from_fn(|r, _| {
                            0.3 * ((1 + i + r) as f64 * t).sin()
                                + if r < 3 { i as f64 } else { 0.0 }
                        }),
                        nu_body: Vec5::from_fn(|r, _| 0.2 * ((2 + i * r) as f64 * t).cos()),
                    })
                    .collect();
                let own: Vec<Estimate> = alone.iter().map(|c| c.estimate()).collect();
                // in lanes: the measurement, the in-neighbour slots, the estimator's rates
                let eta4 = g(std::array::from_fn(|i| &meas[i].eta_earth));
                let nu4 = g(std::array::from_fn(|i| &meas[i].nu_body));
                let (att4, x2_4) = earth_velocity_in_lanes(&eta4, &nu4, &mut StopAtFault).unwrap();
                let rates4 = lanes.estimator.rates_where(
                    leader_slots.leaders(&leaders),
                    follower_slots.followers(&own),
                    F64x4::splat(dt),
                );
                lanes
                    .step_from_rates(
                        (&eta4, &x2_4),
                        &att4,
                        &rates4,
                        F64x4::splat(dt),
                        &mut out4,
                        &mut StopAtFault,
                    )
                    .unwrap();
                for (i, c) in alone.iter_mut().enumerate() {
                    let ls: Vec<LeaderState> =
                        (0..leader_in[i].len()).map(|j| leaders[j]).collect();
                    let fs: Vec<Estimate> = follower_in[i].iter().map(|e| own[e.0]).collect();
                    let out = c.step(&meas[i], &ls, &fs, dt).unwrap();
                    let what = format!("{form:?} step {n}");
                    assert_lane_is(&out4.tau_cmd, i, &out.tau_cmd, &what);
                    assert_lane_is(&out4.tau_applied, i, &out.tau_applied, &what);
                    assert_lane_is(&out4.e1, i, &out.e1, &what);
                    assert_lane_is(&out4.e2, i, &out.e2, &what);
                    assert_lane_is(&out4.alpha, i, &out.alpha, &what);
                    assert_lane_is(&out4.qhat, i, &out.qhat, &what);
                    assert_lane_is(&out4.gamma, i, &out.gamma, &what);
                    assert_lane_is(
                        &lanes.estimator.estimate.xhat1,
                        i,
                        &c.estimate().xhat1,
                        &what,
                    );
                    assert_lane_is(
                        &lanes.estimator.estimate.xhat2,
                        i,
                        &c.estimate().xhat2,
                        &what,
                    );
                    assert_eq!(
                        out.saturated,
                        std::array::from_fn(|ch| out4.saturated[ch].lane(i))
                    );
                }
            }
            assert!(
                alone.iter().any(|c| c.gamma() != Vec5::zeros()) || aux == AuxiliaryVariant::Paper
            );
        }
    }

    fn config(leaders: usize, followers: usize) -> ControllerConfig {
        ControllerConfig {
            params: ControllerParams::paper(),
            nominal: Preset::PaperFit.params(),
            leader_weights: vec![1.0; leaders],
            follower_weights: vec![1.0; followers],
        }
    }

    fn own_state_config() -> ControllerConfig {
        let mut c = config(1, 0);
        c.params.estimator_start = EstimatorStart::OwnState;
        c
    }

    /// With `own_state` the estimate starts at the follower's pose and earth-frame velocity,
    /// once; `zero` and a warm start keep theirs.
    #[test]
    fn the_own_state_start_puts_the_estimate_where_the_follower_is() {
        let meas = Measurement {
            eta_earth: Vec5::new(3.0, -2.0, 10.0, 0.3, 1.2),
            nu_body: Vec5::new(1.0, 0.1, -0.2, 0.05, 0.02),
        };
        let x2_earth = Attitude::of(&meas.eta_earth).unwrap().apply(&meas.nu_body);
        assert_ne!(x2_earth, meas.nu_body, "a pitched and turned vehicle");
        let mut c = Controller::new(own_state_config());
        assert_eq!(c.estimate(), Estimate::default());
        c.start_from(&meas).unwrap();
        let started = Estimate {
            xhat1: meas.eta_earth,
            xhat2: x2_earth,
        };
        assert_eq!(c.estimate(), started);
        // once: a second call and a step do not start it again
        c.start_from(&Measurement::default()).unwrap();
        assert_eq!(c.estimate(), started);

        let mut zero = Controller::new(config(1, 0));
        zero.start_from(&meas).unwrap();
        assert_eq!(zero.estimate(), Estimate::default());

        let mut warm = Controller::new(own_state_config());
        let given = Estimate {
            xhat1: Vec5::repeat(7.0),
            xhat2: Vec5::zeros(),
        };
        warm.warm_start(given);
        warm.start_from(&meas).unwrap();
        assert_eq!(warm.estimate(), given);

        // a singular start pitch is an error, and leaves the start to do
        let mut singular = Controller::new(own_state_config());
        let upright = Measurement {
            eta_earth: Vec5::new(0.0, 0.0, 0.0, std::f64::consts::FRAC_PI_2, 0.0),
            ..meas
        };
        assert!(singular.start_from(&upright).is_err());
        singular.start_from(&meas).unwrap();
        assert_eq!(singular.estimate(), started);
    }

    /// A step on the estimator's rates computed elsewhere, from the same messages at the
    /// controller's estimate, is the step on the messages bit for bit, over 3 000 steps of a
    /// follower chasing a moving leader next to another follower; the centralised variant,
    /// which has no estimator to give rates to, refuses it.
    #[test]
    fn a_step_on_given_estimator_rates_is_the_step_on_the_messages() {
        let mut on_messages = Controller::new(config(1, 1));
        let mut on_rates = on_messages.clone();
        let mut meas = Measurement {
            eta_earth: Vec5::new(3.0, -2.0, 10.0, 0.1, 0.4),
            nu_body: Vec5::new(0.5, 0.25, -0.1, 0.0, 0.02),
        };
        let dt = 1e-3;
        for n in 0..3000 {
            let t = n as f64 * dt;
            let leader = LeaderState {
                phi: Vec5::new(t, (t / 3.0).sin(), 2.0, 0.0, 0.3),
                phi_dot: Vec5::new(1.0, (t / 3.0).cos() / 3.0, 0.0, 0.0, 0.0),
            };
            let neighbour = Estimate {
                xhat1: Vec5::new(1.0 + t, 0.5, 2.5, 0.0, 0.2),
                xhat2: Vec5::new(0.9, 0.0, 0.1, 0.0, 0.0),
            };
            let mut a = StepOutput::default();
            on_messages
                .step_into(
                    &meas,
                    [&leader].into_iter(),
                    [&neighbour].into_iter(),
                    None,
                    dt,
                    &mut a,
                )
                .unwrap();
            let rates = on_rates.blocks().estimator.rates(
                [(1.0, &leader)].into_iter(),
                [(1.0, &neighbour)].into_iter(),
                dt,
            );
            let mut b = StepOutput::default();
            on_rates
                .step_with_estimator_rates(&meas, &rates, dt, &mut b)
                .unwrap();
            let bits = |o: &StepOutput| {
                [
                    o.tau_applied,
                    o.tau_cmd,
                    o.qhat,
                    o.gamma,
                    o.estimate.xhat1,
                    o.alpha,
                ]
                .map(|v| v.map(f64::to_bits))
            };
            assert_eq!(bits(&a), bits(&b), "step {n}");
            // a vehicle of unit mass and no drag, enough to move the measurement along
            meas.nu_body += a.tau_applied * (dt / 100.0);
            meas.eta_earth += meas.nu_body * dt;
        }
        assert_eq!(on_messages.estimate(), on_rates.estimate());
        let mut centralised = config(1, 0);
        centralised.params.reference = Reference::Centralised;
        let mut c = Controller::new(centralised);
        let rates = EstimatorRates::default();
        let mut out = StepOutput::default();
        let refused = c.step_with_estimator_rates(&meas, &rates, dt, &mut out);
        assert_eq!(refused, Err(CoreError::MissingReference));
    }

    /// Without `start_from`, the first step starts the estimate at the follower's state: with
    /// its one leader exactly there (every difference of (9) zero), the step integrates
    /// x̂̇1 = x̂2 from it.
    #[test]
    fn an_own_state_start_not_made_is_made_by_the_first_step() {
        let meas = Measurement {
            eta_earth: Vec5::new(3.0, -2.0, 10.0, 0.0, 0.0),
            nu_body: Vec5::new(0.5, 0.25, -1.0, 0.0, 0.0),
        };
        let leader = LeaderState {
            phi: meas.eta_earth,
            phi_dot: meas.nu_body,
        };
        let mut c = Controller::new(own_state_config());
        let out = c.step(&meas, &[leader], &[], 0.5).unwrap();
        assert_eq!(out.estimate.xhat1, meas.eta_earth);
        assert_eq!(out.e1, Vec5::zeros());
        assert_eq!(
            c.estimate(),
            Estimate {
                xhat1: meas.eta_earth + meas.nu_body * 0.5,
                xhat2: meas.nu_body,
            }
        );
        let mut zero = Controller::new(config(1, 0));
        let out = zero.step(&meas, &[leader], &[], 0.5).unwrap();
        assert_eq!(out.estimate, Estimate::default());
    }

    /// A warm-started estimator starts from the given state: with its one leader exactly where
    /// the estimate says (every difference of (9) zero), a step only integrates x̂̇1 = x̂2.
    #[test]
    fn a_warm_start_replaces_the_estimators_state() {
        let mut c = Controller::new(config(1, 0));
        let est = Estimate {
            xhat1: Vec5::new(3.0, -2.0, 1.0, 0.0, 0.5),
            xhat2: Vec5::new(0.5, 0.25, -1.0, 0.0, 0.0),
        };
        c.warm_start(est);
        assert_eq!(c.estimate(), est);
        let leader = LeaderState {
            phi: est.xhat1,
            phi_dot: est.xhat2,
        };
        c.step(&Measurement::default(), &[leader], &[], 0.5)
            .unwrap();
        assert_eq!(
            c.estimate(),
            Estimate {
                xhat1: est.xhat1 + est.xhat2 * 0.5,
                xhat2: est.xhat2,
            }
        );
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

    /// One step wires the blocks as the equations say, checked from the outside with each
    /// block's own formula: e1 against the broadcast estimate (19), e2 against the repaired
    /// α = −H1 e1 + x̂2 (21, 22), τ = sat(τ_s) (3), the estimator advanced by (9) on the weighted
    /// inbox, the observer (26) fed with x2 = J(η)ν and B·τ of the *applied* τ, and the
    /// auxiliary system (35) with Δτ = τ − τ_s and e2ᵀBΔτ.
    #[test]
    fn one_step_wires_the_blocks_as_the_equations_say() {
        use crate::blocks::control_law::saturate;
        use crate::params::{AlphaFeedforward, AuxiliaryVariant, E2Reference};
        let mut params = ControllerParams::paper();
        params.alpha_feedforward = AlphaFeedforward::Xhat2;
        params.e2_reference = E2Reference::Alpha;
        params.auxiliary = AuxiliaryVariant::Bounded;
        let nominal = Preset::PaperFit.params();
        let mut c = Controller::new(ControllerConfig {
            params: params.clone(),
            nominal,
            leader_weights: vec![1.0, 2.0],
            follower_weights: vec![0.5],
        });
        let leaders = [
            LeaderState {
                phi: Vec5::new(10.0, 4.0, -3.0, 0.0, 0.3),
                phi_dot: Vec5::new(0.6, 0.2, -0.25, 0.0, 0.01),
            },
            LeaderState {
                phi: Vec5::new(-6.0, 1.0, 2.0, 0.0, 0.2),
                phi_dot: Vec5::new(0.6, -0.1, -0.25, 0.0, 0.0),
            },
        ];
        let neighbour = Estimate {
            xhat1: Vec5::new(2.0, 3.0, -1.0, 0.05, 0.25),
            xhat2: Vec5::new(0.5, 0.1, -0.2, 0.0, 0.02),
        };
        c.warm_start(Estimate {
            xhat1: Vec5::new(1.0, 2.5, -0.5, 0.02, 0.2),
            xhat2: Vec5::new(0.4, 0.0, -0.1, 0.0, 0.01),
        });
        let inv_mass = nominal.inverse_mass();
        let dt = 1e-3;
        let mut previous: Option<(StepOutput, Vec5, Attitude)> = None;
        for n in 0..3 {
            // far from its estimate, so that inputs saturate and Δτ ≠ 0
            let meas = Measurement {
                eta_earth: Vec5::new(30.0 + n as f64, -12.0, 8.0, 0.2, 0.7),
                nu_body: Vec5::new(1.0, 0.3, -0.2, 0.05, -0.1),
            };
            let observer_before = *c.observer();
            let out = c.step(&meas, &leaders, &[neighbour], dt).unwrap();
            let att = Attitude::of(&meas.eta_earth).unwrap();
            let x2 = att.apply(&meas.nu_body);
            assert_eq!(out.e1, meas.eta_earth - out.estimate.xhat1);
            let alpha = -params.h1.component_mul(&out.e1) + out.estimate.xhat2;
            assert_eq!(out.e2, x2 - alpha);
            assert_eq!(out.tau_applied, saturate(&out.tau_cmd, &params.tau_max));
            assert!(out.saturated.iter().any(|s| *s), "no channel saturated");
            // (9) from the broadcast estimate on the weighted inbox
            let mut est = Estimator::new(params.delta1, params.delta2);
            est.estimate = out.estimate;
            let rates = est.rates(
                [(1.0, &leaders[0]), (2.0, &leaders[1])].into_iter(),
                [(0.5, &neighbour)].into_iter(),
                dt,
            );
            est.advance(&rates, dt);
            assert_eq!(c.estimate(), est.estimate);
            // (26) on x2 and B τ_applied
            let mut obs = observer_before;
            obs.advance(
                &x2,
                &att.apply(&out.tau_applied.component_mul(&inv_mass)),
                dt,
            );
            assert_eq!(*c.observer(), obs);
            // (35): the γ this step used is last step's γ advanced with last step's Δτ
            if let Some((prev, prev_e2, prev_att)) = previous {
                let dtau = prev.tau_applied - prev.tau_cmd;
                assert!(dtau.norm() > 0.0);
                let mut aux = AuxiliarySystem::new(params.h4, params.b, params.auxiliary);
                aux.gamma = prev.gamma;
                aux.advance(
                    &dtau,
                    || prev_e2.dot(&prev_att.apply(&dtau.component_mul(&inv_mass))),
                    dt,
                );
                assert_eq!(out.gamma, aux.gamma);
                assert!(out.gamma.norm() > 0.0);
            }
            previous = Some((out, out.e2, att));
        }
    }
}
