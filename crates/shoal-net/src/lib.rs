//! # shoal-net — the fleet over a network
//!
//! One process per vehicle over Zenoh: the versioned wire schema of the messages vehicles
//! exchange ([`wire`]), the key expressions they are published under ([`keys`]), per-link
//! bookkeeping that drops and counts malformed, oversized, wrong-version, out-of-order and stale
//! messages without ever failing, the network plan every process reads, the Zenoh sessions,
//! and the kinds of process: an agent per follower ([`run_agent`]; with an external plant it
//! drives a vehicle it does not simulate), a follower's simulated plant on its own
//! ([`run_plant`]), the leaders ([`run_leaders`]) and the collector of `shoal fleet`
//! ([`run_collector`]), in lock-step or in real time (docs/network.md).

#![warn(clippy::unwrap_used, clippy::expect_used)]
#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

mod agent;
mod barrier;
mod collector;
mod convert;
mod error;
pub mod keys;
mod leader_node;
pub mod link;
pub mod loopback;
mod mailbox;
mod measurement;
pub mod plan;
mod plant_node;
pub mod session;
pub mod stats;
pub mod supervision;
pub mod wire;

pub use agent::{run_agent, run_agent_with, AgentEvent, AgentOptions, AgentReport};
pub use collector::{run_collector, run_collector_supervised, CollectorReport, GRACE};
pub use error::NodeError;
pub use leader_node::{run_leaders, WINDOW};
pub use mailbox::{new_incarnation, unix_now};
pub use measurement::PlantCounters;
pub use plan::{
    plant_name, ClockMode, NetPlan, Participant, PlanError, COLLECTOR, LEADERS, ROUTER,
};
pub use plant_node::{run_plant, run_plant_with, PlantDrill, PlantReport};
pub use stats::{Latency, LinkReport, LinkStats};
pub use supervision::{EventKind, FleetEvent, Supervision};
/// The Zenoh session type every process of a fleet opens ([`session::NetOptions::open`]).
pub use zenoh::Session;
