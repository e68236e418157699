//! Per-link bookkeeping on the receiving side: every message from one sender goes through its
//! [`Link`], which accepts it or drops and counts it — malformed (including a valid message of
//! another kind than the link's key carries), wrong version, oversized,
//! from another sender than the key says, a duplicate or out of order (a sequence number not
//! above the last accepted), stale (older than the allowed age) — counts lost messages from
//! gaps in the sequence, late ones (accepted, but older than one period when they arrived) and
//! restarts of the sender (a new incarnation, whose sequence starts over). Nothing here can
//! fail: a bad message is a number in the statistics.

use crate::keys::Topic;
use crate::stats::{Latency, LinkStats};
use crate::wire::{DecodeError, Envelope, Payload};

/// How old a message may be, on the receiver's clock, when it arrives.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Ages {
    /// Older than this (s): accepted but counted late.
    pub late_after: Option<f64>,
    /// Older than this (s): stale, dropped.
    pub max_age: Option<f64>,
}

/// The receiving end of one in-neighbour.
#[derive(Debug, Clone)]
pub struct Link {
    /// One-way latencies (µs) of accepted messages, when arrival times are given.
    latencies: Vec<f32>,
    sender: String,
    /// The topic of the key this link listens to: other payloads are malformed here.
    topic: Topic,
    /// (incarnation, last accepted sequence number).
    last: Option<(u64, u64)>,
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

fn payload_topic(p: &Payload) -> Topic {
    match p {
        Payload::Leader(_) => Topic::Leader,
        Payload::Estimate(_) => Topic::Estimate,
        Payload::Telemetry(_) => Topic::Telemetry,
        Payload::Report(_) => Topic::Report,
        Payload::Measurement(_) => Topic::Measurement,
        Payload::Command(_) => Topic::Command,
    }
}

impl Link {
    /// A link expecting `sender`'s messages of `topic`.
    pub fn new(sender: &str, topic: Topic) -> Self {
        Link {
            sender: sender.to_string(),
            topic,
            last: None,
            latencies: Vec::new(),
            stats: LinkStats::default(),
        }
    }

    /// One-way latency of the accepted messages so far (those given an arrival time).
    pub fn latency(&self) -> Option<Latency> {
        Latency::of(&self.latencies)
    }

    /// The sender's name.
    pub fn sender(&self) -> &str {
        &self.sender
    }

    /// Takes raw bytes arriving at time `now` (the receiver's clock, s), judging their age by
    /// `ages` (no limits: lock-step).
    pub fn receive(&mut self, bytes: &[u8], now: f64, ages: Ages) -> Received {
        self.receive_at(bytes, now, ages, None)
    }

    /// [`Self::receive`], also recording the one-way latency of an accepted message from its
    /// arrival time (s since the Unix epoch).
    pub fn receive_at(
        &mut self,
        bytes: &[u8],
        now: f64,
        ages: Ages,
        arrival_unix: Option<f64>,
    ) -> Received {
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
        if payload_topic(&env.payload) != self.topic {
            // a valid message of another kind than this key carries
            self.stats.malformed += 1;
            return Received::Dropped;
        }
        match self.last {
            Some((inc, last)) if inc == env.incarnation => {
                if env.seq == last {
                    self.stats.duplicate += 1;
                    return Received::Dropped;
                }
                if env.seq < last {
                    self.stats.out_of_order += 1;
                    return Received::Dropped;
                }
                // saturating: a hostile sender's sequence numbers may jump by up to 2⁶⁴ at
                // every restart, and a counter must not wrap (or panic in a debug build)
                self.stats.lost = self.stats.lost.saturating_add(env.seq - last - 1);
            }
            Some(_) => self.stats.restarts += 1,
            None => {}
        }
        self.last = Some((env.incarnation, env.seq));
        let age = now - env.payload.time();
        if ages.max_age.is_some_and(|max| age > max) {
            self.stats.stale += 1;
            return Received::Dropped;
        }
        if ages.late_after.is_some_and(|late| age > late) {
            self.stats.late += 1;
        }
        self.stats.accepted += 1;
        if let Some(at) = arrival_unix {
            // a send stamp far from this clock (a sender's clock set wrong) is no latency
            let latency_us = ((at - env.sent_unix) * 1e6) as f32;
            if latency_us.is_finite() {
                self.latencies.push(latency_us);
            }
        }
        Received::Accepted(env.payload)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::{EstimateMsg, SCHEMA_VERSION};

    fn msg_of(sender: &str, incarnation: u64, seq: u64, t: f64) -> Vec<u8> {
        Envelope {
            version: SCHEMA_VERSION,
            sender: sender.into(),
            incarnation,
            sent_unix: 0.0,
            seq,
            payload: Payload::Estimate(EstimateMsg {
                step: seq,
                t,
                xhat1: [0.0; 5],
                xhat2: [0.0; 5],
                position: [0.0; 3],
            }),
        }
        .encode()
        .unwrap()
    }

    fn msg(sender: &str, seq: u64, t: f64) -> Vec<u8> {
        msg_of(sender, 7, seq, t)
    }

    const NONE: Ages = Ages {
        late_after: None,
        max_age: None,
    };

    #[test]
    fn drops_and_counts_every_kind_of_bad_message() {
        let mut link = Link::new("F2", Topic::Estimate);
        let ok = |r: Received| matches!(r, Received::Accepted(_));
        assert!(ok(link.receive(&msg("F2", 1, 0.0), 0.0, NONE)));
        assert_eq!(
            link.receive(&msg("F2", 1, 0.0), 0.0, NONE),
            Received::Dropped
        ); // duplicate
        assert!(ok(link.receive(&msg("F2", 4, 0.1), 0.1, NONE))); // 2, 3 lost
        assert_eq!(
            link.receive(&msg("F2", 3, 0.1), 0.1, NONE),
            Received::Dropped
        ); // reordered
        assert_eq!(
            link.receive(&msg("F9", 5, 0.1), 0.1, NONE),
            Received::Dropped
        ); // rogue
           // this schema's version (a one-byte varint), then garbage
        let garbage = [&[SCHEMA_VERSION as u8, 0x02][..], b"garbage"].concat();
        assert_eq!(link.receive(&garbage, 0.1, NONE), Received::Dropped);
        assert_eq!(
            link.receive(&vec![0u8; 100_000], 0.1, NONE),
            Received::Dropped
        );
        // a well-formed leader message on this estimate link
        let mut leader = Envelope::decode(&msg("F2", 5, 0.1)).unwrap();
        leader.payload = Payload::Leader(crate::wire::LeaderMsg {
            step: 5,
            t: 0.1,
            phi: [0.0; 5],
            phi_dot: [0.0; 5],
            phi_ddot: [0.0; 5],
        });
        assert_eq!(
            link.receive(&leader.encode().unwrap(), 0.1, NONE),
            Received::Dropped
        );
        let mut newer = Envelope::decode(&msg("F2", 9, 0.2)).unwrap();
        newer.version = SCHEMA_VERSION + 1;
        assert_eq!(
            link.receive(&newer.encode().unwrap(), 0.2, NONE),
            Received::Dropped
        );
        // stale: stamped 0.2 s, arriving at 1.0 s with a 0.5 s age limit
        let ages = Ages {
            late_after: Some(0.01),
            max_age: Some(0.5),
        };
        assert_eq!(
            link.receive(&msg("F2", 10, 0.2), 1.0, ages),
            Received::Dropped
        );
        // late but usable: 0.1 s old against a 0.01 s period
        assert!(ok(link.receive(&msg("F2", 11, 0.9), 1.0, ages)));
        // on time
        assert!(ok(link.receive(&msg("F2", 12, 0.995), 1.0, ages)));
        assert_eq!(
            link.stats,
            LinkStats {
                accepted: 4,
                malformed: 2,
                wrong_version: 1,
                oversized: 1,
                wrong_sender: 1,
                duplicate: 1,
                out_of_order: 1,
                stale: 1,
                lost: 2 + 5, // 2, 3 and 5..9 (the wrong-version 9 was never accepted)
                late: 1,
                restarts: 0,
            }
        );
    }

    #[test]
    fn a_restarted_sender_is_accepted_again_from_sequence_one() {
        let mut link = Link::new("F3", Topic::Estimate);
        for seq in 1..=100 {
            link.receive(&msg_of("F3", 1, seq, 0.0), 0.0, NONE);
        }
        // the process restarts: new incarnation, sequence numbers from 1
        for seq in 1..=10 {
            assert!(matches!(
                link.receive(&msg_of("F3", 2, seq, 0.0), 0.0, NONE),
                Received::Accepted(_)
            ));
        }
        assert_eq!(link.stats.accepted, 110);
        assert_eq!(link.stats.restarts, 1);
        assert_eq!(
            link.stats.out_of_order + link.stats.duplicate + link.stats.lost,
            0
        );
    }

    /// A sender whose sequence numbers jump to the top at every restart makes the loss
    /// counter saturate instead of wrapping (a panic in a debug build).
    #[test]
    fn sequence_jumps_saturate_the_loss_counter() {
        let mut link = Link::new("F3", Topic::Estimate);
        for incarnation in 1..=3 {
            link.receive(&msg_of("F3", incarnation, 0, 0.0), 0.0, NONE);
            link.receive(&msg_of("F3", incarnation, u64::MAX, 0.0), 0.0, NONE);
        }
        assert_eq!(link.stats.lost, u64::MAX);
        assert_eq!(link.stats.accepted, 6);
        assert_eq!(link.stats.restarts, 2);
    }

    /// A send stamp that makes no finite latency (a sender's clock far off) is accepted as a
    /// message but not as a latency sample.
    #[test]
    fn a_far_off_send_stamp_is_no_latency_sample() {
        let mut link = Link::new("F3", Topic::Estimate);
        let stamped = |seq: u64, sent_unix: f64| {
            let mut bytes = msg_of("F3", 1, seq, 0.0);
            let mut env = Envelope::decode(&bytes).unwrap();
            env.sent_unix = sent_unix;
            bytes = env.encode().unwrap();
            bytes
        };
        link.receive_at(&stamped(1, 1e300), 0.0, NONE, Some(10.0));
        link.receive_at(&stamped(2, 9.999), 0.0, NONE, Some(10.0));
        assert_eq!(link.stats.accepted, 2);
        let l = link.latency().unwrap();
        assert_eq!(l.count, 1);
        assert!((l.max_us - 1000.0).abs() < 1.0, "{l:?}");
    }
}
