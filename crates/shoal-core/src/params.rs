//! The parameters of one follower's controller: the gains of Table 3 and the named variant
//! options where the printed scheme is defective or where an ablation removes a block.
//!
//! [`ControllerParams`] is declared once and serves everywhere: it is the `[controller]` table of
//! a scenario file (serde), each block of [`crate::blocks`] is built from its own fields, and the
//! option enums are the command line's values (with the `clap` feature).
//!
//! Matrix gains of the paper (C, H1–H4) are diagonal here, stored as 5-vectors: Table 3 uses
//! scalar multiples of I5, and a diagonal gain keeps λmin and ‖·‖ trivial to check. In a file a
//! diagonal gain is one number (that multiple of I5) or five (the diagonal).

use crate::Vec5;
use serde::{Deserialize, Serialize};

/// Gains and options of one follower's controller (Table 3 of the paper, and the variants).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerParams {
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
    #[serde(with = "diag")]
    pub c: Vec5,
    /// diag(H1) of the virtual control (21).
    #[serde(with = "diag")]
    pub h1: Vec5,
    /// diag(H2) of the control law (34); Theorem 3 needs λmin(H2) > 3/2.
    #[serde(with = "diag")]
    pub h2: Vec5,
    /// diag(H3) of the control law (34).
    #[serde(with = "diag")]
    pub h3: Vec5,
    /// diag(H4) of the auxiliary system (35); Theorem 3 needs λmin(H4) > ½‖H3‖² + ½.
    #[serde(with = "diag")]
    pub h4: Vec5,
    /// Input bounds τ_max per channel [u, v, w, q, r] of the saturation (3).
    #[serde(with = "diag")]
    pub tau_max: Vec5,
    /// What the virtual control (21) feeds forward (default: `xhat2`, the repair).
    #[serde(default)]
    pub alpha_feedforward: AlphaFeedforward,
    /// The shape of the virtual control (21) in e1 (default: `linear`, as printed).
    #[serde(default)]
    pub virtual_control: VirtualControlForm,
    /// Per channel, the bound of the feedback part of α with `virtual_control = "bounded"`
    /// (m/s for x, y, z; rad/s for θ, ψ; `inf`: that channel unbounded). Ignored by the linear
    /// form.
    #[serde(with = "bound", default = "default_alpha_bound")]
    pub alpha_bound: Vec5,
    /// What the velocity error (22) is taken against (default: `alpha`, the paper's form).
    #[serde(default)]
    pub e2_reference: E2Reference,
    /// Which auxiliary system (35) runs (default: `paper`).
    #[serde(default)]
    pub auxiliary: AuxiliaryVariant,
    /// Which disturbance observer runs (default: the super-twisting observer (26)).
    #[serde(default)]
    pub observer: ObserverVariant,
    /// Where the α̇ of (34) comes from (default: the tracking differentiator (24)).
    #[serde(default)]
    pub alpha_derivative: AlphaDerivative,
    /// Where the desired position comes from (default: the distributed estimator (9)).
    #[serde(default)]
    pub reference: Reference,
    /// Where the estimator (9) starts (default: `zero`, the paper's x̂(0) = 0).
    #[serde(default)]
    pub estimator_start: EstimatorStart,
    /// How a step of the estimator (9) takes its sign terms (default: `explicit`, as printed).
    #[serde(default)]
    pub estimator_step: EstimatorStep,
}

impl ControllerParams {
    /// Table 3 of the paper: δ1 = δ2 = 5, β1 = β2 = 2, ε_d = 8, b = 0.01, C = 5 I, H1 = 5 I,
    /// H2 = 1.7 I, H3 = 0.5 I, H4 = I, τ_max = 300 in all five channels; the default options
    /// (α fed forward with x̂2, which the printed α needs to converge at all: docs/paper.md).
    pub fn paper() -> Self {
        ControllerParams {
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
            alpha_feedforward: AlphaFeedforward::default(),
            virtual_control: VirtualControlForm::default(),
            alpha_bound: default_alpha_bound(),
            e2_reference: E2Reference::default(),
            auxiliary: AuxiliaryVariant::default(),
            observer: ObserverVariant::default(),
            alpha_derivative: AlphaDerivative::default(),
            reference: Reference::default(),
            estimator_start: EstimatorStart::default(),
            estimator_step: EstimatorStep::default(),
        }
    }

    /// Table 3 with the scheme exactly as printed (raw α, e2 = x2 − α, the printed (35)), which
    /// chatters, stays saturated and does not converge (docs/paper.md).
    pub fn paper_literal() -> Self {
        ControllerParams {
            alpha_feedforward: AlphaFeedforward::Raw,
            virtual_control: VirtualControlForm::Linear,
            e2_reference: E2Reference::Alpha,
            auxiliary: AuxiliaryVariant::Paper,
            estimator_start: EstimatorStart::Zero,
            estimator_step: EstimatorStep::Explicit,
            ..Self::paper()
        }
    }

    /// Every number with its name as in a scenario file (diagonal gains once per entry, as
    /// `h2[2]`), for range checks that name the field.
    pub fn numbers(&self) -> impl Iterator<Item = (String, f64)> + '_ {
        let scalars = [
            ("delta1", self.delta1),
            ("delta2", self.delta2),
            ("beta1", self.beta1),
            ("beta2", self.beta2),
            ("eps_d", self.eps_d),
            ("b", self.b),
        ]
        .into_iter()
        .map(|(n, v)| (n.to_string(), v));
        let diagonals = [
            ("c", &self.c),
            ("h1", &self.h1),
            ("h2", &self.h2),
            ("h3", &self.h3),
            ("h4", &self.h4),
            ("tau_max", &self.tau_max),
            ("alpha_bound", &self.alpha_bound),
        ]
        .into_iter()
        .flat_map(|(n, v)| {
            v.iter()
                .enumerate()
                .map(move |(i, x)| (format!("{n}[{i}]"), *x))
        });
        scalars.chain(diagonals)
    }
}

// The option enums: snake_case in scenario files and, with the `clap` feature, the same
// spelling on the command line (the kebab-case spelling is accepted there too).

/// What the virtual control (21) feeds forward.
///
/// The printed α = −H1 e1 + x̂̇1 feeds the estimator's δ1·sgn(·) switching straight into e2 and
/// τ_s: 70 % of the inputs stay saturated and the fleet never converges. The authors' smooth
/// logged inputs show they did not run that form.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[cfg_attr(feature = "clap", value(rename_all = "snake_case"))]
pub enum AlphaFeedforward {
    /// Paper-literal: α = −H1 e1 + x̂̇1 (chatters at the switching frequency).
    Raw,
    /// Repair: α = −H1 e1 + x̂2, the estimator's smooth velocity estimate.
    #[default]
    Xhat2,
}

/// The default bound of the bounded virtual control: 0.8 m/s on x, y, z, none (+∞) on θ and ψ.
/// Chosen by measurement on the paper fleet's Monte Carlo study (docs/paper.md, "Pitching
/// over"): a bound on the attitude channels weakens the pitch recovery the bound is there for.
pub fn default_alpha_bound() -> Vec5 {
    Vec5::new(0.8, 0.8, 0.8, f64::INFINITY, f64::INFINITY)
}

/// The shape of the virtual control (21) in the position error e1.
///
/// The printed α = −H1 e1 + (feed-forward) is linear: a follower 5 m from its estimate is asked
/// for 25 m/s. Its thrusters saturate, it builds up surge and heave together, and the Munk moment
/// (m33 − m11)·u·w of a slender hull can then exceed what the saturated pitch input can oppose:
/// the vehicle pitches over (docs/paper.md, "Pitching over").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[cfg_attr(feature = "clap", value(rename_all = "snake_case"))]
pub enum VirtualControlForm {
    /// As printed: α = −H1 e1 + (feed-forward), and −e1 in (34).
    #[default]
    Linear,
    /// α = −σ(H1 e1) + (feed-forward), σ a smooth saturation at `alpha_bound` per channel, and
    /// −H1⁻¹σ(H1 e1) in place of −e1 in (34), which keeps (34)'s cancellation of the e1ᵀe2 cross
    /// term for the Lyapunov function Σ ∫σ/H1. σ is the identity while |H1 e1| ≤ alpha_bound / 2,
    /// so near convergence this is the linear form, bit for bit.
    Bounded,
}

/// Which signal the velocity error e2 = x2 − (·) of (22) is taken against.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[cfg_attr(feature = "clap", value(rename_all = "snake_case"))]
pub enum E2Reference {
    /// Paper-literal: e2 = x2 − α.
    #[default]
    Alpha,
    /// Repair: e2 = x2 − α_d, the tracking differentiator's filtered α (24).
    #[cfg_attr(feature = "clap", value(alias = "alpha-d"))]
    AlphaD,
}

/// Which auxiliary system (35) runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[cfg_attr(feature = "clap", value(rename_all = "snake_case"))]
pub enum AuxiliaryVariant {
    /// Paper-literal (35) with (γᵀ)⁺ = γ/‖γ‖², integrated by explicit Euler. Inert from
    /// γ(0) = 0; explosive when started on the ball.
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[cfg_attr(feature = "clap", value(rename_all = "snake_case"))]
pub enum ObserverVariant {
    /// The super-twisting observer (26).
    #[default]
    #[cfg_attr(feature = "clap", value(alias = "super-twisting"))]
    SuperTwisting,
    /// ω3 ≡ 0: no disturbance compensation (ablation).
    Off,
}

/// Where the α̇ of (34) comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[cfg_attr(feature = "clap", value(rename_all = "snake_case"))]
pub enum AlphaDerivative {
    /// The tracking differentiator (24).
    #[default]
    #[cfg_attr(feature = "clap", value(alias = "tracking-differentiator"))]
    TrackingDifferentiator,
    /// A backward difference (α_n − α_{n−1})/dt, 0 at the first step (ablation).
    #[cfg_attr(feature = "clap", value(alias = "backward-difference"))]
    BackwardDifference,
}

/// Where the desired position comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[cfg_attr(feature = "clap", value(rename_all = "snake_case"))]
pub enum Reference {
    /// The distributed estimator (9) over the graph.
    #[default]
    Distributed,
    /// η_d and η̇_d given exactly to every follower (a centralised baseline; ablation).
    Centralised,
}

/// Where the estimator (9) starts.
///
/// The paper starts every estimate at the origin, x̂1(0) = x̂2(0) = 0, wherever its follower is.
/// The estimates then cross the fleet's space in the first seconds to reach the desired points,
/// and every follower chases its own estimate from metres away: with the linear virtual control
/// (21) that chase is what pitches a slender vehicle over (docs/paper.md, "Pitching over").
/// Started at its follower's own state, an estimate travels only from where the follower is to
/// where it should be.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[cfg_attr(feature = "clap", value(rename_all = "snake_case"))]
pub enum EstimatorStart {
    /// As printed: x̂1(0) = x̂2(0) = 0.
    #[default]
    Zero,
    /// x̂1(0) = η(0) and x̂2(0) = η̇(0) = J(η(0))ν(0): the follower's own pose and velocity at its
    /// first step, so that e1(0) = 0.
    #[cfg_attr(feature = "clap", value(alias = "own-state"))]
    OwnState,
}

/// How one step of the estimator (9) takes its sign terms.
///
/// (9) is a sliding-mode law: in continuous time each estimate reaches its neighbours' consensus
/// in finite time and stays there. A step of explicit Euler evaluates sgn(·) at the step's start,
/// so near consensus every step moves the estimate by the full δ·dt, past the point where the sum
/// changes sign, and back: the estimates chatter in a cycle of several steps, and the followers
/// track the chattering. Taking the sign at the step's end instead (implicit Euler of the
/// set-valued sign, in the follower's own estimate, with its neighbours' messages carried
/// forward by their velocity) gives the same step wherever the sum keeps its sign over the
/// step, and otherwise lands the estimate on the point where it vanishes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[cfg_attr(feature = "clap", value(rename_all = "snake_case"))]
pub enum EstimatorStep {
    /// As printed, by explicit Euler: x̂̇ takes sgn(s) of the sums s of (9) at the step's start.
    #[default]
    Explicit,
    /// sgn(s) taken at the step's end: with d = Σ a the follower's in-weight, sgn(s) becomes
    /// sat(s⁺ / (d·δ·dt)), where s⁺ is the sum one step ahead (s1 + dt·s2 for x̂1, s2 for x̂2).
    /// Identical to `explicit` while |s⁺| > d·δ·dt.
    Implicit,
}

/// Serde form of a diagonal gain: one number (that multiple of I5) or five. Written back as one
/// number when all five entries are equal.
pub mod diag {
    use crate::Vec5;
    use serde::de::{self, SeqAccess, Visitor};
    use serde::{Deserializer, Serializer};

    /// Writes `v` as one number if its entries are equal, else as five.
    pub fn serialize<S: Serializer>(v: &Vec5, s: S) -> Result<S::Ok, S::Error> {
        if v.iter().all(|x| x.to_bits() == v[0].to_bits()) {
            s.serialize_f64(v[0])
        } else {
            let a: [f64; 5] = (*v).into();
            serde::Serialize::serialize(&a, s)
        }
    }

    /// Reads one number or an array of exactly five.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec5, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Vec5;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a number or an array of five numbers")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Vec5, E> {
                Ok(Vec5::repeat(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Vec5, E> {
                Ok(Vec5::repeat(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Vec5, E> {
                Ok(Vec5::repeat(v as f64))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Vec5, A::Error> {
                let mut out = [0.0; 5];
                for (i, slot) in out.iter_mut().enumerate() {
                    *slot = seq
                        .next_element()?
                        .ok_or_else(|| de::Error::invalid_length(i, &self))?;
                }
                if seq.next_element::<f64>()?.is_some() {
                    return Err(de::Error::invalid_length(6, &self));
                }
                Ok(Vec5::from(out))
            }
        }
        d.deserialize_any(V)
    }
}

/// Serde form of a per-channel bound: a diagonal ([`diag`]) whose entries may also be `+∞`,
/// written as the string `"inf"` (JSON has no infinity; TOML's bare `inf` is read too).
pub mod bound {
    use crate::Vec5;
    use serde::de::{self, Deserializer};
    use serde::{Deserialize, Serialize, Serializer};

    #[derive(Serialize, Deserialize)]
    #[serde(untagged)]
    enum Entry {
        Number(f64),
        Text(String),
    }

    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Form {
        One(Entry),
        Many(Vec<Entry>),
    }

    fn entry(x: f64) -> Entry {
        if x == f64::INFINITY {
            Entry::Text("inf".into())
        } else {
            Entry::Number(x)
        }
    }

    /// One entry if all five are equal, else five; `+∞` as `"inf"`.
    pub fn serialize<S: Serializer>(v: &Vec5, s: S) -> Result<S::Ok, S::Error> {
        if v.iter().all(|x| x.to_bits() == v[0].to_bits()) {
            entry(v[0]).serialize(s)
        } else {
            let a: Vec<Entry> = v.iter().map(|&x| entry(x)).collect();
            a.serialize(s)
        }
    }

    fn value<E: de::Error>(e: Entry) -> Result<f64, E> {
        match e {
            Entry::Number(x) => Ok(x),
            Entry::Text(t) if t == "inf" || t == "+inf" => Ok(f64::INFINITY),
            Entry::Text(t) => Err(E::custom(format!("{t:?}: expected a number or \"inf\""))),
        }
    }

    /// Reads one entry or an array of exactly five; an entry is a number or `"inf"`.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec5, D::Error> {
        let form = Form::deserialize(d).map_err(|_| {
            de::Error::custom("expected a number, \"inf\" or an array of five of them")
        })?;
        match form {
            Form::One(e) => value(e).map(Vec5::repeat),
            Form::Many(v) if v.len() == 5 => {
                let mut out = [0.0; 5];
                for (slot, e) in out.iter_mut().zip(v) {
                    *slot = value(e)?;
                }
                Ok(Vec5::from(out))
            }
            Form::Many(v) => Err(de::Error::custom(format!(
                "expected five entries, got {}",
                v.len()
            ))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The default bound (two infinite entries) survives JSON, which has no infinity, and TOML,
    /// in both directions; TOML's bare `inf` reads too.
    #[test]
    fn an_infinite_bound_round_trips_through_json_and_toml() {
        #[derive(Debug, PartialEq, Serialize, Deserialize)]
        struct B {
            #[serde(with = "bound")]
            v: Vec5,
        }
        let b = B {
            v: default_alpha_bound(),
        };
        let json = serde_json::to_string(&b).unwrap();
        assert_eq!(json, r#"{"v":[0.8,0.8,0.8,"inf","inf"]}"#);
        assert_eq!(serde_json::from_str::<B>(&json).unwrap(), b);
        let toml_text = toml::to_string(&b).unwrap();
        assert_eq!(toml::from_str::<B>(&toml_text).unwrap(), b);
        let bare: B = toml::from_str("v = [1, 2.5, 3, inf, inf]").unwrap();
        assert_eq!(
            bare.v,
            Vec5::new(1.0, 2.5, 3.0, f64::INFINITY, f64::INFINITY)
        );
        let one: B = serde_json::from_str(r#"{"v": "inf"}"#).unwrap();
        assert_eq!(one.v, Vec5::repeat(f64::INFINITY));
        assert_eq!(serde_json::to_string(&one).unwrap(), r#"{"v":"inf"}"#);
        for bad in [
            r#"{"v": "fast"}"#,
            r#"{"v": [1, 2, 3, 4]}"#,
            r#"{"v": null}"#,
        ] {
            assert!(serde_json::from_str::<B>(bad).is_err(), "{bad}");
        }
        // the whole parameter set through JSON, as summary.json stores it
        let p = ControllerParams::paper();
        let back: ControllerParams =
            serde_json::from_str(&serde_json::to_string(&p).unwrap()).unwrap();
        assert_eq!(back, p);
    }

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    struct One {
        #[serde(with = "diag")]
        g: Vec5,
    }

    #[test]
    fn a_diagonal_gain_reads_one_number_or_five_and_writes_back_the_same_value() {
        let one: One = serde_json::from_str(r#"{"g": 5}"#).unwrap();
        assert_eq!(one.g, Vec5::repeat(5.0));
        assert_eq!(serde_json::to_string(&one).unwrap(), r#"{"g":5.0}"#);
        let five: One = serde_json::from_str(r#"{"g": [1, 2, 3.5, 4, 5]}"#).unwrap();
        assert_eq!(five.g, Vec5::new(1.0, 2.0, 3.5, 4.0, 5.0));
        let back: One = serde_json::from_str(&serde_json::to_string(&five).unwrap()).unwrap();
        assert_eq!(back, five);
        for bad in [
            r#"{"g": [1, 2, 3, 4]}"#,
            r#"{"g": [1, 2, 3, 4, 5, 6]}"#,
            r#"{"g": "x"}"#,
        ] {
            assert!(serde_json::from_str::<One>(bad).is_err(), "{bad}");
        }
    }

    /// The printed scheme differs from the defaults in exactly its three printed forms.
    #[test]
    fn the_paper_literal_set_is_the_printed_scheme() {
        let literal = ControllerParams::paper_literal();
        assert_eq!(literal.alpha_feedforward, AlphaFeedforward::Raw);
        assert_eq!(literal.e2_reference, E2Reference::Alpha);
        assert_eq!(literal.auxiliary, AuxiliaryVariant::Paper);
        let back_to_defaults = ControllerParams {
            alpha_feedforward: AlphaFeedforward::default(),
            e2_reference: E2Reference::default(),
            auxiliary: AuxiliaryVariant::default(),
            ..literal
        };
        assert_eq!(back_to_defaults, ControllerParams::paper());
        assert_ne!(AlphaFeedforward::default(), AlphaFeedforward::Raw);
    }

    /// Integers, negative integers and decimals all read as a diagonal; a wrong type says what
    /// was expected.
    #[test]
    fn a_diagonal_gain_reads_every_kind_of_number() {
        for (text, v) in [("5", 5.0), ("-3", -3.0), ("2.5", 2.5)] {
            let one: One = serde_json::from_str(&format!("{{\"g\": {text}}}")).unwrap();
            assert_eq!(one.g, Vec5::repeat(v), "{text}");
        }
        let err = serde_json::from_str::<One>(r#"{"g": "x"}"#).unwrap_err();
        assert!(
            err.to_string()
                .contains("a number or an array of five numbers"),
            "{err}"
        );
    }

    #[test]
    fn numbers_name_every_gain_as_a_scenario_file_does() {
        let p = ControllerParams::paper();
        let names: Vec<String> = p.numbers().map(|(n, _)| n).collect();
        assert_eq!(names.len(), 6 + 7 * 5);
        assert_eq!(names[0], "delta1");
        assert!(names.contains(&"h2[2]".to_string()));
        let h2_2 = p.numbers().find(|(n, _)| n == "h2[2]").unwrap().1;
        assert_eq!(h2_2, 1.7);
    }
}
