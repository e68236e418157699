//! `[communication]`: the network the followers' messages travel over (docs/communication.md),
//! resolved against the graph into a [`CommModel`].
//!
//! The section sets what applies to every link; `[communication.leaders]` what applies to the
//! leaders' broadcasts instead (a surface beacon, say); `[[communication.link]]` one edge's own
//! delay and loss ("F3 <- L6" over radio). A delay table overrides only the keys it gives; a loss
//! or send table replaces the whole model.

use super::error::{check_num, invalid, Domain, ScenarioError};
use crate::comm::{
    CommModel, Compensation, DelayModel, LinkModel, LossModel, ReceiverPolicy, SendSchedule,
};
use serde::{Deserialize, Serialize};
use shoal_core::topology::{Node, Topology};
use std::collections::BTreeMap;

/// `[communication]` as written in a scenario file.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CommunicationSpec {
    /// Seed of the links' random streams (each link's stream mixes it with the link's names).
    #[serde(default)]
    pub seed: u64,
    /// Oldest usable message (s); absent: a message is used however old, until a newer one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_age: Option<f64>,
    /// `hold` (default: the newest message as it is) or `predict` (forward over its age).
    #[serde(default)]
    pub compensation: Compensation,
    /// When the followers send.
    #[serde(default)]
    pub send: SendSpec,
    /// How long a message takes.
    #[serde(default)]
    pub delay: DelaySpec,
    /// Whether it arrives.
    #[serde(default)]
    pub loss: LossSpec,
    /// The leaders' broadcasts, where they differ.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub leaders: Option<LeaderLinksSpec>,
    /// Single edges, where they differ.
    #[serde(default, rename = "link", skip_serializing_if = "Vec::is_empty")]
    pub links: Vec<LinkSpec>,
}

/// When a vehicle sends.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "mode", rename_all = "snake_case", deny_unknown_fields)]
pub enum SendSpec {
    /// Every step (the ideal network).
    #[default]
    Continuous,
    /// Every `period` seconds, the first at the vehicle's phase.
    Periodic {
        /// s.
        period: f64,
        /// Every vehicle's phase (s), unless `phases` gives its own.
        #[serde(default)]
        phase: f64,
        /// Per-vehicle phases (s).
        #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
        phases: BTreeMap<String, f64>,
    },
    /// One slot of `slot` seconds per vehicle of `order` in a repeating cycle; each vehicle
    /// sends once per cycle, at the start of its slot.
    Tdma {
        /// s.
        slot: f64,
        /// The vehicles in slot order (default: the followers, then the leaders when they share
        /// the channel, in scenario order).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        order: Option<Vec<String>>,
    },
}

/// How long a message takes; an absent key keeps the value of the table it overrides.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DelaySpec {
    /// Fixed part (s), default 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub latency: Option<f64>,
    /// Whether the distance adds its travel time (default true).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distance: Option<bool>,
    /// Speed of sound (m/s), default 1500.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sound_speed: Option<f64>,
    /// Bits of a message (default 0: no packet duration).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub payload_bits: Option<f64>,
    /// Bit rate (bit/s), needed with `payload_bits`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bit_rate: Option<f64>,
    /// Width of the uniform, seeded jitter (s), default 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub jitter: Option<f64>,
}

/// Whether a message arrives.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum LossSpec {
    /// Every message arrives.
    #[default]
    None,
    /// Independent loss with probability `p`.
    Bernoulli {
        /// Loss probability in [0, 1].
        p: f64,
    },
    /// Bursts: a good and a bad state, stepped once per message.
    GilbertElliott {
        /// P(good → bad) per message.
        p_good_to_bad: f64,
        /// P(bad → good) per message; the mean burst is 1 / this.
        p_bad_to_good: f64,
        /// Loss probability in the good state (default 0).
        #[serde(default)]
        loss_good: f64,
        /// Loss probability in the bad state (default 1).
        #[serde(default = "one")]
        loss_bad: f64,
    },
    /// Sure up to `sure_range`, falling linearly to nothing at `max_range`.
    Range {
        /// m.
        sure_range: f64,
        /// m.
        max_range: f64,
    },
}

fn one() -> f64 {
    1.0
}

/// `[communication.leaders]`: the leaders' broadcasts.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LeaderLinksSpec {
    /// When the leaders send (default: as the followers, sharing their TDMA cycle).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub send: Option<SendSpec>,
    /// Delay of links from leaders.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delay: Option<DelaySpec>,
    /// Loss of links from leaders.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss: Option<LossSpec>,
}

/// `[[communication.link]]`: one edge of the graph.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkSpec {
    /// The edge, `"RECEIVER <- SENDER"`.
    pub edge: String,
    /// Its delay.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delay: Option<DelaySpec>,
    /// Its loss.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss: Option<LossSpec>,
}

impl DelaySpec {
    /// `self` over `base`: the keys `self` gives, the others from `base`.
    fn over(&self, base: &DelaySpec) -> DelaySpec {
        DelaySpec {
            latency: self.latency.or(base.latency),
            distance: self.distance.or(base.distance),
            sound_speed: self.sound_speed.or(base.sound_speed),
            payload_bits: self.payload_bits.or(base.payload_bits),
            bit_rate: self.bit_rate.or(base.bit_rate),
            jitter: self.jitter.or(base.jitter),
        }
    }

    /// Checks and resolves (`field` names the table in errors).
    fn resolve(&self, field: &str) -> Result<DelayModel, ScenarioError> {
        let latency = self.latency.unwrap_or(0.0);
        check_num(&format!("{field}.latency"), latency, Domain::NonNegative)?;
        let sound_speed = self.sound_speed.unwrap_or(1500.0);
        check_num(
            &format!("{field}.sound_speed"),
            sound_speed,
            Domain::Positive,
        )?;
        let jitter = self.jitter.unwrap_or(0.0);
        check_num(&format!("{field}.jitter"), jitter, Domain::NonNegative)?;
        let bits = self.payload_bits.unwrap_or(0.0);
        check_num(&format!("{field}.payload_bits"), bits, Domain::NonNegative)?;
        let packet = match (bits > 0.0, self.bit_rate) {
            (false, _) => 0.0,
            (true, None) => {
                return Err(invalid(
                    format!("{field}.bit_rate"),
                    "required with payload_bits (bit/s)",
                ))
            }
            (true, Some(rate)) => {
                check_num(&format!("{field}.bit_rate"), rate, Domain::Positive)?;
                bits / rate
            }
        };
        Ok(DelayModel {
            latency,
            distance: self.distance.unwrap_or(true),
            sound_speed,
            packet,
            jitter,
        })
    }
}

fn check_probability(field: &str, p: f64) -> Result<(), ScenarioError> {
    check_num(field, p, Domain::NonNegative)?;
    if p > 1.0 {
        return Err(invalid(
            field,
            format!("a probability is at most 1, got {p}"),
        ));
    }
    Ok(())
}

impl LossSpec {
    fn resolve(&self, field: &str) -> Result<LossModel, ScenarioError> {
        Ok(match *self {
            LossSpec::None => LossModel::None,
            LossSpec::Bernoulli { p } => {
                check_probability(&format!("{field}.p"), p)?;
                LossModel::Bernoulli { p }
            }
            LossSpec::GilbertElliott {
                p_good_to_bad,
                p_bad_to_good,
                loss_good,
                loss_bad,
            } => {
                for (name, p) in [
                    ("p_good_to_bad", p_good_to_bad),
                    ("p_bad_to_good", p_bad_to_good),
                    ("loss_good", loss_good),
                    ("loss_bad", loss_bad),
                ] {
                    check_probability(&format!("{field}.{name}"), p)?;
                }
                LossModel::GilbertElliott {
                    p_good_to_bad,
                    p_bad_to_good,
                    loss_good,
                    loss_bad,
                }
            }
            LossSpec::Range {
                sure_range,
                max_range,
            } => {
                check_num(
                    &format!("{field}.sure_range"),
                    sure_range,
                    Domain::NonNegative,
                )?;
                check_num(&format!("{field}.max_range"), max_range, Domain::Positive)?;
                if max_range <= sure_range {
                    return Err(invalid(
                        format!("{field}.max_range"),
                        format!("must exceed sure_range = {sure_range} m, got {max_range}"),
                    ));
                }
                LossModel::Range {
                    sure_range,
                    max_range,
                }
            }
        })
    }
}

/// Whole steps of `seconds` at `dt`, at least one; the error names `field`.
fn steps(field: &str, seconds: f64, dt: f64) -> Result<u64, ScenarioError> {
    check_num(field, seconds, Domain::Positive)?;
    if seconds < dt * (1.0 - 1e-9) {
        return Err(invalid(
            field,
            format!("must be at least one step (dt = {dt} s), got {seconds}"),
        ));
    }
    Ok((seconds / dt).round() as u64)
}

/// The senders of one schedule: names (followers, then leaders) of those it applies to, and
/// whether anybody hears each.
struct Senders<'a> {
    field: &'a str,
    names: &'a [&'a str],
    heard: &'a [bool],
}

impl SendSpec {
    /// One schedule per sender of `senders`; `default_order` is the TDMA order of the whole
    /// channel (the heard followers and leaders sharing it) when none is given.
    fn resolve(
        &self,
        senders: &Senders,
        default_order: &[&str],
        all_names: &[&str],
        dt: f64,
    ) -> Result<Vec<SendSchedule>, ScenarioError> {
        let field = senders.field;
        Ok(match self {
            SendSpec::Continuous => vec![SendSchedule::Continuous; senders.names.len()],
            SendSpec::Periodic {
                period,
                phase,
                phases,
            } => {
                let period_steps = steps(&format!("{field}.period"), *period, dt)?;
                check_num(&format!("{field}.phase"), *phase, Domain::NonNegative)?;
                for (name, p) in phases {
                    let f = format!("{field}.phases.{name}");
                    if !senders.names.contains(&name.as_str()) {
                        return Err(invalid(
                            &f,
                            format!("{name:?} is not one of the vehicles this schedule sends for"),
                        ));
                    }
                    check_num(&f, *p, Domain::NonNegative)?;
                }
                senders
                    .names
                    .iter()
                    .map(|n| {
                        let p = phases.get(*n).copied().unwrap_or(*phase);
                        SendSchedule::Periodic {
                            period: period_steps,
                            phase: (p / dt).round() as u64,
                        }
                    })
                    .collect()
            }
            SendSpec::Tdma { slot, order } => {
                let slot_steps = steps(&format!("{field}.slot"), *slot, dt)?;
                let order: Vec<&str> = match order {
                    Some(o) => o.iter().map(String::as_str).collect(),
                    None => default_order.to_vec(),
                };
                let order_field = format!("{field}.order");
                for (i, name) in order.iter().enumerate() {
                    if !all_names.contains(name) {
                        return Err(invalid(&order_field, format!("unknown vehicle {name:?}")));
                    }
                    if order[..i].contains(name) {
                        return Err(invalid(&order_field, format!("{name:?} has two slots")));
                    }
                }
                let cycle = slot_steps * order.len() as u64;
                senders
                    .names
                    .iter()
                    .zip(senders.heard)
                    .map(|(n, &heard)| match order.iter().position(|o| o == n) {
                        Some(i) => Ok(SendSchedule::Tdma {
                            cycle,
                            offset: i as u64 * slot_steps,
                        }),
                        // nobody listens: no slot needed
                        None if !heard => Ok(SendSchedule::Never),
                        None => Err(invalid(
                            &order_field,
                            format!("{n:?} is heard by a follower but has no slot"),
                        )),
                    })
                    .collect::<Result<_, _>>()?
            }
        })
    }
}

/// Parses `"RECEIVER <- SENDER"` against the graph: the receiver's index and the in-edge's
/// position in its list.
fn edge_of(topo: &Topology, field: &str, text: &str) -> Result<(usize, usize), ScenarioError> {
    let (to, from) = text
        .split_once("<-")
        .ok_or_else(|| invalid(field, format!("{text:?}: expected \"RECEIVER <- SENDER\"")))?;
    let (to, from) = (to.trim(), from.trim());
    let k = topo
        .follower_names()
        .iter()
        .position(|n| n == to)
        .ok_or_else(|| invalid(field, format!("{text:?}: {to:?} is no follower")))?;
    topo.in_edges(k)
        .iter()
        .position(|e| topo.name(e.from) == from)
        .map(|idx| (k, idx))
        .ok_or_else(|| {
            invalid(
                field,
                format!("{text:?}: the graph has no edge {to} <- {from}"),
            )
        })
}

impl CommunicationSpec {
    /// Checks every value and resolves the model against the graph `topo` at step `dt`.
    pub(crate) fn resolve(&self, topo: &Topology, dt: f64) -> Result<CommModel, ScenarioError> {
        let f = "communication";
        if let Some(a) = self.max_age {
            check_num(&format!("{f}.max_age"), a, Domain::Positive)?;
            if a < dt {
                return Err(invalid(
                    format!("{f}.max_age"),
                    format!("must be at least one step (dt = {dt} s), got {a}"),
                ));
            }
        }
        let followers: Vec<&str> = topo.follower_names().iter().map(String::as_str).collect();
        let leaders: Vec<&str> = topo.leader_names().iter().map(String::as_str).collect();
        let all: Vec<&str> = followers.iter().chain(&leaders).copied().collect();
        // who is heard by some follower
        let mut heard_f = vec![false; followers.len()];
        let mut heard_l = vec![false; leaders.len()];
        for k in 0..topo.followers() {
            for e in topo.in_edges(k) {
                match e.from {
                    Node::Follower(i) => heard_f[i] = true,
                    Node::Leader(j) => heard_l[j] = true,
                }
            }
        }
        fn heard<'a>(names: &[&'a str], flags: &[bool]) -> Vec<&'a str> {
            names
                .iter()
                .zip(flags)
                .filter(|(_, &h)| h)
                .map(|(n, _)| *n)
                .collect()
        }
        let leader_send = self.leaders.as_ref().and_then(|l| l.send.as_ref());
        // the followers' channel: the leaders share it unless they have their own schedule
        let mut channel = heard(&followers, &heard_f);
        if leader_send.is_none() {
            channel.extend(heard(&leaders, &heard_l));
        }
        let follower_senders = Senders {
            field: &format!("{f}.send"),
            names: &followers,
            heard: &heard_f,
        };
        let follower_send = self.send.resolve(&follower_senders, &channel, &all, dt)?;
        let leader_send = match leader_send {
            Some(s) => s.resolve(
                &Senders {
                    field: &format!("{f}.leaders.send"),
                    names: &leaders,
                    heard: &heard_l,
                },
                &heard(&leaders, &heard_l),
                &all,
                dt,
            )?,
            None => self.send.resolve(
                &Senders {
                    field: &format!("{f}.send"),
                    names: &leaders,
                    heard: &heard_l,
                },
                &channel,
                &all,
                dt,
            )?,
        };
        // the models of every edge: section, then leaders, then the edge's own
        let section = LinkModel {
            delay: self.delay.resolve(&format!("{f}.delay"))?,
            loss: self.loss.resolve(&format!("{f}.loss"))?,
        };
        let from_leaders = match &self.leaders {
            None => section,
            Some(l) => LinkModel {
                delay: match &l.delay {
                    Some(d) => d.over(&self.delay).resolve(&format!("{f}.leaders.delay"))?,
                    None => section.delay,
                },
                loss: match &l.loss {
                    Some(x) => x.resolve(&format!("{f}.leaders.loss"))?,
                    None => section.loss,
                },
            },
        };
        let mut links: Vec<Vec<LinkModel>> = (0..topo.followers())
            .map(|k| {
                topo.in_edges(k)
                    .iter()
                    .map(|e| match e.from {
                        Node::Leader(_) => from_leaders,
                        Node::Follower(_) => section,
                    })
                    .collect()
            })
            .collect();
        let mut seen = Vec::new();
        for (i, l) in self.links.iter().enumerate() {
            let lf = format!("{f}.link[{i}]");
            let (k, idx) = edge_of(topo, &format!("{lf}.edge"), &l.edge)?;
            if seen.contains(&(k, idx)) {
                return Err(invalid(
                    format!("{lf}.edge"),
                    format!("{:?} is given twice", l.edge),
                ));
            }
            seen.push((k, idx));
            let is_leader = matches!(topo.in_edges(k)[idx].from, Node::Leader(_));
            let base_delay = match (&self.leaders, is_leader) {
                (Some(LeaderLinksSpec { delay: Some(d), .. }), true) => d.over(&self.delay),
                _ => self.delay.clone(),
            };
            let link = &mut links[k][idx];
            if let Some(d) = &l.delay {
                link.delay = d.over(&base_delay).resolve(&format!("{lf}.delay"))?;
            }
            if let Some(x) = &l.loss {
                link.loss = x.resolve(&format!("{lf}.loss"))?;
            }
        }
        Ok(CommModel {
            seed: self.seed,
            receiver: ReceiverPolicy {
                max_age: self.max_age,
                compensation: self.compensation,
            },
            follower_send,
            leader_send,
            links,
        })
    }
}
