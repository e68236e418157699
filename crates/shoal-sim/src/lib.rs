//! # shoal-sim — scenarios, fleet assembly, the in-process run loop and the recorder
//!
//! [`scenario::Scenario`] is the typed form of a scenario file; [`scenario::Scenario::validate`]
//! turns it into a [`scenario::Validated`] one, [`run::run`] simulates it, streaming recorded
//! steps to a [`recorder::Sink`] and returning [`metrics::RunMetrics`].

pub mod check;
pub mod compare;
pub mod expr;
pub mod fleet;
pub mod gen;
mod handoff;
mod helper_thread;
mod leaders;
pub mod locate;
pub mod metrics;
pub mod recorder;
pub mod run;
pub mod scenario;
pub mod sweep;
pub mod vehicle;

pub use run::{run, RunError};
pub use scenario::{Scenario, ScenarioError, Validated, PAPER_TOML};
