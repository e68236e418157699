//! Errors of a networked process.

use crate::session::SessionError;

/// Errors of a networked process.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// The session.
    #[error(transparent)]
    Session(#[from] SessionError),
    /// A Zenoh operation failed.
    #[error("{what}: {message}")]
    Zenoh {
        /// What was being done.
        what: String,
        /// Zenoh's message.
        message: String,
    },
    /// The plan does not fit the scenario.
    #[error("network plan: {0}")]
    Plan(String),
    /// The plan cannot be used.
    #[error("network plan: {0}")]
    BadPlan(#[from] crate::plan::PlanError),
    /// A message could not be encoded.
    #[error(transparent)]
    Encode(#[from] crate::wire::EncodeError),
    /// Inputs did not arrive in time (lock-step).
    #[error("{me} waited {waited:.1} s for step {step} and heard nothing from {}", silent.join(", "))]
    Timeout {
        /// Who waited.
        me: String,
        /// The step.
        step: u64,
        /// Seconds waited.
        waited: f64,
        /// The in-neighbours that are silent.
        silent: Vec<String>,
    },
    /// The vehicle itself failed.
    #[error(transparent)]
    Step(#[from] shoal_sim::StepError),
    /// Writing the outputs.
    #[error("writing the time series failed: {0}")]
    Io(#[from] std::io::Error),
}

pub(crate) fn zerr(what: impl Into<String>) -> impl FnOnce(zenoh::Error) -> NodeError {
    let what = what.into();
    move |e| NodeError::Zenoh {
        what,
        message: e.to_string(),
    }
}
