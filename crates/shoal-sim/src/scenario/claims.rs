//! `[claims]`: what a run is expected to show (for the paper: its claims and the authors' logs),
//! resolved into the [`Claims`] the metrics and the claims table read.

use super::error::{check_num, invalid, Domain, ScenarioError};
use super::followers::FollowerSpec;
use crate::model::{Claims, ObserverClaim};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// `claims.observer` as written in a scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObserverClaimSpec {
    /// Which follower.
    pub follower: String,
    /// Which channel of Q: x, y, z, theta or psi.
    pub channel: String,
    /// From when (s).
    pub after: f64,
    /// Bound on |ω3 − Q| in that channel.
    pub bound: f64,
}

/// `[claims]` as written in a scenario file. Every key is optional.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClaimsSpec {
    /// Expected ‖E_c(0)‖ per follower.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub ec0: BTreeMap<String, f64>,
    /// Tolerance on ec0.
    #[serde(default = "default_ec0_tol")]
    pub ec0_tolerance: f64,
    /// Containment: max ‖E_c‖ over t ≥ containment_after below containment_bound.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub containment_after: Option<f64>,
    /// See `containment_after`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub containment_bound: Option<f64>,
    /// Containment in the hull: the max distance of every follower to the leaders' convex hull
    /// over the recorded steps with t ≥ containment_after below this (m); default: the
    /// containment bound. The measure that matters when η_d changes with a switching graph.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hull_bound: Option<f64>,
    /// Estimation: max ‖E_e‖ over t ≥ estimation_after at most estimation_bound.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub estimation_after: Option<f64>,
    /// See `estimation_after`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub estimation_bound: Option<f64>,
    /// No channel saturated from this time on.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub saturation_free_after: Option<f64>,
    /// The observer claim.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub observer: Option<ObserverClaimSpec>,
    /// ‖E_c‖ tolerance of the settling time ("enters and stays below").
    #[serde(default = "default_settle_tol")]
    pub settle_tolerance: f64,
    /// Start times of the windows over which the saturated share of inputs is reported.
    #[serde(default = "default_windows")]
    pub saturation_windows: Vec<f64>,
    /// A reference saturated share per window (e.g. the authors' logs), shown beside ours.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub saturation_share_reference: Option<Vec<f64>>,
}

fn default_settle_tol() -> f64 {
    0.02
}

fn default_windows() -> Vec<f64> {
    vec![0.0, 5.0, 20.0]
}

fn default_ec0_tol() -> f64 {
    1e-4
}

impl Default for ClaimsSpec {
    fn default() -> Self {
        ClaimsSpec {
            ec0: BTreeMap::new(),
            ec0_tolerance: default_ec0_tol(),
            containment_after: None,
            containment_bound: None,
            hull_bound: None,
            estimation_after: None,
            estimation_bound: None,
            saturation_free_after: None,
            observer: None,
            settle_tolerance: default_settle_tol(),
            saturation_windows: default_windows(),
            saturation_share_reference: None,
        }
    }
}

impl ClaimsSpec {
    /// Default of `containment_after` and `saturation_free_after`: the paper's 40 s.
    pub const DEFAULT_CONTAINMENT_AFTER: f64 = 40.0;
    /// Default of `estimation_after`: the paper's 6 s.
    pub const DEFAULT_ESTIMATION_AFTER: f64 = 6.0;

    /// From when containment is measured (`containment_after`, or 40 s).
    pub fn containment_time(&self) -> f64 {
        self.containment_after
            .unwrap_or(Self::DEFAULT_CONTAINMENT_AFTER)
    }

    /// From when estimation is measured (`estimation_after`, or 6 s).
    pub fn estimation_time(&self) -> f64 {
        self.estimation_after
            .unwrap_or(Self::DEFAULT_ESTIMATION_AFTER)
    }

    /// Checks every value and resolves the follower names and the channel against `followers`.
    pub(crate) fn resolve(&self, followers: &[FollowerSpec]) -> Result<Claims, ScenarioError> {
        check_num("claims.ec0_tolerance", self.ec0_tolerance, Domain::Positive)?;
        check_num(
            "claims.settle_tolerance",
            self.settle_tolerance,
            Domain::Positive,
        )?;
        for (name, v) in [
            ("containment_after", self.containment_after),
            ("estimation_after", self.estimation_after),
            ("saturation_free_after", self.saturation_free_after),
        ] {
            if let Some(v) = v {
                check_num(&format!("claims.{name}"), v, Domain::NonNegative)?;
            }
        }
        for (name, v) in [
            ("containment_bound", self.containment_bound),
            ("hull_bound", self.hull_bound),
            ("estimation_bound", self.estimation_bound),
        ] {
            if let Some(v) = v {
                check_num(&format!("claims.{name}"), v, Domain::Positive)?;
            }
        }
        let windows = &self.saturation_windows;
        if windows.is_empty()
            || windows.windows(2).any(|w| w[0] >= w[1])
            || windows.iter().any(|t| !t.is_finite())
        {
            return Err(invalid(
                "claims.saturation_windows",
                "must be a non-empty, strictly increasing list of finite start times",
            ));
        }
        if let Some(r) = &self.saturation_share_reference {
            if r.len() != windows.len() {
                return Err(invalid(
                    "claims.saturation_share_reference",
                    "needs one value per entry of saturation_windows",
                ));
            }
            for (i, &share) in r.iter().enumerate() {
                let field = format!("claims.saturation_share_reference[{i}]");
                check_num(&field, share, Domain::NonNegative)?;
                if share > 1.0 {
                    return Err(invalid(field, format!("a share is at most 1, got {share}")));
                }
            }
        }
        let index = |name: &str| followers.iter().position(|f| f.name == name);
        let mut ec0 = vec![None; followers.len()];
        for (name, &v) in &self.ec0 {
            let field = format!("claims.ec0.{name}");
            let k = index(name).ok_or_else(|| invalid(&field, "names no follower"))?;
            check_num(&field, v, Domain::NonNegative)?;
            ec0[k] = Some(v);
        }
        let observer = match &self.observer {
            None => None,
            Some(o) => {
                let follower = index(&o.follower).ok_or_else(|| {
                    invalid(
                        "claims.observer.follower",
                        format!("{:?} names no follower", o.follower),
                    )
                })?;
                let channel = channel_index(&o.channel).ok_or_else(|| {
                    invalid(
                        "claims.observer.channel",
                        format!("{:?} is not one of x, y, z, theta, psi", o.channel),
                    )
                })?;
                check_num("claims.observer.after", o.after, Domain::NonNegative)?;
                check_num("claims.observer.bound", o.bound, Domain::Positive)?;
                Some(ObserverClaim {
                    follower,
                    channel,
                    after: o.after,
                    bound: o.bound,
                })
            }
        };
        Ok(Claims {
            ec0,
            ec0_tolerance: self.ec0_tolerance,
            containment_after: self.containment_time(),
            containment_bound: self.containment_bound,
            hull_bound: self.hull_bound.or(self.containment_bound),
            estimation_after: self.estimation_time(),
            estimation_bound: self.estimation_bound,
            saturation_free_after: self
                .saturation_free_after
                .unwrap_or(Self::DEFAULT_CONTAINMENT_AFTER),
            saturation_free_claimed: self.saturation_free_after.is_some(),
            observer,
            settle_tolerance: self.settle_tolerance,
            saturation_windows: windows.clone(),
            saturation_share_reference: self.saturation_share_reference.clone(),
        })
    }
}

/// Index of an η channel name (`x`, `y`, `z`, `theta`, `psi`).
pub fn channel_index(name: &str) -> Option<usize> {
    shoal_core::ETA_CHANNELS.iter().position(|&c| c == name)
}
