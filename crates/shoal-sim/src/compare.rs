//! `shoal compare`: the same scenario under several controller variants, to measure what each
//! block of the scheme is worth.

use crate::fleet::FollowerSample;
use crate::model::Model;
use crate::outcome::{csv_text, RunOutcome};
use crate::recorder::{Recorded, Sink};
use rayon::prelude::*;
use shoal_core::params::{
    AlphaDerivative, AlphaFeedforward, AuxiliaryVariant, ControllerParams, ObserverVariant,
    Reference,
};
use std::io;

/// A named controller variant.
#[derive(Clone, Copy)]
pub struct Variant {
    /// Name used on the command line and in tables.
    pub name: &'static str,
    /// What it changes.
    pub description: &'static str,
    apply: fn(&mut ControllerParams),
}

impl std::fmt::Debug for Variant {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name)
    }
}

/// "full": every block, with the bounded auxiliary system. The ablations start from it.
fn full(c: &mut ControllerParams) {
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
        description: "α = −H1e1 + x̂̇1 as printed",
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
    /// The model with this variant's controller (all other settings untouched).
    pub fn apply_to(&self, v: &Model) -> Model {
        let mut v = v.clone();
        (self.apply)(&mut v.controller);
        v
    }
}

/// One variant's result.
#[derive(Debug, Clone)]
pub struct VariantResult {
    /// Variant name.
    pub variant: String,
    /// Its description.
    pub description: String,
    /// What the run came to.
    pub outcome: RunOutcome,
    /// (t, max_k ‖E_c,k‖, mean_k ‖τ_k‖) at the recording rate, for overlay figures.
    pub trace: Vec<(f64, f64, f64)>,
}

/// A sink that keeps only the fleet-level trace, and fails its next row once `stop` says so.
struct TraceSink<'a> {
    trace: Vec<(f64, f64, f64)>,
    stop: &'a (dyn Fn() -> bool + Sync),
    stopped: bool,
}

impl Sink for TraceSink<'_> {
    fn begin(&mut self, _: &[String], _: &[String]) -> io::Result<()> {
        Ok(())
    }
    fn record(&mut self, step: &Recorded) -> io::Result<()> {
        if (self.stop)() {
            self.stopped = true;
            return Err(io::Error::new(io::ErrorKind::Interrupted, "stopped"));
        }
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

/// Runs the model under each variant, in parallel (one run per thread; results are the same
/// whatever the thread count).
pub fn compare(model: &Model, variants: &[Variant]) -> Vec<VariantResult> {
    compare_until(model, variants, &|| false)
        .into_iter()
        .flatten()
        .collect()
}

/// [`compare`], asking `stop` at every recorded step of every run: a run it stops gives
/// `None` (and a variant not started yet once it says so is not run).
pub fn compare_until(
    model: &Model,
    variants: &[Variant],
    stop: &(dyn Fn() -> bool + Sync),
) -> Vec<Option<VariantResult>> {
    variants
        .par_iter()
        .map(|variant| {
            if stop() {
                return None;
            }
            let mut sink = TraceSink {
                trace: Vec::new(),
                stop,
                stopped: false,
            };
            let result = crate::run(&variant.apply_to(model), &mut sink, &mut |_, _| {});
            if sink.stopped {
                return None;
            }
            Some(VariantResult {
                variant: variant.name.into(),
                description: variant.description.into(),
                outcome: RunOutcome::of(&result),
                trace: sink.trace,
            })
        })
        .collect()
}

/// The columns of compare.csv.
const CSV_COLUMNS: [&str; 10] = [
    "variant",
    "diverged",
    "settle_time",
    "max_ec_after",
    "iae",
    "saturated_share",
    "effort",
    "max_ee_after",
    "error",
    "description",
];

/// The results as CSV text: one row per variant, with the run's error if it failed (quoted:
/// the messages hold commas).
pub fn to_csv(results: &[VariantResult]) -> Result<String, csv::Error> {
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
    let rows: Vec<Row> = results
        .iter()
        .map(|r| {
            let o = &r.outcome;
            Row {
                variant: &r.variant,
                diverged: o.failed(),
                settle_time: o.settle_time,
                max_ec_after: o.max_ec_after,
                iae: o.iae,
                saturated_share: o.saturated_share,
                effort: o.effort,
                max_ee_after: o.max_ee_after,
                error: o.failure.as_ref().map(|f| f.message.as_str()),
                description: &r.description,
            }
        })
        .collect();
    csv_text(&rows, &CSV_COLUMNS)
}
