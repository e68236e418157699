//! The collector (run by `shoal fleet`): hears every follower's telemetry, adds what only an
//! observer of the whole fleet knows — the leaders' states (computed from the scenario's paths,
//! as the simulator does), η_d = (W ⊗ I5) φ_L, hence E_c, E_e and the hull distance — and feeds
//! each complete step to the same [`Analysis`] as `shoal run`: same metrics, same
//! `timeseries.csv`, same summary. On a graph whose edges come and go it keeps the same
//! [`ActiveGraph`] as the simulator (from the followers' telemetered positions) for the W of each
//! step. It also gathers every process's end-of-run link report, with what the communication
//! model did on each edge.

use crate::barrier::start_barrier;
use crate::error::NodeError;
use crate::keys::{self, Topic};
use crate::link::{Ages, Link, Received};
use crate::mailbox::{unix_now, Arrival, Inbox};
use crate::plan::{ClockMode, NetPlan, COLLECTOR, LEADERS};
use crate::session::SessionError;
use crate::stats::{Latency, LinkReport, LinkStats};
use crate::supervision::{EventKind, Supervision};
use crate::wire::Payload;
use shoal_core::leader::{Leader, LeaderState};
use shoal_core::Vec3;
use shoal_sim::comm::LinkCounts;
use shoal_sim::model::weight_row;
use shoal_sim::run::Analysis;
use shoal_sim::vehicle::desired_position;
use shoal_sim::{ActiveGraph, FollowerSample, Model, RunMetrics, Sink, StepError, VehicleStep};
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// In real-time mode, a step still incomplete this long (s) after its time is analysed with the
/// missing followers' last telemetry held.
pub const GRACE: f64 = 0.5;

/// What the collector saw of the network.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct CollectorReport {
    /// Every process's incoming links (from their end-of-run reports).
    pub links: Vec<LinkReport>,
    /// The collector's own telemetry links, by follower.
    pub telemetry: Vec<(String, LinkStats)>,
    /// Per follower: steps analysed with its telemetry missing (held from the last one).
    pub held_steps: Vec<(String, u64)>,
    /// Processes whose end-of-run report never arrived.
    pub missing_reports: Vec<String>,
    /// Real time: per process that measured it, how late its ticks started (µs).
    pub tick_lateness: Vec<(String, Latency)>,
    /// Why the run ended before its horizon (a process died in lock-step, a termination
    /// signal), if it did; the metrics cover the steps before.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stopped: Option<String>,
}

/// Collects the run of `v`, feeding `sink`; `progress(step, steps)` as `shoal run`.
pub fn run_collector(
    v: &Model,
    session: &zenoh::Session,
    plan: &NetPlan,
    sink: &mut dyn Sink,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<(RunMetrics, CollectorReport), NodeError> {
    let start_unix = match plan.clock {
        ClockMode::RealTime { start_unix, .. } => Some(start_unix),
        ClockMode::LockStep { .. } => None,
    };
    let supervision = Supervision::new(&v.follower_names(), start_unix);
    run_collector_supervised(v, session, plan, sink, progress, &supervision)
}

/// [`run_collector`] told by a supervisor of the processes which died ([`Supervision`]).
///
/// In real time, a follower whose process died has its data recorded as missing at every step
/// without its telemetry (instead of its last telemetry held), until its telemetry comes
/// again; both are logged ([`EventKind::Lost`], [`EventKind::Rejoined`]). In lock-step a
/// process that died ends the run at the last step completed, as does a stop request in both
/// modes: the metrics are those of the steps collected, and [`CollectorReport::stopped`] says
/// why.
pub fn run_collector_supervised(
    v: &Model,
    session: &zenoh::Session,
    plan: &NetPlan,
    sink: &mut dyn Sink,
    progress: &mut dyn FnMut(u64, u64),
    supervision: &Supervision,
) -> Result<(RunMetrics, CollectorReport), NodeError> {
    let fleet = plan.fleet.as_str();
    let followers: Vec<String> = v.follower_names();
    let n_f = followers.len();
    let mut keys_in = Vec::new();
    for f in &followers {
        keys_in.push(keys::key(fleet, Topic::Telemetry, f).map_err(SessionError::from)?);
    }
    let mut reporters = followers.clone();
    reporters.push(LEADERS.to_string());
    // the plant processes of agents that drive external plants
    reporters.extend(
        followers
            .iter()
            .map(|f| crate::plan::plant_name(f))
            .filter(|p| plan.participants.contains_key(p)),
    );
    for r in &reporters {
        keys_in.push(keys::key(fleet, Topic::Report, r).map_err(SessionError::from)?);
    }
    let inbox = Inbox::new(session, &keys_in)?;
    let mut telemetry_links: Vec<Link> = followers
        .iter()
        .map(|f| Link::new(f, Topic::Telemetry))
        .collect();
    let mut report_links: Vec<Link> = reporters
        .iter()
        .map(|r| Link::new(r, Topic::Report))
        .collect();
    let mut report = CollectorReport::default();
    let mut reported = vec![false; reporters.len()];
    let everyone = plan.barrier(&followers);
    let _ready = start_barrier(
        session,
        fleet,
        COLLECTOR,
        &everyone,
        Duration::from_secs(60),
    )?;

    let dt = v.simulation.dt;
    let steps = v.simulation.steps;
    let m = v.topology.leaders();
    let w = v.weights_row_major();
    let mut graph = ActiveGraph::new(&v.topology, v.schedule.clone(), v.range, w.clone());
    let mut positions = vec![Vec3::zeros(); n_f];
    // per follower, the ages its telemetry carried last (empty on the ideal network)
    let mut last_ages: Vec<Vec<f64>> = vec![Vec::new(); n_f];
    let mut ages = Vec::with_capacity(v.topology.edge_count());
    let mut leaders: Vec<Leader> = v
        .leaders
        .iter()
        .map(|l| Leader::new(l.path.clone()))
        .collect();
    let mut leader_states = vec![LeaderState::default(); m];
    let mut last: Vec<VehicleStep> = v
        .followers
        .iter()
        .map(|f| VehicleStep {
            eta_earth: f.eta0,
            nu_body: f.nu0,
            ..Default::default()
        })
        .collect();
    let mut held = vec![0u64; n_f];
    let mut samples = vec![FollowerSample::default(); n_f];
    type Slot = Vec<Option<(VehicleStep, Vec<f64>)>>;
    let mut pending: BTreeMap<u64, Slot> = BTreeMap::new();
    let mut analysis = Analysis::new(v, sink)?;
    let every = (steps / 200).max(1);
    let real_time = matches!(plan.clock, ClockMode::RealTime { .. });
    let (timeout, start_unix) = match plan.clock {
        ClockMode::LockStep { timeout } => (timeout, None),
        ClockMode::RealTime { start_unix, .. } => (f64::INFINITY, Some(start_unix)),
    };

    let mut next = 0u64;
    let mut last_progress = Instant::now();
    let mut take = |a: Arrival,
                    pending: &mut BTreeMap<u64, Slot>,
                    report: &mut CollectorReport,
                    reported: &mut [bool]| {
        if a.source < n_f {
            if let Received::Accepted(Payload::Telemetry(t)) =
                telemetry_links[a.source].receive(&a.bytes, 0.0, Ages::default())
            {
                let slot = pending.entry(t.step).or_insert_with(|| vec![None; n_f]);
                slot[a.source] = Some((t.vehicle_step(), t.link_ages.clone()));
            }
        } else if let Some(l) = report_links.get_mut(a.source - n_f) {
            if let Received::Accepted(Payload::Report(r)) =
                l.receive(&a.bytes, 0.0, Ages::default())
            {
                reported[a.source - n_f] = true;
                report.links.extend(r.links);
                if let Some(l) = r.tick_lateness {
                    report
                        .tick_lateness
                        .push((reporters[a.source - n_f].clone(), l));
                }
            }
        }
    };
    while next <= steps {
        // analyse every step that is complete (or, in real time, overdue)
        loop {
            let t = next as f64 * dt;
            let overdue = start_unix.is_some_and(|s| unix_now() - s > t + GRACE);
            let complete = pending
                .get(&next)
                .is_some_and(|slot| slot.iter().all(Option::is_some));
            if next > steps || !(complete || overdue) {
                break;
            }
            let slot = pending.remove(&next).unwrap_or_else(|| vec![None; n_f]);
            for (k, s) in slot.into_iter().enumerate() {
                match s {
                    Some((s, a)) => {
                        last[k] = s;
                        last_ages[k] = a;
                        if analysis.is_absent(k) {
                            analysis.set_absent(k, false);
                            supervision.heard_from(k);
                            supervision.log_at(&followers[k], EventKind::Rejoined, "", Some(t));
                        }
                    }
                    // its process died: its data is missing, not held
                    None if supervision.is_down(k) => {
                        if !analysis.is_absent(k) {
                            analysis.set_absent(k, true);
                            supervision.log_at(&followers[k], EventKind::Lost, "", Some(t));
                        }
                    }
                    None => held[k] += 1,
                }
            }
            for (j, leader) in leaders.iter_mut().enumerate() {
                leader_states[j] = leader.state(t).map_err(|cause| StepError {
                    vehicle: v.topology.leader_names()[j].clone(),
                    t,
                    cause,
                })?;
            }
            for (p, s) in positions.iter_mut().zip(&last) {
                *p = s.eta_earth.fixed_rows::<3>(0).into_owned();
            }
            graph.update(next, &leader_states, &positions);
            let w_now = graph.w();
            for (k, sample) in samples.iter_mut().enumerate() {
                let eta_d = desired_position(weight_row(w_now, m, k), &leader_states);
                *sample = FollowerSample::new(&last[k], eta_d);
            }
            ages.clear();
            last_ages.iter().for_each(|a| ages.extend_from_slice(a));
            analysis.step(next, t, &samples, &leader_states, &ages)?;
            supervision.collected(t);
            if next % every == 0 {
                progress(next, steps);
            }
            next += 1;
            last_progress = Instant::now();
            // steps older than the one analysed are of no use any more
            while pending.first_key_value().is_some_and(|(&s, _)| s < next) {
                pending.pop_first();
            }
        }
        if next > steps {
            break;
        }
        if supervision.stop_requested() {
            report.stopped = Some("stopped on request".into());
            break;
        }
        if !real_time && supervision.any_died() {
            // lock-step: every process waits on the one that died
            report.stopped = Some(format!(
                "{} died; in lock-step the fleet cannot go on without it",
                supervision.died().join(", ")
            ));
            break;
        }
        let waited = last_progress.elapsed().as_secs_f64();
        if waited > timeout {
            let slot = pending.get(&next);
            let silent = followers
                .iter()
                .enumerate()
                .filter(|(k, _)| !slot.is_some_and(|s| s[*k].is_some()))
                .map(|(_, f)| f.clone())
                .collect();
            return Err(NodeError::Timeout {
                me: COLLECTOR.into(),
                step: next,
                waited,
                silent,
            });
        }
        if let Ok(a) = inbox.rx.recv_timeout(Duration::from_millis(20)) {
            take(a, &mut pending, &mut report, &mut reported);
        }
    }
    // the processes' link reports follow their last step (none come from a fleet stopped
    // early)
    let wait = if report.stopped.is_some() { 0 } else { 5 };
    let deadline = Instant::now() + Duration::from_secs(wait);
    while !reported.iter().all(|&r| r) && Instant::now() < deadline {
        if let Ok(a) = inbox.rx.recv_timeout(Duration::from_millis(50)) {
            take(a, &mut pending, &mut report, &mut reported);
        }
    }
    progress(next.min(steps), steps);
    report.telemetry = followers
        .iter()
        .cloned()
        .zip(telemetry_links.iter().map(|l| l.stats))
        .collect();
    report.held_steps = followers.iter().cloned().zip(held).collect();
    report.missing_reports = reporters
        .iter()
        .zip(&reported)
        .filter(|(_, &r)| !r)
        .map(|(n, _)| n.clone())
        .collect();
    let mut metrics = analysis.finish()?;
    if !v.ideal_network() {
        metrics.links = shoal_sim::metrics::link_summaries(v, Some(model_counts(v, &report.links)));
    }
    Ok((metrics, report))
}

/// Per follower, per in-edge in the graph's order: what the communication model did, from the
/// agents' reports (zeros for an edge nobody reported).
fn model_counts(v: &Model, reports: &[LinkReport]) -> Vec<Vec<LinkCounts>> {
    let topo = &v.topology;
    (0..topo.followers())
        .map(|k| {
            let to = &topo.follower_names()[k];
            topo.in_edges(k)
                .iter()
                .map(|e| {
                    let from = topo.name(e.from);
                    reports
                        .iter()
                        .find(|r| &r.to == to && r.from == from)
                        .and_then(|r| r.model.as_ref())
                        .map(LinkCounts::from)
                        .unwrap_or_default()
                })
                .collect()
        })
        .collect()
}
