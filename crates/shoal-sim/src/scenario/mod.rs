//! The scenario file: everything a run needs, as TOML, and its resolution into a [`Model`].
//!
//! Scenarios are TOML files (`scenarios/*.toml`); the paper's Section 4 set-up is embedded as
//! [`PAPER_TOML`]. [`Scenario::from_toml`] parses (serde, unknown fields rejected) and
//! [`Scenario::validate`] resolves every table into the core's types — one module per table —
//! so a bad file fails before a run starts with an error that names the field, vehicle or edge.
//!
//! ```
//! use shoal_sim::Scenario;
//!
//! let model = Scenario::validated_from_toml(shoal_sim::PAPER_TOML)?;
//! assert_eq!(model.followers.len(), 5);
//! assert_eq!(model.simulation.steps, 550_000);
//! // a bad value is named, with its line and column
//! let bad = shoal_sim::PAPER_TOML.replace("delta1 = 5.0", "delta1 = -5.0");
//! let err = Scenario::validated_from_toml(&bad).unwrap_err();
//! assert!(err.to_string().starts_with("controller.delta1 (line"));
//! # Ok::<(), shoal_sim::ScenarioError>(())
//! ```

mod claims;
mod communication;
mod controller;
mod disturbance;
mod error;
mod followers;
mod graph;
mod leaders;
pub(crate) mod locate;
mod simulation;
mod sweep;
mod vehicles;

pub use claims::{channel_index, ClaimsSpec, ObserverClaimSpec};
pub use communication::{
    CommunicationSpec, DelaySpec, LeaderLinksSpec, LinkSpec, LossSpec, SendSpec,
};
pub use disturbance::DisturbanceSpec;
pub use error::ScenarioError;
pub use followers::FollowerSpec;
pub use graph::{GraphSpec, PhaseSpec};
pub use leaders::{AxisSource, AxisSpec, LeaderPath, LeaderPreset, LeaderSpec};
pub use simulation::SimulationSpec;
pub use sweep::SweepSpec;
pub use vehicles::VehicleSpec;

pub(crate) use error::invalid;

use crate::model::Model;
use serde::{Deserialize, Serialize};
use shoal_core::params::ControllerParams;
use std::collections::{BTreeMap, HashMap};

/// The paper scenario, byte for byte `scenarios/paper.toml`.
pub const PAPER_TOML: &str = include_str!("../../../../scenarios/paper.toml");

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
    pub simulation: SimulationSpec,
    /// `[controller]`: Table 3's gains and the variant options.
    pub controller: ControllerParams,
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
    /// `[communication]`: the network (absent: every message arrives at once, every step).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub communication: Option<CommunicationSpec>,
    /// `[claims]`
    #[serde(default)]
    pub claims: ClaimsSpec,
    /// `[sweep]`: the Monte Carlo study of `shoal sweep` (optional).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sweep: Option<SweepSpec>,
}

impl Scenario {
    /// The embedded paper scenario.
    pub fn paper() -> Self {
        match Self::from_toml(PAPER_TOML) {
            Ok(s) => s,
            // the file is part of the build and parsed by the tests
            Err(e) => unreachable!("the embedded paper scenario does not parse: {e}"),
        }
    }

    /// Parses TOML. Unknown fields, wrong types and missing fields are errors naming them.
    pub fn from_toml(text: &str) -> Result<Self, ScenarioError> {
        Ok(toml::from_str(text)?)
    }

    /// Parses and validates TOML; validation errors carry the line and column of the field.
    pub fn validated_from_toml(text: &str) -> Result<Model, ScenarioError> {
        Self::from_toml(text)?
            .validate()
            .map_err(|e| e.locate_in(text))
    }

    /// Serialises back to TOML (for summaries and generated files).
    pub fn to_toml(&self) -> Result<String, toml::ser::Error> {
        toml::to_string(self)
    }

    /// Checks every value and resolves the scenario into what a run needs.
    pub fn validate(&self) -> Result<Model, ScenarioError> {
        let simulation = self.simulation.resolve()?;
        controller::check(&self.controller)?;
        self.check_names()?;
        let models = vehicles::resolve(&self.vehicles)?;
        let shared = self.disturbance.model("disturbance")?;
        let followers = followers::resolve(&self.followers, &models, &shared)?;
        let leaders = leaders::resolve(&self.leaders, simulation.horizon)?;
        let graph = graph::resolve(&self.graph, &self.followers, &self.leaders, simulation.dt)?;
        let weights = graph.topology.containment_weights()?;
        let communication = match &self.communication {
            Some(c) => Some(c.resolve(&graph.topology, simulation.dt)?),
            None => None,
        };
        let claims = self.claims.resolve(&self.followers)?;
        Ok(Model {
            name: self.name.clone(),
            simulation,
            controller: self.controller.clone(),
            leaders,
            followers,
            topology: graph.topology,
            schedule: graph.schedule,
            range: graph.range,
            communication,
            weights,
            claims,
        })
    }

    /// Names: unique across leaders and followers, usable in edge lines; at least one of each.
    fn check_names(&self) -> Result<(), ScenarioError> {
        let mut seen: HashMap<&str, &str> = HashMap::new();
        for (kind, index, name) in self
            .leaders
            .iter()
            .enumerate()
            .map(|(i, l)| ("leaders", i, l.name.as_str()))
            .chain(
                self.followers
                    .iter()
                    .enumerate()
                    .map(|(i, f)| ("followers", i, f.name.as_str())),
            )
        {
            if name.is_empty() || name.contains(['<', ',', '*']) || name.trim() != name {
                return Err(invalid(
                    format!("{kind}[{name:?}].name"),
                    "names must be non-empty, without spaces at the ends, and contain no '<', ',' or '*'",
                ));
            }
            if let Some(prev) = seen.insert(name, kind) {
                // by index: the name would point at its first use, not at the duplicate
                return Err(invalid(
                    format!("{kind}[{index}].name"),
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
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shoal_core::disturbance::Disturbance;
    use shoal_core::leader::SinePath;
    use shoal_core::topology::Topology;
    use shoal_core::Vec5;

    #[test]
    fn paper_scenario_is_valid_and_matches_the_paper() {
        let v = Scenario::paper().validate().unwrap();
        assert_eq!(v.simulation.steps, 550_000);
        assert_eq!(v.simulation.record_stride, 100);
        assert_eq!(v.controller, ControllerParams::paper());
        assert_eq!(v.topology, Topology::paper_fig3());
        assert_eq!(v.followers.len(), 5);
        let nu = Vec5::new(0.3, -0.2, 0.0, 0.1, -0.4);
        for f in &v.followers {
            assert_eq!(
                f.disturbance.force(12.5, &nu),
                Disturbance::paper().force(12.5, &nu)
            );
        }
        let spec = SinePath::paper_leaders();
        for (l, s) in v.leaders.iter().zip(spec.iter()) {
            for &t in &[0.0, 123.4, 550.0] {
                let (a, b) = (l.path.sample(t), shoal_core::leader::Path::sample(s, t));
                assert!((a.p - b.p).abs().max() < 1e-12);
                assert!((a.v - b.v).abs().max() < 1e-14);
            }
        }
    }

    fn with(edit: impl FnOnce(&mut Scenario)) -> Result<Model, ScenarioError> {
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
                Box::new(|s| s.controller.h2 = Vec5::new(1.7, 1.7, -1.0, 1.7, 1.7)),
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
            let text = s.to_toml().unwrap();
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
        assert_eq!(v.followers[1].disturbance.force(3.0, &nu), Vec5::zeros());
        assert_eq!(
            v.followers[0].disturbance.force(3.0, &nu),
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
