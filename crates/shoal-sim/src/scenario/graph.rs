//! `[graph]`: the directed graph as lines `"RECEIVER <- SENDER, SENDER*w, …"`, resolved into a
//! [`Topology`] (Assumption 1 checked) and W = −L2⁻¹L1.

use super::error::{check_num, invalid, Domain, ScenarioError};
use super::followers::FollowerSpec;
use super::leaders::LeaderSpec;
use crate::model::GraphSchedule;
use serde::{Deserialize, Serialize};
use shoal_core::topology::{InEdge, Node, Topology};
use std::collections::HashMap;

/// `[graph]` as written in a scenario file: one edge list, or a schedule of phases.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraphSpec {
    /// Lines `"RECEIVER <- SENDER, SENDER, …"`; a sender may carry a weight, `"F2*0.5"`. Empty
    /// when `phases` gives the graph.
    #[serde(default)]
    pub edges: Vec<String>,
    /// A switching graph: the edge sets in the order they are active.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub phases: Vec<PhaseSpec>,
    /// With `phases`: every phase lasts this long (s) and the schedule repeats; without it,
    /// every phase gives its `start` and the last one holds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dwell: Option<f64>,
    /// An edge is usable only while its two vehicles are within this distance (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub range: Option<f64>,
}

/// One phase of a switching graph.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhaseSpec {
    /// When it starts (s; the first phase at 0). Not with `dwell`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<f64>,
    /// Its edges, as `graph.edges`.
    pub edges: Vec<String>,
}

/// The edges of `lines` (field names start with `prefix`), per receiving follower.
fn parse_edges(
    lines: &[String],
    prefix: &str,
    followers: &[FollowerSpec],
    leaders: &[LeaderSpec],
) -> Result<Vec<Vec<InEdge>>, ScenarioError> {
    let follower_index: HashMap<&str, usize> = followers
        .iter()
        .enumerate()
        .map(|(i, f)| (f.name.as_str(), i))
        .collect();
    let leader_index: HashMap<&str, usize> = leaders
        .iter()
        .enumerate()
        .map(|(i, l)| (l.name.as_str(), i))
        .collect();
    let mut in_edges: Vec<Vec<InEdge>> = vec![Vec::new(); followers.len()];
    for (line_no, line) in lines.iter().enumerate() {
        let field = format!("{prefix}[{line_no}]");
        let (to, from) = line.split_once("<-").ok_or_else(|| {
            invalid(
                &field,
                format!("{line:?}: expected \"RECEIVER <- SENDER, SENDER, ...\""),
            )
        })?;
        let to = to.trim();
        let k = match (follower_index.get(to), leader_index.get(to)) {
            (Some(&k), _) => k,
            (None, Some(_)) => {
                return Err(invalid(
                    &field,
                    format!("{line:?}: {to} is a leader; leaders receive from nobody"),
                ))
            }
            (None, None) => {
                return Err(invalid(&field, format!("{line:?}: unknown vehicle {to:?}")))
            }
        };
        for sender in from.split(',') {
            let sender = sender.trim();
            if sender.is_empty() {
                return Err(invalid(&field, format!("{line:?}: empty sender name")));
            }
            let (name, weight) = match sender.split_once('*') {
                Some((n, w)) => (
                    n.trim(),
                    w.trim().parse::<f64>().map_err(|_| {
                        invalid(
                            &field,
                            format!("{line:?}: weight {:?} is not a number", w.trim()),
                        )
                    })?,
                ),
                None => (sender, 1.0),
            };
            let node = match (follower_index.get(name), leader_index.get(name)) {
                (Some(&i), _) => Node::Follower(i),
                (None, Some(&j)) => Node::Leader(j),
                (None, None) => {
                    return Err(invalid(
                        &field,
                        format!("{line:?}: unknown vehicle {name:?}"),
                    ))
                }
            };
            // the topology's own checks of an edge, here where its line is known
            let edge = InEdge { from: node, weight };
            let node_name = |n: Node| match n {
                Node::Follower(i) => followers[i].name.clone(),
                Node::Leader(j) => leaders[j].name.clone(),
            };
            shoal_core::topology::check_in_edge(k, &edge, &in_edges[k], node_name)
                .map_err(|e| invalid(&field, format!("{line:?}: {e}")))?;
            in_edges[k].push(edge);
        }
    }
    Ok(in_edges)
}

/// The resolved graph: the union of every edge that ever exists (Assumption 1 checked on it),
/// and, for a switching graph, its schedule.
pub(crate) struct ResolvedGraph {
    pub(crate) topology: Topology,
    pub(crate) schedule: Option<GraphSchedule>,
    pub(crate) range: Option<f64>,
}

/// Parses `[graph]` against these followers and leaders.
pub(crate) fn resolve(
    graph: &GraphSpec,
    followers: &[FollowerSpec],
    leaders: &[LeaderSpec],
    dt: f64,
) -> Result<ResolvedGraph, ScenarioError> {
    let names = || -> (Vec<String>, Vec<String>) {
        (
            followers.iter().map(|f| f.name.clone()).collect(),
            leaders.iter().map(|l| l.name.clone()).collect(),
        )
    };
    let range = match graph.range {
        Some(r) => {
            check_num("graph.range", r, Domain::Positive)?;
            Some(r)
        }
        None => None,
    };
    if graph.phases.is_empty() {
        if graph.dwell.is_some() {
            return Err(invalid("graph.dwell", "needs graph.phases"));
        }
        let in_edges = parse_edges(&graph.edges, "graph.edges", followers, leaders)?;
        let (f, l) = names();
        return Ok(ResolvedGraph {
            topology: Topology::new(f, l, in_edges)?,
            schedule: None,
            range,
        });
    }
    if !graph.edges.is_empty() {
        return Err(invalid(
            "graph.edges",
            "give either edges (a fixed graph) or phases (a switching one), not both",
        ));
    }
    // every phase structurally sound on its own
    let mut phases = Vec::with_capacity(graph.phases.len());
    for (i, p) in graph.phases.iter().enumerate() {
        let prefix = format!("graph.phases[{i}].edges");
        let in_edges = parse_edges(&p.edges, &prefix, followers, leaders)?;
        let (f, l) = names();
        Topology::structural(f, l, in_edges.clone())
            .map_err(|e| invalid(format!("graph.phases[{i}]"), e.to_string()))?;
        phases.push(in_edges);
    }
    // when each starts
    let (starts, cycle) = match graph.dwell {
        Some(d) => {
            check_num("graph.dwell", d, Domain::Positive)?;
            if let Some(i) = graph.phases.iter().position(|p| p.start.is_some()) {
                return Err(invalid(
                    format!("graph.phases[{i}].start"),
                    "not with graph.dwell: every phase lasts the dwell time",
                ));
            }
            let dwell_steps = (d / dt).round().max(1.0) as u64;
            let starts: Vec<u64> = (0..phases.len() as u64).map(|i| i * dwell_steps).collect();
            (starts, Some(dwell_steps * phases.len() as u64))
        }
        None => {
            let mut starts = Vec::with_capacity(phases.len());
            for (i, p) in graph.phases.iter().enumerate() {
                let field = format!("graph.phases[{i}].start");
                let s = p
                    .start
                    .ok_or_else(|| invalid(&field, "required (or give graph.dwell)"))?;
                check_num(&field, s, Domain::NonNegative)?;
                let steps = (s / dt).round() as u64;
                if i == 0 && steps != 0 {
                    return Err(invalid(&field, "the first phase starts at 0"));
                }
                if starts.last().is_some_and(|&prev| steps <= prev) {
                    return Err(invalid(
                        &field,
                        format!("phases must start in order: {s} s is not after the phase before"),
                    ));
                }
                starts.push(steps);
            }
            (starts, None)
        }
    };
    // the union: every edge of every phase, in order of first appearance, one weight each
    let mut union: Vec<Vec<InEdge>> = vec![Vec::new(); followers.len()];
    for (i, phase) in phases.iter().enumerate() {
        for (k, edges) in phase.iter().enumerate() {
            for e in edges {
                match union[k].iter().find(|u| u.from == e.from) {
                    Some(u) if u.weight != e.weight => {
                        return Err(invalid(
                            format!("graph.phases[{i}].edges"),
                            format!(
                                "the edge into {} has weight {} here and {} in an earlier phase: \
                                 an edge keeps its weight in every phase",
                                followers[k].name, e.weight, u.weight
                            ),
                        ))
                    }
                    Some(_) => {}
                    None => union[k].push(*e),
                }
            }
        }
    }
    let (f, l) = names();
    let topology = Topology::new(f, l, union).map_err(|e| match e {
        shoal_core::topology::TopologyError::Unreachable { followers } => invalid(
            "graph.phases",
            format!(
                "Assumption 1 fails for the union of the phases: no leader ever reaches {}",
                followers.join(", ")
            ),
        ),
        other => other.into(),
    })?;
    let active = phases
        .iter()
        .map(|phase| {
            (0..topology.followers())
                .map(|k| {
                    topology
                        .in_edges(k)
                        .iter()
                        .map(|u| phase[k].iter().any(|e| e.from == u.from))
                        .collect()
                })
                .collect()
        })
        .collect();
    Ok(ResolvedGraph {
        topology,
        schedule: Some(GraphSchedule {
            starts,
            cycle,
            active,
        }),
        range,
    })
}
