//! Link statistics: what a receiver counted on one incoming link, as kept at run time and as
//! reported at the end of a run (the wire schema's report message carries [`LinkReport`]s, so
//! this module depends on nothing else of the crate).

use serde::{Deserialize, Serialize};

/// Counters of one link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct LinkStats {
    /// Messages accepted.
    pub accepted: u64,
    /// Not a valid encoding (or non-finite numbers).
    pub malformed: u64,
    /// Another schema version.
    pub wrong_version: u64,
    /// Over the size limit.
    pub oversized: u64,
    /// Claimed another sender than the link's.
    pub wrong_sender: u64,
    /// The last accepted sequence number again.
    pub duplicate: u64,
    /// Sequence number below the last accepted one (reordered).
    pub out_of_order: u64,
    /// Older than the allowed age when it arrived.
    pub stale: u64,
    /// Sequence numbers skipped between accepted messages.
    pub lost: u64,
    /// Accepted, but older than the late limit (one period) when they arrived.
    pub late: u64,
    /// Times the sender started again (a new incarnation).
    pub restarts: u64,
}

/// One-way latency statistics of a link (µs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Latency {
    /// Messages measured.
    pub count: u64,
    /// Median.
    pub p50_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// Largest.
    pub max_us: f64,
}

impl Latency {
    /// From samples (µs); `None` when there are none.
    pub fn of(samples: &[f32]) -> Option<Self> {
        if samples.is_empty() {
            return None;
        }
        let mut s = samples.to_vec();
        s.sort_by(f32::total_cmp);
        let at = |q: f64| f64::from(s[((s.len() - 1) as f64 * q).round() as usize]);
        Some(Latency {
            count: s.len() as u64,
            p50_us: at(0.5),
            p99_us: at(0.99),
            max_us: at(1.0),
        })
    }
}

/// The statistics of one incoming link, for reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinkReport {
    /// Receiver.
    pub to: String,
    /// Sender.
    pub from: String,
    /// Counters.
    pub stats: LinkStats,
    /// Steps at which this link's latest message was too old to use (real-time; the edge's
    /// term was left out of the estimator's sums).
    pub unused_steps: u64,
    /// One-way latency of the accepted messages (send to arrival in the receiver's callback).
    #[serde(default)]
    pub latency: Option<Latency>,
    /// On a simulated network other than the ideal one: what the communication model did on
    /// this edge (beside what the real network did, in `stats`).
    #[serde(default)]
    pub model: Option<ModelCounts>,
}

/// What the communication model did on one edge (the simulator's per-link counts).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ModelCounts {
    /// Messages the sender put on the simulated link.
    pub sent: u64,
    /// Messages that arrived.
    pub delivered: u64,
    /// Messages the loss model took.
    pub lost: u64,
    /// Arrived after a newer one: not used.
    pub superseded: u64,
    /// Steps at which a message was used.
    pub used_steps: u64,
    /// Steps at which the edge existed but nothing usable was held.
    pub absent_steps: u64,
    /// Steps at which the edge did not exist.
    pub inactive_steps: u64,
    /// Σ of the used messages' ages (s).
    pub age_sum: f64,
    /// The oldest message used (s).
    pub age_max: f64,
}
