//! An agent's feed of its vehicle's measured state, when the vehicle is not simulated by the
//! agent (`shoal agent --plant external`): the subscription to `measurement/<vehicle>`, its
//! link (which drops and counts what is malformed, from another sender, stale, …) and the
//! measurements received, by step.

use crate::error::NodeError;
use crate::keys::{self, Topic};
use crate::link::{Ages, Link, Received};
use crate::mailbox::{wait_for, Inbox};
use crate::plan::plant_name;
use crate::session::SessionError;
use crate::stats::LinkReport;
use crate::wire::Payload;
use shoal_core::controller::Measurement;
use shoal_core::Vec5;
use std::collections::BTreeMap;
use std::time::Duration;

/// One measurement as received: its time, the state, and the true Q of the step that ended
/// at it (if the sender knows it).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Measured {
    pub t: f64,
    pub state: Measurement,
    pub q_true: Option<Vec5>,
}

/// What the agent did without a fresh measurement (real time).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct PlantCounters {
    /// Ticks controlled on a fresh measurement.
    pub controlled: u64,
    /// Ticks at which the measurement was too old and the last τ was sent again.
    pub held: u64,
    /// Ticks at which the measurement was older still (or none had come): τ = 0 was sent.
    pub zeroed: u64,
}

pub(crate) struct MeasurementFeed {
    inbox: Inbox,
    link: Link,
    vehicle: String,
    received: BTreeMap<u64, Measured>,
    pub counters: PlantCounters,
}

impl MeasurementFeed {
    pub fn new(session: &zenoh::Session, fleet: &str, vehicle: &str) -> Result<Self, NodeError> {
        let key = keys::key(fleet, Topic::Measurement, vehicle).map_err(SessionError::from)?;
        Ok(MeasurementFeed {
            inbox: Inbox::new(session, &[key])?,
            link: Link::new(vehicle, Topic::Measurement),
            vehicle: vehicle.to_string(),
            received: BTreeMap::new(),
            counters: PlantCounters::default(),
        })
    }

    /// Lock-step: waits for step `n`'s measurement (older ones are dropped).
    pub fn wait(&mut self, n: u64, timeout: f64, me: &str) -> Result<Measured, NodeError> {
        let mut state = (&mut self.link, &mut self.received);
        wait_for(
            &self.inbox,
            Duration::from_secs_f64(timeout),
            &mut state,
            |(link, received), a| {
                take(
                    link,
                    received,
                    &a.bytes,
                    0.0,
                    Some(a.at_unix),
                    Ages::default(),
                )
            },
            |(_, received)| {
                while received.first_key_value().is_some_and(|(&s, _)| s < n) {
                    received.pop_first();
                }
                received.contains_key(&n)
            },
        )
        .map_err(|waited| NodeError::Timeout {
            me: me.to_string(),
            step: n,
            waited: waited.as_secs_f64(),
            silent: vec![plant_name(&self.vehicle)],
        })?;
        self.received
            .get(&n)
            .copied()
            .ok_or_else(|| NodeError::Plan(format!("no measurement of step {n}")))
    }

    /// Real time: takes in what arrived (times relative to `start_unix`); the newest
    /// measurement, if any.
    pub fn newest(&mut self, start_unix: f64, ages: Ages) -> Option<Measured> {
        while let Ok(a) = self.inbox.rx.try_recv() {
            let now = a.at_unix - start_unix;
            take(
                &mut self.link,
                &mut self.received,
                &a.bytes,
                now,
                Some(a.at_unix),
                ages,
            );
        }
        // keep the newest alone
        while self.received.len() > 1 {
            self.received.pop_first();
        }
        self.received.values().next_back().copied()
    }

    /// The link's report, addressed to `to`.
    pub fn report(&self, to: &str) -> LinkReport {
        LinkReport {
            to: to.to_string(),
            from: plant_name(&self.vehicle),
            stats: self.link.stats,
            unused_steps: self.counters.held + self.counters.zeroed,
            latency: self.link.latency(),
            model: None,
        }
    }
}

/// Accepts one arrival's measurement, by step.
fn take(
    link: &mut Link,
    received: &mut BTreeMap<u64, Measured>,
    bytes: &[u8],
    now: f64,
    at_unix: Option<f64>,
    ages: Ages,
) {
    if let Received::Accepted(Payload::Measurement(m)) = link.receive_at(bytes, now, ages, at_unix)
    {
        received.insert(
            m.step,
            Measured {
                t: m.t,
                state: Measurement {
                    eta_earth: Vec5::from(m.eta_earth),
                    nu_body: Vec5::from(m.nu_body),
                },
                q_true: m.q_true.map(Vec5::from),
            },
        );
    }
}
