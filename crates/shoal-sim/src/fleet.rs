//! Fleet assembly and the synchronous step of the in-process simulator.
//!
//! Each step (t_n = n·dt): every leader publishes φ, φ̇; every follower publishes its estimate;
//! then every follower's [`Controller`] steps on *its own* measurement and *its in-neighbours'*
//! messages of that same step (Jacobi-style), and every plant is integrated over dt. That is the
//! explicit-Euler discretisation of the paper's closed loop (ARCHITECTURE.md). The simulator alone
//! knows W and η_d = (W ⊗ I5) φ_L, and uses them only to measure E_c and E_e.

use crate::scenario::Validated;
use nalgebra::DMatrix;
use shoal_core::controller::{Controller, ControllerConfig, Measurement};
use shoal_core::disturbance::DisturbanceModel;
use shoal_core::estimator::Estimate;
use shoal_core::leader::{Leader, LeaderState};
use shoal_core::plant::{Integrator, Plant};
use shoal_core::topology::Node;
use shoal_core::vehicle::{composite_disturbance_from_rates, VehicleParams};
use shoal_core::{CoreError, Vec5};
use std::sync::Arc;

/// A run that had to stop: which vehicle, when, and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{vehicle} failed at t = {t:.3} s: {cause}")]
pub struct StepError {
    /// The vehicle's name.
    pub vehicle: String,
    /// Simulated time of the failing step.
    pub t: f64,
    /// What went wrong.
    pub cause: CoreError,
}

/// What one follower did in one step: the columns of `timeseries.csv`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FollowerSample {
    /// η at t_n.
    pub eta_earth: Vec5,
    /// ν at t_n.
    pub nu_body: Vec5,
    /// η_d = (W ⊗ I5) φ_L at t_n (simulator's knowledge, for metrics only).
    pub eta_desired: Vec5,
    /// E_c = x1 − η_d.
    pub ec: Vec5,
    /// E_e = x̂1 − η_d.
    pub ee: Vec5,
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

struct Follower {
    name: String,
    disturbance: Arc<dyn DisturbanceModel>,
    controller: Controller,
    plant: Plant,
    nominal: VehicleParams,
    leader_in: Vec<usize>,
    follower_in: Vec<usize>,
    leader_inbox: Vec<LeaderState>,
    follower_inbox: Vec<Estimate>,
}

/// The whole fleet of one run.
pub struct Fleet {
    leader_names: Vec<String>,
    leaders: Vec<Leader>,
    followers: Vec<Follower>,
    /// W (N×M), row-major copy for the η_d computation.
    w: DMatrix<f64>,
    integrator: Integrator,
    dt: f64,
    /// Centralised-reference baseline: every controller is given η_d, η̇_d.
    centralised: bool,
    step_index: u64,
    leader_states: Vec<LeaderState>,
    estimates: Vec<Estimate>,
    samples: Vec<FollowerSample>,
}

impl Fleet {
    /// Builds the fleet of a validated scenario with the paper's initial conditions.
    pub fn new(v: &Validated) -> Self {
        let topo = &v.topology;
        let w = topo
            .containment_weights()
            .expect("validated scenarios have a valid W");
        let followers = v
            .scenario
            .followers
            .iter()
            .enumerate()
            .map(|(k, spec)| {
                let (nominal, truth) = v.models[k];
                let mut leader_in = Vec::new();
                let mut leader_weights = Vec::new();
                let mut follower_in = Vec::new();
                let mut follower_weights = Vec::new();
                for e in topo.in_edges(k) {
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
                    gains: v.gains.clone(),
                    options: v.options,
                    nominal,
                    leader_weights,
                    follower_weights,
                };
                Follower {
                    name: spec.name.clone(),
                    disturbance: v.disturbances[k].clone(),
                    controller: Controller::new(config),
                    plant: Plant {
                        params: truth,
                        eta_earth: Vec5::from(spec.eta0),
                        nu_body: Vec5::from(spec.nu0),
                    },
                    nominal,
                    leader_inbox: Vec::with_capacity(leader_in.len()),
                    follower_inbox: Vec::with_capacity(follower_in.len()),
                    leader_in,
                    follower_in,
                }
            })
            .collect::<Vec<_>>();
        let n = followers.len();
        let m = v.paths.len();
        Fleet {
            leader_names: topo.leader_names().to_vec(),
            leaders: v.paths.iter().map(|p| Leader::new(p.clone())).collect(),
            followers,
            w,
            integrator: v.scenario.simulation.integrator,
            dt: v.scenario.simulation.dt,
            centralised: v.options.reference == shoal_core::gains::Reference::Centralised,
            step_index: 0,
            leader_states: vec![LeaderState::default(); m],
            estimates: vec![Estimate::default(); n],
            samples: vec![FollowerSample::default(); n],
        }
    }

    /// Follower names.
    pub fn follower_names(&self) -> impl Iterator<Item = &str> {
        self.followers.iter().map(|f| f.name.as_str())
    }

    /// Leader names.
    pub fn leader_names(&self) -> &[String] {
        &self.leader_names
    }

    /// Time of the next step.
    pub fn time(&self) -> f64 {
        self.step_index as f64 * self.dt
    }

    /// The samples of the last step, per follower.
    pub fn samples(&self) -> &[FollowerSample] {
        &self.samples
    }

    /// The leader states of the last step.
    pub fn leader_states(&self) -> &[LeaderState] {
        &self.leader_states
    }

    /// One synchronous step at t_n: computes every follower's sample at t_n, then advances.
    pub fn step(&mut self) -> Result<(), StepError> {
        let t = self.time();
        let dt = self.dt;
        for (j, leader) in self.leaders.iter_mut().enumerate() {
            self.leader_states[j] = leader.state(t).map_err(|cause| StepError {
                vehicle: self.leader_names[j].clone(),
                t,
                cause,
            })?;
        }
        for (k, f) in self.followers.iter().enumerate() {
            self.estimates[k] = f.controller.estimate();
        }
        let m = self.leader_states.len();
        for (k, f) in self.followers.iter_mut().enumerate() {
            let fail = |cause| StepError {
                vehicle: f.name.clone(),
                t,
                cause,
            };
            f.leader_inbox.clear();
            f.leader_inbox
                .extend(f.leader_in.iter().map(|&j| self.leader_states[j]));
            f.follower_inbox.clear();
            f.follower_inbox
                .extend(f.follower_in.iter().map(|&i| self.estimates[i]));
            let meas = Measurement {
                eta_earth: f.plant.eta_earth,
                nu_body: f.plant.nu_body,
            };
            let mut eta_desired = Vec5::zeros();
            let mut eta_desired_dot = Vec5::zeros();
            for j in 0..m {
                let wkj = self.w[(k, j)];
                eta_desired += self.leader_states[j].phi * wkj;
                eta_desired_dot += self.leader_states[j].phi_dot * wkj;
            }
            let reference = self.centralised.then_some((eta_desired, eta_desired_dot));
            let out = f
                .controller
                .step_with_reference(&meas, &f.leader_inbox, &f.follower_inbox, reference, dt)
                .map_err(fail)?;
            let rates = f
                .plant
                .step(
                    &out.tau_applied,
                    f.disturbance.as_ref(),
                    t,
                    dt,
                    self.integrator,
                )
                .map_err(fail)?;
            let q_true = composite_disturbance_from_rates(
                &rates.attitude,
                &meas.nu_body,
                &rates.nu_dot,
                &f.nominal.mass,
                &out.tau_applied,
            );
            self.samples[k] = FollowerSample {
                eta_earth: meas.eta_earth,
                nu_body: meas.nu_body,
                eta_desired,
                ec: meas.eta_earth - eta_desired,
                ee: out.estimate.xhat1 - eta_desired,
                tau_applied: out.tau_applied,
                tau_cmd: out.tau_cmd,
                saturated: out.saturated,
                q_true,
                qhat: out.qhat,
                gamma_norm: out.gamma.norm(),
            };
        }
        self.step_index += 1;
        Ok(())
    }
}
