//! The scenario: everything a run needs, as a typed, validated value.
//!
//! Scenarios are TOML files (`scenarios/*.toml`); the paper's Section 4 set-up is embedded as
//! [`PAPER_TOML`]. [`Scenario::from_toml`] parses (serde, unknown fields rejected) and
//! [`Scenario::validate`] checks every value, so a bad file fails before a run starts with an
//! error that names the field, vehicle or edge.

use serde::{Deserialize, Serialize};
use shoal_core::disturbance::{Disturbance, SignCosSin};
use shoal_core::gains::{
    AlphaFeedforward, AuxiliaryVariant, ControllerOptions, E2Reference, Gains,
};
use shoal_core::leader::{SineAxis, SinePath};
use shoal_core::plant::Integrator;
use shoal_core::topology::{InEdge, Node, Topology, TopologyError};
use shoal_core::vehicle::{Preset, VehicleParams};
use shoal_core::Vec5;
use std::collections::{BTreeMap, HashMap};

/// The paper scenario, byte for byte `scenarios/paper.toml`.
pub const PAPER_TOML: &str = include_str!("../../../scenarios/paper.toml");

/// An error in a scenario, naming what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    /// The TOML did not parse or did not match the format (toml's message has line and column).
    #[error("{0}")]
    Parse(String),
    /// A value is out of its domain.
    #[error("{field}: {problem}")]
    Invalid {
        /// Dotted path of the field, e.g. `controller.delta1` or `followers[F3].eta0`.
        field: String,
        /// What is wrong with it.
        problem: String,
    },
    /// The graph is malformed or violates Assumption 1.
    #[error("graph: {0}")]
    Graph(#[from] TopologyError),
}

fn invalid(field: impl Into<String>, problem: impl Into<String>) -> ScenarioError {
    ScenarioError::Invalid {
        field: field.into(),
        problem: problem.into(),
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
    /// SPEC §5.2: `paper` (default) or `off`.
    #[serde(default)]
    pub auxiliary: AuxiliaryVariant,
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
}

fn one() -> f64 {
    1.0
}

impl DisturbanceSpec {
    /// The core disturbance.
    pub fn disturbance(&self) -> Disturbance {
        match self {
            DisturbanceSpec::None => Disturbance::None,
            DisturbanceSpec::Paper { scale } => match Disturbance::paper() {
                Disturbance::SignCosSin(d) => {
                    Disturbance::SignCosSin(SignCosSin { scale: *scale, ..d })
                }
                other => other,
            },
            DisturbanceSpec::SignCosSin(d) => Disturbance::SignCosSin(*d),
        }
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

/// `[[leaders]]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LeaderSpec {
    /// Unique name.
    pub name: String,
    /// x(t)
    pub x: AxisSpec,
    /// y(t)
    pub y: AxisSpec,
    /// z(t)
    pub z: AxisSpec,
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
    /// Controller gains.
    pub gains: Gains,
    /// Controller options.
    pub options: ControllerOptions,
    /// Per follower: (nominal, true) parameters.
    pub models: Vec<(VehicleParams, VehicleParams)>,
    /// Leader paths.
    pub paths: Vec<SinePath>,
    /// Disturbance.
    pub disturbance: Disturbance,
    /// Number of steps: horizon / dt, rounded.
    pub steps: u64,
    /// Record every this many steps.
    pub record_stride: u64,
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

        let mut paths = Vec::with_capacity(self.leaders.len());
        for l in &self.leaders {
            let field = |axis: &str| format!("leaders[{}].{axis}", l.name);
            paths.push(SinePath {
                x: l.x.to_axis(&field("x"))?,
                y: l.y.to_axis(&field("y"))?,
                z: l.z.to_axis(&field("z"))?,
            });
        }

        let topology = self.topology()?;
        topology.containment_weights()?;

        let disturbance = self.disturbance.disturbance();
        if let Disturbance::SignCosSin(d) = &disturbance {
            check_num("disturbance.scale", d.scale, Domain::Finite)?;
            check_vec("disturbance.sign_amp", &d.sign_amp, Domain::Finite)?;
            check_vec("disturbance.cos_amp", &d.cos_amp, Domain::Finite)?;
            check_vec("disturbance.sin_amp", &d.sin_amp, Domain::Finite)?;
            check_num("disturbance.cos_period", d.cos_period, Domain::Positive)?;
            check_num("disturbance.sin_period", d.sin_period, Domain::Positive)?;
        }

        self.validate_claims()?;

        Ok(Validated {
            scenario: self.clone(),
            topology,
            gains: c.gains(),
            options: c.options(),
            models,
            paths,
            disturbance,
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
            let field = format!("graph.edges[{line_no}] ({line:?})");
            let (to, from) = line
                .split_once("<-")
                .ok_or_else(|| invalid(&field, "expected \"RECEIVER <- SENDER, SENDER, ...\""))?;
            let to = to.trim();
            let k = match (follower_index.get(to), leader_index.get(to)) {
                (Some(&k), _) => k,
                (None, Some(_)) => {
                    return Err(invalid(
                        &field,
                        format!("{to} is a leader; leaders receive from nobody"),
                    ))
                }
                (None, None) => return Err(invalid(&field, format!("unknown vehicle {to:?}"))),
            };
            for sender in from.split(',') {
                let sender = sender.trim();
                if sender.is_empty() {
                    return Err(invalid(&field, "empty sender name"));
                }
                let (name, weight) = match sender.split_once('*') {
                    Some((n, w)) => (
                        n.trim(),
                        w.trim().parse::<f64>().map_err(|_| {
                            invalid(&field, format!("weight {:?} is not a number", w.trim()))
                        })?,
                    ),
                    None => (sender, 1.0),
                };
                let node = match (follower_index.get(name), leader_index.get(name)) {
                    (Some(&i), _) => Node::Follower(i),
                    (None, Some(&j)) => Node::Leader(j),
                    (None, None) => {
                        return Err(invalid(&field, format!("unknown vehicle {name:?}")))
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
        assert_eq!(v.disturbance, Disturbance::paper());
        let spec = SinePath::paper_leaders();
        for (p, s) in v.paths.iter().zip(spec.iter()) {
            for &t in &[0.0, 123.4, 550.0] {
                let (a, b) = (
                    shoal_core::leader::Path::sample(p, t),
                    shoal_core::leader::Path::sample(s, t),
                );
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
    fn unknown_field_is_a_parse_error_naming_it() {
        let text = PAPER_TOML.replace("delta1 = 5.0", "delta_1 = 5.0");
        let msg = Scenario::from_toml(&text).unwrap_err().to_string();
        assert!(msg.contains("delta_1"), "{msg}");
        assert!(msg.contains("line"), "{msg}");
    }
}
