//! `shoal compare`: the same scenario under several controller variants, to measure what each
//! block of the scheme is worth (issue 6).

use crate::fleet::FollowerSample;
use crate::recorder::{Recorded, Sink};
use crate::scenario::{ControllerSpec, Scenario, ScenarioError};
use rayon::prelude::*;
use serde::Serialize;
use shoal_core::gains::{
    AlphaDerivative, AlphaFeedforward, AuxiliaryVariant, ObserverVariant, Reference,
};
use std::io;

/// A named controller variant.
#[derive(Clone, Copy)]
pub struct Variant {
    /// Name used on the command line and in tables.
    pub name: &'static str,
    /// What it changes.
    pub description: &'static str,
    apply: fn(&mut ControllerSpec),
}

impl std::fmt::Debug for Variant {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name)
    }
}

/// "full": every block, with the bounded auxiliary system. The ablations start from it.
fn full(c: &mut ControllerSpec) {
    c.auxiliary = AuxiliaryVariant::Bounded;
}

/// Every variant, "full" first.
pub const VARIANTS: [Variant; 8] = [
    Variant {
        name: "full",
        description: "every block: estimator (9), TD (24), observer (26), bounded auxiliary system",
        apply: full,
    },
    Variant {
        name: "no-observer",
        description: "ω3 ≡ 0: no disturbance compensation",
        apply: |c| {
            full(c);
            c.observer = ObserverVariant::Off;
        },
    },
    Variant {
        name: "no-aux",
        description: "γ ≡ 0: no anti-windup",
        apply: |c| c.auxiliary = AuxiliaryVariant::Off,
    },
    Variant {
        name: "paper-aux",
        description: "the auxiliary system (35) as printed",
        apply: |c| c.auxiliary = AuxiliaryVariant::Paper,
    },
    Variant {
        name: "no-td",
        description: "α̇ by backward difference instead of the TD (24)",
        apply: |c| {
            full(c);
            c.alpha_derivative = AlphaDerivative::BackwardDifference;
        },
    },
    Variant {
        name: "centralised",
        description: "η_d, η̇_d given exactly to every follower (no estimator)",
        apply: |c| {
            full(c);
            c.reference = Reference::Centralised;
        },
    },
    Variant {
        name: "paper-alpha",
        description: "α = −H1e1 + x̂̇1 as printed (SPEC §5.1)",
        apply: |c| {
            full(c);
            c.alpha_feedforward = AlphaFeedforward::Raw;
        },
    },
    Variant {
        name: "scenario",
        description: "the scenario file's own [controller] settings, unchanged",
        apply: |_| {},
    },
];

/// Looks a variant up by name.
pub fn variant(name: &str) -> Option<Variant> {
    VARIANTS.iter().copied().find(|v| v.name == name)
}

impl Variant {
    /// The scenario with this variant applied (all other settings untouched).
    pub fn apply_to(&self, s: &Scenario) -> Scenario {
        let mut s = s.clone();
        (self.apply)(&mut s.controller);
        s
    }
}

/// One variant's result.
#[derive(Debug, Clone, Serialize)]
pub struct VariantResult {
    /// Variant name.
    pub variant: String,
    /// Its description.
    pub description: String,
    /// Whether the run stopped (non-finite state, singular pitch, …).
    pub diverged: bool,
    /// Why, if it diverged.
    pub error: Option<String>,
    /// Time from which every ‖E_c‖ stays below the settle tolerance (None: never).
    pub settle_time: Option<f64>,
    /// max over followers of max ‖E_c‖ for t ≥ containment_after.
    pub max_ec_after: f64,
    /// Σ over followers of ∫‖E_c‖ dt.
    pub iae: f64,
    /// Saturated share of all input channel-samples.
    pub saturated_share: f64,
    /// Σ over followers of ∫‖τ‖ dt.
    pub effort: f64,
    /// max ‖E_e‖ after estimation_after over followers.
    pub max_ee_after: f64,
    /// (t, max_k ‖E_c,k‖, mean_k ‖τ_k‖) at the recording rate, for overlay figures.
    #[serde(skip)]
    pub trace: Vec<(f64, f64, f64)>,
}

/// A sink that keeps only the fleet-level trace.
#[derive(Default)]
struct TraceSink {
    trace: Vec<(f64, f64, f64)>,
}

impl Sink for TraceSink {
    fn begin(&mut self, _: &[String], _: &[String]) -> io::Result<()> {
        Ok(())
    }
    fn record(&mut self, step: &Recorded) -> io::Result<()> {
        let fs: &[FollowerSample] = step.followers;
        let max_ec = fs.iter().map(|s| s.ec.norm()).fold(0.0, f64::max);
        let mean_tau =
            fs.iter().map(|s| s.vehicle.tau_applied.norm()).sum::<f64>() / fs.len() as f64;
        self.trace.push((step.t, max_ec, mean_tau));
        Ok(())
    }
    fn finish(&mut self) -> io::Result<()> {
        Ok(())
    }
}

/// Runs `scenario` under each variant, in parallel (one run per thread; results are the same
/// whatever the thread count).
pub fn compare(
    scenario: &Scenario,
    variants: &[Variant],
) -> Result<Vec<VariantResult>, ScenarioError> {
    // validate every variant first: a bad scenario is an input error, not a diverged row
    let validated = variants
        .iter()
        .map(|v| v.apply_to(scenario).validate().map(|x| (*v, x)))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(validated
        .into_par_iter()
        .map(|(variant, v)| {
            let mut sink = TraceSink::default();
            let result = crate::run(&v, &mut sink, &mut |_, _| {});
            match result {
                Ok(m) => VariantResult {
                    variant: variant.name.into(),
                    description: variant.description.into(),
                    diverged: false,
                    error: None,
                    settle_time: m.fleet_settle_time(),
                    max_ec_after: m.fleet_max(|f| f.max_ec_after),
                    iae: m.fleet_sum(|f| f.iae_ec),
                    saturated_share: m.saturated_share,
                    effort: m.fleet_sum(|f| f.effort),
                    max_ee_after: m.fleet_max(|f| f.max_ee_after),
                    trace: sink.trace,
                },
                Err(e) => VariantResult {
                    variant: variant.name.into(),
                    description: variant.description.into(),
                    diverged: true,
                    error: Some(e.to_string()),
                    settle_time: None,
                    max_ec_after: f64::NAN,
                    iae: f64::NAN,
                    saturated_share: f64::NAN,
                    effort: f64::NAN,
                    max_ee_after: f64::NAN,
                    trace: sink.trace,
                },
            }
        })
        .collect())
}

/// The results as CSV text: one row per variant, with the run's error if it failed (quoted:
/// the messages hold commas).
pub fn to_csv(results: &[VariantResult]) -> String {
    /// One row of compare.csv: a variant's metrics, why it failed if it did, what it is.
    #[derive(serde::Serialize)]
    struct Row<'a> {
        variant: &'a str,
        diverged: bool,
        settle_time: Option<f64>,
        max_ec_after: f64,
        iae: f64,
        saturated_share: f64,
        effort: f64,
        max_ee_after: f64,
        error: Option<&'a str>,
        description: &'a str,
    }
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in results {
        // into memory, plain fields: cannot fail
        w.serialize(Row {
            variant: &r.variant,
            diverged: r.diverged,
            settle_time: r.settle_time,
            max_ec_after: r.max_ec_after,
            iae: r.iae,
            saturated_share: r.saturated_share,
            effort: r.effort,
            max_ee_after: r.max_ee_after,
            error: r.error.as_deref(),
            description: &r.description,
        })
        .expect("a compare row serialises to CSV");
    }
    let bytes = w.into_inner().expect("flushing into memory");
    String::from_utf8(bytes).expect("CSV of UTF-8 fields is UTF-8")
}
