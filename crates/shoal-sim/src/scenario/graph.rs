//! `[graph]`: the directed graph as lines `"RECEIVER <- SENDER, SENDER*w, …"`, resolved into a
//! [`Topology`] (Assumption 1 checked) and W = −L2⁻¹L1.

use super::error::{invalid, ScenarioError};
use super::followers::FollowerSpec;
use super::leaders::LeaderSpec;
use serde::{Deserialize, Serialize};
use shoal_core::topology::{InEdge, Node, Topology};
use std::collections::HashMap;

/// `[graph]` as written in a scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraphSpec {
    /// Lines `"RECEIVER <- SENDER, SENDER, …"`; a sender may carry a weight, `"F2*0.5"`.
    pub edges: Vec<String>,
}

/// Parses `edges` into a [`Topology`] of these followers and leaders (Assumption 1 checked).
pub(crate) fn topology(
    graph: &GraphSpec,
    followers: &[FollowerSpec],
    leaders: &[LeaderSpec],
) -> Result<Topology, ScenarioError> {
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
    for (line_no, line) in graph.edges.iter().enumerate() {
        let field = format!("graph.edges[{line_no}]");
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
            in_edges[k].push(InEdge { from: node, weight });
        }
    }
    Ok(Topology::new(
        followers.iter().map(|f| f.name.clone()).collect(),
        leaders.iter().map(|l| l.name.clone()).collect(),
        in_edges,
    )?)
}
