//! # shoal-sim — scenarios, fleet assembly, the in-process run loop and the recorder
//!
//! A [`Scenario`] is the typed form of a scenario file; [`Scenario::validate`] resolves it into
//! a [`Model`] (or names the field at fault), and [`run()`] simulates a model, streaming
//! recorded steps to a [`Sink`] and returning the [`RunMetrics`].
//!
//! ```no_run
//! use shoal_sim::{claims_table, run, CsvSink, Scenario};
//!
//! let model = Scenario::paper().validate()?;
//! let file = std::fs::File::create("timeseries.csv")?;
//! let mut sink = CsvSink::new(std::io::BufWriter::new(file));
//! let metrics = run(&model, &mut sink, &mut |_step, _steps| {})?;
//! for row in claims_table(&model, &metrics) {
//!     println!("{}: {} ({:?})", row.quantity, row.measured, row.status);
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![warn(clippy::unwrap_used, clippy::expect_used)]
#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

pub mod active_graph;
pub mod check;
pub mod comm;
pub mod compare;
mod estimators;
pub mod expr;
pub mod fleet;
pub mod gen;
mod handoff;
mod helper_thread;
mod leaders;
pub mod metrics;
pub mod model;
pub mod outcome;
pub mod recorder;
pub mod robustness;
pub mod run;
pub mod scenario;
pub mod sweep;
pub mod vehicle;

pub use active_graph::ActiveGraph;
pub use fleet::{Fleet, FollowerSample, LeaderAccelerations, LeaderFeedChoice, StepError};
pub use leaders::SharedTimeInputs;
pub use metrics::{claims_table, ClaimRow, ClaimStatus, ClaimTally, RunMetrics};
pub use model::Model;
pub use recorder::{CsvSink, NullSink, Sink};
pub use run::{run, RunError};
pub use scenario::{Scenario, ScenarioError, PAPER_TOML};
pub use vehicle::{VehicleSim, VehicleStep};
