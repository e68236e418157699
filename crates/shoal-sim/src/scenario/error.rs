//! Errors in a scenario, and the range checks every table uses.

use shoal_core::topology::TopologyError;
use shoal_core::Vec5;

/// An error in a scenario, naming what is wrong and, when known, where.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    /// The TOML did not parse or did not match the format (its message has line and column;
    /// it is the whole message, not also a source, so that a chain of causes prints it once).
    #[error("{0}")]
    Parse(Box<toml::de::Error>),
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

impl ScenarioError {
    /// Fills in the line and column of an `Invalid` error from the scenario's source text.
    pub fn locate_in(self, text: &str) -> Self {
        match self {
            ScenarioError::Invalid {
                field,
                problem,
                at: None,
            } => {
                let at = super::locate::locate(text, &field);
                ScenarioError::Invalid { field, problem, at }
            }
            other => other,
        }
    }

    /// The dotted path of the field at fault, when the error names one.
    pub fn field(&self) -> Option<&str> {
        match self {
            ScenarioError::Invalid { field, .. } => Some(field),
            ScenarioError::Parse(_) => None,
            ScenarioError::Graph(_) => Some("graph.edges"),
        }
    }

    /// Line and column (1-based) of the error in `text`, the scenario it came from, when known.
    pub fn line_column(&self, text: &str) -> Option<(usize, usize)> {
        match self {
            ScenarioError::Invalid { at: Some(at), .. } => Some(*at),
            ScenarioError::Invalid { field, .. } => super::locate::locate(text, field),
            ScenarioError::Parse(e) => e.span().map(|s| super::locate::line_column(text, s.start)),
            ScenarioError::Graph(_) => super::locate::locate(text, "graph.edges"),
        }
    }
}

impl From<toml::de::Error> for ScenarioError {
    fn from(e: toml::de::Error) -> Self {
        ScenarioError::Parse(Box::new(e))
    }
}

/// An `Invalid` error without a location (validation fills it in from the text).
pub(crate) fn invalid(field: impl Into<String>, problem: impl Into<String>) -> ScenarioError {
    ScenarioError::Invalid {
        field: field.into(),
        problem: problem.into(),
        at: None,
    }
}

/// The range a number must lie in.
#[derive(Clone, Copy)]
pub(crate) enum Domain {
    /// Any finite number.
    Finite,
    /// Finite and > 0.
    Positive,
    /// Finite and ≥ 0.
    NonNegative,
    /// > 0, +∞ allowed (a bound that does not bound).
    PositiveOrInfinite,
}

/// Checks that `v` lies in `d`; the error names `field`.
pub(crate) fn check_num(field: &str, v: f64, d: Domain) -> Result<(), ScenarioError> {
    match outside(v, d) {
        Some(problem) => Err(invalid(field, problem)),
        None => Ok(()),
    }
}

/// What is wrong with `v` for `d`, if anything.
fn outside(v: f64, d: Domain) -> Option<String> {
    if let Domain::PositiveOrInfinite = d {
        return (v <= 0.0 || v.is_nan()).then(|| format!("must be > 0 (or inf), got {v}"));
    }
    if !v.is_finite() {
        return Some(format!("must be a finite number, got {v}"));
    }
    match d {
        Domain::Positive if v <= 0.0 => Some(format!("must be > 0, got {v}")),
        Domain::NonNegative if v < 0.0 => Some(format!("must be ≥ 0, got {v}")),
        _ => None,
    }
}

/// [`check_num`] of every component; the error names `field[i]` (`field` is written only for
/// an error: a scenario of 10 000 followers checks 100 000 components).
pub(crate) fn check_vec(
    field: impl FnOnce() -> String,
    v: &Vec5,
    d: Domain,
) -> Result<(), ScenarioError> {
    match v
        .iter()
        .enumerate()
        .find_map(|(i, &x)| Some((i, outside(x, d)?)))
    {
        Some((i, problem)) => Err(invalid(format!("{}[{i}]", field()), problem)),
        None => Ok(()),
    }
}
