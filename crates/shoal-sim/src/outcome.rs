//! What a run came to, as a row of a table of runs (a sweep's seeds, a comparison's variants):
//! the fleet-level metrics of a completed run, or which vehicle failed, when and why; and the
//! one CSV writer such tables use.

use crate::metrics::RunMetrics;
use crate::RunError;
use serde::Serialize;

/// A failed run: which vehicle, when, what kind of failure, the whole message.
#[derive(Debug, Clone, PartialEq)]
pub struct Failure {
    /// The vehicle whose step failed (`None` when the run could not write its outputs).
    pub vehicle: Option<String>,
    /// Simulated time of the failing step (s).
    pub t: Option<f64>,
    /// A short, stable name of the kind ([`shoal_core::CoreError::kind`], e.g.
    /// `singular_pitch`; `io` when the run could not write).
    pub kind: String,
    /// The error's message.
    pub message: String,
}

/// The fleet-level result of one run: the metrics of a completed run, NaN (and `None`) where a
/// failed run has none.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOutcome {
    /// Time from which every ‖E_c‖ stays below the settle tolerance (`None`: never, or failed).
    pub settle_time: Option<f64>,
    /// max over followers of max ‖E_c‖ for t ≥ containment_after.
    pub max_ec_after: f64,
    /// max over followers of max ‖E_e‖ for t ≥ estimation_after.
    pub max_ee_after: f64,
    /// Σ over followers of ∫‖E_c‖ dt.
    pub iae: f64,
    /// Σ over followers of ∫‖τ‖ dt.
    pub effort: f64,
    /// Saturated share of all input channel-samples.
    pub saturated_share: f64,
    /// Why the run stopped, if it did.
    pub failure: Option<Failure>,
}

impl RunOutcome {
    /// The outcome of a run's result.
    pub fn of(result: &Result<RunMetrics, RunError>) -> Self {
        match result {
            Ok(m) => RunOutcome {
                settle_time: m.fleet_settle_time(),
                max_ec_after: m.fleet_max(|f| f.max_ec_after),
                max_ee_after: m.fleet_max(|f| f.max_ee_after),
                iae: m.fleet_sum(|f| f.iae_ec),
                effort: m.fleet_sum(|f| f.effort),
                saturated_share: m.saturated_share,
                failure: None,
            },
            Err(e) => {
                let failure = match e {
                    RunError::Step(step) => Failure {
                        vehicle: Some(step.vehicle.clone()),
                        t: Some(step.t),
                        kind: step.cause.kind().to_string(),
                        message: e.to_string(),
                    },
                    RunError::Io(_) => Failure {
                        vehicle: None,
                        t: None,
                        kind: "io".to_string(),
                        message: e.to_string(),
                    },
                };
                RunOutcome {
                    settle_time: None,
                    max_ec_after: f64::NAN,
                    max_ee_after: f64::NAN,
                    iae: f64::NAN,
                    effort: f64::NAN,
                    saturated_share: f64::NAN,
                    failure: Some(failure),
                }
            }
        }
    }

    /// Whether the run failed.
    pub fn failed(&self) -> bool {
        self.failure.is_some()
    }
}

/// CSV text of `rows` (one per run, columns in the struct's field order: shortest round-trip
/// floats, an absent value an empty field, a field with a comma or a quote quoted), with
/// `header` written alone when there are no rows.
pub fn csv_text<T: Serialize>(rows: &[T], header: &[&str]) -> Result<String, csv::Error> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r)?;
    }
    if rows.is_empty() {
        w.write_record(header)?;
    }
    let bytes = w.into_inner().map_err(|e| e.into_error())?;
    String::from_utf8(bytes)
        .map_err(|e| csv::Error::from(std::io::Error::new(std::io::ErrorKind::InvalidData, e)))
}
