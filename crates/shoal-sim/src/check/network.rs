//! `shoal check` on a network other than the ideal one: the switching graph's phases against
//! Assumption 1, the joint connectivity of their unions over windows (the condition of the
//! switching-digraph containment results, e.g. Cao, Ren & Egerstedt, Automatica 2012), and what
//! the communication model implies for the age of the information the followers use.

use crate::active_graph::reachable;
use crate::comm::{CommModel, Compensation, LinkModel, SendSchedule};
use crate::model::{weight_row, Model};
use crate::vehicle::desired_position;
use shoal_core::leader::{leader_state, LeaderState};
use shoal_core::topology::Node;

/// One phase of a switching graph.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PhaseReport {
    /// Its index.
    pub phase: usize,
    /// When it starts (s; within the cycle for a repeating schedule).
    pub start: f64,
    /// Its edges.
    pub edges: usize,
    /// The followers it leaves without a path from a leader (empty: Assumption 1 holds).
    pub unreachable: Vec<String>,
}

/// The phases of the schedule, each against Assumption 1.
pub fn phases(v: &Model) -> Vec<PhaseReport> {
    let Some(s) = &v.schedule else {
        return Vec::new();
    };
    let dt = v.simulation.dt;
    s.active
        .iter()
        .enumerate()
        .map(|(i, active)| {
            let reached = reachable(&v.topology, active);
            PhaseReport {
                phase: i,
                start: s.starts[i] as f64 * dt,
                edges: active.iter().flatten().filter(|&&a| a).count(),
                unreachable: names_of(v, &reached),
            }
        })
        .collect()
}

fn names_of(v: &Model, reached: &[bool]) -> Vec<String> {
    reached
        .iter()
        .zip(v.topology.follower_names())
        .filter(|(r, _)| !**r)
        .map(|(_, n)| n.clone())
        .collect()
}

/// Joint connectivity over windows of one length.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct JointConnectivity {
    /// The window length (s).
    pub window: f64,
    /// Windows checked (one starting at every phase start: the union over a window is smallest
    /// when it starts at a phase boundary).
    pub windows: usize,
    /// The first window whose union leaves followers without a path from a leader: its start
    /// and end (s) and those followers.
    pub failure: Option<(f64, f64, Vec<String>)>,
}

/// Whether the union of the phases active in every window of `window` seconds gives every
/// follower a path from a leader; `None` for a fixed graph. The windows start at every phase
/// start of one cycle (a repeating schedule) or of the horizon.
pub fn joint_connectivity(v: &Model, window: f64) -> Option<JointConnectivity> {
    let s = v.schedule.as_ref()?;
    let dt = v.simulation.dt;
    let w_steps = (window / dt).round().max(1.0) as u64;
    let n_phases = s.starts.len();
    // the phases as intervals [from, to) of steps: one cycle more than a window spans, or the
    // schedule as it is (the last phase holding)
    let mut intervals: Vec<(u64, u64, usize)> = Vec::new();
    match s.cycle {
        Some(c) => {
            for rep in 0..=(w_steps / c + 1) {
                for j in 0..n_phases {
                    let from = rep * c + s.starts[j];
                    let to = rep * c + s.starts.get(j + 1).copied().unwrap_or(c);
                    intervals.push((from, to, j));
                }
            }
        }
        None => {
            for j in 0..n_phases {
                let to = s.starts.get(j + 1).copied().unwrap_or(u64::MAX);
                intervals.push((s.starts[j], to, j));
            }
        }
    }
    let mut windows = 0;
    for &start in &s.starts {
        if s.cycle.is_none() && start > v.simulation.steps {
            break;
        }
        windows += 1;
        let end = start.saturating_add(w_steps);
        let mut union: Vec<Vec<bool>> = (0..v.topology.followers())
            .map(|k| vec![false; v.topology.in_edges(k).len()])
            .collect();
        for &(from, to, j) in &intervals {
            if from < end && to > start {
                for (u, a) in union.iter_mut().zip(&s.active[j]) {
                    for (x, &y) in u.iter_mut().zip(a) {
                        *x |= y;
                    }
                }
            }
        }
        let unreachable = names_of(v, &reachable(&v.topology, &union));
        if !unreachable.is_empty() {
            return Some(JointConnectivity {
                window,
                windows,
                failure: Some((start as f64 * dt, end as f64 * dt, unreachable)),
            });
        }
    }
    Some(JointConnectivity {
        window,
        windows,
        failure: None,
    })
}

/// The default window of the joint-connectivity check: one cycle of a repeating schedule, the
/// horizon otherwise.
pub fn default_window(v: &Model) -> f64 {
    let dt = v.simulation.dt;
    match v.schedule.as_ref().and_then(|s| s.cycle) {
        Some(c) => c as f64 * dt,
        None => v.simulation.horizon,
    }
}

/// What the communication model implies for the information the followers use.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct InformationAge {
    /// The longest time between two messages of one sender (s): the TDMA cycle, the period,
    /// or one step.
    pub longest_interval: f64,
    /// The TDMA cycle (s), if the followers share one.
    pub tdma_cycle: Option<f64>,
    /// The largest distance (m) between the two ends of an edge over the horizon, with the
    /// followers at their desired points η_d(t) (the fleet's expected spread).
    pub max_distance: f64,
    /// The longest delay of a link at that distance (s), jitter included.
    pub max_delay: f64,
    /// An upper bound of the age of a message in use (s): interval + delay.
    pub max_age: f64,
    /// The largest speed of a leader over the horizon (m/s).
    pub max_leader_speed: f64,
    /// How far a held message of `max_age` lags a leader at that speed (m).
    pub hold_lag: f64,
    /// The same with prediction, ½μ·age² (m), μ = max ‖φ̈‖.
    pub predicted_lag: f64,
    /// The estimator's convergence time from x̂(0) = 0 (s): the largest initial error per
    /// channel of x̂1 over δ1 (the switching term moves each channel at δ1).
    pub estimator_convergence: f64,
    /// The receivers' choice.
    pub compensation: Compensation,
}

/// The age of information of `v`'s communication model; `None` on the ideal network.
pub fn information_age(v: &Model, mu: f64) -> Option<InformationAge> {
    let c: &CommModel = v.communication.as_ref()?;
    let dt = v.simulation.dt;
    let interval = |s: &SendSchedule| match *s {
        SendSchedule::Continuous | SendSchedule::Never => dt,
        SendSchedule::Periodic { period, .. } => period as f64 * dt,
        SendSchedule::Tdma { cycle, .. } => cycle as f64 * dt,
    };
    let longest_interval = c
        .follower_send
        .iter()
        .chain(&c.leader_send)
        .map(interval)
        .fold(dt, f64::max);
    let tdma_cycle = c.follower_send.iter().find_map(|s| match *s {
        SendSchedule::Tdma { cycle, .. } => Some(cycle as f64 * dt),
        _ => None,
    });
    // the fleet's expected spread: leaders on their paths, followers at η_d(t)
    let w = v.weights_row_major();
    let m = v.leaders.len();
    let samples = 200.min(v.simulation.steps as usize).max(1);
    let (mut max_distance, mut max_speed) = (0.0f64, 0.0f64);
    for i in 0..=samples {
        let t = v.simulation.horizon * i as f64 / samples as f64;
        let leaders: Vec<LeaderState> = v
            .leaders
            .iter()
            .filter_map(|l| leader_state(&l.path.sample(t), t, None).ok())
            .collect();
        if leaders.len() != m {
            continue;
        }
        for l in &leaders {
            max_speed = max_speed.max(l.phi_dot.fixed_rows::<3>(0).norm());
        }
        let at = |node: Node| match node {
            Node::Leader(j) => leaders[j].phi.fixed_rows::<3>(0).into_owned(),
            Node::Follower(k) => desired_position(weight_row(&w, m, k), &leaders)
                .fixed_rows::<3>(0)
                .into_owned(),
        };
        for k in 0..v.topology.followers() {
            for e in v.topology.in_edges(k) {
                max_distance = max_distance.max((at(e.from) - at(Node::Follower(k))).norm());
            }
        }
    }
    let delay = |l: &LinkModel| l.delay.seconds(max_distance, 1.0);
    let max_delay = c.links.iter().flatten().map(delay).fold(0.0, f64::max);
    let max_age = longest_interval + max_delay;
    // x̂1(0) = 0 against η_d(0): the largest channel error over δ1
    let leaders0: Vec<LeaderState> = v
        .leaders
        .iter()
        .filter_map(|l| leader_state(&l.path.sample(0.0), 0.0, None).ok())
        .collect();
    let initial = if leaders0.len() == m {
        (0..v.topology.followers())
            .map(|k| {
                desired_position(weight_row(&w, m, k), &leaders0)
                    .abs()
                    .max()
            })
            .fold(0.0, f64::max)
    } else {
        f64::NAN
    };
    Some(InformationAge {
        longest_interval,
        tdma_cycle,
        max_distance,
        max_delay,
        max_age,
        max_leader_speed: max_speed,
        hold_lag: max_speed * max_age,
        predicted_lag: 0.5 * mu * max_age * max_age,
        estimator_convergence: initial / v.controller.delta1,
        compensation: c.receiver.compensation,
    })
}
