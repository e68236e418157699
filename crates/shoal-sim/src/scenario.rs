//! The scenario: everything a run needs, as a typed, validated value.
//!
//! Scenarios are TOML files (`scenarios/*.toml`); the paper's Section 4 set-up is embedded as
//! [`PAPER_TOML`]. [`Scenario::from_toml`] parses (serde, unknown fields rejected) and
//! [`Scenario::validate`] checks every value, so a bad file fails before a run starts with an
//! error that names the field, vehicle or edge.

use serde::{Deserialize, Serialize};
use shoal_core::disturbance::{Disturbance, SignCosSin};
use shoal_core::gains::{
    AlphaDerivative, AlphaFeedforward, AuxiliaryVariant, ControllerOptions, E2Reference, Gains,
    ObserverVariant, Reference,
};
use shoal_core::leader::{SineAxis, SinePath};
use shoal_core::plant::Integrator;
use shoal_core::topology::{InEdge, Node, Topology, TopologyError};
use shoal_core::vehicle::{Preset, VehicleParams};
use shoal_core::Vec5;
use std::collections::{BTreeMap, HashMap};
use std::sync::Arc;

/// The paper scenario, byte for byte `scenarios/paper.toml`.
pub const PAPER_TOML: &str = include_str!("../../../scenarios/paper.toml");

/// An error in a scenario, naming what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    /// The TOML did not parse or did not match the format (toml's message has line and column).
    #[error("{0}")]
    Parse(String),
    /// A value is out of its domain.
    #[error("{field}{}: {problem}", at.map_or(String::new(), |(l, c)| format!(" (line {l}, column {c})")))]
    Invalid {
        /// Dotted path of the field, e.g. `controller.delta1` or `followers[F3].eta0`.
        field: String,
        /// What is wrong with it.
        problem: String,
        /// Line and column (1-based) in the scenario file, when known.
        at: Option<(usize, usize)>,
    },
    /// The graph is malformed or violates Assumption 1.
    #[error("graph: {0}")]
    Graph(#[from] TopologyError),
}

fn invalid(field: impl Into<String>, problem: impl Into<String>) -> ScenarioError {
    ScenarioError::Invalid {
        field: field.into(),
        problem: problem.into(),
        at: None,
    }
}

impl ScenarioError {
    /// Fills in the line and column of an `Invalid` error from the scenario's source text.
    pub fn locate_in(self, text: &str) -> Self {
        match self {
            ScenarioError::Invalid {
                field,
                problem,
                at: None,
            } => {
                let at = crate::locate::locate(text, &field);
                ScenarioError::Invalid { field, problem, at }
            }
            other => other,
        }
    }
}

/// A diagonal gain or bound: one number (that multiple of I5) or five.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Diag {
    /// s·I5.
    Scalar(f64),
    /// diag(d1..d5).
    Vector([f64; 5]),
}

impl Diag {
    /// As a 5-vector.
    pub fn to_vec5(self) -> Vec5 {
        match self {
            Diag::Scalar(s) => Vec5::repeat(s),
            Diag::Vector(v) => Vec5::from(v),
        }
    }
}

/// `[simulation]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Simulation {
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

/// `[controller]`: Table 3 and the variant options.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerSpec {
    /// δ1 of (9).
    pub delta1: f64,
    /// δ2 of (9).
    pub delta2: f64,
    /// β1 of (26).
    pub beta1: f64,
    /// β2 of (26).
    pub beta2: f64,
    /// ε_d of (24).
    pub eps_d: f64,
    /// Dead-ball radius b of (35).
    pub b: f64,
    /// C of (26).
    pub c: Diag,
    /// H1 of (21).
    pub h1: Diag,
    /// H2 of (34).
    pub h2: Diag,
    /// H3 of (34).
    pub h3: Diag,
    /// H4 of (35).
    pub h4: Diag,
    /// Input bounds.
    pub tau_max: Diag,
    /// SPEC §5.1: `xhat2` (default, repair) or `raw` (paper-literal).
    #[serde(default)]
    pub alpha_feedforward: AlphaFeedforward,
    /// SPEC §5.1: `alpha` (default, paper) or `alpha_d` (repair).
    #[serde(default)]
    pub e2_reference: E2Reference,
    /// SPEC §5.2: `paper` (default), `bounded` (numerically sound) or `off`.
    #[serde(default)]
    pub auxiliary: AuxiliaryVariant,
    /// `super_twisting` (default) or `off` (ω3 ≡ 0).
    #[serde(default)]
    pub observer: ObserverVariant,
    /// `tracking_differentiator` (default) or `backward_difference`.
    #[serde(default)]
    pub alpha_derivative: AlphaDerivative,
    /// `distributed` (default) or `centralised` (η_d, η̇_d given exactly).
    #[serde(default)]
    pub reference: Reference,
}

impl ControllerSpec {
    /// The core gains.
    pub fn gains(&self) -> Gains {
        Gains {
            delta1: self.delta1,
            delta2: self.delta2,
            beta1: self.beta1,
            beta2: self.beta2,
            eps_d: self.eps_d,
            b: self.b,
            c: self.c.to_vec5(),
            h1: self.h1.to_vec5(),
            h2: self.h2.to_vec5(),
            h3: self.h3.to_vec5(),
            h4: self.h4.to_vec5(),
            tau_max: self.tau_max.to_vec5(),
        }
    }

    /// The variant options.
    pub fn options(&self) -> ControllerOptions {
        ControllerOptions {
            alpha_feedforward: self.alpha_feedforward,
            e2_reference: self.e2_reference,
            auxiliary: self.auxiliary,
            observer: self.observer,
            alpha_derivative: self.alpha_derivative,
            reference: self.reference,
        }
    }
}

/// `[vehicles.NAME]`: a preset, a preset with overrides, or explicit parameters.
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
        check_vec(&format!("{field}.mass"), &p.mass, Domain::Positive)?;
        check_vec(&format!("{field}.damping"), &p.damping, Domain::NonNegative)?;
        check_num(&format!("{field}.k_theta"), p.k_theta, Domain::Finite)?;
        if p.munk_sign != 1.0 && p.munk_sign != -1.0 {
            return Err(invalid(format!("{field}.munk_sign"), "must be 1 or -1"));
        }
        Ok(p)
    }
}

/// `[disturbance]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum DisturbanceSpec {
    /// No disturbance.
    None,
    /// The paper's τ_d (SPEC §3), optionally scaled.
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

impl DisturbanceSpec {
    /// Resolves and checks the model; `field` names the table in errors.
    pub fn model(
        &self,
        field: &str,
    ) -> Result<Arc<dyn shoal_core::disturbance::DisturbanceModel>, ScenarioError> {
        if let DisturbanceSpec::Formula { u, v, w, q, r } = self {
            let f = crate::expr::FormulaDisturbance::new([u, v, w, q, r])
                .map_err(|(i, e)| invalid(format!("{field}.{}", shoal_core::NU_CHANNELS[i]), e))?;
            return Ok(Arc::new(f));
        }
        let d = self.builtin().expect("non-formula models are built in");
        if let Disturbance::SignCosSin(d) = &d {
            check_num(&format!("{field}.scale"), d.scale, Domain::Finite)?;
            check_vec(&format!("{field}.sign_amp"), &d.sign_amp, Domain::Finite)?;
            check_vec(&format!("{field}.cos_amp"), &d.cos_amp, Domain::Finite)?;
            check_vec(&format!("{field}.sin_amp"), &d.sin_amp, Domain::Finite)?;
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
        Ok(Arc::new(d))
    }

    /// The built-in core model, `None` for formulas.
    pub fn builtin(&self) -> Option<Disturbance> {
        Some(match self {
            DisturbanceSpec::None => Disturbance::None,
            DisturbanceSpec::Paper { scale } => match Disturbance::paper() {
                Disturbance::SignCosSin(d) => {
                    Disturbance::SignCosSin(SignCosSin { scale: *scale, ..d })
                }
                other => other,
            },
            DisturbanceSpec::SignCosSin(d) => Disturbance::SignCosSin(*d),
            DisturbanceSpec::Formula { .. } => return None,
        })
    }
}

impl Default for DisturbanceSpec {
    fn default() -> Self {
        DisturbanceSpec::Paper { scale: 1.0 }
    }
}

/// One axis of a leader path: offset + rate·t + amplitude·sin(2π t / period + phase).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct AxisSpec {
    /// m
    #[serde(default)]
    pub offset: f64,
    /// m/s
    #[serde(default)]
    pub rate: f64,
    /// m
    #[serde(default)]
    pub amplitude: f64,
    /// s (required when amplitude ≠ 0)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub period: Option<f64>,
    /// rad
    #[serde(default)]
    pub phase: f64,
}

impl AxisSpec {
    fn to_axis(self, field: &str) -> Result<SineAxis, ScenarioError> {
        for (name, v) in [
            ("offset", self.offset),
            ("rate", self.rate),
            ("amplitude", self.amplitude),
            ("phase", self.phase),
        ] {
            check_num(&format!("{field}.{name}"), v, Domain::Finite)?;
        }
        let omega = match self.period {
            Some(p) => {
                check_num(&format!("{field}.period"), p, Domain::Positive)?;
                std::f64::consts::TAU / p
            }
            None if self.amplitude != 0.0 => {
                return Err(invalid(
                    format!("{field}.period"),
                    "required when amplitude is not 0",
                ))
            }
            None => 0.0,
        };
        Ok(SineAxis {
            offset: self.offset,
            rate: self.rate,
            amplitude: self.amplitude,
            omega,
            phase: self.phase,
        })
    }
}

/// One axis of a leader path: a table (see [`AxisSpec`]), a formula of `t`, or a number.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum AxisSource {
    /// `x = "0.6*t + 21"`: a formula of t, differentiated symbolically.
    Formula(String),
    /// `x = { rate = 0.6 }`.
    Sine(AxisSpec),
}

impl<'de> Deserialize<'de> for AxisSource {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = AxisSource;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a formula of t (a string), a number, or a table {offset, rate, amplitude, period, phase}")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<AxisSource, E> {
                Ok(AxisSource::Formula(v.to_string()))
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<AxisSource, E> {
                Ok(AxisSource::Sine(AxisSpec {
                    offset: v,
                    ..Default::default()
                }))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<AxisSource, E> {
                self.visit_f64(v as f64)
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                map: A,
            ) -> Result<AxisSource, A::Error> {
                AxisSpec::deserialize(serde::de::value::MapAccessDeserializer::new(map))
                    .map(AxisSource::Sine)
            }
        }
        d.deserialize_any(V)
    }
}

/// A leader trajectory of the paper's Table 2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LeaderPreset {
    /// L#6: x = 0.6t, y = 280 sin(πt/560), z = −0.25t + 11.
    PaperL6,
    /// L#7: x = 0.6t, y = 280 sin(πt/560) + 14√3, z = −0.25t − 31.
    PaperL7,
    /// L#8: x = 0.6t + 21, y = 280 sin(πt/560) − 7√3, z = −0.25t − 31.
    PaperL8,
    /// L#9: x = 0.6t − 21, y = 280 sin(πt/560) − 7√3, z = −0.25t − 31.
    PaperL9,
}

/// `[[leaders]]`: a preset, or x, y, z (each a table, a formula of t, or a number).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LeaderSpec {
    /// Unique name.
    pub name: String,
    /// A Table 2 trajectory (instead of x, y, z).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub preset: Option<LeaderPreset>,
    /// x(t)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x: Option<AxisSource>,
    /// y(t)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub y: Option<AxisSource>,
    /// z(t)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub z: Option<AxisSource>,
}

/// One axis of a resolved leader path.
#[derive(Debug, Clone)]
enum AxisFn {
    Sine(SineAxis),
    Formula(Box<crate::expr::FormulaAxis>),
}

/// A resolved leader path: three axes, each a sine axis or a formula with exact derivatives.
#[derive(Debug, Clone)]
pub struct LeaderPath {
    axes: [AxisFn; 3],
}

impl shoal_core::leader::Path for LeaderPath {
    fn sample(&self, t: f64) -> shoal_core::leader::PathSample {
        let mut out = [(0.0, 0.0, 0.0); 3];
        for (o, a) in out.iter_mut().zip(&self.axes) {
            *o = match a {
                AxisFn::Sine(s) => s.eval(t),
                AxisFn::Formula(f) => f.eval(t),
            };
        }
        shoal_core::leader::PathSample {
            p: shoal_core::Vec3::new(out[0].0, out[1].0, out[2].0),
            v: shoal_core::Vec3::new(out[0].1, out[1].1, out[2].1),
            a: shoal_core::Vec3::new(out[0].2, out[1].2, out[2].2),
        }
    }
}

impl LeaderSpec {
    /// Resolves the path; errors name the leader and the axis.
    pub fn path(&self) -> Result<LeaderPath, ScenarioError> {
        let name = &self.name;
        let axes = [&self.x, &self.y, &self.z];
        match (self.preset, axes.iter().any(|a| a.is_some())) {
            (Some(_), true) => Err(invalid(
                format!("leaders[{name}].preset"),
                "give either a preset or x, y, z, not both",
            )),
            (Some(p), false) => {
                let idx = match p {
                    LeaderPreset::PaperL6 => 0,
                    LeaderPreset::PaperL7 => 1,
                    LeaderPreset::PaperL8 => 2,
                    LeaderPreset::PaperL9 => 3,
                };
                let sp = SinePath::paper_leaders()[idx];
                Ok(LeaderPath {
                    axes: [AxisFn::Sine(sp.x), AxisFn::Sine(sp.y), AxisFn::Sine(sp.z)],
                })
            }
            (None, _) => {
                let mut out = Vec::with_capacity(3);
                for (axis, src) in ["x", "y", "z"].iter().zip(axes) {
                    let field = format!("leaders[{name}].{axis}");
                    out.push(match src {
                        None => {
                            return Err(invalid(field, "required (or give a preset)"));
                        }
                        Some(AxisSource::Sine(a)) => AxisFn::Sine(a.to_axis(&field)?),
                        Some(AxisSource::Formula(text)) => AxisFn::Formula(Box::new(
                            crate::expr::FormulaAxis::new(text).map_err(|e| invalid(field, e))?,
                        )),
                    });
                }
                let [x, y, z]: [AxisFn; 3] = out.try_into().expect("three axes");
                Ok(LeaderPath { axes: [x, y, z] })
            }
        }
    }
}

/// `[[followers]]`.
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

/// `[graph]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraphSpec {
    /// Lines `"RECEIVER <- SENDER, SENDER, …"`; a sender may carry a weight, `"F2*0.5"`.
    pub edges: Vec<String>,
}

/// `claims.observer`: the disturbance-observer claim.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObserverClaim {
    /// Which follower.
    pub follower: String,
    /// Which channel of Q: x, y, z, theta or psi.
    pub channel: String,
    /// From when (s).
    pub after: f64,
    /// Bound on |ω3 − Q| in that channel.
    pub bound: f64,
}

/// `[claims]`: what a run is expected to show (for the paper: SPEC §6). Each is optional.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Claims {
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
    pub observer: Option<ObserverClaim>,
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

impl Claims {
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

    /// From when no input may saturate (`saturation_free_after`, or 40 s).
    pub fn saturation_free_time(&self) -> f64 {
        self.saturation_free_after
            .unwrap_or(Self::DEFAULT_CONTAINMENT_AFTER)
    }
}

impl Default for Claims {
    fn default() -> Self {
        Claims {
            ec0: BTreeMap::new(),
            ec0_tolerance: default_ec0_tol(),
            containment_after: None,
            containment_bound: None,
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

/// A complete scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name (used in output).
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// `[simulation]`
    pub simulation: Simulation,
    /// `[controller]`
    pub controller: ControllerSpec,
    /// `[vehicles.NAME]`
    pub vehicles: BTreeMap<String, VehicleSpec>,
    /// `[disturbance]` (the paper's by default)
    #[serde(default)]
    pub disturbance: DisturbanceSpec,
    /// `[[leaders]]`
    pub leaders: Vec<LeaderSpec>,
    /// `[[followers]]`
    pub followers: Vec<FollowerSpec>,
    /// `[graph]`
    pub graph: GraphSpec,
    /// `[claims]`
    #[serde(default)]
    pub claims: Claims,
    /// `[sweep]`: the Monte Carlo study of `shoal sweep` (optional).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sweep: Option<crate::sweep::SweepSpec>,
}

#[derive(Clone, Copy)]
enum Domain {
    Finite,
    Positive,
    NonNegative,
}

fn check_num(field: &str, v: f64, d: Domain) -> Result<(), ScenarioError> {
    if !v.is_finite() {
        return Err(invalid(field, format!("must be a finite number, got {v}")));
    }
    match d {
        Domain::Positive if v <= 0.0 => Err(invalid(field, format!("must be > 0, got {v}"))),
        Domain::NonNegative if v < 0.0 => Err(invalid(field, format!("must be ≥ 0, got {v}"))),
        _ => Ok(()),
    }
}

fn check_vec(field: &str, v: &Vec5, d: Domain) -> Result<(), ScenarioError> {
    for (i, &x) in v.iter().enumerate() {
        check_num(&format!("{field}[{i}]"), x, d)?;
    }
    Ok(())
}

/// A scenario that passed validation, with everything resolved to core types.
#[derive(Debug, Clone)]
pub struct Validated {
    /// The source scenario.
    pub scenario: Scenario,
    /// The graph.
    pub topology: Topology,
    /// W = −L2⁻¹L1 (N×M), checked: ≥ 0 with unit row sums.
    pub weights: nalgebra::DMatrix<f64>,
    /// Controller gains.
    pub gains: Gains,
    /// Controller options.
    pub options: ControllerOptions,
    /// Per follower: (nominal, true) parameters.
    pub models: Vec<(VehicleParams, VehicleParams)>,
    /// Leader paths.
    pub paths: Vec<Arc<dyn shoal_core::leader::Path>>,
    /// Per follower: the disturbance acting on its plant.
    pub disturbances: Vec<Arc<dyn shoal_core::disturbance::DisturbanceModel>>,
    /// Number of steps: horizon / dt, rounded.
    pub steps: u64,
    /// Record every this many steps.
    pub record_stride: u64,
}

impl Validated {
    /// The followers' names, in scenario order.
    pub fn follower_names(&self) -> Vec<String> {
        self.scenario
            .followers
            .iter()
            .map(|f| f.name.clone())
            .collect()
    }
}

impl Scenario {
    /// The embedded paper scenario.
    pub fn paper() -> Self {
        Self::from_toml(PAPER_TOML).expect("the embedded paper scenario parses")
    }

    /// Parses TOML. Unknown fields, wrong types and missing fields are errors naming them.
    pub fn from_toml(text: &str) -> Result<Self, ScenarioError> {
        toml::from_str(text).map_err(|e| ScenarioError::Parse(e.to_string()))
    }

    /// Parses and validates TOML; validation errors carry the line and column of the field.
    pub fn validated_from_toml(text: &str) -> Result<Validated, ScenarioError> {
        Self::from_toml(text)?
            .validate()
            .map_err(|e| e.locate_in(text))
    }

    /// Serialises back to TOML (for summaries).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// Checks every value and resolves the scenario.
    pub fn validate(&self) -> Result<Validated, ScenarioError> {
        let sim = &self.simulation;
        check_num("simulation.dt", sim.dt, Domain::Positive)?;
        check_num("simulation.horizon", sim.horizon, Domain::Positive)?;
        check_num(
            "simulation.record_every",
            sim.record_every,
            Domain::Positive,
        )?;
        let steps_f = (sim.horizon / sim.dt).round();
        if !(1.0..=1e12).contains(&steps_f) {
            return Err(invalid(
                "simulation.horizon",
                format!("horizon / dt = {steps_f} steps is out of range (1 to 1e12)"),
            ));
        }
        let stride_f = sim.record_every / sim.dt;
        if stride_f < 1.0 - 1e-9 || (stride_f - stride_f.round()).abs() > 1e-6 {
            return Err(invalid(
                "simulation.record_every",
                format!("must be a whole multiple of dt = {} s", sim.dt),
            ));
        }

        let c = &self.controller;
        for (name, v) in [
            ("delta1", c.delta1),
            ("delta2", c.delta2),
            ("beta1", c.beta1),
            ("beta2", c.beta2),
            ("eps_d", c.eps_d),
        ] {
            check_num(&format!("controller.{name}"), v, Domain::Positive)?;
        }
        check_num("controller.b", c.b, Domain::NonNegative)?;
        for (name, v) in [
            ("c", c.c),
            ("h1", c.h1),
            ("h2", c.h2),
            ("h3", c.h3),
            ("h4", c.h4),
            ("tau_max", c.tau_max),
        ] {
            check_vec(
                &format!("controller.{name}"),
                &v.to_vec5(),
                Domain::Positive,
            )?;
        }

        // names: unique across leaders and followers
        let mut seen: HashMap<&str, &str> = HashMap::new();
        for (kind, name) in self
            .leaders
            .iter()
            .map(|l| ("leaders", l.name.as_str()))
            .chain(
                self.followers
                    .iter()
                    .map(|f| ("followers", f.name.as_str())),
            )
        {
            if name.is_empty() || name.contains(['<', ',', '*']) || name.trim() != name {
                return Err(invalid(
                    format!("{kind}[{name:?}].name"),
                    "names must be non-empty, without spaces at the ends, and contain no '<', ',' or '*'",
                ));
            }
            if let Some(prev) = seen.insert(name, kind) {
                return Err(invalid(
                    format!("{kind}[{name}].name"),
                    format!("duplicate name {name:?} (already used in {prev})"),
                ));
            }
        }
        if self.leaders.is_empty() {
            return Err(invalid("leaders", "at least one leader is required"));
        }
        if self.followers.is_empty() {
            return Err(invalid("followers", "at least one follower is required"));
        }

        let mut vehicle_params = BTreeMap::new();
        for (name, v) in &self.vehicles {
            vehicle_params.insert(name.as_str(), v.params(&format!("vehicles.{name}"))?);
        }
        let lookup = |field: String, key: &str| {
            vehicle_params.get(key).copied().ok_or_else(|| {
                invalid(
                    field,
                    format!(
                        "unknown vehicle {key:?}; [vehicles] defines {}",
                        vehicle_params
                            .keys()
                            .copied()
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                )
            })
        };
        let mut models = Vec::with_capacity(self.followers.len());
        for f in &self.followers {
            let nominal = lookup(format!("followers[{}].vehicle", f.name), &f.vehicle)?;
            let truth = match &f.true_vehicle {
                Some(tv) => lookup(format!("followers[{}].true_vehicle", f.name), tv)?,
                None => nominal,
            };
            models.push((nominal, truth));
            let eta0 = Vec5::from(f.eta0);
            check_vec(
                &format!("followers[{}].eta0", f.name),
                &eta0,
                Domain::Finite,
            )?;
            check_vec(
                &format!("followers[{}].nu0", f.name),
                &Vec5::from(f.nu0),
                Domain::Finite,
            )?;
            if eta0[3].cos() < shoal_core::kinematics::MIN_COS_PITCH {
                return Err(invalid(
                    format!("followers[{}].eta0", f.name),
                    format!(
                        "initial pitch θ = {}° must satisfy |θ| < 90°",
                        eta0[3].to_degrees()
                    ),
                ));
            }
        }

        let mut paths: Vec<Arc<dyn shoal_core::leader::Path>> =
            Vec::with_capacity(self.leaders.len());
        for l in &self.leaders {
            let path = l.path()?;
            // the heading must exist over the whole horizon: probe the path once per second
            let n_probe = (sim.horizon.ceil() as usize).clamp(1, 100_000);
            for i in 0..=n_probe {
                let t = sim.horizon * i as f64 / n_probe as f64;
                let sample = shoal_core::leader::Path::sample(&path, t);
                let finite = sample
                    .p
                    .iter()
                    .chain(sample.v.iter())
                    .chain(sample.a.iter())
                    .all(|v| v.is_finite());
                if !finite {
                    return Err(invalid(
                        format!("leaders[{}]", l.name),
                        format!("the path is not finite at t = {t} s"),
                    ));
                }
                if let Err(e) = shoal_core::leader::leader_state(&sample, t, None) {
                    return Err(invalid(format!("leaders[{}]", l.name), e.to_string()));
                }
            }
            paths.push(Arc::new(path));
        }

        let topology = self.topology()?;
        let weights = topology.containment_weights()?;

        let shared = self.disturbance.model("disturbance")?;
        let mut disturbances = Vec::with_capacity(self.followers.len());
        for f in &self.followers {
            disturbances.push(match &f.disturbance {
                Some(d) => d.model(&format!("followers[{}].disturbance", f.name))?,
                None => shared.clone(),
            });
        }

        self.validate_claims()?;

        Ok(Validated {
            scenario: self.clone(),
            topology,
            weights,
            gains: c.gains(),
            options: c.options(),
            models,
            paths,
            disturbances,
            steps: steps_f as u64,
            record_stride: stride_f.round() as u64,
        })
    }

    fn validate_claims(&self) -> Result<(), ScenarioError> {
        let cl = &self.claims;
        check_num("claims.ec0_tolerance", cl.ec0_tolerance, Domain::Positive)?;
        check_num(
            "claims.settle_tolerance",
            cl.settle_tolerance,
            Domain::Positive,
        )?;
        for (name, v) in [
            ("containment_after", cl.containment_after),
            ("estimation_after", cl.estimation_after),
            ("saturation_free_after", cl.saturation_free_after),
        ] {
            if let Some(v) = v {
                check_num(&format!("claims.{name}"), v, Domain::NonNegative)?;
            }
        }
        for (name, v) in [
            ("containment_bound", cl.containment_bound),
            ("estimation_bound", cl.estimation_bound),
        ] {
            if let Some(v) = v {
                check_num(&format!("claims.{name}"), v, Domain::Positive)?;
            }
        }
        if cl.saturation_windows.is_empty()
            || cl.saturation_windows.windows(2).any(|w| w[0] >= w[1])
            || cl.saturation_windows.iter().any(|t| !t.is_finite())
        {
            return Err(invalid(
                "claims.saturation_windows",
                "must be a non-empty, strictly increasing list of finite start times",
            ));
        }
        if let Some(r) = &cl.saturation_share_reference {
            if r.len() != cl.saturation_windows.len() {
                return Err(invalid(
                    "claims.saturation_share_reference",
                    "needs one value per entry of saturation_windows",
                ));
            }
        }
        for name in cl.ec0.keys() {
            if !self.followers.iter().any(|f| &f.name == name) {
                return Err(invalid(format!("claims.ec0.{name}"), "names no follower"));
            }
        }
        if let Some(o) = &cl.observer {
            if !self.followers.iter().any(|f| f.name == o.follower) {
                return Err(invalid(
                    "claims.observer.follower",
                    format!("{:?} names no follower", o.follower),
                ));
            }
            if channel_index(&o.channel).is_none() {
                return Err(invalid(
                    "claims.observer.channel",
                    format!("{:?} is not one of x, y, z, theta, psi", o.channel),
                ));
            }
        }
        Ok(())
    }

    /// Parses `[graph].edges` into a [`Topology`] (Assumption 1 checked).
    pub fn topology(&self) -> Result<Topology, ScenarioError> {
        let follower_index: HashMap<&str, usize> = self
            .followers
            .iter()
            .enumerate()
            .map(|(i, f)| (f.name.as_str(), i))
            .collect();
        let leader_index: HashMap<&str, usize> = self
            .leaders
            .iter()
            .enumerate()
            .map(|(i, l)| (l.name.as_str(), i))
            .collect();
        let mut in_edges: Vec<Vec<InEdge>> = vec![Vec::new(); self.followers.len()];
        for (line_no, line) in self.graph.edges.iter().enumerate() {
            let field = format!("graph.edges[{line_no}]");
            let (to, from) = line.split_once("<-").ok_or_else(|| {
                invalid(
                    &field,
                    format!("{line:?}: expected \"RECEIVER <- SENDER, SENDER, ...\""),
                )
            })?;
            let to = to.trim();
            let k = match (follower_index.get(to), leader_index.get(to)) {
                (Some(&k), _) => k,
                (None, Some(_)) => {
                    return Err(invalid(
                        &field,
                        format!("{line:?}: {to} is a leader; leaders receive from nobody"),
                    ))
                }
                (None, None) => {
                    return Err(invalid(&field, format!("{line:?}: unknown vehicle {to:?}")))
                }
            };
            for sender in from.split(',') {
                let sender = sender.trim();
                if sender.is_empty() {
                    return Err(invalid(&field, format!("{line:?}: empty sender name")));
                }
                let (name, weight) = match sender.split_once('*') {
                    Some((n, w)) => (
                        n.trim(),
                        w.trim().parse::<f64>().map_err(|_| {
                            invalid(
                                &field,
                                format!("{line:?}: weight {:?} is not a number", w.trim()),
                            )
                        })?,
                    ),
                    None => (sender, 1.0),
                };
                let node = match (follower_index.get(name), leader_index.get(name)) {
                    (Some(&i), _) => Node::Follower(i),
                    (None, Some(&j)) => Node::Leader(j),
                    (None, None) => {
                        return Err(invalid(
                            &field,
                            format!("{line:?}: unknown vehicle {name:?}"),
                        ))
                    }
                };
                in_edges[k].push(InEdge { from: node, weight });
            }
        }
        Ok(Topology::new(
            self.followers.iter().map(|f| f.name.clone()).collect(),
            self.leaders.iter().map(|l| l.name.clone()).collect(),
            in_edges,
        )?)
    }
}

/// Index of an η channel name (`x`, `y`, `z`, `theta`, `psi`).
pub fn channel_index(name: &str) -> Option<usize> {
    shoal_core::ETA_CHANNELS.iter().position(|&c| c == name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_scenario_is_valid_and_matches_spec() {
        let v = Scenario::paper().validate().unwrap();
        assert_eq!(v.steps, 550_000);
        assert_eq!(v.record_stride, 100);
        assert_eq!(v.gains, Gains::paper());
        assert_eq!(v.topology, Topology::paper_fig3());
        assert_eq!(v.scenario.disturbance.builtin(), Some(Disturbance::paper()));
        assert_eq!(v.disturbances.len(), 5);
        let spec = SinePath::paper_leaders();
        for (p, s) in v.paths.iter().zip(spec.iter()) {
            for &t in &[0.0, 123.4, 550.0] {
                let (a, b) = (p.sample(t), shoal_core::leader::Path::sample(s, t));
                assert!((a.p - b.p).abs().max() < 1e-12);
                assert!((a.v - b.v).abs().max() < 1e-14);
            }
        }
    }

    fn with(edit: impl FnOnce(&mut Scenario)) -> Result<Validated, ScenarioError> {
        let mut s = Scenario::paper();
        edit(&mut s);
        s.validate()
    }

    #[test]
    fn bad_values_name_their_field() {
        type Edit = Box<dyn FnOnce(&mut Scenario)>;
        let cases: Vec<(Edit, &str)> = vec![
            (Box::new(|s| s.simulation.dt = 0.0), "simulation.dt"),
            (
                Box::new(|s| s.simulation.horizon = -1.0),
                "simulation.horizon",
            ),
            (
                Box::new(|s| s.controller.delta1 = f64::NAN),
                "controller.delta1",
            ),
            (
                Box::new(|s| s.controller.h2 = Diag::Vector([1.7, 1.7, -1.0, 1.7, 1.7])),
                "controller.h2[2]",
            ),
            (
                Box::new(|s| s.followers[2].eta0[3] = 1.6),
                "followers[F3].eta0",
            ),
            (
                Box::new(|s| s.followers[1].vehicle = "sub".into()),
                "followers[F2].vehicle",
            ),
            (
                Box::new(|s| s.followers[4].name = "L6".into()),
                "duplicate name",
            ),
            (
                Box::new(|s| s.graph.edges[0] = "F1 <- F2, L66".into()),
                "unknown vehicle \"L66\"",
            ),
            (
                Box::new(|s| s.graph.edges[0] = "L6 <- F2".into()),
                "L6 is a leader",
            ),
            (
                Box::new(|s| s.simulation.record_every = 0.0015),
                "simulation.record_every",
            ),
        ];
        for (edit, needle) in cases {
            let msg = with(edit).unwrap_err().to_string();
            assert!(msg.contains(needle), "{msg:?} does not mention {needle:?}");
        }
    }

    #[test]
    fn unreachable_follower_is_named_in_the_error() {
        // F5 listening to F4 only is fine: F4 hears L8
        assert!(with(|s| s.graph.edges[4] = "F5 <- F4".into()).is_ok());
        // F4 and F5 listening only to each other are cut off from every leader
        let msg = with(|s| {
            s.graph.edges[3] = "F4 <- F5".into();
            s.graph.edges[4] = "F5 <- F4".into();
        })
        .unwrap_err()
        .to_string();
        assert!(msg.contains("F4, F5"), "{msg}");
    }

    #[test]
    fn to_toml_round_trips() {
        let mut scenarios = vec![Scenario::paper()];
        scenarios.push(crate::gen::random_fleet(&crate::gen::FleetSpec::default()));
        let mut with_formula = Scenario::paper();
        with_formula.disturbance = DisturbanceSpec::Formula {
            u: "0.5*sgn(u)".into(),
            v: "0".into(),
            w: "sin(t)".into(),
            q: "0".into(),
            r: "0".into(),
        };
        with_formula.followers[0].disturbance = Some(DisturbanceSpec::None);
        scenarios.push(with_formula);
        for s in scenarios {
            let text = s.to_toml();
            assert!(!text.is_empty(), "{} did not serialise", s.name);
            assert_eq!(Scenario::from_toml(&text).unwrap(), s, "{}", s.name);
        }
    }

    #[test]
    fn a_follower_may_override_the_disturbance() {
        let text = PAPER_TOML.replacen(
            "name = \"F2\"\nvehicle = \"auv\"",
            "name = \"F2\"\nvehicle = \"auv\"\ndisturbance = { model = \"none\" }",
            1,
        );
        let v = Scenario::validated_from_toml(&text).unwrap();
        let nu = Vec5::new(1.0, 1.0, 1.0, 1.0, 1.0);
        assert_eq!(v.disturbances[1].force(3.0, &nu), Vec5::zeros());
        assert_eq!(
            v.disturbances[0].force(3.0, &nu),
            Disturbance::paper().force(3.0, &nu)
        );
    }

    #[test]
    fn unknown_field_is_a_parse_error_naming_it() {
        let text = PAPER_TOML.replace("delta1 = 5.0", "delta_1 = 5.0");
        let msg = Scenario::from_toml(&text).unwrap_err().to_string();
        assert!(msg.contains("delta_1"), "{msg}");
        assert!(msg.contains("line"), "{msg}");
    }
}
