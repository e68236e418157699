//! `shoal agent`: one follower as its own process. It subscribes to exactly its in-neighbours'
//! keys (leaders' states and followers' estimates, from the scenario's graph), publishes its own
//! estimate every step, steps the very [`VehicleSim`] the in-process simulator uses, and
//! publishes its telemetry.
//!
//! Lock-step: step n waits for step n's message of every in-neighbour, so the agent computes
//! exactly what `shoal run` computes. Real-time: the agent ticks every dt from the common start
//! time on the latest messages; one older than `max_age` is not used, and its edge drops out of
//! the estimator's sums for that step (the neighbour's slot is filled with the agent's own
//! estimate, whose difference term is zero) — the estimator then runs on the remaining
//! neighbours, or dead-reckons on its own x̂2.
//!
//! On a scenario whose network is not the ideal one (a `[communication]` section, graph phases,
//! a range), the messages pass through the simulator's own receiving end
//! ([`shoal_sim::comm::Inbox`], owned by the agent's [`VehicleSim`]): in lock-step each step's
//! messages are what the senders would transmit, and the communication model decides, in
//! simulated time, what arrives when — as in `shoal run`, bit for bit. In real time each sender's
//! newest real message is put on the simulated link at the sender's slot, delayed by the model
//! from the sender's time stamp and dropped by the link's seeded loss.

use crate::barrier::start_barrier;
use crate::error::NodeError;
use crate::keys::{self, Topic};
use crate::link::{Ages, Link, Received};
use crate::mailbox::{new_incarnation, unix_now, wait_for, Arrival, Inbox, Outbox};
use crate::measurement::{MeasurementFeed, PlantCounters};
use crate::plan::{ClockMode, NetPlan};
use crate::session::SessionError;
use crate::stats::{Latency, LinkReport, ModelCounts};
use crate::wire::{CommandMsg, EstimateMsg, Payload, ReportMsg, TelemetryMsg};
use shoal_core::params::Reference;
use shoal_core::topology::Node;
use shoal_core::{Estimate, LeaderState, Vec3, Vec5};
use shoal_sim::comm::{NetworkStep, SendSchedule};
use shoal_sim::{ActiveGraph, Model, StepError, VehicleSim, VehicleStep};
use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// What an agent did.
#[derive(Debug, Clone)]
pub struct AgentReport {
    /// The step it began at: 0, or later when it started after the common start (a restart,
    /// or a start that took too long) and joined the fleet at the current step.
    pub first_step: u64,
    /// Steps taken (with an external plant in real time: the ticks controlled on a fresh
    /// measurement).
    pub steps: u64,
    /// Its incoming links.
    pub links: Vec<LinkReport>,
    /// With an external plant: how many ticks it controlled, held τ, zeroed τ.
    pub plant: Option<PlantCounters>,
    /// Real time: how late its ticks started against the common clock (µs; `None` in
    /// lock-step).
    pub tick_lateness: Option<Latency>,
}

/// An in-neighbour: its link, and the messages not used yet (lock-step) or the latest one.
struct InLink {
    link: Link,
    kind: Kind,
    queue: VecDeque<(u64, f64, Msg)>,
    unused_steps: u64,
    was_fresh: bool,
}

#[derive(Clone, Copy)]
enum Kind {
    Leader(usize),
    Follower(usize),
}

#[derive(Clone, Copy)]
enum Msg {
    /// A leader's state and φ̈.
    Leader(LeaderState, Vec5),
    /// A follower's estimate and position.
    Estimate(Estimate, Vec3),
}

/// What an agent on a network other than the ideal one keeps for its inbox: the fleet-sized
/// arrays a [`NetworkStep`] reads (only the in-neighbours' entries and its own are filled),
/// and its row of the active graph.
struct SimulatedNetwork {
    follower_send: Vec<SendSchedule>,
    leader_send: Vec<SendSchedule>,
    leader_accel: Vec<Vec5>,
    positions: Vec<Vec3>,
    graph: ActiveGraph,
    /// Real time: per sender, the step of its newest usable message (`None`: nothing heard).
    leader_stamps: Vec<Option<u64>>,
    follower_stamps: Vec<Option<u64>>,
}

impl SimulatedNetwork {
    fn new(v: &Model, real_time: bool) -> Self {
        let (follower_send, leader_send) = v.send_schedules();
        let (n, m) = (v.topology.followers(), v.topology.leaders());
        SimulatedNetwork {
            follower_send,
            leader_send,
            leader_accel: vec![Vec5::zeros(); m],
            positions: vec![Vec3::zeros(); n],
            graph: ActiveGraph::new(
                &v.topology,
                v.schedule.clone(),
                v.range,
                v.weights_row_major(),
            ),
            leader_stamps: if real_time { vec![None; m] } else { Vec::new() },
            follower_stamps: if real_time { vec![None; n] } else { Vec::new() },
        }
    }
}

/// What an agent noticed while it ran, for its operator (the library prints nothing: the
/// caller decides where events go).
#[derive(Debug, Clone, PartialEq)]
pub enum AgentEvent {
    /// Real time: an in-neighbour's newest message has become too old to use; its edge drops
    /// out of the estimator's sums until it speaks again.
    NeighbourSilent {
        /// The in-neighbour.
        neighbour: String,
        /// Time stamp of its newest message (s; 0 if none was ever heard).
        last_heard: f64,
        /// The agent's step time (s).
        now: f64,
    },
    /// Real time with an external plant: the vehicle's newest measurement has become too old
    /// to control on; the agent sends its last τ again for a while, then zero.
    MeasurementSilent {
        /// Time stamp of the newest measurement (s; 0 if none was ever received).
        last: f64,
        /// The agent's step time (s).
        now: f64,
        /// What it sends meanwhile: "holding τ" or "τ = 0".
        tau: &'static str,
    },
    /// Real time with an external plant: a fresh measurement came after a silence; the agent
    /// controls on it again. What the silence cost is in the counts of its ticks.
    MeasurementBack {
        /// Time stamp of the newest measurement before the silence (s; 0 if none had come).
        silent_since: f64,
        /// The agent's step time (s).
        now: f64,
        /// Ticks of the silence at which the last τ was sent again.
        held: u64,
        /// Ticks of the silence at which τ = 0 was sent.
        zeroed: u64,
    },
}

impl std::fmt::Display for AgentEvent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            AgentEvent::MeasurementSilent { last, now, tau } => write!(
                f,
                "no fresh measurement of the vehicle since t = {last:.2} s (now {now:.2} s): {tau}"
            ),
            AgentEvent::MeasurementBack {
                silent_since,
                now,
                held,
                zeroed,
            } => write!(
                f,
                "fresh measurement of the vehicle again at t = {now:.2} s, after none since \
                 t = {silent_since:.2} s: τ held {held} ticks, zero {zeroed} ticks"
            ),
            AgentEvent::NeighbourSilent {
                neighbour,
                last_heard,
                now,
            } => write!(
                f,
                "{neighbour} silent, no usable message since t = {last_heard:.2} s (now {now:.2} s)"
            ),
        }
    }
}

/// How an agent runs: where its vehicle's state comes from, and fault drills.
#[derive(Debug, Clone, Copy, Default)]
pub struct AgentOptions {
    /// The vehicle is not simulated by the agent: its measured state comes from
    /// `measurement/<vehicle>` and τ goes out on `command/<vehicle>` (`shoal plant`, a real
    /// vehicle, another simulator).
    pub external_plant: bool,
    /// Stop (silently, no report) after this step, as a vehicle that crashes or loses its
    /// link would.
    pub stop_after: Option<u64>,
}

/// Runs follower `vehicle` of `v` on `session` under `plan` until the horizon; `on_event`
/// hears what the agent noticed on the way.
pub fn run_agent(
    v: &Model,
    vehicle: &str,
    session: &zenoh::Session,
    plan: &NetPlan,
    on_event: &mut dyn FnMut(AgentEvent),
) -> Result<AgentReport, NodeError> {
    run_agent_with(v, vehicle, session, plan, AgentOptions::default(), on_event)
}

/// [`run_agent`] with fault drills.
pub fn run_agent_with(
    v: &Model,
    vehicle: &str,
    session: &zenoh::Session,
    plan: &NetPlan,
    drill: AgentOptions,
    on_event: &mut dyn FnMut(AgentEvent),
) -> Result<AgentReport, NodeError> {
    if v.controller.reference == Reference::Centralised {
        return Err(NodeError::Plan(
            "the centralised baseline gives every follower η_d, which needs every leader: \
             it runs in `shoal run` only"
                .into(),
        ));
    }
    let k = v
        .follower_index(vehicle)
        .ok_or_else(|| NodeError::Plan(format!("no follower {vehicle:?} in the scenario")))?;
    let fleet = plan.fleet.as_str();
    let followers: Vec<String> = v.follower_names();
    let leader_names = v.topology.leader_names();
    let mut me = VehicleSim::new(v, k);

    // subscribe to exactly the in-neighbours' keys
    let mut links = Vec::new();
    let mut keys_in = Vec::new();
    for &j in me.leader_in() {
        keys_in
            .push(keys::key(fleet, Topic::Leader, &leader_names[j]).map_err(SessionError::from)?);
        links.push(InLink::new(&leader_names[j], Kind::Leader(j)));
    }
    for &i in me.follower_in() {
        keys_in.push(keys::key(fleet, Topic::Estimate, &followers[i]).map_err(SessionError::from)?);
        links.push(InLink::new(&followers[i], Kind::Follower(i)));
    }
    let inbox = Inbox::new(session, &keys_in)?;
    let incarnation = new_incarnation();
    let mut estimate_out = Outbox::new(session, fleet, Topic::Estimate, vehicle, incarnation)?;
    let mut feed = drill
        .external_plant
        .then(|| MeasurementFeed::new(session, fleet, vehicle))
        .transpose()?;
    let mut command_out = drill
        .external_plant
        .then(|| Outbox::new(session, fleet, Topic::Command, vehicle, incarnation))
        .transpose()?;
    let mut telemetry_out = Outbox::new(session, fleet, Topic::Telemetry, vehicle, incarnation)?;
    let mut report_out = Outbox::new(session, fleet, Topic::Report, vehicle, incarnation)?;
    let everyone = plan.barrier(&followers);
    let _ready = start_barrier(session, fleet, vehicle, &everyone, Duration::from_secs(60))?;

    let sim = &v.simulation;
    let (dt, integrator) = (sim.dt, sim.integrator);
    let mut leader_states = vec![LeaderState::default(); v.topology.leaders()];
    let mut estimates = vec![Estimate::default(); v.topology.followers()];
    let real_time = matches!(plan.clock, ClockMode::RealTime { .. });
    let mut network = (!v.ideal_network()).then(|| SimulatedNetwork::new(v, real_time));
    // per in-neighbour link, its in-edge's index in the graph's order (the inbox's order)
    let edge_of: Vec<usize> = links
        .iter()
        .map(|l| {
            let from = match l.kind {
                Kind::Leader(j) => Node::Leader(j),
                Kind::Follower(i) => Node::Follower(i),
            };
            v.topology
                .in_edges(k)
                .iter()
                .position(|e| e.from == from)
                .unwrap_or(usize::MAX)
        })
        .collect();
    let fail = |t: f64, cause| StepError {
        vehicle: vehicle.to_string(),
        t,
        cause,
    };

    let (first, ages) = match plan.clock {
        ClockMode::LockStep { .. } => (0, Ages::default()),
        ClockMode::RealTime {
            start_unix,
            max_age,
        } => {
            // a restarted agent joins at the current step
            let now = unix_now() - start_unix;
            let first = if now <= 0.0 {
                0
            } else {
                (now / dt).ceil() as u64
            };
            let ages = Ages {
                late_after: Some(dt),
                max_age: Some(max_age),
            };
            (first, ages)
        }
    };
    if first > 0 {
        if let ClockMode::RealTime { start_unix, .. } = plan.clock {
            warm_start(&mut me, &inbox, &mut links, start_unix, ages, v, k);
        }
    }
    let mut steps = 0;
    let mut step = VehicleStep::default();
    // external plant, real time: the last τ sent on a fresh measurement
    let mut last_tau: Option<Vec5> = None;
    // the silence under way: the newest measurement's time when it began, and the plant
    // counters then
    let mut silence: Option<(f64, PlantCounters)> = None;
    let mut last_position = me.position();
    let mut lateness: Vec<f32> = Vec::new();
    for n in first..=sim.steps {
        let t = n as f64 * dt;
        if let ClockMode::RealTime { start_unix, .. } = plan.clock {
            // µs, as f32: 4 bytes a tick
            lateness.push((sleep_until(start_unix + t) * 1e6) as f32);
        }
        // the vehicle's state this step runs on: its own plant's, or the one measured
        let measured = match (feed.as_mut(), plan.clock) {
            (None, _) => None,
            (Some(f), ClockMode::LockStep { timeout }) => Some(f.wait(n, timeout, vehicle)?),
            (
                Some(f),
                ClockMode::RealTime {
                    start_unix,
                    max_age,
                },
            ) => match f.newest(start_unix, ages) {
                Some(m) if t - m.t <= max_age => {
                    if let Some((silent_since, before)) = silence.take() {
                        on_event(AgentEvent::MeasurementBack {
                            silent_since,
                            now: t,
                            held: f.counters.held - before.held,
                            zeroed: f.counters.zeroed - before.zeroed,
                        });
                    }
                    f.counters.controlled += 1;
                    Some(m)
                }
                newest => {
                    // hold τ for another max_age, then zero it; the controller waits
                    let hold =
                        last_tau.is_some() && newest.is_some_and(|m| t - m.t <= 2.0 * max_age);
                    let last = newest.map_or(0.0, |m| m.t);
                    let silence_begins = silence.is_none();
                    if silence_begins {
                        silence = Some((last, f.counters));
                    }
                    let tau = match last_tau {
                        Some(tau) if hold => {
                            f.counters.held += 1;
                            tau
                        }
                        _ => {
                            f.counters.zeroed += 1;
                            Vec5::zeros()
                        }
                    };
                    if let Some(out) = command_out.as_mut() {
                        out.send(Payload::Command(CommandMsg {
                            step: n,
                            t,
                            tau: tau.into(),
                        }))?;
                    }
                    if silence_begins {
                        on_event(AgentEvent::MeasurementSilent {
                            last,
                            now: t,
                            tau: if hold { "holding τ" } else { "τ = 0" },
                        });
                    }
                    // the neighbours still hear this follower's (waiting) estimate
                    drain(&inbox, &mut links, start_unix, ages);
                    let own = me.estimate();
                    estimate_out.send(Payload::Estimate(EstimateMsg::new(
                        n,
                        t,
                        &own,
                        &last_position,
                    )))?;
                    continue;
                }
            },
        };
        let meas = measured.map_or_else(|| me.measurement(), |m| m.state);
        let own = me.estimate();
        let own_position = meas.eta_earth.fixed_rows::<3>(0).into_owned();
        last_position = own_position;
        let own_msg = EstimateMsg::new(n, t, &own, &own_position);
        match plan.clock {
            ClockMode::LockStep { timeout } => {
                estimate_out.send(Payload::Estimate(own_msg))?;
                wait_for_step(&inbox, &mut links, n, vehicle, timeout)?;
                for l in &mut links {
                    // wait_for_step saw step n at the front of every queue
                    if let Some((_, _, msg)) = l.queue.pop_front() {
                        l.fill(msg, &mut leader_states, &mut estimates, network.as_mut());
                    }
                }
            }
            ClockMode::RealTime {
                start_unix,
                max_age,
            } => {
                drain(&inbox, &mut links, start_unix, ages);
                estimate_out.send(Payload::Estimate(own_msg))?;
                for l in &mut links {
                    let fresh = match l.queue.back() {
                        Some(&(step, t_msg, msg)) if t - t_msg <= max_age => Some((step, msg)),
                        _ => None,
                    };
                    match (fresh, network.as_mut()) {
                        (Some((step, msg)), Some(net)) => {
                            l.fill(msg, &mut leader_states, &mut estimates, Some(&mut *net));
                            l.stamp(net, Some(step));
                        }
                        (Some((_, msg)), None) => {
                            l.fill(msg, &mut leader_states, &mut estimates, None)
                        }
                        // the simulated link holds what it last received
                        (None, Some(net)) => {
                            l.unused_steps += 1;
                            l.stamp(net, None);
                        }
                        (None, None) => {
                            // the edge drops out of this step's sums
                            l.unused_steps += 1;
                            let substitute = match l.kind {
                                Kind::Leader(_) => Msg::Leader(
                                    LeaderState {
                                        phi: own.xhat1,
                                        phi_dot: own.xhat2,
                                    },
                                    Vec5::zeros(),
                                ),
                                Kind::Follower(_) => Msg::Estimate(own, own_position),
                            };
                            l.fill(substitute, &mut leader_states, &mut estimates, None);
                        }
                    }
                    if l.was_fresh && fresh.is_none() {
                        on_event(AgentEvent::NeighbourSilent {
                            neighbour: l.link.sender().to_string(),
                            last_heard: l.queue.back().map_or(0.0, |m| m.1),
                            now: t,
                        });
                    }
                    l.was_fresh = fresh.is_some();
                }
            }
        }
        if let Some(net) = network.as_mut() {
            net.positions[k] = own_position;
            net.graph.update_row(k, n, &leader_states, &net.positions);
        }
        let net_step = network.as_ref().map(|net| NetworkStep {
            n,
            dt,
            follower_send: &net.follower_send,
            leader_send: &net.leader_send,
            leaders: &leader_states,
            leader_accel: &net.leader_accel,
            estimates: &estimates,
            positions: &net.positions,
            active: net.graph.active(),
            leader_stamps: &net.leader_stamps,
            follower_stamps: &net.follower_stamps,
        });
        match (feed.as_mut(), command_out.as_mut()) {
            (Some(f), Some(out)) => {
                let ctl = me
                    .control_into(
                        &meas,
                        &leader_states,
                        &estimates,
                        dt,
                        net_step.as_ref(),
                        &mut step,
                    )
                    .map_err(|cause| fail(t, cause))?;
                let tau = ctl.tau_applied;
                out.send(Payload::Command(CommandMsg {
                    step: n,
                    t,
                    tau: tau.into(),
                }))?;
                last_tau = Some(tau);
                // the true Q of this step is the plant's to know: lock-step, it comes with the
                // next measurement; real time, the newest measurement's (a tick old)
                let q_true = match plan.clock {
                    ClockMode::LockStep { timeout } => f.wait(n + 1, timeout, vehicle)?.q_true,
                    ClockMode::RealTime { .. } => measured.and_then(|m| m.q_true),
                };
                step.q_true = q_true.unwrap_or_else(|| Vec5::repeat(f64::NAN));
            }
            _ => {
                let time_part = me.disturbance().time_part(t);
                me.step_into(
                    t,
                    dt,
                    integrator,
                    &leader_states,
                    &estimates,
                    time_part.as_ref(),
                    None,
                    true, // the telemetry carries Q and ‖γ‖ of every step
                    net_step.as_ref(),
                    &mut step,
                )
                .map_err(|cause| fail(t, cause))?;
            }
        }
        let link_ages = me.inbox().map_or(&[][..], |i| i.ages());
        telemetry_out.send(Payload::Telemetry(Box::new(TelemetryMsg::new(
            n, t, &step, link_ages,
        ))))?;
        steps += 1;
        if drill.stop_after == Some(n) {
            return Ok(AgentReport {
                first_step: first,
                steps,
                links: Vec::new(),
                plant: None,
                tick_lateness: None,
            });
        }
    }
    // drain what is left, for the statistics
    if let ClockMode::RealTime { start_unix, .. } = plan.clock {
        drain(&inbox, &mut links, start_unix, ages);
    }
    let model_counts: Vec<_> = me
        .inbox()
        .map(|i| i.counts().copied().collect())
        .unwrap_or_default();
    let mut reports: Vec<LinkReport> = links
        .iter()
        .zip(&edge_of)
        .map(|(l, &e)| LinkReport {
            to: vehicle.to_string(),
            from: l.link.sender().to_string(),
            stats: l.link.stats,
            unused_steps: l.unused_steps,
            latency: l.link.latency(),
            model: model_counts.get(e).map(ModelCounts::from),
        })
        .collect();
    reports.extend(feed.as_ref().map(|f| f.report(vehicle)));
    let tick_lateness = Latency::of(&lateness);
    report_out.send(Payload::Report(ReportMsg {
        t: sim.steps as f64 * dt,
        links: reports.clone(),
        tick_lateness,
    }))?;
    Ok(AgentReport {
        first_step: first,
        steps,
        links: reports,
        plant: feed.map(|f| f.counters),
        tick_lateness,
    })
}

impl InLink {
    fn new(sender: &str, kind: Kind) -> Self {
        InLink {
            link: Link::new(
                sender,
                match kind {
                    Kind::Leader(_) => Topic::Leader,
                    Kind::Follower(_) => Topic::Estimate,
                },
            ),
            kind,
            queue: VecDeque::new(),
            unused_steps: 0,
            was_fresh: false,
        }
    }

    /// Accepts one arrival's bytes into the queue (lock-step keeps all, real-time the latest).
    fn take(&mut self, bytes: &[u8], now: f64, at_unix: f64, ages: Ages, keep_all: bool) {
        let Received::Accepted(payload) = self.link.receive_at(bytes, now, ages, Some(at_unix))
        else {
            return;
        };
        let item = match (self.kind, payload) {
            (Kind::Leader(_), Payload::Leader(m)) => {
                (m.step, m.t, Msg::Leader(m.state(), m.phi_ddot()))
            }
            (Kind::Follower(_), Payload::Estimate(m)) => {
                (m.step, m.t, Msg::Estimate(m.estimate(), m.position()))
            }
            // the link accepts only its key's kind of message
            _ => return,
        };
        if !keep_all {
            self.queue.clear();
        }
        self.queue.push_back(item);
    }

    /// Puts a message where the step reads it: the leaders' states and the followers'
    /// estimates, and for a simulated network the leader's φ̈ and the follower's position.
    fn fill(
        &self,
        msg: Msg,
        leaders: &mut [LeaderState],
        estimates: &mut [Estimate],
        network: Option<&mut SimulatedNetwork>,
    ) {
        match (self.kind, msg) {
            (Kind::Leader(j), Msg::Leader(s, accel)) => {
                leaders[j] = s;
                if let Some(net) = network {
                    net.leader_accel[j] = accel;
                }
            }
            (Kind::Follower(i), Msg::Estimate(e, position)) => {
                estimates[i] = e;
                if let Some(net) = network {
                    net.positions[i] = position;
                }
            }
            _ => {}
        }
    }

    /// Real time on a simulated network: the step of the sender's newest usable message.
    fn stamp(&self, net: &mut SimulatedNetwork, step: Option<u64>) {
        match self.kind {
            Kind::Leader(j) => net.leader_stamps[j] = step,
            Kind::Follower(i) => net.follower_stamps[i] = step,
        }
    }
}

/// Joining a running fleet: waits (up to a second) for a message from every in-neighbour, then
/// starts the estimator from their a_kj-weighted mean (leaders' φ, φ̇; followers' x̂1, x̂2).
fn warm_start(
    me: &mut VehicleSim,
    inbox: &Inbox,
    links: &mut [InLink],
    start_unix: f64,
    ages: Ages,
    v: &Model,
    k: usize,
) {
    let deadline = Instant::now() + Duration::from_secs(1);
    while Instant::now() < deadline && links.iter().any(|l| l.queue.is_empty()) {
        std::thread::sleep(Duration::from_millis(5));
        drain(inbox, links, start_unix, ages);
    }
    let mut sum = Estimate::default();
    let mut weight = 0.0;
    for l in links.iter() {
        let Some(&(_, _, msg)) = l.queue.back() else {
            continue;
        };
        let from = match l.kind {
            Kind::Leader(j) => Node::Leader(j),
            Kind::Follower(i) => Node::Follower(i),
        };
        let Some(e) = v.topology.in_edges(k).iter().find(|e| e.from == from) else {
            continue;
        };
        let (x1, x2) = match msg {
            Msg::Leader(s, _) => (s.phi, s.phi_dot),
            Msg::Estimate(e, _) => (e.xhat1, e.xhat2),
        };
        sum.xhat1 += x1 * e.weight;
        sum.xhat2 += x2 * e.weight;
        weight += e.weight;
    }
    if weight > 0.0 {
        me.warm_start(Estimate {
            xhat1: sum.xhat1 / weight,
            xhat2: sum.xhat2 / weight,
        });
    }
}

fn drain(inbox: &Inbox, links: &mut [InLink], start_unix: f64, ages: Ages) {
    while let Ok(a) = inbox.rx.try_recv() {
        if let Some(l) = links.get_mut(a.source) {
            l.take(&a.bytes, a.at_unix - start_unix, a.at_unix, ages, false);
        }
    }
}

/// Lock-step: waits until every link's queue starts with step `n` (older ones are dropped).
fn wait_for_step(
    inbox: &Inbox,
    links: &mut [InLink],
    n: u64,
    me: &str,
    timeout: f64,
) -> Result<(), NodeError> {
    let take = |links: &mut &mut [InLink], a: Arrival| {
        if let Some(l) = links.get_mut(a.source) {
            l.take(&a.bytes, 0.0, a.at_unix, Ages::default(), true);
        }
    };
    let has_step = |l: &InLink| l.queue.front().is_some_and(|m| m.0 == n);
    let done = |links: &mut &mut [InLink]| {
        let mut all = true;
        for l in links.iter_mut() {
            while l.queue.front().is_some_and(|m| m.0 < n) {
                l.queue.pop_front();
            }
            all &= has_step(l);
        }
        all
    };
    let mut state = links;
    wait_for(
        inbox,
        Duration::from_secs_f64(timeout),
        &mut state,
        take,
        done,
    )
    .map_err(|waited| NodeError::Timeout {
        me: me.to_string(),
        step: n,
        waited: waited.as_secs_f64(),
        silent: state
            .iter()
            .filter(|l| !has_step(l))
            .map(|l| l.link.sender().to_string())
            .collect(),
    })
}

/// Sleeps until the given Unix time (returns at once if it has passed); returns how late it
/// woke (s, ≥ 0): the tick's lateness.
pub(crate) fn sleep_until(unix: f64) -> f64 {
    let left = unix - unix_now();
    if left > 0.0 {
        std::thread::sleep(Duration::from_secs_f64(left));
    }
    (unix_now() - unix).max(0.0)
}
