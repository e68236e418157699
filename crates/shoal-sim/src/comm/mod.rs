//! The communication model: what happens, in simulated time, to every message a follower
//! receives — its in-neighbours' estimates and the leaders' states (docs/communication.md).
//!
//! - **When a vehicle sends** ([`SendSchedule`]): every step (continuous, the ideal network),
//!   periodically with a per-vehicle phase, or once per TDMA cycle in its slot.
//! - **How long a message takes** ([`DelayModel`]): a fixed latency, plus the distance between
//!   sender and receiver at send time over the speed of sound, plus the packet's duration
//!   (payload bits over the bit rate), plus a seeded jitter; rounded to whole steps.
//! - **Whether it arrives** ([`LossModel`]): Bernoulli, Gilbert–Elliott bursts, or by range
//!   (sure below one range, falling off linearly to nothing at a maximum range).
//! - **What the receiver uses** ([`ReceiverPolicy`]): the newest message received (zero-order
//!   hold, the sender's time stamp kept); past `max_age` the link counts as absent and its terms
//!   drop out of the estimator's sums; optionally *predicted* forward over the message's age
//!   with the sender's own rates ([`Compensation::Predict`]).
//!
//! Every link draws from its own random stream, derived from the model's seed and the link's
//! names ([`link_seed`]): the results do not depend on the thread count, and adding a vehicle
//! elsewhere does not change another link's draws. The receiving end owns all of a link's state
//! ([`InLink`]), so the very same code runs in the in-process fleet and in a networked agent.

mod inbox;
mod link;

pub use inbox::{Inbox, NetworkStep};
pub use link::{InLink, LinkCounts, Payload, Received, Usable};

/// When a sender transmits, in whole steps of the simulation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SendSchedule {
    /// Every step (the ideal network).
    Continuous,
    /// Every `period` steps, the first at step `phase`.
    Periodic {
        /// Steps between two transmissions (≥ 1).
        period: u64,
        /// Step of the first transmission.
        phase: u64,
    },
    /// Never: a vehicle nobody hears needs no slot.
    Never,
    /// Once per TDMA cycle, at the start of the sender's slot.
    Tdma {
        /// Steps of a whole cycle (every slot).
        cycle: u64,
        /// Step of the sender's slot within the cycle.
        offset: u64,
    },
}

impl SendSchedule {
    /// Whether the sender transmits at step `n`.
    #[inline]
    pub fn sends_at(&self, n: u64) -> bool {
        match *self {
            SendSchedule::Continuous => true,
            SendSchedule::Periodic { period, phase } => n >= phase && (n - phase) % period == 0,
            SendSchedule::Never => false,
            SendSchedule::Tdma { cycle, offset } => n % cycle == offset,
        }
    }
}

/// How long a message takes, in seconds: `latency + distance / sound_speed (if distance) +
/// packet + U[0, jitter)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DelayModel {
    /// Fixed part (s): processing, queueing.
    pub latency: f64,
    /// Whether the distance between sender and receiver adds its travel time.
    pub distance: bool,
    /// Speed of sound (m/s) for the travel time.
    pub sound_speed: f64,
    /// The packet's duration on the channel (s): payload bits over the bit rate.
    pub packet: f64,
    /// Width of the uniform jitter (s), 0 for none.
    pub jitter: f64,
}

impl DelayModel {
    /// No delay at all.
    pub const NONE: DelayModel = DelayModel {
        latency: 0.0,
        distance: false,
        sound_speed: 1500.0,
        packet: 0.0,
        jitter: 0.0,
    };

    /// The delay of a message over `distance` metres, with `u` ∈ [0, 1) the link's jitter draw.
    #[inline]
    pub fn seconds(&self, distance: f64, u: f64) -> f64 {
        let travel = if self.distance {
            distance / self.sound_speed
        } else {
            0.0
        };
        self.latency + travel + self.packet + self.jitter * u
    }

    /// True when every message arrives in the step it is sent.
    pub fn is_none(&self) -> bool {
        self.latency == 0.0 && !self.distance && self.packet == 0.0 && self.jitter == 0.0
    }
}

/// Whether a message arrives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LossModel {
    /// Every message arrives.
    None,
    /// Each message is lost with probability `p`, independently.
    Bernoulli {
        /// Loss probability.
        p: f64,
    },
    /// A two-state Markov chain stepped once per message: in the good state a message is lost
    /// with probability `loss_good`, in the bad one with `loss_bad`. The mean number of
    /// consecutive messages in the bad state is 1 / `p_bad_to_good`.
    GilbertElliott {
        /// Probability of going from good to bad, per message.
        p_good_to_bad: f64,
        /// Probability of going from bad to good, per message.
        p_bad_to_good: f64,
        /// Loss probability in the good state.
        loss_good: f64,
        /// Loss probability in the bad state.
        loss_bad: f64,
    },
    /// Sure delivery up to `sure_range`, then a delivery probability falling linearly to 0 at
    /// `max_range`; nothing arrives beyond it.
    Range {
        /// Distance (m) up to which every message arrives.
        sure_range: f64,
        /// Distance (m) from which no message arrives.
        max_range: f64,
    },
}

impl LossModel {
    /// The probability that a message over `distance` metres arrives, in state `bad` of a
    /// Gilbert–Elliott chain (ignored by the other models).
    #[inline]
    pub fn delivery_probability(&self, distance: f64, bad: bool) -> f64 {
        match *self {
            LossModel::None => 1.0,
            LossModel::Bernoulli { p } => 1.0 - p,
            LossModel::GilbertElliott {
                loss_good,
                loss_bad,
                ..
            } => 1.0 - if bad { loss_bad } else { loss_good },
            LossModel::Range {
                sure_range,
                max_range,
            } => {
                if distance <= sure_range {
                    1.0
                } else if distance >= max_range {
                    0.0
                } else {
                    (max_range - distance) / (max_range - sure_range)
                }
            }
        }
    }
}

/// What happens on one directed link: its delay and its loss.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkModel {
    /// How long a message takes.
    pub delay: DelayModel,
    /// Whether it arrives.
    pub loss: LossModel,
}

impl LinkModel {
    /// The ideal link: no delay, no loss.
    pub const IDEAL: LinkModel = LinkModel {
        delay: DelayModel::NONE,
        loss: LossModel::None,
    };

    /// True for the ideal link.
    pub fn is_ideal(&self) -> bool {
        self.delay.is_none() && self.loss == LossModel::None
    }
}

/// What a receiver does with an old message.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Compensation {
    /// Use the newest message as it is (zero-order hold).
    #[default]
    Hold,
    /// Predict the sender's state forward over the message's age with its own rates: a
    /// follower's x̂1 + x̂2·age (exact for a sender moving at constant x̂2), a leader's
    /// φ + φ̇·age + ½φ̈·age² and φ̇ + φ̈·age.
    Predict,
}

/// How receivers use what arrives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReceiverPolicy {
    /// Oldest usable message (s); `None`: a message is used however old (until a newer one).
    pub max_age: Option<f64>,
    /// Hold or predict.
    pub compensation: Compensation,
}

/// The communication model of a fleet, resolved against its graph.
#[derive(Debug, Clone, PartialEq)]
pub struct CommModel {
    /// Seed of every link's random stream.
    pub seed: u64,
    /// What receivers do with old messages.
    pub receiver: ReceiverPolicy,
    /// When each follower sends its estimate (scenario order).
    pub follower_send: Vec<SendSchedule>,
    /// When each leader sends its state (scenario order).
    pub leader_send: Vec<SendSchedule>,
    /// Per follower, the model of each of its in-edges, in the graph's in-edge order.
    pub links: Vec<Vec<LinkModel>>,
}

impl CommModel {
    /// True when the model is the ideal network (every message every step, no delay, no loss,
    /// no age limit): a run with it is the same as a run without any.
    pub fn is_ideal(&self) -> bool {
        let continuous = |s: &SendSchedule| *s == SendSchedule::Continuous;
        self.receiver.max_age.is_none()
            && self.follower_send.iter().all(continuous)
            && self.leader_send.iter().all(continuous)
            && self.links.iter().flatten().all(LinkModel::is_ideal)
    }
}

/// The seed of link `to <- from`'s random stream: the model's seed and the two names, mixed by
/// a fixed hash (FNV-1a, then SplitMix64), the same on every machine and in every process.
pub fn link_seed(seed: u64, to: &str, from: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in to.bytes().chain([0u8]).chain(from.bytes()) {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    let mut z = seed ^ h;
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tdma_sends_exactly_once_per_cycle_and_periodic_from_its_phase() {
        let tdma = SendSchedule::Tdma {
            cycle: 600,
            offset: 240,
        };
        for cycle in 0..20u64 {
            let sends: Vec<u64> = (cycle * 600..(cycle + 1) * 600)
                .filter(|&n| tdma.sends_at(n))
                .collect();
            assert_eq!(sends, vec![cycle * 600 + 240]);
        }
        let p = SendSchedule::Periodic {
            period: 250,
            phase: 40,
        };
        let sends: Vec<u64> = (0..1000).filter(|&n| p.sends_at(n)).collect();
        assert_eq!(sends, vec![40, 290, 540, 790]);
        assert!((0..100).all(|n| SendSchedule::Continuous.sends_at(n)));
    }

    #[test]
    fn link_seeds_depend_on_the_seed_and_both_names_in_order() {
        let a = link_seed(1, "F3", "L6");
        assert_eq!(a, link_seed(1, "F3", "L6"));
        assert_ne!(a, link_seed(2, "F3", "L6"));
        assert_ne!(a, link_seed(1, "L6", "F3"));
        // the separator keeps ("F1", "2F") and ("F12", "F") apart
        assert_ne!(link_seed(1, "F1", "2F"), link_seed(1, "F12", "F"));
    }

    #[test]
    fn range_loss_is_sure_then_linear_then_nothing() {
        let r = LossModel::Range {
            sure_range: 100.0,
            max_range: 300.0,
        };
        assert_eq!(r.delivery_probability(50.0, false), 1.0);
        assert_eq!(r.delivery_probability(100.0, false), 1.0);
        assert_eq!(r.delivery_probability(200.0, false), 0.5);
        assert_eq!(r.delivery_probability(300.0, false), 0.0);
        assert_eq!(r.delivery_probability(1e6, false), 0.0);
    }

    #[test]
    fn the_delay_adds_latency_travel_packet_and_jitter() {
        let d = DelayModel {
            latency: 0.1,
            distance: true,
            sound_speed: 1500.0,
            packet: 640.0 / 5400.0,
            jitter: 0.2,
        };
        let s = d.seconds(1500.0, 0.5);
        assert!(
            (s - (0.1 + 1.0 + 640.0 / 5400.0 + 0.1)).abs() < 1e-12,
            "{s}"
        );
        let no_distance = DelayModel {
            distance: false,
            ..d
        };
        assert!((no_distance.seconds(1e9, 0.0) - (0.1 + 640.0 / 5400.0)).abs() < 1e-12);
        assert!(DelayModel::NONE.is_none());
        assert!(!d.is_none());
    }
}
