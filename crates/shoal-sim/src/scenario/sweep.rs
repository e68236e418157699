//! `[sweep]`: the Monte Carlo study of `shoal sweep` (a run ignores it).

use super::error::{invalid, ScenarioError};
use serde::{Deserialize, Serialize};

/// `[sweep]` as written in a scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// Number of runs (seeds first_seed … first_seed + runs − 1).
    pub runs: u64,
    /// First seed.
    #[serde(default)]
    pub first_seed: u64,
    /// Half-width of the uniform offset added to every follower's initial x, y, z (m).
    #[serde(default)]
    pub initial_offset: f64,
    /// Range of the disturbance factor.
    #[serde(default = "unit_range")]
    pub disturbance_scale: [f64; 2],
    /// Range of the factor on the true plants' masses.
    #[serde(default = "unit_range")]
    pub mass_scale: [f64; 2],
    /// "max ‖E_c‖ after" is taken over t ≥ this (s); default: the containment claim time or 40.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_ec_after: Option<f64>,
    /// Range of the Bernoulli loss probability of every link (a `[communication]` section is
    /// made if the scenario has none; its seed becomes each run's seed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss: Option<[f64; 2]>,
    /// Range of the fixed latency of every link (s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub latency: Option<[f64; 2]>,
}

fn unit_range() -> [f64; 2] {
    [1.0, 1.0]
}

fn check_range(field: &str, r: [f64; 2], positive: bool) -> Result<(), ScenarioError> {
    let ok = r.iter().all(|v| v.is_finite()) && r[0] <= r[1] && (!positive || r[0] > 0.0);
    if ok {
        Ok(())
    } else {
        Err(invalid(
            format!("sweep.{field}"),
            format!(
                "must be [low, high] with low ≤ high{}, got {r:?}",
                if positive { " and low > 0" } else { "" }
            ),
        ))
    }
}

impl SweepSpec {
    /// Checks every value.
    pub fn check(&self) -> Result<(), ScenarioError> {
        if self.runs == 0 {
            return Err(invalid("sweep.runs", "must be at least 1"));
        }
        if !(self.initial_offset.is_finite() && self.initial_offset >= 0.0) {
            return Err(invalid(
                "sweep.initial_offset",
                format!("must be a finite number ≥ 0, got {}", self.initial_offset),
            ));
        }
        check_range("disturbance_scale", self.disturbance_scale, false)?;
        check_range("mass_scale", self.mass_scale, true)?;
        if let Some(t) = self.max_ec_after {
            super::error::check_num("sweep.max_ec_after", t, super::error::Domain::NonNegative)?;
        }
        if let Some(r) = self.loss {
            check_range("loss", r, false)?;
            if r[0] < 0.0 || r[1] > 1.0 {
                return Err(invalid(
                    "sweep.loss",
                    format!("must lie in [0, 1], got {r:?}"),
                ));
            }
        }
        if let Some(r) = self.latency {
            check_range("latency", r, false)?;
            if r[0] < 0.0 {
                return Err(invalid("sweep.latency", format!("must be ≥ 0, got {r:?}")));
            }
        }
        Ok(())
    }
}
