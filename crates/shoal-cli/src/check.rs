//! `shoal check FILE`: validate without running, and show what the theorems need.

use crate::{load, BadInput, CheckArgs};
use anyhow::Result;
use std::process::ExitCode;

pub fn cmd_check(args: CheckArgs) -> Result<ExitCode> {
    let loaded = load(args.file.as_deref())?;
    let v = loaded.validate()?;
    let s = &loaded.scenario;
    println!("scenario {:?}: {}", s.name, s.description);
    let sim = &v.simulation;
    println!(
        "simulation: dt = {} s, horizon = {} s ({} steps), integrator {:?}, recording every {} s",
        sim.dt, sim.horizon, sim.steps, sim.integrator, sim.record_every
    );
    let c = &v.controller;
    println!(
        "controller: alpha_feedforward {:?}, e2_reference {:?}, auxiliary {:?}, observer {:?}, \
         alpha_derivative {:?}, reference {:?}",
        c.alpha_feedforward,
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
    let conds = shoal_sim::check::conditions(&v, &mu);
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
    let violated = conds.iter().filter(|c| !c.holds).count();
    if violated == 0 {
        println!("{}: valid; every condition holds", loaded.source);
        return Ok(ExitCode::SUCCESS);
    }
    if args.strict {
        return Err(BadInput(format!(
            "{}: {violated} theorem condition(s) violated (--strict)",
            loaded.source
        ))
        .into());
    }
    eprintln!(
        "warning: {}: {violated} theorem condition(s) violated; the paper's guarantees do not apply",
        loaded.source
    );
    Ok(ExitCode::SUCCESS)
}
