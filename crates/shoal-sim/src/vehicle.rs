//! One follower vehicle as it runs anywhere: its [`Controller`] on its own measurement and its
//! in-neighbours' messages, and (until hardware replaces it) its simulated plant and the
//! disturbance acting on it. The in-process [`crate::fleet::Fleet`] steps one of these per
//! follower; a networked agent (`shoal agent`, crate shoal-net) steps exactly one. Both call the
//! same [`VehicleSim::step_into`], which is why a lock-step fleet over a network reproduces
//! `shoal run` bit for bit.

use crate::comm::{Inbox, NetworkStep};
use crate::model::Model;
use shoal_core::blocks::estimator::EstimatorRates;
use shoal_core::controller::{Controller, ControllerConfig, Measurement, StepOutput};
use shoal_core::disturbance::DisturbanceModel;
use shoal_core::lane::{Lane, Vec5Of};
use shoal_core::leader::LeaderState;
use shoal_core::plant::{Integrator, Plant};
use shoal_core::topology::Node;
use shoal_core::vehicle::composite_disturbance_from_rates;
use shoal_core::Estimate;
use shoal_core::{CoreError, Vec5};
use std::sync::Arc;

/// One follower: controller, plant, disturbance, and who it listens to.
pub struct VehicleSim {
    name: String,
    controller: Controller,
    plant: PlantSim,
    leader_in: Vec<usize>,
    follower_in: Vec<usize>,
    /// How many leader and follower message slots a step's arrays must hold (1 + the largest
    /// index heard).
    slots_needed: (usize, usize),
    /// The controller's output of the last step of [`Self::control_into`], which returns it
    /// (a simulated step keeps it on the stack).
    output: StepOutput,
    /// The receiving end of its in-edges on a network other than the ideal one.
    inbox: Option<Inbox>,
}

/// A follower's simulated plant: its true vehicle model, the disturbance acting on it, and what
/// the true composite disturbance Q needs (the nominal M⁻¹). [`VehicleSim`] steps one after its
/// controller; `shoal plant` runs one alone, for an agent that drives a vehicle it does not
/// simulate.
pub struct PlantSim {
    plant: Plant,
    /// The nominal model's M⁻¹ (for the true composite disturbance Q).
    nominal_inverse_mass: Vec5,
    disturbance: Arc<dyn DisturbanceModel>,
}

impl PlantSim {
    /// Follower `k`'s plant of a scenario's model, at its initial conditions.
    pub fn new(v: &Model, k: usize) -> Self {
        let spec = &v.followers[k];
        PlantSim {
            plant: Plant::new(spec.truth, spec.eta0, spec.nu0),
            nominal_inverse_mass: spec.nominal.inverse_mass(),
            disturbance: spec.disturbance.clone(),
        }
    }

    /// The measurement at the start of the next step: η, ν.
    pub fn measurement(&self) -> Measurement {
        Measurement {
            eta_earth: self.plant.eta_earth,
            nu_body: self.plant.nu_body,
        }
    }

    /// The disturbance model acting on this vehicle.
    pub fn disturbance(&self) -> &Arc<dyn DisturbanceModel> {
        &self.disturbance
    }

    /// The simulated vehicle: its true model and state.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The nominal model's M⁻¹ (what the true composite disturbance Q is measured against).
    pub fn nominal_inverse_mass(&self) -> &Vec5 {
        &self.nominal_inverse_mass
    }

    /// One step at t under `tau_applied` (eq. (4)–(5) with the disturbance at t and the
    /// step's ν); `attitude` is the controller's of this step's η, if it has it. Returns the
    /// true composite disturbance Q of the step relative to the nominal B (NaN unless
    /// `diagnostics`). `time_part`: see [`VehicleSim::step_into`].
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn step(
        &mut self,
        t: f64,
        dt: f64,
        integrator: Integrator,
        attitude: Option<&shoal_core::kinematics::Attitude>,
        tau_applied: &Vec5,
        time_part: Option<&Vec5>,
        diagnostics: bool,
    ) -> Result<Vec5, CoreError> {
        let nu_body = self.plant.nu_body;
        let tau_d = match time_part {
            Some(tp) => self.disturbance.force_with_time_part(tp, t, &nu_body),
            None => self.disturbance.force(t, &nu_body),
        };
        let rates = self.plant.step_with_attitude(
            attitude,
            tau_applied,
            tau_d,
            self.disturbance.as_ref(),
            t,
            dt,
            integrator,
        )?;
        Ok(if diagnostics {
            composite_disturbance_from_rates(
                &rates.attitude,
                &nu_body,
                &rates.nu_dot,
                &self.nominal_inverse_mass,
                tau_applied,
            )
        } else {
            Vec5::repeat(f64::NAN)
        })
    }
}

/// What a vehicle knows after one step at t_n: everything of its `timeseries.csv` columns but
/// what needs the whole fleet (η_d = (W ⊗ I5) φ_L, hence E_c, E_e and the hull distance).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VehicleStep {
    /// η at t_n.
    pub eta_earth: Vec5,
    /// ν at t_n.
    pub nu_body: Vec5,
    /// The estimate x̂1 used (and broadcast) at t_n.
    pub xhat1: Vec5,
    /// τ applied.
    pub tau_applied: Vec5,
    /// τ_s commanded.
    pub tau_cmd: Vec5,
    /// Channels saturated.
    pub saturated: [bool; 5],
    /// True composite disturbance Q (η-space) relative to the nominal B.
    pub q_true: Vec5,
    /// Its estimate ω3.
    pub qhat: Vec5,
    /// ‖γ‖.
    pub gamma_norm: f64,
}

impl VehicleSim {
    /// Follower `k` of a scenario's model, at its initial conditions.
    pub fn new(v: &Model, k: usize) -> Self {
        let spec = &v.followers[k];
        let nominal = spec.nominal;
        let mut leader_in = Vec::new();
        let mut leader_weights = Vec::new();
        let mut follower_in = Vec::new();
        let mut follower_weights = Vec::new();
        let mut edges = Vec::new();
        for e in v.topology.in_edges(k) {
            edges.push(match e.from {
                Node::Leader(j) => (true, j),
                Node::Follower(i) => (false, i),
            });
            match e.from {
                Node::Leader(j) => {
                    leader_in.push(j);
                    leader_weights.push(e.weight);
                }
                Node::Follower(i) => {
                    follower_in.push(i);
                    follower_weights.push(e.weight);
                }
            }
        }
        let config = ControllerConfig {
            params: v.controller.clone(),
            nominal,
            leader_weights,
            follower_weights,
        };
        let plant = PlantSim::new(v, k);
        let mut controller = Controller::new(config);
        // `estimator_start = "own_state"`: the first broadcast is the follower's start state (a
        // start at a singular pitch is left to fail the first step, with its own error)
        let _ = controller.start_from(&plant.measurement());
        VehicleSim {
            name: spec.name.clone(),
            controller,
            plant,
            slots_needed: (
                leader_in.iter().max().map_or(0, |&j| j + 1),
                follower_in.iter().max().map_or(0, |&i| i + 1),
            ),
            leader_in,
            follower_in,
            output: StepOutput::default(),
            inbox: (!v.ideal_network()).then(|| {
                Inbox::new(
                    k,
                    v.communication.as_ref(),
                    &edges,
                    &spec.name,
                    |is_leader, j| {
                        if is_leader {
                            v.leader_names()[j].clone()
                        } else {
                            v.followers[j].name.clone()
                        }
                    },
                )
            }),
        }
    }

    /// The receiving end of its in-edges, on a network other than the ideal one.
    pub fn inbox(&self) -> Option<&Inbox> {
        self.inbox.as_ref()
    }

    /// The vehicle's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Indices (scenario order) of the leaders this vehicle hears, in inbox order.
    pub fn leader_in(&self) -> &[usize] {
        &self.leader_in
    }

    /// Indices (scenario order) of the followers this vehicle hears, in inbox order.
    pub fn follower_in(&self) -> &[usize] {
        &self.follower_in
    }

    /// The disturbance model acting on this vehicle.
    pub fn disturbance(&self) -> &Arc<dyn DisturbanceModel> {
        self.plant.disturbance()
    }

    /// Its controller.
    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// Its simulated plant.
    pub fn plant_sim(&self) -> &PlantSim {
        &self.plant
    }

    /// Its simulated plant's measurement (η, ν) at the start of the next step.
    pub fn measurement(&self) -> Measurement {
        self.plant.measurement()
    }

    /// Its position (x, y, z) at the start of the next step.
    pub fn position(&self) -> shoal_core::Vec3 {
        self.plant.plant.eta_earth.fixed_rows::<3>(0).into_owned()
    }

    /// The estimate this vehicle broadcasts at the start of the next step.
    pub fn estimate(&self) -> Estimate {
        self.controller.estimate()
    }

    /// Starts the estimator from `estimate` (see [`Controller::warm_start`]).
    pub fn warm_start(&mut self, estimate: Estimate) {
        self.controller.warm_start(estimate);
    }

    /// One step at t: the controller on this vehicle's measurement and its in-neighbours'
    /// messages, then the plant over dt; what the vehicle knows afterwards is written into
    /// `out` (the fleet's sample buffer, so the hot loop moves no results around; on an error
    /// `out` is left unchanged). `leaders` and `followers` are indexed like the scenario's
    /// leaders and followers (every slot this vehicle hears must hold this step's message; the
    /// others are not read). `time_part` is the disturbance's time part at t when the caller
    /// evaluated it once for several vehicles; `reference` is (η_d, η̇_d) for the centralised
    /// baseline only. Without `diagnostics` the two quantities no step needs, the true
    /// composite disturbance Q and ‖γ‖ (5 % of a paper fleet step), are not computed: `out`
    /// holds NaN for them. With a `network` step and an inbox (a network other than the ideal
    /// one), the messages come through the inbox instead: what the senders transmitted, delayed,
    /// lost, held, as the communication model says.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn step_into(
        &mut self,
        t: f64,
        dt: f64,
        integrator: Integrator,
        leaders: &[LeaderState],
        followers: &[Estimate],
        time_part: Option<&Vec5>,
        reference: Option<(Vec5, Vec5)>,
        diagnostics: bool,
        network: Option<&NetworkStep>,
        out: &mut VehicleStep,
    ) -> Result<(), CoreError> {
        let meas = self.plant.measurement();
        // the controller's output lives on the stack for the step: kept in `self`, its 424
        // bytes would be 7 more cache lines of every follower touched at every step
        let mut output = StepOutput::default();
        self.run_controller(
            &meas,
            leaders,
            followers,
            reference,
            dt,
            network,
            &mut output,
        )?;
        let when = (t, dt, integrator);
        self.step_plant(when, (&meas, &output), time_part, diagnostics, out)
    }

    /// [`Self::step_into`] on the ideal network with the rates of the controller's estimator
    /// (9) given instead of the messages they come from
    /// ([`shoal_core::Controller::step_with_estimator_rates`]): a fleet that steps its
    /// followers' estimators on their own hands each vehicle its own. The same step bit for
    /// bit; the distributed reference only.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn step_with_estimator_rates_into(
        &mut self,
        t: f64,
        dt: f64,
        integrator: Integrator,
        rates: &EstimatorRates,
        time_part: Option<&Vec5>,
        diagnostics: bool,
        out: &mut VehicleStep,
    ) -> Result<(), CoreError> {
        let meas = self.plant.measurement();
        let mut output = StepOutput::default();
        (self.controller).step_with_estimator_rates(&meas, rates, dt, &mut output)?;
        let when = (t, dt, integrator);
        self.step_plant(when, (&meas, &output), time_part, diagnostics, out)
    }

    /// The plant's step at t over dt on the controller's output `ctl` of the measurement
    /// `meas`, then what the vehicle knows of the step into `out`.
    #[inline]
    fn step_plant(
        &mut self,
        (t, dt, integrator): (f64, f64, Integrator),
        (meas, ctl): (&Measurement, &StepOutput),
        time_part: Option<&Vec5>,
        diagnostics: bool,
        out: &mut VehicleStep,
    ) -> Result<(), CoreError> {
        let q_true = self.plant.step(
            t,
            dt,
            integrator,
            Some(&ctl.attitude),
            &ctl.tau_applied,
            time_part,
            diagnostics,
        )?;
        Self::write_step(meas, ctl, diagnostics, out);
        out.q_true = q_true;
        Ok(())
    }

    /// The controller alone, for a vehicle this process does not simulate: one step on the
    /// measurement `meas` (the vehicle's η, ν at t) and the messages, as in [`Self::step_into`];
    /// writes what the vehicle knows into `out` but the true Q (NaN: only the plant knows it)
    /// and returns the controller's output, whose `tau_applied` goes to the vehicle.
    #[allow(clippy::too_many_arguments)]
    pub fn control_into(
        &mut self,
        meas: &Measurement,
        leaders: &[LeaderState],
        followers: &[Estimate],
        dt: f64,
        network: Option<&NetworkStep>,
        out: &mut VehicleStep,
    ) -> Result<&StepOutput, CoreError> {
        let mut output = self.output;
        self.run_controller(meas, leaders, followers, None, dt, network, &mut output)?;
        self.output = output;
        Self::write_step(meas, &self.output, true, out);
        out.q_true = Vec5::repeat(f64::NAN);
        Ok(&self.output)
    }

    /// The controller's step into `output`.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn run_controller(
        &mut self,
        meas: &Measurement,
        leaders: &[LeaderState],
        followers: &[Estimate],
        reference: Option<(Vec5, Vec5)>,
        dt: f64,
        network: Option<&NetworkStep>,
        output: &mut StepOutput,
    ) -> Result<(), CoreError> {
        let short = |kind, got, needed: usize| {
            if got < needed {
                Err(CoreError::InboxMismatch {
                    kind,
                    got,
                    expected: needed,
                })
            } else {
                Ok(())
            }
        };
        short("leader", leaders.len(), self.slots_needed.0)?;
        short("follower", followers.len(), self.slots_needed.1)?;
        match (&mut self.inbox, network) {
            (Some(inbox), Some(net)) => {
                let own = self.controller.estimate();
                let position = meas.eta_earth.fixed_rows::<3>(0).into_owned();
                let (l, f) = inbox.step(net, &own, &position);
                self.controller
                    .step_into(meas, l.iter(), f.iter(), reference, dt, output)
            }
            _ => self.controller.step_into(
                meas,
                self.leader_in.iter().map(|&j| &leaders[j]),
                self.follower_in.iter().map(|&i| &followers[i]),
                reference,
                dt,
                output,
            ),
        }
    }

    /// What the vehicle knows of a step but the true Q.
    #[inline]
    fn write_step(meas: &Measurement, ctl: &StepOutput, diagnostics: bool, out: &mut VehicleStep) {
        // field by field: a struct literal is built on the stack and then copied
        out.eta_earth = meas.eta_earth;
        out.nu_body = meas.nu_body;
        out.xhat1 = ctl.estimate.xhat1;
        out.tau_applied = ctl.tau_applied;
        out.tau_cmd = ctl.tau_cmd;
        out.saturated = ctl.saturated;
        out.qhat = ctl.qhat;
        out.gamma_norm = if diagnostics {
            ctl.gamma.norm()
        } else {
            f64::NAN
        };
    }
}

/// η_d = Σ_j w_kj φ_j and η̇_d = Σ_j w_kj φ̇_j for one follower's row of W (what only a simulator
/// or an observer of the whole fleet can compute).
pub fn desired(w_row: &[f64], leaders: &[LeaderState]) -> (Vec5, Vec5) {
    let mut eta_desired_dot = Vec5::zeros();
    for (l, &wkj) in leaders.iter().zip(w_row) {
        eta_desired_dot += l.phi_dot * wkj;
    }
    (desired_position(w_row, leaders), eta_desired_dot)
}

/// η_d = Σ_j w_kj φ_j alone (the metrics need no η̇_d).
#[inline]
pub fn desired_position(w_row: &[f64], leaders: &[LeaderState]) -> Vec5 {
    desired_position_in(w_row, leaders)
}

/// [`desired_position`] of one follower (`weights` its row of W) or of the followers of a lane
/// set (per leader j, their weights w_kj in lanes): summed from 0 in leader order.
#[inline]
pub fn desired_position_in<T: Lane>(weights: &[T], leaders: &[LeaderState]) -> Vec5Of<T> {
    let mut eta_desired = Vec5Of::repeat(T::splat(0.0));
    for (l, &w) in leaders.iter().zip(weights) {
        let (phi, s) = (&l.phi, T::splat);
        eta_desired += Vec5Of::new(s(phi[0]), s(phi[1]), s(phi[2]), s(phi[3]), s(phi[4])) * w;
    }
    eta_desired
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fleet::Fleet;
    use crate::Scenario;

    /// The paper scenario, its leaders' states after one step and an estimate of zero from
    /// every follower: messages a vehicle can be stepped on.
    fn paper_messages() -> (Model, Vec<LeaderState>, Vec<Estimate>) {
        let v = Scenario::paper().validate().unwrap();
        let mut fleet = Fleet::new(&v);
        fleet.step().unwrap();
        let leaders = fleet.leader_states().to_vec();
        let estimates = vec![Estimate::default(); v.followers.len()];
        (v, leaders, estimates)
    }

    /// Whom each follower hears, as an agent and `shoal.Controller` read it (`leader_in`,
    /// `follower_in`): leaders and followers by their index in the scenario, in the order the
    /// receiver's graph line lists them. The paper's Fig. 3, then F3's leaders listed backwards.
    #[test]
    fn each_follower_hears_its_graph_lines_senders_in_their_order() {
        // F1 <- F2, L6; F2 <- F3, L6, L9; F3 <- L6, L7, L8, L9; F4 <- F3, L8; F5 <- F4, L9
        let fig3: [(&[usize], &[usize]); 5] = [
            (&[0], &[1]),
            (&[0, 3], &[2]),
            (&[0, 1, 2, 3], &[]),
            (&[2], &[2]),
            (&[3], &[3]),
        ];
        let v = Scenario::paper().validate().unwrap();
        for (k, (leaders, followers)) in fig3.iter().enumerate() {
            let sim = VehicleSim::new(&v, k);
            assert_eq!(sim.leader_in(), *leaders, "F{}'s leaders", k + 1);
            assert_eq!(sim.follower_in(), *followers, "F{}'s followers", k + 1);
        }
        let mut s = Scenario::paper();
        s.graph.edges[2] = "F3 <- L9, L8, L7, L6".into();
        s.graph.edges[0] = "F1 <- L6, F2".into();
        let v = s.validate().unwrap();
        assert_eq!(VehicleSim::new(&v, 2).leader_in(), [3, 2, 1, 0]);
        assert_eq!(VehicleSim::new(&v, 0).leader_in(), [0]);
        assert_eq!(VehicleSim::new(&v, 0).follower_in(), [1]);
    }

    /// η_d = Σ_j w_kj φ_j and η̇_d = Σ_j w_kj φ̇_j on a row of weights that are not 1 (a weight
    /// divided instead of multiplied, or a term subtracted, changes both), by hand.
    #[test]
    fn the_desired_state_is_the_weighted_sum_of_the_leaders_states() {
        let leader = |phi: [f64; 5], phi_dot: [f64; 5]| LeaderState {
            phi: Vec5::from_column_slice(&phi),
            phi_dot: Vec5::from_column_slice(&phi_dot),
        };
        let leaders = [
            leader([4.0, -8.0, 2.0, 0.0, 1.0], [1.0, 2.0, -4.0, 0.5, 0.0]),
            leader([8.0, 4.0, -2.0, 1.0, -1.0], [-2.0, 0.0, 4.0, 1.0, 2.0]),
        ];
        let w_row = [0.25, 0.75];
        let (eta_d, eta_d_dot) = desired(&w_row, &leaders);
        assert_eq!(eta_d, Vec5::new(7.0, 1.0, -1.0, 0.75, -0.5));
        assert_eq!(eta_d_dot, Vec5::new(-1.25, 0.5, 2.0, 0.875, 1.5));
        assert_eq!(desired_position(&w_row, &leaders), eta_d);
    }

    /// A vehicle warm-started from an estimate (an agent joining a running fleet) broadcasts it
    /// and steps from it: the next step's x̂1 is that estimate, not the x̂(0) = 0 of t = 0.
    #[test]
    fn a_warm_started_vehicle_broadcasts_and_steps_from_the_estimate_given() {
        let (v, leaders, estimates) = paper_messages();
        let given = Estimate {
            xhat1: Vec5::new(1.5, -2.0, 30.0, 0.1, -0.2),
            xhat2: Vec5::new(0.3, 0.0, -0.1, 0.0, 0.05),
        };
        let mut sim = VehicleSim::new(&v, 2);
        assert_eq!(sim.estimate(), Estimate::default());
        sim.warm_start(given);
        assert_eq!(sim.estimate(), given);
        let meas = sim.measurement();
        let mut step = VehicleStep::default();
        let out = *sim
            .control_into(
                &meas,
                &leaders,
                &estimates,
                v.simulation.dt,
                None,
                &mut step,
            )
            .unwrap();
        assert_eq!(out.estimate, given);
        assert_eq!(step.xhat1, given.xhat1);
    }

    /// `estimator_start = "own_state"`: a vehicle's first broadcast is its start pose (the
    /// paper's vehicles start at rest), not the paper's x̂(0) = 0.
    #[test]
    fn an_own_state_start_is_the_vehicles_first_broadcast() {
        let mut s = Scenario::paper();
        s.controller.estimator_start = shoal_core::params::EstimatorStart::OwnState;
        let v = s.validate().unwrap();
        for k in 0..v.followers.len() {
            let sim = VehicleSim::new(&v, k);
            let start = sim.measurement();
            assert_ne!(start.eta_earth, Vec5::zeros());
            assert_eq!(
                sim.estimate(),
                Estimate {
                    xhat1: start.eta_earth,
                    xhat2: Vec5::zeros(),
                },
                "F{}",
                k + 1
            );
        }
    }

    /// An agent's controller (`control_into`, fed the vehicle's measurement) is the simulated
    /// vehicle's controller: the same τ, estimate and step record, step after step, and the
    /// output it returns is the one it computed.
    #[test]
    fn the_agents_controller_computes_what_the_simulated_step_does() {
        let (v, leaders, estimates) = paper_messages();
        let dt = v.simulation.dt;
        for k in 0..v.followers.len() {
            let (mut simulated, mut agent) = (VehicleSim::new(&v, k), VehicleSim::new(&v, k));
            let (mut sim_step, mut agent_step) = (VehicleStep::default(), VehicleStep::default());
            for n in 0..200 {
                let meas = simulated.measurement();
                let out = *agent
                    .control_into(&meas, &leaders, &estimates, dt, None, &mut agent_step)
                    .unwrap();
                simulated
                    .step_into(
                        n as f64 * dt,
                        dt,
                        v.simulation.integrator,
                        &leaders,
                        &estimates,
                        None,
                        None,
                        true,
                        None,
                        &mut sim_step,
                    )
                    .unwrap();
                let at = format!("F{} step {n}", k + 1);
                assert_eq!(out.tau_applied, sim_step.tau_applied, "{at}");
                assert_eq!(out.estimate.xhat1, sim_step.xhat1, "{at}");
                assert_eq!(agent_step.tau_applied, sim_step.tau_applied, "{at}");
                assert_eq!(agent_step.qhat, sim_step.qhat, "{at}");
                assert_eq!(agent_step.eta_earth, sim_step.eta_earth, "{at}");
                assert!(agent_step.q_true.iter().all(|q| q.is_nan()), "{at}");
                assert_eq!(agent.estimate(), simulated.estimate(), "{at}");
            }
            assert!(
                sim_step.tau_applied.norm() > 0.0,
                "F{}: no thrust: not evaluated",
                k + 1
            );
        }
    }
}
