//! `[[leaders]]`: the virtual leaders' paths, each a Table 2 preset or three axes (a table, a
//! formula of t, or a number), resolved into paths with exact derivatives.

use super::error::{check_num, invalid, Domain, ScenarioError};
use crate::model::LeaderModel;
use serde::{Deserialize, Serialize};
use shoal_core::leader::{SineAxis, SinePath};
use std::sync::Arc;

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

    fn position(&self, t: f64) -> shoal_core::Vec3 {
        let p = self.axes.each_ref().map(|a| match a {
            AxisFn::Sine(s) => s.position(t),
            AxisFn::Formula(f) => f.position(t),
        });
        shoal_core::Vec3::new(p[0], p[1], p[2])
    }

    /// Each axis's derivatives: a sine axis's rate, amplitude, ω and phase, a formula axis's
    /// derivative formulas (each parsed from its text, so equal texts evaluate alike).
    fn motion_key(&self) -> Option<String> {
        let keys = self.axes.each_ref().map(|a| match a {
            AxisFn::Sine(s) => s.motion_key(),
            AxisFn::Formula(f) => {
                let (v, a) = f.derivative_texts();
                format!("F{}:{v}{}:{a}", v.len(), a.len())
            }
        });
        Some(keys.join(";"))
    }
}

impl LeaderSpec {
    /// Resolves the path; errors name the leader and the axis.
    pub fn path(&self) -> Result<LeaderPath, ScenarioError> {
        let name = &self.name;
        let any_axis = self.x.is_some() || self.y.is_some() || self.z.is_some();
        match (self.preset, any_axis) {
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
                let axis = |axis: &str, src: &Option<AxisSource>| {
                    let field = format!("leaders[{name}].{axis}");
                    Ok(match src {
                        None => return Err(invalid(field, "required (or give a preset)")),
                        Some(AxisSource::Sine(a)) => AxisFn::Sine(a.to_axis(&field)?),
                        Some(AxisSource::Formula(text)) => AxisFn::Formula(Box::new(
                            crate::expr::FormulaAxis::new(text)
                                .map_err(|e| invalid(field, e.to_string()))?,
                        )),
                    })
                };
                Ok(LeaderPath {
                    axes: [
                        axis("x", &self.x)?,
                        axis("y", &self.y)?,
                        axis("z", &self.z)?,
                    ],
                })
            }
        }
    }
}

/// Every leader resolved; each path is probed over the horizon (once per simulated second) for
/// a finite sample and a defined heading.
pub(crate) fn resolve(
    leaders: &[LeaderSpec],
    horizon: f64,
) -> Result<Vec<LeaderModel>, ScenarioError> {
    let mut out = Vec::with_capacity(leaders.len());
    for l in leaders {
        let path = l.path()?;
        let n_probe = (horizon.ceil() as usize).clamp(1, 100_000);
        for i in 0..=n_probe {
            let t = horizon * i as f64 / n_probe as f64;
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
        out.push(LeaderModel {
            name: l.name.clone(),
            path: Arc::new(path),
        });
    }
    Ok(out)
}
