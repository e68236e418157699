//! `shoal leaders`: the virtual leaders as one process, publishing each leader's φ, φ̇ (and φ̈,
//! when the scenario's receivers predict) under `shoal/<fleet>/leader/<name>` every step. Lock-step: step n goes out once every follower's
//! estimate of step n − WINDOW has been heard (so nobody's queue grows without bound); real-time:
//! at t_n on the wall clock.

use crate::agent::sleep_until;
use crate::barrier::start_barrier;
use crate::error::NodeError;
use crate::keys::{self, Topic};
use crate::link::{Ages, Link, Received};
use crate::mailbox::{new_incarnation, wait_for, Arrival, Inbox, Outbox};
use crate::plan::{ClockMode, NetPlan, LEADERS};
use crate::session::SessionError;
use crate::stats::LinkReport;
use crate::wire::{LeaderMsg, Payload, ReportMsg};
use shoal_core::leader::Leader;
use shoal_core::Vec5;
use shoal_sim::{LeaderAccelerations, Model, StepError};
use std::time::Duration;

/// How many steps the leaders may run ahead of the slowest follower in lock-step.
pub const WINDOW: u64 = 8;

/// Runs the leaders of `v` until the horizon; returns the links it listened to (lock-step).
pub fn run_leaders(
    v: &Model,
    session: &zenoh::Session,
    plan: &NetPlan,
) -> Result<Vec<LinkReport>, NodeError> {
    let fleet = plan.fleet.as_str();
    let names = v.topology.leader_names();
    let followers: Vec<String> = v.follower_names();
    let incarnation = new_incarnation();
    let mut outs = names
        .iter()
        .map(|n| Outbox::new(session, fleet, Topic::Leader, n, incarnation))
        .collect::<Result<Vec<_>, _>>()?;
    let mut report_out = Outbox::new(session, fleet, Topic::Report, LEADERS, incarnation)?;
    let lockstep = matches!(plan.clock, ClockMode::LockStep { .. });
    // lock-step: hear every follower's estimates, to keep within WINDOW steps of them
    let keys_in = if lockstep {
        followers
            .iter()
            .map(|f| keys::key(fleet, Topic::Estimate, f).map_err(SessionError::from))
            .collect::<Result<Vec<_>, _>>()?
    } else {
        Vec::new()
    };
    let inbox = Inbox::new(session, &keys_in)?;
    let mut links: Vec<Link> = followers
        .iter()
        .map(|f| Link::new(f, Topic::Estimate))
        .collect();
    let mut heard: Vec<Option<u64>> = vec![None; followers.len()];
    let everyone = plan.barrier(&followers);
    let _ready = start_barrier(session, fleet, LEADERS, &everyone, Duration::from_secs(60))?;

    let mut leaders: Vec<Leader> = v
        .leaders
        .iter()
        .map(|l| Leader::new(l.path.clone()))
        .collect();
    let mut accel = LeaderAccelerations::new(v);
    let dt = v.simulation.dt;
    let steps = v.simulation.steps;
    // real time: leaders started again (after their process died) join at the current step
    let first = match plan.clock {
        ClockMode::RealTime { start_unix, .. } => {
            let now = crate::mailbox::unix_now() - start_unix;
            if now <= 0.0 {
                0
            } else {
                ((now / dt).ceil() as u64).min(steps)
            }
        }
        ClockMode::LockStep { .. } => 0,
    };
    for n in first..=steps {
        let t = n as f64 * dt;
        match plan.clock {
            ClockMode::LockStep { timeout } => {
                let need = n.saturating_sub(WINDOW);
                let caught_up = |h: &Option<u64>| h.is_some_and(|s| s >= need);
                let mut state = (&mut links, &mut heard);
                let take = |(links, heard): &mut (&mut Vec<Link>, &mut Vec<Option<u64>>),
                            a: Arrival| hear(links, heard, a);
                let done = |(_, heard): &mut (&mut Vec<Link>, &mut Vec<Option<u64>>)| {
                    n < WINDOW || heard.iter().all(caught_up)
                };
                let timeout = Duration::from_secs_f64(timeout);
                if let Err(waited) = wait_for(&inbox, timeout, &mut state, take, done) {
                    return Err(NodeError::Timeout {
                        me: LEADERS.into(),
                        step: n,
                        waited: waited.as_secs_f64(),
                        silent: followers
                            .iter()
                            .zip(&heard)
                            .filter(|(_, h)| !caught_up(h))
                            .map(|(f, _)| f.clone())
                            .collect(),
                    });
                }
            }
            ClockMode::RealTime { start_unix, .. } => {
                sleep_until(start_unix + t);
            }
        }
        accel.update(n, t);
        for (j, (leader, out)) in leaders.iter_mut().zip(&mut outs).enumerate() {
            let state = leader.state(t).map_err(|cause| StepError {
                vehicle: names[j].clone(),
                t,
                cause,
            })?;
            let phi_ddot = accel.get().get(j).copied().unwrap_or_else(Vec5::zeros);
            out.send(Payload::Leader(LeaderMsg::new(n, t, &state, &phi_ddot)))?;
        }
    }
    // real time: the leaders listen to nobody
    let listened = if lockstep { links.as_slice() } else { &[] };
    let reports: Vec<LinkReport> = listened
        .iter()
        .map(|l| LinkReport {
            to: LEADERS.to_string(),
            from: l.sender().to_string(),
            stats: l.stats,
            unused_steps: 0,
            latency: l.latency(),
            model: None,
        })
        .collect();
    report_out.send(Payload::Report(ReportMsg {
        t: steps as f64 * dt,
        links: reports.clone(),
        tick_lateness: None,
    }))?;
    Ok(reports)
}

/// Lock-step: notes the step of a follower's estimate.
fn hear(links: &mut [Link], heard: &mut [Option<u64>], a: Arrival) {
    if let (Some(l), Some(h)) = (links.get_mut(a.source), heard.get_mut(a.source)) {
        if let Received::Accepted(Payload::Estimate(m)) =
            l.receive_at(&a.bytes, 0.0, Ages::default(), Some(a.at_unix))
        {
            *h = Some(m.step);
        }
    }
}
