//! Controller gains (Table 3) and the variant options of SPEC §5.
//!
//! Matrix gains of the paper (C, H1–H4) are diagonal here, stored as 5-vectors: Table 3 uses
//! scalar multiples of I5, and a diagonal gain keeps λmin and ‖·‖ trivial to check.

use crate::Vec5;
use serde::{Deserialize, Serialize};

/// Gains of one follower's controller (Table 3 of the paper).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Gains {
    /// δ1 of the estimator (9); Theorem 1 needs δ1 > 0.
    pub delta1: f64,
    /// δ2 of the estimator (9); Theorem 1 needs δ2 > μ ≥ ‖φ̈‖.
    pub delta2: f64,
    /// β1 of the disturbance observer (26).
    pub beta1: f64,
    /// β2 of the disturbance observer (26).
    pub beta2: f64,
    /// ε_d of the tracking differentiator (24).
    pub eps_d: f64,
    /// Radius b of the auxiliary system's dead ball (35).
    pub b: f64,
    /// diag(C) of the observer (26).
    pub c: Vec5,
    /// diag(H1) of the virtual control (21).
    pub h1: Vec5,
    /// diag(H2) of the control law (34); Theorem 3 needs λmin(H2) > 3/2.
    pub h2: Vec5,
    /// diag(H3) of the control law (34).
    pub h3: Vec5,
    /// diag(H4) of the auxiliary system (35); Theorem 3 needs λmin(H4) > ½‖H3‖² + ½.
    pub h4: Vec5,
    /// Input bounds τ_max per channel [u, v, w, q, r].
    pub tau_max: Vec5,
}

impl Gains {
    /// Table 3 of the paper: δ1 = δ2 = 5, β1 = β2 = 2, ε_d = 8, b = 0.01, C = 5 I, H1 = 5 I,
    /// H2 = 1.7 I, H3 = 0.5 I, H4 = I, τ_max = 300 in all five channels.
    pub fn paper() -> Self {
        Gains {
            delta1: 5.0,
            delta2: 5.0,
            beta1: 2.0,
            beta2: 2.0,
            eps_d: 8.0,
            b: 0.01,
            c: Vec5::repeat(5.0),
            h1: Vec5::repeat(5.0),
            h2: Vec5::repeat(1.7),
            h3: Vec5::repeat(0.5),
            h4: Vec5::repeat(1.0),
            tau_max: Vec5::repeat(300.0),
        }
    }
}

/// What the virtual control (21) feeds forward. SPEC §5.1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum AlphaFeedforward {
    /// Paper-literal: α = −H1 e1 + x̂̇1, where x̂̇1 contains the estimator's δ1·sgn(·) term, so α
    /// chatters at the switching frequency.
    Raw,
    /// Repair: α = −H1 e1 + x̂2 (the estimator's smooth velocity estimate).
    #[default]
    Xhat2,
}

/// Which signal the velocity error e2 = x2 − (·) of (22) is taken against. SPEC §5.1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum E2Reference {
    /// Paper-literal: e2 = x2 − α.
    #[default]
    Alpha,
    /// Repair: e2 = x2 − α_d, the tracking differentiator's filtered α (24).
    AlphaD,
}

/// Which auxiliary system (35) runs. SPEC §5.2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum AuxiliaryVariant {
    /// Paper-literal (35) with (γᵀ)⁺ = γ/‖γ‖², integrated by explicit Euler. Inert from γ(0) = 0.
    #[default]
    Paper,
    /// Numerically sound form (docs/anti-windup.md): inside the ball γ̇ = −H4γ + Δτ, so it
    /// engages on saturation from γ = 0; outside, (35) with its radial term integrated exactly
    /// and clamped at the ball, so a step never throws γ across it.
    Bounded,
    /// γ ≡ 0: the anti-windup term H3 γ is removed from (34).
    Off,
}

/// Which disturbance observer runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ObserverVariant {
    /// The super-twisting observer (26).
    #[default]
    SuperTwisting,
    /// ω3 ≡ 0: no disturbance compensation (ablation).
    Off,
}

/// Where the α̇ of (34) comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum AlphaDerivative {
    /// The tracking differentiator (24).
    #[default]
    TrackingDifferentiator,
    /// A backward difference (α_n − α_{n−1})/dt, 0 at the first step (ablation).
    BackwardDifference,
}

/// Where the desired position comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Reference {
    /// The distributed estimator (9) over the graph.
    #[default]
    Distributed,
    /// η_d and η̇_d given exactly to every follower (a centralised baseline; ablation).
    Centralised,
}

/// The named variant options of the controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ControllerOptions {
    /// SPEC §5.1 repair 1 (default: `xhat2`).
    #[serde(default)]
    pub alpha_feedforward: AlphaFeedforward,
    /// SPEC §5.1 repair 2 (default: `alpha`, the paper's form).
    #[serde(default)]
    pub e2_reference: E2Reference,
    /// SPEC §5.2 (default: `paper`).
    #[serde(default)]
    pub auxiliary: AuxiliaryVariant,
    /// The disturbance observer (default: super-twisting).
    #[serde(default)]
    pub observer: ObserverVariant,
    /// Source of α̇ (default: the tracking differentiator).
    #[serde(default)]
    pub alpha_derivative: AlphaDerivative,
    /// Source of the desired position (default: distributed).
    #[serde(default)]
    pub reference: Reference,
}

impl ControllerOptions {
    /// The combination printed in the paper (raw α, e2 = x2 − α), which SPEC §5.1 shows
    /// chatters, stays saturated and does not converge.
    pub fn paper_literal() -> Self {
        ControllerOptions {
            alpha_feedforward: AlphaFeedforward::Raw,
            e2_reference: E2Reference::Alpha,
            auxiliary: AuxiliaryVariant::Paper,
            ..Default::default()
        }
    }
}
