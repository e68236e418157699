//! Per-link bookkeeping on the receiving side: every message from one sender goes through its
//! [`Link`], which accepts it or drops and counts it — malformed, wrong version, oversized,
//! from another sender than the key says, out of order (a sequence number not above the last
//! accepted), stale (older than the allowed age) — and counts lost messages from gaps in the
//! sequence. Nothing here can fail: a bad message is a number in the statistics.

use crate::wire::{DecodeError, Envelope, Payload};
use serde::Serialize;

/// Counters of one link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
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
    /// Sequence number not above the last accepted one (duplicate or reordered).
    pub out_of_order: u64,
    /// Older than the allowed age when it arrived.
    pub stale: u64,
    /// Sequence numbers skipped between accepted messages.
    pub lost: u64,
}

/// The receiving end of one in-neighbour.
#[derive(Debug, Clone)]
pub struct Link {
    sender: String,
    last_seq: Option<u64>,
    /// Statistics so far.
    pub stats: LinkStats,
}

/// What [`Link::receive`] made of a message.
#[derive(Debug, Clone, PartialEq)]
pub enum Received {
    /// Use it.
    Accepted(Payload),
    /// Dropped (and counted).
    Dropped,
}

fn payload_time(p: &Payload) -> f64 {
    match p {
        Payload::Leader(m) => m.t,
        Payload::Estimate(m) => m.t,
        Payload::Telemetry(m) => m.t,
    }
}

impl Link {
    /// A link expecting messages from `sender`.
    pub fn new(sender: &str) -> Self {
        Link {
            sender: sender.to_string(),
            last_seq: None,
            stats: LinkStats::default(),
        }
    }

    /// The sender's name.
    pub fn sender(&self) -> &str {
        &self.sender
    }

    /// Takes raw bytes arriving at time `now` (the receiver's clock, s). With `max_age`, a
    /// message whose time stamp is older than `now − max_age` is stale.
    pub fn receive(&mut self, bytes: &[u8], now: f64, max_age: Option<f64>) -> Received {
        let env = match Envelope::decode(bytes) {
            Ok(e) => e,
            Err(e) => {
                match e {
                    DecodeError::Oversized(_) => self.stats.oversized += 1,
                    DecodeError::WrongVersion(_) => self.stats.wrong_version += 1,
                    DecodeError::Malformed(_) | DecodeError::NonFinite => self.stats.malformed += 1,
                }
                return Received::Dropped;
            }
        };
        if env.sender != self.sender {
            self.stats.wrong_sender += 1;
            return Received::Dropped;
        }
        if let Some(last) = self.last_seq {
            if env.seq <= last {
                self.stats.out_of_order += 1;
                return Received::Dropped;
            }
            self.stats.lost += env.seq - last - 1;
        }
        self.last_seq = Some(env.seq);
        if let Some(age) = max_age {
            if payload_time(&env.payload) < now - age {
                self.stats.stale += 1;
                return Received::Dropped;
            }
        }
        self.stats.accepted += 1;
        Received::Accepted(env.payload)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::{EstimateMsg, SCHEMA_VERSION};

    fn msg(sender: &str, seq: u64, t: f64) -> Vec<u8> {
        Envelope {
            version: SCHEMA_VERSION,
            sender: sender.into(),
            seq,
            payload: Payload::Estimate(EstimateMsg {
                step: seq,
                t,
                xhat1: [0.0; 5],
                xhat2: [0.0; 5],
            }),
        }
        .encode()
    }

    #[test]
    fn drops_and_counts_every_kind_of_bad_message() {
        let mut link = Link::new("F2");
        assert!(matches!(
            link.receive(&msg("F2", 1, 0.0), 0.0, None),
            Received::Accepted(_)
        ));
        assert_eq!(
            link.receive(&msg("F2", 1, 0.0), 0.0, None),
            Received::Dropped
        ); // duplicate
        assert!(matches!(
            link.receive(&msg("F2", 4, 0.1), 0.1, None),
            Received::Accepted(_)
        )); // 2, 3 lost
        assert_eq!(
            link.receive(&msg("F2", 3, 0.1), 0.1, None),
            Received::Dropped
        ); // late, reordered
        assert_eq!(
            link.receive(&msg("F9", 5, 0.1), 0.1, None),
            Received::Dropped
        ); // rogue sender
        assert_eq!(
            link.receive(b"\x01\x02garbage", 0.1, None),
            Received::Dropped
        );
        assert_eq!(
            link.receive(&vec![0u8; 100_000], 0.1, None),
            Received::Dropped
        );
        let mut newer = Envelope::decode(&msg("F2", 9, 0.2)).unwrap();
        newer.version = SCHEMA_VERSION + 1;
        assert_eq!(link.receive(&newer.encode(), 0.2, None), Received::Dropped);
        // stale: stamped 0.2 s, arriving at 1.0 s with a 0.5 s age limit
        assert_eq!(
            link.receive(&msg("F2", 10, 0.2), 1.0, Some(0.5)),
            Received::Dropped
        );
        assert!(matches!(
            link.receive(&msg("F2", 11, 0.9), 1.0, Some(0.5)),
            Received::Accepted(_)
        ));
        assert_eq!(
            link.stats,
            LinkStats {
                accepted: 3,
                malformed: 1,
                wrong_version: 1,
                oversized: 1,
                wrong_sender: 1,
                out_of_order: 2,
                stale: 1,
                lost: 2 + 5, // 2, 3 and 5..9 (the wrong-version 9 was never accepted)
            }
        );
    }
}
