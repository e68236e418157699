//! `[vehicles.NAME]`: named vehicle models, each a preset, a preset with overrides, or explicit
//! parameters, resolved into the core's [`VehicleParams`].

use super::error::{check_num, check_vec, invalid, Domain, ScenarioError};
use serde::{Deserialize, Serialize};
use shoal_core::vehicle::{Preset, VehicleParams};
use shoal_core::Vec5;
use std::collections::BTreeMap;

/// `[vehicles.NAME]` as written in a scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleSpec {
    /// `do_pan` or `paper_fit`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub preset: Option<Preset>,
    /// [m11, m22, m33, m55, m66].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass: Option<[f64; 5]>,
    /// [d11, d22, d33, d55, d66].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub damping: Option<[f64; 5]>,
    /// k_θ.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k_theta: Option<f64>,
    /// Sign of the Munk moment, +1 or −1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub munk_sign: Option<f64>,
}

impl VehicleSpec {
    /// Resolves the parameters; `field` names the table in errors.
    pub fn params(&self, field: &str) -> Result<VehicleParams, ScenarioError> {
        let base = self.preset.map(Preset::params);
        let need = |what: &str| {
            invalid(
                format!("{field}.{what}"),
                "required when no preset is given",
            )
        };
        let p = VehicleParams {
            mass: match (self.mass, base) {
                (Some(m), _) => Vec5::from(m),
                (None, Some(b)) => b.mass,
                (None, None) => return Err(need("mass")),
            },
            damping: match (self.damping, base) {
                (Some(d), _) => Vec5::from(d),
                (None, Some(b)) => b.damping,
                (None, None) => return Err(need("damping")),
            },
            k_theta: match (self.k_theta, base) {
                (Some(k), _) => k,
                (None, Some(b)) => b.k_theta,
                (None, None) => return Err(need("k_theta")),
            },
            munk_sign: self.munk_sign.or(base.map(|b| b.munk_sign)).unwrap_or(1.0),
        };
        check_vec(|| format!("{field}.mass"), &p.mass, Domain::Positive)?;
        check_vec(
            || format!("{field}.damping"),
            &p.damping,
            Domain::NonNegative,
        )?;
        check_num(&format!("{field}.k_theta"), p.k_theta, Domain::Finite)?;
        if p.munk_sign != 1.0 && p.munk_sign != -1.0 {
            return Err(invalid(format!("{field}.munk_sign"), "must be 1 or -1"));
        }
        Ok(p)
    }
}

/// Every named model of `[vehicles]`, resolved.
pub(crate) fn resolve(
    vehicles: &BTreeMap<String, VehicleSpec>,
) -> Result<BTreeMap<String, VehicleParams>, ScenarioError> {
    vehicles
        .iter()
        .map(|(name, v)| Ok((name.clone(), v.params(&format!("vehicles.{name}"))?)))
        .collect()
}

/// The model named `key`; the error names `field` and lists the models there are.
pub(crate) fn lookup(
    models: &BTreeMap<String, VehicleParams>,
    field: String,
    key: &str,
) -> Result<VehicleParams, ScenarioError> {
    models.get(key).copied().ok_or_else(|| {
        invalid(
            field,
            format!(
                "unknown vehicle {key:?}; [vehicles] defines {}",
                models.keys().cloned().collect::<Vec<_>>().join(", ")
            ),
        )
    })
}
