//! `shoal plant`: one follower's simulated vehicle as its own process, for an agent that drives
//! a vehicle it does not simulate (`shoal agent --plant external`). It speaks what a real
//! vehicle, or another simulator, would: it publishes the vehicle's measured state under
//! `shoal/<fleet>/measurement/<vehicle>` and applies the τ the agent publishes under
//! `shoal/<fleet>/command/<vehicle>` (docs/network.md, "External plants").
//!
//! Lock-step: measurement n goes out, the plant waits for command n, integrates over dt with
//! the scenario's integrator and disturbance — the very [`PlantSim`] step the in-process
//! simulator takes — and sends measurement n + 1 with the step's true composite disturbance Q.
//! So a fleet of agents and plant processes equals `shoal run` bit for bit. Real time: at each
//! tick on the common clock the plant publishes its state and integrates with the newest
//! command; a command older than `max_age` is not applied (zero τ, counted).

use crate::agent::sleep_until;
use crate::barrier::start_barrier;
use crate::error::NodeError;
use crate::keys::{self, Topic};
use crate::link::{Ages, Link, Received};
use crate::mailbox::{new_incarnation, wait_for, Inbox, Outbox};
use crate::plan::{plant_name, ClockMode, NetPlan};
use crate::session::SessionError;
use crate::stats::LinkReport;
use crate::wire::{MeasurementMsg, Payload, ReportMsg};
use shoal_core::Vec5;
use shoal_sim::vehicle::PlantSim;
use shoal_sim::{Model, StepError};
use std::time::Duration;

/// What a plant process did.
#[derive(Debug, Clone)]
pub struct PlantReport {
    /// Steps integrated.
    pub steps: u64,
    /// Real time: ticks integrated with zero τ because no command was fresh.
    pub zero_tau_steps: u64,
    /// Its command link.
    pub link: LinkReport,
}

/// Fault drills of a plant process.
#[derive(Debug, Clone, Copy, Default)]
pub struct PlantDrill {
    /// Publish no measurement for the steps in `[from, to)` (it goes on integrating), as a
    /// vehicle whose link drops out would.
    pub silent: Option<(u64, u64)>,
}

/// Runs follower `vehicle`'s plant of `v` on `session` under `plan` until the horizon.
pub fn run_plant(
    v: &Model,
    vehicle: &str,
    session: &zenoh::Session,
    plan: &NetPlan,
) -> Result<PlantReport, NodeError> {
    run_plant_with(v, vehicle, session, plan, PlantDrill::default())
}

/// [`run_plant`] with fault drills.
pub fn run_plant_with(
    v: &Model,
    vehicle: &str,
    session: &zenoh::Session,
    plan: &NetPlan,
    drill: PlantDrill,
) -> Result<PlantReport, NodeError> {
    let k = v
        .follower_index(vehicle)
        .ok_or_else(|| NodeError::Plan(format!("no follower {vehicle:?} in the scenario")))?;
    let fleet = plan.fleet.as_str();
    let me = plant_name(vehicle);
    let key_in = keys::key(fleet, Topic::Command, vehicle).map_err(SessionError::from)?;
    let inbox = Inbox::new(session, &[key_in])?;
    let mut link = Link::new(vehicle, Topic::Command);
    let incarnation = new_incarnation();
    let mut out = Outbox::new(session, fleet, Topic::Measurement, vehicle, incarnation)?;
    let mut report_out = Outbox::new(session, fleet, Topic::Report, &me, incarnation)?;
    let _ready = start_barrier(
        session,
        fleet,
        &me,
        &plan.barrier(&v.follower_names()),
        Duration::from_secs(60),
    )?;

    let sim = &v.simulation;
    let (dt, integrator) = (sim.dt, sim.integrator);
    let mut plant = PlantSim::new(v, k);
    let fail = |t: f64, cause| StepError {
        vehicle: vehicle.to_string(),
        t,
        cause,
    };
    let silent = |n: u64| {
        drill
            .silent
            .is_some_and(|(from, to)| (from..to).contains(&n))
    };
    let mut send = |plant: &PlantSim, n: u64, q_true: Option<Vec5>| {
        if silent(n) {
            return Ok(());
        }
        let m = plant.measurement();
        out.send(Payload::Measurement(MeasurementMsg {
            step: n,
            t: n as f64 * dt,
            eta_earth: m.eta_earth.into(),
            nu_body: m.nu_body.into(),
            q_true: q_true.map(Into::into),
        }))
    };
    let mut zero_tau_steps = 0;
    // the newest command: its step, its time and τ
    let mut newest: Option<(u64, f64, Vec5)> = None;
    match plan.clock {
        ClockMode::LockStep { timeout } => {
            send(&plant, 0, None)?;
            for n in 0..=sim.steps {
                let t = n as f64 * dt;
                let mut state = (&mut link, &mut newest);
                wait_for(
                    &inbox,
                    Duration::from_secs_f64(timeout),
                    &mut state,
                    |(link, newest), a| take(link, newest, &a.bytes, 0.0, Ages::default()),
                    |(_, newest)| newest.is_some_and(|(step, _, _)| step >= n),
                )
                .map_err(|waited| NodeError::Timeout {
                    me: me.clone(),
                    step: n,
                    waited: waited.as_secs_f64(),
                    silent: vec![vehicle.to_string()],
                })?;
                let tau = newest.map_or_else(Vec5::zeros, |(_, _, tau)| tau);
                let time_part = plant.disturbance().time_part(t);
                let q = plant
                    .step(t, dt, integrator, None, &tau, time_part.as_ref(), true)
                    .map_err(|cause| fail(t, cause))?;
                send(&plant, n + 1, Some(q))?;
            }
        }
        ClockMode::RealTime {
            start_unix,
            max_age,
        } => {
            let ages = Ages {
                late_after: Some(dt),
                max_age: Some(max_age),
            };
            let mut q = None;
            for n in 0..=sim.steps {
                let t = n as f64 * dt;
                sleep_until(start_unix + t);
                send(&plant, n, q)?;
                while let Ok(a) = inbox.rx.try_recv() {
                    take(
                        &mut link,
                        &mut newest,
                        &a.bytes,
                        a.at_unix - start_unix,
                        ages,
                    );
                }
                let tau = match newest {
                    Some((_, t_cmd, tau)) if t - t_cmd <= max_age => tau,
                    _ => {
                        zero_tau_steps += 1;
                        Vec5::zeros()
                    }
                };
                let time_part = plant.disturbance().time_part(t);
                q = Some(
                    plant
                        .step(t, dt, integrator, None, &tau, time_part.as_ref(), true)
                        .map_err(|cause| fail(t, cause))?,
                );
            }
        }
    }
    let report = LinkReport {
        to: me.clone(),
        from: vehicle.to_string(),
        stats: link.stats,
        unused_steps: zero_tau_steps,
        latency: link.latency(),
        model: None,
    };
    report_out.send(Payload::Report(ReportMsg {
        t: sim.steps as f64 * dt,
        links: vec![report.clone()],
        tick_lateness: None,
    }))?;
    Ok(PlantReport {
        steps: sim.steps + 1,
        zero_tau_steps,
        link: report,
    })
}

/// Accepts a command into `newest` (a newer step replaces an older one).
fn take(
    link: &mut Link,
    newest: &mut Option<(u64, f64, Vec5)>,
    bytes: &[u8],
    now: f64,
    ages: Ages,
) {
    if let Received::Accepted(Payload::Command(c)) = link.receive(bytes, now, ages) {
        if newest.map_or(true, |(step, _, _)| c.step >= step) {
            *newest = Some((c.step, c.t, Vec5::from(c.tau)));
        }
    }
}
