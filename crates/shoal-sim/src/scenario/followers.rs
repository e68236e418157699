//! `[[followers]]`: each follower's models, start and disturbance, resolved against
//! `[vehicles]` and `[disturbance]`.

use super::disturbance::DisturbanceSpec;
use super::error::{check_vec, invalid, Domain, ScenarioError};
use super::vehicles;
use crate::model::FollowerModel;
use serde::{Deserialize, Serialize};
use shoal_core::disturbance::DisturbanceModel;
use shoal_core::vehicle::VehicleParams;
use shoal_core::Vec5;
use std::collections::BTreeMap;
use std::sync::Arc;

/// `[[followers]]` as written in a scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FollowerSpec {
    /// Unique name.
    pub name: String,
    /// Key into `[vehicles]`: the controller's nominal model, and the plant's unless
    /// `true_vehicle` is given.
    pub vehicle: String,
    /// Key into `[vehicles]` for the true plant (model mismatch).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub true_vehicle: Option<String>,
    /// η(0) = [x, y, z, θ, ψ].
    pub eta0: [f64; 5],
    /// ν(0) = [u, v, w, q, r], zero by default.
    #[serde(default)]
    pub nu0: [f64; 5],
    /// This follower's disturbance, instead of the scenario's `[disturbance]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub disturbance: Option<DisturbanceSpec>,
}

/// Every follower resolved: models looked up in `models`, the start checked (|θ(0)| < 90°), the
/// disturbance its own or `shared` (one model, shared by reference: a simulator evaluates a
/// shared model's time part once per step).
pub(crate) fn resolve(
    followers: &[FollowerSpec],
    models: &BTreeMap<String, VehicleParams>,
    shared: &Arc<dyn DisturbanceModel>,
) -> Result<Vec<FollowerModel>, ScenarioError> {
    let mut out = Vec::with_capacity(followers.len());
    for f in followers {
        let field = |what: &str| format!("followers[{}].{what}", f.name);
        let nominal = vehicles::lookup(models, field("vehicle"), &f.vehicle)?;
        let truth = match &f.true_vehicle {
            Some(tv) => vehicles::lookup(models, field("true_vehicle"), tv)?,
            None => nominal,
        };
        let eta0 = Vec5::from(f.eta0);
        let nu0 = Vec5::from(f.nu0);
        check_vec(|| field("eta0"), &eta0, Domain::Finite)?;
        check_vec(|| field("nu0"), &nu0, Domain::Finite)?;
        if eta0[3].cos() < shoal_core::kinematics::MIN_COS_PITCH {
            return Err(invalid(
                format!("{}[3]", field("eta0")),
                format!(
                    "initial pitch θ = {}° must satisfy |θ| < 90°",
                    eta0[3].to_degrees()
                ),
            ));
        }
        out.push(FollowerModel {
            name: f.name.clone(),
            nominal,
            truth,
            eta0,
            nu0,
            disturbance: shared.clone(),
        });
    }
    // the followers' own disturbances after every other check, in the order validation has
    // always reported them
    for (model, f) in out.iter_mut().zip(followers) {
        if let Some(d) = &f.disturbance {
            model.disturbance = d.model(&format!("followers[{}].disturbance", f.name))?;
        }
    }
    Ok(out)
}
