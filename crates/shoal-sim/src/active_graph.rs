//! The graph as it is at a step: which edges of the union graph exist (the phase of a switching
//! graph, and the vehicles within the communication range), and the W = −L2⁻¹L1 of those edges,
//! which sets η_d = (W(σ) ⊗ I5) φ_L for the metrics.
//!
//! A follower that the active edges leave without a path from any leader has no η_d of the
//! active graph; it keeps the union graph's row of W, and the edges from such followers do not
//! enter the other rows. (For such runs the distance to the leaders' hull, which no graph
//! changes, is the measure that matters: docs/communication.md.)

use crate::model::GraphSchedule;
use shoal_core::topology::{InEdge, Node, Topology};
use shoal_core::{LeaderState, Vec3};
use std::collections::HashMap;
use std::sync::Arc;

/// Which followers have a directed path from a leader over the edges `active` marks (per
/// follower, per in-edge of `topo`).
pub fn reachable(topo: &Topology, active: &[Vec<bool>]) -> Vec<bool> {
    let n = topo.followers();
    let mut reached = vec![false; n];
    let mut queue = std::collections::VecDeque::new();
    let mut out: Vec<Vec<usize>> = vec![Vec::new(); n];
    for k in 0..n {
        for (e, &on) in topo.in_edges(k).iter().zip(&active[k]) {
            if !on {
                continue;
            }
            match e.from {
                Node::Leader(_) if !reached[k] => {
                    reached[k] = true;
                    queue.push_back(k);
                }
                Node::Follower(i) => out[i].push(k),
                _ => {}
            }
        }
    }
    while let Some(i) = queue.pop_front() {
        for &k in &out[i] {
            if !reached[k] {
                reached[k] = true;
                queue.push_back(k);
            }
        }
    }
    reached
}

/// W of the edges `active` marks, N × M row-major; rows of followers no leader reaches over
/// them are `union_w`'s.
pub fn active_weights(topo: &Topology, active: &[Vec<bool>], union_w: &[f64]) -> Vec<f64> {
    let (n, m) = (topo.followers(), topo.leaders());
    let reached = reachable(topo, active);
    let mut w = union_w.to_vec();
    let kept: Vec<usize> = (0..n).filter(|&k| reached[k]).collect();
    if kept.is_empty() {
        return w;
    }
    // the reached followers alone, re-indexed, over the active edges among them
    let index: HashMap<usize, usize> = kept.iter().enumerate().map(|(a, &k)| (k, a)).collect();
    let in_edges: Vec<Vec<InEdge>> = kept
        .iter()
        .map(|&k| {
            topo.in_edges(k)
                .iter()
                .zip(&active[k])
                .filter(|(_, &on)| on)
                .filter_map(|(e, _)| match e.from {
                    Node::Leader(j) => Some(InEdge {
                        from: Node::Leader(j),
                        weight: e.weight,
                    }),
                    Node::Follower(i) => index.get(&i).map(|&a| InEdge {
                        from: Node::Follower(a),
                        weight: e.weight,
                    }),
                })
                .collect()
        })
        .collect();
    let names = kept
        .iter()
        .map(|&k| topo.follower_names()[k].clone())
        .collect();
    let sub = Topology::new(names, topo.leader_names().to_vec(), in_edges)
        .and_then(|t| t.containment_weights());
    if let Ok(sub_w) = sub {
        for (a, &k) in kept.iter().enumerate() {
            for j in 0..m {
                w[k * m + j] = sub_w[(a, j)];
            }
        }
    }
    w
}

/// The active graph of a run, updated step by step.
#[derive(Debug, Clone)]
pub struct ActiveGraph {
    topology: Topology,
    schedule: Option<GraphSchedule>,
    range: Option<f64>,
    union_w: Arc<Vec<f64>>,
    /// Per follower, per in-edge: whether it exists at the current step.
    active: Vec<Vec<bool>>,
    /// W of `active`.
    w: Arc<Vec<f64>>,
    /// W of every edge set met so far.
    cache: HashMap<Vec<bool>, Arc<Vec<f64>>>,
    started: bool,
}

impl ActiveGraph {
    /// The union graph `topology` with its `schedule` and `range`, and the union's W
    /// (N × M row-major); every edge exists until the first update.
    pub fn new(
        topology: &Topology,
        schedule: Option<GraphSchedule>,
        range: Option<f64>,
        union_w: Vec<f64>,
    ) -> Self {
        let union_w = Arc::new(union_w);
        let active = (0..topology.followers())
            .map(|k| vec![true; topology.in_edges(k).len()])
            .collect();
        ActiveGraph {
            topology: topology.clone(),
            schedule,
            range,
            w: union_w.clone(),
            union_w,
            active,
            cache: HashMap::new(),
            started: false,
        }
    }

    /// Whether edges come and go (a schedule or a range): otherwise every edge always exists.
    pub fn changes(&self) -> bool {
        self.schedule.is_some() || self.range.is_some()
    }

    /// The edges at step `n`, the vehicles at `positions` (followers) and `leaders`.
    pub fn update(&mut self, n: u64, leaders: &[LeaderState], positions: &[Vec3]) {
        if !self.changes() {
            return;
        }
        let mut changed = !self.started;
        for k in 0..self.topology.followers() {
            changed |= self.update_edges_of(k, n, leaders, positions);
        }
        self.started = true;
        if changed {
            let key: Vec<bool> = self.active.iter().flatten().copied().collect();
            let w = match self.cache.get(&key) {
                Some(w) => w.clone(),
                None => {
                    let w = Arc::new(active_weights(&self.topology, &self.active, &self.union_w));
                    // a range-limited graph can meet many edge sets: keep the cache bounded
                    if self.cache.len() > 4096 {
                        self.cache.clear();
                    }
                    self.cache.insert(key, w.clone());
                    w
                }
            };
            self.w = w;
        }
    }

    /// Follower `k`'s in-edges alone at step `n` (what a networked agent knows: its own
    /// position and its in-neighbours'; the other entries of `positions` are not read), without
    /// W, which needs every row.
    pub fn update_row(&mut self, k: usize, n: u64, leaders: &[LeaderState], positions: &[Vec3]) {
        if self.changes() {
            self.update_edges_of(k, n, leaders, positions);
        }
    }

    /// Whether each in-edge of follower `k` exists at step `n`: in the schedule's phase, and
    /// its two vehicles within the range. True if some edge changed.
    fn update_edges_of(
        &mut self,
        k: usize,
        n: u64,
        leaders: &[LeaderState],
        positions: &[Vec3],
    ) -> bool {
        let phase = self.schedule.as_ref().map(|s| &s.active[s.phase_at(n)]);
        let mut changed = false;
        for (idx, e) in self.topology.in_edges(k).iter().enumerate() {
            let scheduled = phase.map_or(true, |p| p[k][idx]);
            let in_range = self.range.map_or(true, |r| {
                let from = match e.from {
                    Node::Leader(j) => leaders[j].phi.fixed_rows::<3>(0).into_owned(),
                    Node::Follower(i) => positions[i],
                };
                (from - positions[k]).norm() <= r
            });
            let on = scheduled && in_range;
            if self.active[k][idx] != on {
                self.active[k][idx] = on;
                changed = true;
            }
        }
        changed
    }

    /// Per follower, per in-edge: whether it exists now (`None`: every edge always does).
    pub fn active(&self) -> Option<&[Vec<bool>]> {
        self.changes().then_some(self.active.as_slice())
    }

    /// W of the current edges, N × M row-major.
    pub fn w(&self) -> &[f64] {
        &self.w
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn w_of_the_active_edges_keeps_the_union_rows_of_unreached_followers() {
        // Fig. 3 with F3's leader edges gone: F3 hears nobody, F2 and F4 hear F3; F1 and F2
        // still reach L6/L9, F4 and F5 reach L8/L9
        let topo = Topology::paper_fig3();
        let union = topo.containment_weights().unwrap();
        let union_w: Vec<f64> = (0..5)
            .flat_map(|k| (0..4).map(move |j| (k, j)))
            .map(|(k, j)| union[(k, j)])
            .collect();
        let mut active: Vec<Vec<bool>> =
            (0..5).map(|k| vec![true; topo.in_edges(k).len()]).collect();
        active[2] = vec![false; 4];
        let reached = reachable(&topo, &active);
        assert_eq!(reached, vec![true, true, false, true, true]);
        let w = active_weights(&topo, &active, &union_w);
        // F3 keeps its union row; the others' rows are stochastic and no longer use F3
        assert_eq!(&w[8..12], &union_w[8..12]);
        for k in [0, 1, 3, 4] {
            let row = &w[k * 4..(k + 1) * 4];
            assert!(
                (row.iter().sum::<f64>() - 1.0).abs() < 1e-12,
                "row {k}: {row:?}"
            );
            assert!(row.iter().all(|&x| x >= 0.0));
        }
        // F4 ← {F3, L8} with F3 cut off: F4 follows L8 alone
        assert!((w[3 * 4 + 2] - 1.0).abs() < 1e-12, "{:?}", &w[12..16]);
        // every edge on: the union's W
        let all: Vec<Vec<bool>> = (0..5).map(|k| vec![true; topo.in_edges(k).len()]).collect();
        let same = active_weights(&topo, &all, &union_w);
        assert!(same
            .iter()
            .zip(&union_w)
            .all(|(a, b)| (a - b).abs() < 1e-14));
    }
}
