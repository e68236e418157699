//! `shoal check FILE`: validate without running, and show what the theorems need.

use crate::{load, BadInput, CheckArgs};
use anyhow::Result;
use std::process::ExitCode;

pub fn cmd_check(args: CheckArgs) -> Result<ExitCode> {
    let mut loaded = load(args.file.as_deref())?;
    args.controller.apply(&mut loaded.scenario);
    let mut v = loaded.validate()?;
    if let Some(seed) = args.sweep_seed {
        let (seeded, model, draws) = loaded.seeded(seed)?;
        println!("{draws}");
        loaded.scenario = seeded;
        v = model;
    }
    let s = &loaded.scenario;
    println!("scenario {:?}: {}", s.name, s.description);
    let sim = &v.simulation;
    println!(
        "simulation: dt = {} s, horizon = {} s ({} steps), integrator {:?}, recording every {} s",
        sim.dt, sim.horizon, sim.steps, sim.integrator, sim.record_every
    );
    let c = &v.controller;
    println!(
        "controller: alpha_feedforward {:?}, virtual_control {:?}, e2_reference {:?}, auxiliary {:?}, \
         observer {:?}, alpha_derivative {:?}, reference {:?}",
        c.alpha_feedforward,
        c.virtual_control,
        c.e2_reference,
        c.auxiliary,
        c.observer,
        c.alpha_derivative,
        c.reference
    );
    let topo = &v.topology;
    println!(
        "fleet: {} followers, {} leaders ({})",
        topo.followers(),
        topo.leaders(),
        topo.leader_names().join(", ")
    );
    for (f, m) in s.followers.iter().zip(&v.followers) {
        let (nominal, truth) = (&m.nominal, &m.truth);
        let model = match &f.true_vehicle {
            Some(t) => format!("nominal {} / true {}", f.vehicle, t),
            None => format!("vehicle {}", f.vehicle),
        };
        let mismatch = if nominal != truth {
            " (model mismatch)"
        } else {
            ""
        };
        println!("  {:<6} {model}{mismatch}, η(0) = {:?}", f.name, f.eta0);
    }
    let w = &v.weights;
    println!(
        "graph: {} edges; W = −L2⁻¹L1 (columns {})",
        topo.edge_count(),
        topo.leader_names().join(" ")
    );
    for k in 0..topo.followers() {
        let senders: Vec<String> = topo
            .in_edges(k)
            .iter()
            .map(|e| {
                if e.weight == 1.0 {
                    topo.name(e.from).to_string()
                } else {
                    format!("{}*{}", topo.name(e.from), e.weight)
                }
            })
            .collect();
        let row: Vec<String> = (0..topo.leaders())
            .map(|j| format!("{:.4}", w[(k, j)]))
            .collect();
        println!(
            "  {:<6} in-degree {:<2} <- {:<22} W: {}",
            topo.follower_names()[k],
            topo.in_edges(k).len(),
            senders.join(", "),
            row.join(" ")
        );
    }
    let mu = shoal_sim::check::mu_bound(&v);
    let mut conds = shoal_sim::check::conditions(&v, &mu);
    if let Some(c) = network_report(&v, args.window, mu.mu)? {
        conds.push(c);
    }
    println!("conditions:");
    for c in &conds {
        let mark = if c.holds { "ok" } else { "VIOLATED" };
        println!("  [{mark}] {}: {}", c.source, c.text);
    }
    let d1 = v.controller.delta1;
    println!(
        "note: the estimator's sign chattering sets an error floor of about δ1·dt = {:.4} per \
         channel (√5·δ1·dt = {:.4} over five) at dt = {} s",
        d1 * sim.dt,
        5f64.sqrt() * d1 * sim.dt,
        sim.dt
    );
    let pitch_warnings = pitch_report(&v);
    let violated = conds.iter().filter(|c| !c.holds).count();
    if violated == 0 && pitch_warnings == 0 {
        println!("{}: valid; every condition holds", loaded.source);
        return Ok(ExitCode::SUCCESS);
    }
    if args.strict {
        let mut what = Vec::new();
        if violated > 0 {
            what.push(format!("{violated} theorem condition(s) violated"));
        }
        if pitch_warnings > 0 {
            what.push(format!(
                "{pitch_warnings} follower(s) short of pitch authority"
            ));
        }
        return Err(BadInput(format!("{}: {} (--strict)", loaded.source, what.join(", "))).into());
    }
    if violated > 0 {
        eprintln!(
            "warning: {}: {violated} theorem condition(s) violated; the paper's guarantees do not apply",
            loaded.source
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// Prints every follower's pitch authority and warns for each one that may pitch over;
/// returns how many may.
fn pitch_report(v: &shoal_sim::Model) -> usize {
    let all = shoal_sim::check::pitch_authority(v);
    if all.is_empty() {
        println!("pitch authority: not evaluated (no sample of the horizon gives every leader an attitude)");
        return 0;
    }
    println!(
        "pitch authority (τ_max,q against the Munk, restoring, damping and disturbance moments of the true plant along η_d; virtual control {:?}):",
        v.controller.virtual_control
    );
    let mut short = 0;
    for p in &all {
        let limit = if p.chase_bounded { " (the bound)" } else { "" };
        let start = if p.behind > 0.0 {
            format!("{:.2} m behind", p.behind)
        } else {
            format!("{:.2} m ahead of", -p.behind)
        };
        println!(
            "  {:<6} needs up to {:.0} of {:.0} N·m (t = {:.1} s): margin {:.0} N·m, spent by {:.2} m/s more surge; starts {start} its desired point, a chase of {:.2} m/s{limit}",
            p.follower, p.steady_moment, p.tau_q_max, p.steady_at, p.margin, p.surge_headroom, p.chase
        );
        if !p.steady_holds() {
            short += 1;
            eprintln!(
                "warning: {}: its desired motion needs {:.0} N·m of pitch moment, above τ_max,q = {:.0} (margin {:.0} N·m): it cannot hold its pitch",
                p.follower, p.steady_moment, p.tau_q_max, p.margin
            );
        } else if !p.chase_holds() {
            short += 1;
            let advice =
                if v.controller.virtual_control == shoal_core::params::VirtualControlForm::Linear {
                    "; virtual_control = \"bounded\" limits the chase"
                } else {
                    "; a smaller alpha_bound limits the chase"
                };
            eprintln!(
                "warning: {}: may pitch over: it starts {:.2} m behind its desired point and may surge {:.2} m/s faster than the fleet, more than the {:.2} m/s its pitch margin of {:.0} N·m allows{advice}",
                p.follower, p.behind, p.chase, p.surge_headroom, p.margin
            );
        }
    }
    short
}

/// Prints what the switching graph, the range and the communication model imply; returns the
/// joint-connectivity condition of a switching graph.
fn network_report(
    v: &shoal_sim::Model,
    window: Option<f64>,
    mu: f64,
) -> Result<Option<shoal_sim::check::Condition>> {
    use shoal_sim::check::{
        default_window, information_age, joint_connectivity, phases, Condition,
    };
    let mut condition = None;
    if let Some(s) = &v.schedule {
        let dt = v.simulation.dt;
        match s.cycle {
            Some(c) => println!(
                "switching graph: {} phases, {} s each, repeating every {} s",
                s.starts.len(),
                s.starts.get(1).map_or(c, |&x| x) as f64 * dt,
                c as f64 * dt
            ),
            None => println!(
                "switching graph: {} phases, the last one holds",
                s.starts.len()
            ),
        }
        for p in phases(v) {
            let verdict = if p.unreachable.is_empty() {
                "Assumption 1 holds".to_string()
            } else {
                format!("no path from a leader to {}", p.unreachable.join(", "))
            };
            println!(
                "  phase {} from {} s: {} edges; {verdict}",
                p.phase, p.start, p.edges
            );
        }
        let window = window.unwrap_or_else(|| default_window(v));
        if !(window.is_finite() && window > 0.0) {
            return Err(BadInput(format!(
                "--window {window}: must be a positive number of seconds"
            ))
            .into());
        }
        if let Some(j) = joint_connectivity(v, window) {
            condition = Some(match &j.failure {
                None => Condition {
                    source: "Joint connectivity",
                    text: format!(
                        "the union of the phases over every {window} s window gives every follower a path from a leader ({} windows)",
                        j.windows
                    ),
                    holds: true,
                },
                Some((from, to, who)) => Condition {
                    source: "Joint connectivity",
                    text: format!(
                        "the union over [{from}, {to}) s leaves {} without a path from a leader (window {window} s)",
                        who.join(", ")
                    ),
                    holds: false,
                },
            });
        }
    }
    if let Some(r) = v.range {
        println!("graph range: an edge is usable only while its two vehicles are within {r} m");
    }
    if let Some(a) = information_age(v, mu) {
        if let Some(c) = a.tdma_cycle {
            println!("network: TDMA cycle {c:.3} s");
        }
        println!(
            "network: a sender speaks at least every {:.3} s; edges span up to {:.1} m over the horizon (followers at η_d), \
             a message takes up to {:.3} s over it; messages in use are up to {:.3} s old",
            a.longest_interval, a.max_distance, a.max_delay, a.max_age
        );
        println!(
            "network: held that long, an estimate lags a leader moving at up to {:.2} m/s by up to {:.3} m; predicted, by about {:.2e} m (½μ·age²)",
            a.max_leader_speed, a.hold_lag, a.predicted_lag
        );
        let bound = v
            .claims
            .containment_bound
            .unwrap_or(v.claims.settle_tolerance);
        if a.compensation == shoal_sim::comm::Compensation::Hold && a.hold_lag > bound {
            eprintln!(
                "warning: with hold, the information age ({:.3} s) lets the estimates lag by {:.3} m, above the containment bound {bound}; consider compensation = \"predict\"",
                a.max_age, a.hold_lag
            );
        }
        if a.max_age > a.estimator_convergence {
            eprintln!(
                "warning: messages up to {:.3} s old, longer than the estimator's convergence time (≈ {:.2} s: the initial error over δ1): the estimates may not settle",
                a.max_age, a.estimator_convergence
            );
        }
    }
    Ok(condition)
}
