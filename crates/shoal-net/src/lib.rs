//! # shoal-net — the fleet over a network (groundwork for issue 7)
//!
//! What every transport needs, independent of Zenoh: the versioned, compact wire format of the
//! messages vehicles exchange ([`wire`]), the key expressions they are published under
//! ([`keys`]) and per-link bookkeeping that drops and counts malformed, oversized, wrong-version,
//! out-of-order and stale messages without ever failing ([`link`]). The Zenoh sessions, the agent
//! processes and the lock-step/real-time clocks build on these.

pub mod agent;
pub mod collector;
pub mod keys;
pub mod leader_node;
pub mod link;
pub mod node;
pub mod session;
pub mod wire;

/// The Zenoh crate this one is built on (its `Session` type appears in the API).
pub use zenoh;
