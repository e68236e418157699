//! `[disturbance]` (and a follower's own `disturbance`): the disturbance τ_d acting on a plant,
//! resolved into a [`DisturbanceModel`].

use super::error::{check_num, check_vec, invalid, Domain, ScenarioError};
use serde::{Deserialize, Serialize};
use shoal_core::disturbance::{Disturbance, DisturbanceModel, SignCosSin};
use std::sync::Arc;

/// `[disturbance]` as written in a scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum DisturbanceSpec {
    /// No disturbance.
    None,
    /// The paper's τ_d, optionally scaled.
    Paper {
        /// Overall factor.
        #[serde(default = "one")]
        scale: f64,
    },
    /// The same family with explicit amplitudes.
    SignCosSin(SignCosSin),
    /// One formula per body channel in `t, u, v, w, q, r` (missing channels are 0).
    Formula {
        /// τ_d,u
        #[serde(default = "zero_text")]
        u: String,
        /// τ_d,v
        #[serde(default = "zero_text")]
        v: String,
        /// τ_d,w
        #[serde(default = "zero_text")]
        w: String,
        /// τ_d,q
        #[serde(default = "zero_text")]
        q: String,
        /// τ_d,r
        #[serde(default = "zero_text")]
        r: String,
    },
}

fn zero_text() -> String {
    "0".into()
}

fn one() -> f64 {
    1.0
}

impl Default for DisturbanceSpec {
    fn default() -> Self {
        DisturbanceSpec::Paper { scale: 1.0 }
    }
}

impl DisturbanceSpec {
    /// Resolves and checks the model; `field` names the table in errors.
    pub fn model(&self, field: &str) -> Result<Arc<dyn DisturbanceModel>, ScenarioError> {
        let builtin = match self {
            DisturbanceSpec::Formula { u, v, w, q, r } => {
                let f =
                    crate::expr::FormulaDisturbance::new([u, v, w, q, r]).map_err(|(i, e)| {
                        invalid(
                            format!("{field}.{}", shoal_core::NU_CHANNELS[i]),
                            e.to_string(),
                        )
                    })?;
                return Ok(Arc::new(f));
            }
            DisturbanceSpec::None => Disturbance::None,
            DisturbanceSpec::Paper { scale } => match Disturbance::paper() {
                Disturbance::SignCosSin(d) => {
                    Disturbance::SignCosSin(SignCosSin { scale: *scale, ..d })
                }
                other => other,
            },
            DisturbanceSpec::SignCosSin(d) => Disturbance::SignCosSin(*d),
        };
        if let Disturbance::SignCosSin(d) = &builtin {
            check_num(&format!("{field}.scale"), d.scale, Domain::Finite)?;
            check_vec(|| format!("{field}.sign_amp"), &d.sign_amp, Domain::Finite)?;
            check_vec(|| format!("{field}.cos_amp"), &d.cos_amp, Domain::Finite)?;
            check_vec(|| format!("{field}.sin_amp"), &d.sin_amp, Domain::Finite)?;
            check_num(
                &format!("{field}.cos_period"),
                d.cos_period,
                Domain::Positive,
            )?;
            check_num(
                &format!("{field}.sin_period"),
                d.sin_period,
                Domain::Positive,
            )?;
        }
        Ok(Arc::new(builtin))
    }
}
