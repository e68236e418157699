//! `[simulation]`: step, horizon, integrator, recording interval.

use super::error::{check_num, invalid, Domain, ScenarioError};
use crate::model::Simulation;
use serde::{Deserialize, Serialize};
use shoal_core::plant::Integrator;

/// `[simulation]` as written in a scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationSpec {
    /// Fixed step (s).
    pub dt: f64,
    /// Simulated time (s).
    pub horizon: f64,
    /// Plant integrator: `euler` (paper) or `rk4`.
    #[serde(default)]
    pub integrator: Integrator,
    /// Recording interval of `timeseries.csv` (s); a multiple of dt.
    #[serde(default = "default_record_every")]
    pub record_every: f64,
}

fn default_record_every() -> f64 {
    0.1
}

impl SimulationSpec {
    /// Checks the values and counts the steps.
    pub fn resolve(&self) -> Result<Simulation, ScenarioError> {
        check_num("simulation.dt", self.dt, Domain::Positive)?;
        check_num("simulation.horizon", self.horizon, Domain::Positive)?;
        check_num(
            "simulation.record_every",
            self.record_every,
            Domain::Positive,
        )?;
        let steps_f = (self.horizon / self.dt).round();
        if !(1.0..=1e12).contains(&steps_f) {
            return Err(invalid(
                "simulation.horizon",
                format!("horizon / dt = {steps_f} steps is out of range (1 to 1e12)"),
            ));
        }
        let stride_f = self.record_every / self.dt;
        if stride_f < 1.0 - 1e-9 || (stride_f - stride_f.round()).abs() > 1e-6 {
            return Err(invalid(
                "simulation.record_every",
                format!("must be a whole multiple of dt = {} s", self.dt),
            ));
        }
        Ok(Simulation {
            dt: self.dt,
            horizon: self.horizon,
            integrator: self.integrator,
            record_every: self.record_every,
            steps: steps_f as u64,
            record_stride: stride_f.round() as u64,
        })
    }
}
