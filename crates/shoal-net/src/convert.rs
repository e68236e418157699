//! Between the wire schema and the simulator's types: the messages a vehicle sends from what it
//! computed, and back.

use crate::stats::ModelCounts;
use crate::wire::{EstimateMsg, LeaderMsg, TelemetryMsg};
use shoal_core::{Estimate, LeaderState, Vec3, Vec5};
use shoal_sim::comm::LinkCounts;
use shoal_sim::VehicleStep;

impl TelemetryMsg {
    /// From a vehicle's step and the ages of the messages its inbox holds (empty on the ideal
    /// network).
    pub fn new(step: u64, t: f64, s: &VehicleStep, link_ages: &[f64]) -> Self {
        TelemetryMsg {
            step,
            t,
            eta_earth: s.eta_earth.into(),
            nu_body: s.nu_body.into(),
            xhat1: s.xhat1.into(),
            tau_applied: s.tau_applied.into(),
            tau_cmd: s.tau_cmd.into(),
            saturated: s
                .saturated
                .iter()
                .enumerate()
                .fold(0u8, |b, (i, &on)| b | (u8::from(on) << i)),
            q_true: s.q_true.into(),
            qhat: s.qhat.into(),
            gamma_norm: s.gamma_norm,
            link_ages: link_ages.to_vec(),
        }
    }

    /// Back to the simulator's type.
    pub fn vehicle_step(&self) -> VehicleStep {
        VehicleStep {
            eta_earth: Vec5::from(self.eta_earth),
            nu_body: Vec5::from(self.nu_body),
            xhat1: Vec5::from(self.xhat1),
            tau_applied: Vec5::from(self.tau_applied),
            tau_cmd: Vec5::from(self.tau_cmd),
            saturated: std::array::from_fn(|i| self.saturated & (1 << i) != 0),
            q_true: Vec5::from(self.q_true),
            qhat: Vec5::from(self.qhat),
            gamma_norm: self.gamma_norm,
        }
    }
}

impl LeaderMsg {
    /// From a leader's state and φ̈.
    pub fn new(step: u64, t: f64, s: &LeaderState, phi_ddot: &Vec5) -> Self {
        LeaderMsg {
            step,
            t,
            phi: s.phi.into(),
            phi_dot: s.phi_dot.into(),
            phi_ddot: (*phi_ddot).into(),
        }
    }

    /// φ̈.
    pub fn phi_ddot(&self) -> Vec5 {
        Vec5::from(self.phi_ddot)
    }

    /// Back to the core type.
    pub fn state(&self) -> LeaderState {
        LeaderState {
            phi: Vec5::from(self.phi),
            phi_dot: Vec5::from(self.phi_dot),
        }
    }
}

impl EstimateMsg {
    /// From an estimate and the sender's position.
    pub fn new(step: u64, t: f64, e: &Estimate, position: &Vec3) -> Self {
        EstimateMsg {
            step,
            t,
            xhat1: e.xhat1.into(),
            xhat2: e.xhat2.into(),
            position: (*position).into(),
        }
    }

    /// The sender's position.
    pub fn position(&self) -> Vec3 {
        Vec3::from(self.position)
    }

    /// Back to the core type.
    pub fn estimate(&self) -> Estimate {
        Estimate {
            xhat1: Vec5::from(self.xhat1),
            xhat2: Vec5::from(self.xhat2),
        }
    }
}

impl From<&LinkCounts> for ModelCounts {
    fn from(c: &LinkCounts) -> Self {
        ModelCounts {
            sent: c.sent,
            delivered: c.delivered,
            lost: c.lost,
            superseded: c.superseded,
            used_steps: c.used_steps,
            absent_steps: c.absent_steps,
            inactive_steps: c.inactive_steps,
            age_sum: c.age_sum,
            age_max: c.age_max,
        }
    }
}

impl From<&ModelCounts> for LinkCounts {
    fn from(c: &ModelCounts) -> Self {
        LinkCounts {
            sent: c.sent,
            delivered: c.delivered,
            lost: c.lost,
            superseded: c.superseded,
            used_steps: c.used_steps,
            absent_steps: c.absent_steps,
            inactive_steps: c.inactive_steps,
            age_sum: c.age_sum,
            age_max: c.age_max,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn telemetry_round_trips_a_vehicle_step() {
        let s = VehicleStep {
            eta_earth: Vec5::new(1.0, 2.0, 3.0, 0.1, -0.2),
            saturated: [true, false, false, true, false],
            gamma_norm: 0.25,
            ..Default::default()
        };
        let m = TelemetryMsg::new(5, 0.005, &s, &[]);
        assert_eq!(m.saturated, 0b01001);
        assert_eq!(m.vehicle_step(), s);
    }

    #[test]
    fn estimates_and_leader_states_round_trip() {
        let core = Estimate {
            xhat1: Vec5::new(1.0, 2.0, 3.0, 4.0, 5.0),
            xhat2: Vec5::repeat(-1.0),
        };
        let p = Vec3::new(1.0, -2.0, 0.5);
        let m = EstimateMsg::new(1, 0.0, &core, &p);
        assert_eq!((m.estimate(), m.position()), (core, p));
        let l = LeaderState {
            phi: Vec5::new(1.0, -2.0, 3.0, 0.1, 0.2),
            phi_dot: Vec5::new(0.5, 0.0, -0.25, 0.0, 1e-3),
        };
        let a = Vec5::new(0.0, 0.1, 0.0, 0.0, -1e-4);
        let m = LeaderMsg::new(3, 0.003, &l, &a);
        assert_eq!((m.state(), m.phi_ddot()), (l, a));
    }
}
