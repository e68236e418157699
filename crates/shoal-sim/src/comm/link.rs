//! The receiving end of one directed link: its random stream, its loss process, the messages
//! in flight, the newest one received, and what it counted.

use super::{Compensation, LinkModel, LossModel, ReceiverPolicy};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use shoal_core::{Estimate, LeaderState, Vec5};
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// What a message carries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Payload {
    /// A follower's estimate x̂1, x̂2.
    Estimate(Estimate),
    /// A leader's φ, φ̇, and φ̈ for a receiver that predicts.
    Leader {
        /// φ, φ̇.
        state: LeaderState,
        /// φ̈ (zeros when nobody predicts).
        phi_ddot: Vec5,
    },
}

impl Payload {
    /// The payload predicted `age` seconds forward with the sender's own rates.
    #[inline]
    pub fn predicted(&self, age: f64) -> Payload {
        match self {
            Payload::Estimate(e) => Payload::Estimate(predict_estimate(e, age)),
            Payload::Leader { state, phi_ddot } => Payload::Leader {
                state: predict_leader(state, phi_ddot, age),
                phi_ddot: *phi_ddot,
            },
        }
    }
}

/// A follower's estimate `age` seconds on: x̂1 + x̂2·age, x̂2.
#[inline]
pub(crate) fn predict_estimate(e: &Estimate, age: f64) -> Estimate {
    Estimate {
        xhat1: e.xhat1 + e.xhat2 * age,
        xhat2: e.xhat2,
    }
}

/// A leader's state `age` seconds on: φ + φ̇·age + ½φ̈·age², φ̇ + φ̈·age.
#[inline]
pub(crate) fn predict_leader(state: &LeaderState, phi_ddot: &Vec5, age: f64) -> LeaderState {
    LeaderState {
        phi: state.phi + state.phi_dot * age + phi_ddot * (0.5 * age * age),
        phi_dot: state.phi_dot + phi_ddot * age,
    }
}

/// A message on its way: when it arrives, when it was sent, what it carries.
#[derive(Debug, Clone, Copy)]
struct InFlight {
    arrival: u64,
    stamp: u64,
    payload: Payload,
}

// a min-heap on (arrival, stamp): the earliest arrival first, ties in sending order
impl Ord for InFlight {
    fn cmp(&self, other: &Self) -> Ordering {
        (other.arrival, other.stamp).cmp(&(self.arrival, self.stamp))
    }
}
impl PartialOrd for InFlight {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl PartialEq for InFlight {
    fn eq(&self, other: &Self) -> bool {
        (self.arrival, self.stamp) == (other.arrival, other.stamp)
    }
}
impl Eq for InFlight {}

/// What one link counted.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct LinkCounts {
    /// Messages the sender put on this link.
    pub sent: u64,
    /// Messages that arrived.
    pub delivered: u64,
    /// Messages the loss model took.
    pub lost: u64,
    /// Arrived after a newer one (jitter reordered them): not used.
    pub superseded: u64,
    /// Steps at which a message was used.
    pub used_steps: u64,
    /// Steps at which the edge existed but nothing usable was held: nothing received yet, or
    /// the newest message older than `max_age`.
    pub absent_steps: u64,
    /// Steps at which the edge did not exist (a switching graph's phase, out of range).
    pub inactive_steps: u64,
    /// Σ of the used messages' ages (s), for the mean.
    pub age_sum: f64,
    /// The oldest message used (s).
    pub age_max: f64,
}

impl LinkCounts {
    /// Mean age of the messages used (s); `None` if none was.
    pub fn mean_age(&self) -> Option<f64> {
        (self.used_steps > 0).then(|| self.age_sum / self.used_steps as f64)
    }
}

/// What the receiver holds on a link at a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Received {
    /// A message to use (predicted, with [`Compensation::Predict`]) and its age (s).
    Use {
        /// The message.
        payload: Payload,
        /// Its age at this step (s).
        age: f64,
    },
    /// Nothing usable: the link's terms drop out of the sums. The age of the newest message
    /// held, if any.
    Absent {
        /// Age (s) of the newest message, too old to use; `None` if nothing arrived yet.
        age: Option<f64>,
    },
}

/// Whether a link's newest message is usable at a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Usable {
    /// Yes, of this age (s).
    Yes(f64),
    /// No: nothing received (`None`), or the newest message is of this age (s), too old.
    No(Option<f64>),
}

/// The receiving end of one directed link.
#[derive(Debug, Clone)]
pub struct InLink {
    model: LinkModel,
    rng: ChaCha8Rng,
    /// The Gilbert–Elliott chain's state.
    bad: bool,
    in_flight: BinaryHeap<InFlight>,
    /// The newest message received: its sending step and content.
    latest: Option<(u64, Payload)>,
    /// The stamp of the last message put on the link.
    last_sent: Option<u64>,
    /// What the link counted.
    pub counts: LinkCounts,
}

impl InLink {
    /// A link of model `model` drawing from the stream `seed` (see [`super::link_seed`]).
    pub fn new(model: LinkModel, seed: u64) -> Self {
        InLink {
            model,
            rng: ChaCha8Rng::seed_from_u64(seed),
            bad: false,
            in_flight: BinaryHeap::with_capacity(16),
            latest: None,
            last_sent: None,
            counts: LinkCounts::default(),
        }
    }

    /// The link's model.
    pub fn model(&self) -> &LinkModel {
        &self.model
    }

    /// The stamp (sending step) of the last message put on the link, if any.
    pub fn last_sent(&self) -> Option<u64> {
        self.last_sent
    }

    /// The sender transmits at step `n` over `distance` metres: the loss model decides whether
    /// the message arrives, the delay model when (`n` + round(delay / dt)). Only the draws a
    /// model needs are taken from the stream, in a fixed order: the chain's transition, the
    /// loss, the jitter.
    #[inline]
    pub fn transmit(&mut self, n: u64, payload: Payload, distance: f64, dt: f64) {
        self.transmit_stamped(n, n, payload, distance, dt);
    }

    /// [`Self::transmit`] of a message the sender stamped at step `stamp` ≤ `n` (a real
    /// network carried it to the receiver by step `n`): the model's delay counts from the
    /// stamp, and it arrives no earlier than `n`.
    #[inline]
    pub fn transmit_stamped(
        &mut self,
        n: u64,
        stamp: u64,
        payload: Payload,
        distance: f64,
        dt: f64,
    ) {
        self.counts.sent += 1;
        self.last_sent = Some(stamp);
        if let LossModel::GilbertElliott {
            p_good_to_bad,
            p_bad_to_good,
            ..
        } = self.model.loss
        {
            let u: f64 = self.rng.gen();
            self.bad = if self.bad {
                u >= p_bad_to_good
            } else {
                u < p_good_to_bad
            };
        }
        let lost = match self.model.loss {
            LossModel::None => false,
            loss => {
                let u: f64 = self.rng.gen();
                u >= loss.delivery_probability(distance, self.bad)
            }
        };
        let jitter: f64 = if self.model.delay.jitter > 0.0 {
            self.rng.gen()
        } else {
            0.0
        };
        if lost {
            self.counts.lost += 1;
            return;
        }
        let delay = self.model.delay.seconds(distance, jitter);
        let steps = (delay / dt).round().max(0.0) as u64;
        self.in_flight.push(InFlight {
            arrival: (stamp + steps).max(n),
            stamp,
            payload,
        });
    }

    /// Takes in every message arriving by step `n`, keeping the newest by sending time.
    #[inline]
    pub fn deliver(&mut self, n: u64) {
        while self.in_flight.peek().is_some_and(|m| m.arrival <= n) {
            let Some(m) = self.in_flight.pop() else { break };
            self.counts.delivered += 1;
            match self.latest {
                Some((stamp, _)) if stamp >= m.stamp => self.counts.superseded += 1,
                _ => self.latest = Some((m.stamp, m.payload)),
            }
        }
    }

    /// What the receiver uses at step `n` (time step `dt`) under `policy`, counted.
    #[inline]
    pub fn current(&mut self, n: u64, dt: f64, policy: &ReceiverPolicy) -> Received {
        match (self.usable(n, dt, policy), self.latest) {
            (Usable::Yes(age), Some((_, payload))) => {
                let payload = match policy.compensation {
                    Compensation::Hold => payload,
                    Compensation::Predict => payload.predicted(age),
                };
                Received::Use { payload, age }
            }
            (Usable::No(age), _) => Received::Absent { age },
            // usable means something was received
            (Usable::Yes(_), None) => Received::Absent { age: None },
        }
    }

    /// Whether the newest message received is usable at step `n` under `policy` (counted),
    /// and its age; [`Self::latest`] is then the message. What [`Self::current`] decides,
    /// without copying the message.
    #[inline]
    pub fn usable(&mut self, n: u64, dt: f64, policy: &ReceiverPolicy) -> Usable {
        let Some((stamp, _)) = &self.latest else {
            self.counts.absent_steps += 1;
            return Usable::No(None);
        };
        let age = n.saturating_sub(*stamp) as f64 * dt;
        if policy.max_age.is_some_and(|max| age > max) {
            self.counts.absent_steps += 1;
            return Usable::No(Some(age));
        }
        self.counts.used_steps += 1;
        self.counts.age_sum += age;
        self.counts.age_max = self.counts.age_max.max(age);
        Usable::Yes(age)
    }

    /// The newest message received, if any (as sent: not predicted).
    #[inline]
    pub fn latest(&self) -> Option<&Payload> {
        self.latest.as_ref().map(|(_, p)| p)
    }

    /// Messages still on their way.
    pub fn in_flight(&self) -> usize {
        self.in_flight.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::comm::{DelayModel, SendSchedule};

    fn est(x: f64) -> Payload {
        Payload::Estimate(Estimate {
            xhat1: Vec5::repeat(x),
            xhat2: Vec5::zeros(),
        })
    }

    const HOLD: ReceiverPolicy = ReceiverPolicy {
        max_age: None,
        compensation: Compensation::Hold,
    };

    fn delayed(latency: f64) -> LinkModel {
        LinkModel {
            delay: DelayModel {
                latency,
                ..DelayModel::NONE
            },
            loss: LossModel::None,
        }
    }

    /// Sends the step number every step for `steps` steps; returns the value used per step.
    fn run(link: &mut InLink, steps: u64, dt: f64, policy: &ReceiverPolicy) -> Vec<Option<f64>> {
        (0..steps)
            .map(|n| {
                link.transmit(n, est(n as f64), 0.0, dt);
                link.deliver(n);
                match link.current(n, dt, policy) {
                    Received::Use {
                        payload: Payload::Estimate(e),
                        ..
                    } => Some(e.xhat1[0]),
                    _ => None,
                }
            })
            .collect()
    }

    #[test]
    fn a_fixed_latency_delays_by_exactly_its_rounded_number_of_steps() {
        let dt = 1e-3;
        for (latency, steps) in [
            (0.0, 0u64),
            (0.0004, 0),
            (0.0006, 1),
            (0.25, 250),
            (1.2345, 1235),
        ] {
            let mut link = InLink::new(delayed(latency), 1);
            let used = run(&mut link, 3000, dt, &HOLD);
            for (n, u) in used.iter().enumerate() {
                let n = n as u64;
                if n < steps {
                    assert_eq!(*u, None, "latency {latency}: step {n} used something");
                } else {
                    assert_eq!(*u, Some((n - steps) as f64), "latency {latency}, step {n}");
                }
            }
            assert_eq!(link.counts.age_max, steps as f64 * dt);
        }
    }

    #[test]
    fn bernoulli_loss_delivers_one_minus_p_within_three_sigma() {
        let n = 40_000u64;
        for p in [0.05, 0.3, 0.7] {
            let mut link = InLink::new(
                LinkModel {
                    delay: DelayModel::NONE,
                    loss: LossModel::Bernoulli { p },
                },
                super::super::link_seed(9, "F1", "F2"),
            );
            for k in 0..n {
                link.transmit(k, est(0.0), 0.0, 1e-3);
                link.deliver(k);
            }
            let share = link.counts.delivered as f64 / n as f64;
            let sigma = (p * (1.0 - p) / n as f64).sqrt();
            assert!(
                (share - (1.0 - p)).abs() < 3.0 * sigma,
                "p = {p}: delivered {share}, expected {} ± {}",
                1.0 - p,
                3.0 * sigma
            );
            assert_eq!(link.counts.delivered + link.counts.lost, n);
        }
    }

    #[test]
    fn gilbert_elliott_bursts_have_the_mean_length_of_their_parameters() {
        // loss only in the bad state: a burst of losses is a stay in the bad state, geometric
        // with mean 1 / p_bad_to_good; the stationary loss share is p_gb / (p_gb + p_bg)
        let (p_gb, p_bg) = (0.02, 0.25);
        let mut link = InLink::new(
            LinkModel {
                delay: DelayModel::NONE,
                loss: LossModel::GilbertElliott {
                    p_good_to_bad: p_gb,
                    p_bad_to_good: p_bg,
                    loss_good: 0.0,
                    loss_bad: 1.0,
                },
            },
            3,
        );
        let n = 400_000u64;
        let (mut bursts, mut in_burst, mut lost_total) = (0u64, false, 0u64);
        for k in 0..n {
            let before = link.counts.lost;
            link.transmit(k, est(0.0), 0.0, 1e-3);
            let lost = link.counts.lost > before;
            if lost && !in_burst {
                bursts += 1;
            }
            in_burst = lost;
            lost_total += u64::from(lost);
        }
        let mean_burst = lost_total as f64 / bursts as f64;
        let expected = 1.0 / p_bg;
        // the burst length is geometric: its standard deviation is √(1 − p)/p; over ≥ 3 000
        // bursts the mean is within 3σ/√bursts
        let sigma = (1.0 - p_bg).sqrt() / p_bg / (bursts as f64).sqrt();
        assert!(bursts > 3000, "{bursts} bursts");
        assert!(
            (mean_burst - expected).abs() < 3.0 * sigma,
            "mean burst {mean_burst}, expected {expected} ± {}",
            3.0 * sigma
        );
        let share = lost_total as f64 / n as f64;
        let stationary = p_gb / (p_gb + p_bg);
        assert!((share - stationary).abs() < 0.01, "{share} vs {stationary}");
    }

    #[test]
    fn nothing_arrives_beyond_the_maximum_range() {
        let mut link = InLink::new(
            LinkModel {
                delay: DelayModel::NONE,
                loss: LossModel::Range {
                    sure_range: 100.0,
                    max_range: 400.0,
                },
            },
            5,
        );
        for (k, d) in (0..20_000u64).zip([400.0, 401.0, 1e4].iter().cycle()) {
            link.transmit(k, est(0.0), *d, 1e-3);
        }
        assert_eq!(link.counts.lost, 20_000);
        for k in 0..5_000u64 {
            link.transmit(k, est(0.0), 99.9, 1e-3);
        }
        assert_eq!(link.counts.lost, 20_000, "lost below the sure range");
    }

    #[test]
    fn past_max_age_the_link_is_absent_and_tdma_messages_age_by_the_cycle() {
        // one message per 100-step cycle, 20 steps of latency, max age 0.1 s: used from its
        // arrival until it is 0.1 s old, then absent until the next arrives
        let dt = 1e-3;
        let tdma = SendSchedule::Tdma {
            cycle: 100,
            offset: 30,
        };
        let policy = ReceiverPolicy {
            max_age: Some(0.1),
            compensation: Compensation::Hold,
        };
        let mut link = InLink::new(delayed(0.02), 1);
        let mut used = Vec::new();
        for n in 0..1000u64 {
            if tdma.sends_at(n) {
                link.transmit(n, est(n as f64), 0.0, dt);
            }
            link.deliver(n);
            used.push(link.current(n, dt, &policy));
        }
        assert_eq!(link.counts.sent, 10, "one message per cycle");
        for (n, r) in used.iter().enumerate() {
            // steps since the last transmission (at 30 + 100 m), which arrives 20 steps later
            let since = (n as i64 - 30).rem_euclid(100) as u64;
            let n = n as u64;
            let expected = if n < 50 {
                None // nothing has arrived
            } else if since >= 20 {
                Some((n - since, since)) // the last one, arrived
            } else if since == 0 {
                Some((n - 100, 100)) // the one before, exactly 0.1 s old
            } else {
                None // the one before is older than 0.1 s, the last not arrived yet
            };
            match (r, expected) {
                (Received::Use { payload, age }, Some((sent, steps))) => {
                    assert_eq!(*payload, est(sent as f64), "step {n}");
                    assert!(
                        (age - steps as f64 * dt).abs() < 1e-12,
                        "step {n}: age {age}"
                    );
                }
                (Received::Absent { .. }, None) => {}
                other => panic!("step {n}: {other:?}"),
            }
        }
    }

    #[test]
    fn prediction_equals_hold_at_zero_age_and_is_exact_at_constant_rate() {
        let e = Estimate {
            xhat1: Vec5::new(1.0, -2.0, 3.5, 0.1, 0.25),
            xhat2: Vec5::new(0.6, 0.3, -0.25, 0.001, -0.002),
        };
        assert_eq!(Payload::Estimate(e).predicted(0.0), Payload::Estimate(e));
        // a neighbour moving at constant x̂2: its estimate `age` later is x̂1 + x̂2·age
        for age in [0.5, 3.0, 20.0] {
            let later = Estimate {
                xhat1: e.xhat1 + e.xhat2 * age,
                xhat2: e.xhat2,
            };
            assert_eq!(
                Payload::Estimate(e).predicted(age),
                Payload::Estimate(later)
            );
        }
        // a leader under constant φ̈: exact to rounding
        let (phi, v, a) = (
            Vec5::new(10.0, -4.0, 2.0, 0.05, 1.0),
            Vec5::new(0.6, 1.5, -0.25, 0.0, 0.01),
            Vec5::new(0.0, -0.01, 0.0, 0.0, 1e-4),
        );
        let leader = Payload::Leader {
            state: LeaderState { phi, phi_dot: v },
            phi_ddot: a,
        };
        assert_eq!(leader.predicted(0.0), leader);
        let t = 7.0;
        let Payload::Leader { state, .. } = leader.predicted(t) else {
            unreachable!()
        };
        assert!((state.phi - (phi + v * t + a * (t * t / 2.0))).abs().max() < 1e-12);
        assert!((state.phi_dot - (v + a * t)).abs().max() < 1e-12);
    }

    #[test]
    fn jitter_never_lets_an_older_message_replace_a_newer_one() {
        let dt = 1e-3;
        let model = LinkModel {
            delay: DelayModel {
                jitter: 0.05,
                ..DelayModel::NONE
            },
            loss: LossModel::None,
        };
        let mut link = InLink::new(model, 11);
        let mut newest = -1.0f64;
        for n in 0..5000u64 {
            link.transmit(n, est(n as f64), 0.0, dt);
            link.deliver(n);
            if let Received::Use {
                payload: Payload::Estimate(e),
                ..
            } = link.current(n, dt, &HOLD)
            {
                assert!(e.xhat1[0] >= newest, "went back at step {n}");
                newest = e.xhat1[0];
            }
        }
        assert!(link.counts.superseded > 0, "the jitter reordered nothing");
        assert!(link.counts.age_max <= 0.05 + 1e-12);
    }
}
