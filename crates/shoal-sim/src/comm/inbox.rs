//! The receiving end of all of one follower's in-edges: it takes what its senders transmit at a
//! step, delivers what has arrived, and hands the controller one message per in-edge — the
//! newest received, predicted if asked — or, for an absent edge, the follower's own estimate,
//! whose difference term in (9) is zero: the edge drops out of the sums.

use super::link::{predict_estimate, predict_leader, Usable};
use super::{
    link_seed, CommModel, Compensation, InLink, LinkCounts, Payload, ReceiverPolicy, SendSchedule,
};
use shoal_core::{Estimate, LeaderState, Vec3, Vec5};

/// What a step of the network needs from the whole fleet (the same for every follower).
#[derive(Debug, Clone, Copy)]
pub struct NetworkStep<'a> {
    /// Step index.
    pub n: u64,
    /// Step (s).
    pub dt: f64,
    /// When each follower sends (scenario order).
    pub follower_send: &'a [SendSchedule],
    /// When each leader sends.
    pub leader_send: &'a [SendSchedule],
    /// The leaders' states at this step.
    pub leaders: &'a [LeaderState],
    /// The leaders' φ̈ at this step (for receivers that predict; may be empty otherwise).
    pub leader_accel: &'a [Vec5],
    /// The followers' estimates at this step (what they would transmit).
    pub estimates: &'a [Estimate],
    /// The followers' positions at this step.
    pub positions: &'a [Vec3],
    /// Per follower, per in-edge of the graph: whether the edge exists at this step (`None`:
    /// every edge does).
    pub active: Option<&'a [Vec<bool>]>,
    /// Where the payloads came over a real network (a networked agent in real time): per
    /// leader, the step its newest message was stamped with (`None`: nothing heard). Empty:
    /// every payload is of step `n` (the simulator, lock-step).
    pub leader_stamps: &'a [Option<u64>],
    /// The same per follower.
    pub follower_stamps: &'a [Option<u64>],
}

/// The stamp of sender `j`'s payload: `n` without stamps, `None` when nothing new was heard.
#[inline]
fn stamp_of(stamps: &[Option<u64>], j: usize, n: u64) -> Option<u64> {
    if stamps.is_empty() {
        Some(n)
    } else {
        stamps.get(j).copied().flatten()
    }
}

/// The sender of one in-edge.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Sender {
    Leader(usize),
    Follower(usize),
}

/// One follower's in-edges on the network.
#[derive(Debug, Clone)]
pub struct Inbox {
    follower: usize,
    policy: ReceiverPolicy,
    /// Per in-edge in the graph's order: its sender, its slot among the controller's messages
    /// of that kind (the graph's order, leaders and followers apart), and its link.
    edges: Vec<(Sender, usize, InLink)>,
    /// The messages handed to the controller this step, in its order.
    leader_msgs: Vec<LeaderState>,
    follower_msgs: Vec<Estimate>,
    /// Per in-edge (graph order): age (s) of the newest message held, NaN before the first.
    ages: Vec<f64>,
}

impl Inbox {
    /// The in-edges of follower `k` under `model` (or the ideal network), their senders named by
    /// `names(sender)` for the links' random streams. `edges` lists the in-edges in the graph's
    /// order: the sender and whether it is a leader.
    pub fn new(
        k: usize,
        model: Option<&CommModel>,
        edges: &[(bool, usize)],
        receiver_name: &str,
        sender_name: impl Fn(bool, usize) -> String,
    ) -> Self {
        let policy = model.map_or(
            ReceiverPolicy {
                max_age: None,
                compensation: super::Compensation::Hold,
            },
            |m| m.receiver,
        );
        let seed = model.map_or(0, |m| m.seed);
        let mut built = Vec::with_capacity(edges.len());
        let (mut n_leaders, mut n_followers) = (0, 0);
        for (idx, &(is_leader, j)) in edges.iter().enumerate() {
            let link_model = model.map_or(super::LinkModel::IDEAL, |m| m.links[k][idx]);
            let link = InLink::new(
                link_model,
                link_seed(seed, receiver_name, &sender_name(is_leader, j)),
            );
            if is_leader {
                built.push((Sender::Leader(j), n_leaders, link));
                n_leaders += 1;
            } else {
                built.push((Sender::Follower(j), n_followers, link));
                n_followers += 1;
            }
        }
        Inbox {
            follower: k,
            policy,
            leader_msgs: vec![LeaderState::default(); n_leaders],
            follower_msgs: vec![Estimate::default(); n_followers],
            ages: vec![f64::NAN; built.len()],
            edges: built,
        }
    }

    /// One step: every in-edge whose sender transmits at `net.n` puts its message on the link
    /// (over the distance from `own_position`), every link delivers what has arrived, and the
    /// controller's messages are chosen: the newest usable one, or `own` where the edge is
    /// absent (not in the graph now, nothing received, or too old). Returns the messages in the
    /// controller's order (leaders, followers).
    #[inline]
    pub fn step(
        &mut self,
        net: &NetworkStep,
        own: &Estimate,
        own_position: &Vec3,
    ) -> (&[LeaderState], &[Estimate]) {
        let n = net.n;
        let active = net.active.map(|a| &a[self.follower]);
        for (idx, (sender, slot, link)) in self.edges.iter_mut().enumerate() {
            let (sends, stamps, j) = match *sender {
                Sender::Leader(j) => (net.leader_send[j].sends_at(n), net.leader_stamps, j),
                Sender::Follower(i) => (net.follower_send[i].sends_at(n), net.follower_stamps, i),
            };
            // a sender transmits in its slot what it has; over a real network, only a message
            // newer than the last one it put on this link
            let stamp = if sends { stamp_of(stamps, j, n) } else { None };
            if let Some(stamp) = stamp.filter(|&s| link.last_sent().map_or(true, |l| s > l)) {
                let (payload, position) = match *sender {
                    Sender::Leader(j) => (
                        Payload::Leader {
                            state: net.leaders[j],
                            phi_ddot: net.leader_accel.get(j).copied().unwrap_or_else(Vec5::zeros),
                        },
                        net.leaders[j].phi.fixed_rows::<3>(0).into_owned(),
                    ),
                    Sender::Follower(i) => (Payload::Estimate(net.estimates[i]), net.positions[i]),
                };
                let distance = (position - own_position).norm();
                link.transmit_stamped(n, stamp, payload, distance, net.dt);
            }
            link.deliver(n);
            let exists = active.map_or(true, |a| a[idx]);
            let usable = if exists {
                link.usable(n, net.dt, &self.policy)
            } else {
                link.counts.inactive_steps += 1;
                Usable::No(None)
            };
            let predict = self.policy.compensation == Compensation::Predict;
            // the message (predicted over its age if asked), or what makes the edge's terms zero
            self.ages[idx] = match (usable, link.latest()) {
                (Usable::Yes(age), Some(p)) => {
                    match (*sender, p) {
                        (Sender::Leader(_), Payload::Leader { state, phi_ddot }) => {
                            self.leader_msgs[*slot] = if predict {
                                predict_leader(state, phi_ddot, age)
                            } else {
                                *state
                            };
                        }
                        (Sender::Follower(_), Payload::Estimate(e)) => {
                            self.follower_msgs[*slot] = if predict {
                                predict_estimate(e, age)
                            } else {
                                *e
                            };
                        }
                        // a link carries its sender's kind of message only
                        _ => {}
                    }
                    age
                }
                (usable, _) => {
                    match *sender {
                        Sender::Leader(_) => {
                            self.leader_msgs[*slot] = LeaderState {
                                phi: own.xhat1,
                                phi_dot: own.xhat2,
                            };
                        }
                        Sender::Follower(_) => self.follower_msgs[*slot] = *own,
                    }
                    match usable {
                        Usable::No(Some(age)) => age,
                        _ => f64::NAN,
                    }
                }
            };
        }
        (&self.leader_msgs, &self.follower_msgs)
    }

    /// Per in-edge (graph order): the age (s) of the newest message held at the last step, NaN
    /// before the first arrived.
    pub fn ages(&self) -> &[f64] {
        &self.ages
    }

    /// What each in-edge counted (graph order).
    pub fn counts(&self) -> impl Iterator<Item = &LinkCounts> {
        self.edges.iter().map(|(_, _, l)| &l.counts)
    }
}
