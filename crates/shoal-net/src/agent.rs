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

use crate::barrier::start_barrier;
use crate::error::NodeError;
use crate::keys::{self, Topic};
use crate::link::{Ages, Link, Received};
use crate::mailbox::{new_incarnation, unix_now, wait_for, Arrival, Inbox, Outbox};
use crate::plan::{ClockMode, NetPlan};
use crate::session::SessionError;
use crate::stats::LinkReport;
use crate::wire::{EstimateMsg, Payload, ReportMsg, TelemetryMsg};
use shoal_core::params::Reference;
use shoal_core::topology::Node;
use shoal_core::{Estimate, LeaderState};
use shoal_sim::{Model, StepError, VehicleSim, VehicleStep};
use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// What an agent did.
#[derive(Debug, Clone)]
pub struct AgentReport {
    /// Steps taken.
    pub steps: u64,
    /// Its incoming links.
    pub links: Vec<LinkReport>,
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
    Leader(LeaderState),
    Estimate(Estimate),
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
}

impl std::fmt::Display for AgentEvent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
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

/// Fault drills.
#[derive(Debug, Clone, Copy, Default)]
pub struct AgentOptions {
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
    if !v.ideal_network() {
        return Err(NodeError::Plan(
            "the networked fleet carries every message at once over a fixed graph: a \
             [communication] section, graph phases or a graph range run in `shoal run`"
                .into(),
        ));
    }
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
    let mut telemetry_out = Outbox::new(session, fleet, Topic::Telemetry, vehicle, incarnation)?;
    let mut report_out = Outbox::new(session, fleet, Topic::Report, vehicle, incarnation)?;
    let everyone = crate::plan::participants(&followers);
    let _ready = start_barrier(session, fleet, vehicle, &everyone, Duration::from_secs(60))?;

    let sim = &v.simulation;
    let (dt, integrator) = (sim.dt, sim.integrator);
    let mut leader_states = vec![LeaderState::default(); v.topology.leaders()];
    let mut estimates = vec![Estimate::default(); v.topology.followers()];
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
    for n in first..=sim.steps {
        let t = n as f64 * dt;
        let own = me.estimate();
        match plan.clock {
            ClockMode::LockStep { timeout } => {
                estimate_out.send(Payload::Estimate(EstimateMsg::new(n, t, &own)))?;
                wait_for_step(&inbox, &mut links, n, vehicle, timeout)?;
                for l in &mut links {
                    // wait_for_step saw step n at the front of every queue
                    if let Some((_, _, msg)) = l.queue.pop_front() {
                        l.fill(msg, &mut leader_states, &mut estimates);
                    }
                }
            }
            ClockMode::RealTime {
                start_unix,
                max_age,
            } => {
                sleep_until(start_unix + t);
                drain(&inbox, &mut links, start_unix, ages);
                estimate_out.send(Payload::Estimate(EstimateMsg::new(n, t, &own)))?;
                for l in &mut links {
                    let fresh = match l.queue.back() {
                        Some(&(_, t_msg, msg)) if t - t_msg <= max_age => Some(msg),
                        _ => None,
                    };
                    match fresh {
                        Some(msg) => l.fill(msg, &mut leader_states, &mut estimates),
                        None => {
                            // the edge drops out of this step's sums
                            l.unused_steps += 1;
                            let substitute = match l.kind {
                                Kind::Leader(_) => Msg::Leader(LeaderState {
                                    phi: own.xhat1,
                                    phi_dot: own.xhat2,
                                }),
                                Kind::Follower(_) => Msg::Estimate(own),
                            };
                            l.fill(substitute, &mut leader_states, &mut estimates);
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
            None,
            &mut step,
        )
        .map_err(|cause| fail(t, cause))?;
        telemetry_out.send(Payload::Telemetry(Box::new(TelemetryMsg::new(n, t, &step))))?;
        steps += 1;
        if drill.stop_after == Some(n) {
            return Ok(AgentReport {
                steps,
                links: Vec::new(),
            });
        }
    }
    // drain what is left, for the statistics
    if let ClockMode::RealTime { start_unix, .. } = plan.clock {
        drain(&inbox, &mut links, start_unix, ages);
    }
    let reports: Vec<LinkReport> = links
        .iter()
        .map(|l| LinkReport {
            to: vehicle.to_string(),
            from: l.link.sender().to_string(),
            stats: l.link.stats,
            unused_steps: l.unused_steps,
            latency: l.link.latency(),
        })
        .collect();
    report_out.send(Payload::Report(ReportMsg {
        t: sim.steps as f64 * dt,
        links: reports.clone(),
    }))?;
    Ok(AgentReport {
        steps,
        links: reports,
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
            (Kind::Leader(_), Payload::Leader(m)) => (m.step, m.t, Msg::Leader(m.state())),
            (Kind::Follower(_), Payload::Estimate(m)) => (m.step, m.t, Msg::Estimate(m.estimate())),
            // the link accepts only its key's kind of message
            _ => return,
        };
        if !keep_all {
            self.queue.clear();
        }
        self.queue.push_back(item);
    }

    fn fill(&self, msg: Msg, leaders: &mut [LeaderState], estimates: &mut [Estimate]) {
        match (self.kind, msg) {
            (Kind::Leader(j), Msg::Leader(s)) => leaders[j] = s,
            (Kind::Follower(i), Msg::Estimate(e)) => estimates[i] = e,
            _ => {}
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
            Msg::Leader(s) => (s.phi, s.phi_dot),
            Msg::Estimate(e) => (e.xhat1, e.xhat2),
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

/// Sleeps until the given Unix time (returns at once if it has passed).
pub(crate) fn sleep_until(unix: f64) {
    let left = unix - unix_now();
    if left > 0.0 {
        std::thread::sleep(Duration::from_secs_f64(left));
    }
}
