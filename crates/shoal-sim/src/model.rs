//! The resolved model of a scenario: everything a run needs, in the core's types, checked.
//!
//! A [`crate::Scenario`] is the file format; [`crate::Scenario::validate`] resolves it into a
//! [`Model`] or names the field at fault. The runtime (fleet, vehicles, metrics, the run loop,
//! the networked agents) reads only the model, never the file format.

use shoal_core::disturbance::DisturbanceModel;
use shoal_core::leader::Path;
use shoal_core::params::ControllerParams;
use shoal_core::plant::Integrator;
use shoal_core::topology::Topology;
use shoal_core::vehicle::VehicleParams;
use shoal_core::Vec5;
use std::sync::Arc;

/// Step, horizon and recording of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Simulation {
    /// Fixed step (s).
    pub dt: f64,
    /// Simulated time (s): steps t_n = n·dt for n = 0 … `steps`.
    pub horizon: f64,
    /// The plants' integrator.
    pub integrator: Integrator,
    /// Recording interval of `timeseries.csv` (s).
    pub record_every: f64,
    /// Number of steps after t = 0: horizon / dt, rounded.
    pub steps: u64,
    /// Record every this many steps.
    pub record_stride: u64,
}

/// A virtual leader.
#[derive(Debug, Clone)]
pub struct LeaderModel {
    /// Its name.
    pub name: String,
    /// Its position path (with exact derivatives).
    pub path: Arc<dyn Path>,
}

/// A follower.
#[derive(Debug, Clone)]
pub struct FollowerModel {
    /// Its name.
    pub name: String,
    /// The model its controller believes in (for B = J M⁻¹).
    pub nominal: VehicleParams,
    /// The model its simulated plant follows (the nominal one unless the scenario says
    /// otherwise).
    pub truth: VehicleParams,
    /// η(0).
    pub eta0: Vec5,
    /// ν(0).
    pub nu0: Vec5,
    /// The disturbance acting on its plant.
    pub disturbance: Arc<dyn DisturbanceModel>,
}

/// The observer claim: max |ω3 − Q| in one channel of one follower after a time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObserverClaim {
    /// The follower (index in scenario order).
    pub follower: usize,
    /// The η-channel (0 = x … 4 = ψ).
    pub channel: usize,
    /// From when (s).
    pub after: f64,
    /// The bound.
    pub bound: f64,
}

/// What a run is expected to show, and the times its metrics refer to.
#[derive(Debug, Clone, PartialEq)]
pub struct Claims {
    /// Expected ‖E_c(0)‖ per follower (scenario order), where claimed.
    pub ec0: Vec<Option<f64>>,
    /// Tolerance on `ec0`.
    pub ec0_tolerance: f64,
    /// From when containment is measured (s).
    pub containment_after: f64,
    /// The bound on max ‖E_c‖ over t ≥ `containment_after`.
    pub containment_bound: Option<f64>,
    /// The bound on the distance to the leaders' hull over t ≥ `containment_after` (m).
    pub hull_bound: Option<f64>,
    /// From when estimation is measured (s).
    pub estimation_after: f64,
    /// The bound on max ‖E_e‖ over t ≥ `estimation_after`.
    pub estimation_bound: Option<f64>,
    /// From when saturated inputs are counted (s).
    pub saturation_free_after: f64,
    /// Whether the scenario claims that no input saturates from `saturation_free_after` on.
    pub saturation_free_claimed: bool,
    /// The observer claim.
    pub observer: Option<ObserverClaim>,
    /// ‖E_c‖ tolerance of the settling time.
    pub settle_tolerance: f64,
    /// Start times of the windows whose saturated share is reported, strictly increasing.
    pub saturation_windows: Vec<f64>,
    /// A reference share per window, printed beside the measured one.
    pub saturation_share_reference: Option<Vec<f64>>,
}

/// The schedule of a switching graph: which edges of the union graph ([`Model::topology`]) exist
/// in which phase, and when each phase is active.
#[derive(Debug, Clone, PartialEq)]
pub struct GraphSchedule {
    /// The step at which each phase starts (the first at 0), in order.
    pub starts: Vec<u64>,
    /// With a dwell time, the steps of a whole cycle of phases, which then repeats; `None`: the
    /// last phase holds.
    pub cycle: Option<u64>,
    /// Per phase, per follower, per in-edge of the union graph: whether the edge exists.
    pub active: Vec<Vec<Vec<bool>>>,
}

impl GraphSchedule {
    /// The phase active at step `n`.
    #[inline]
    pub fn phase_at(&self, n: u64) -> usize {
        let n = match self.cycle {
            Some(c) => n % c,
            None => n,
        };
        self.starts.partition_point(|&s| s <= n).saturating_sub(1)
    }
}

/// A scenario resolved into what a run needs.
#[derive(Debug, Clone)]
pub struct Model {
    /// The scenario's name.
    pub name: String,
    /// Step, horizon, recording.
    pub simulation: Simulation,
    /// The controller every follower runs (gains and options).
    pub controller: ControllerParams,
    /// The leaders, in scenario order.
    pub leaders: Vec<LeaderModel>,
    /// The followers, in scenario order.
    pub followers: Vec<FollowerModel>,
    /// The graph (Assumption 1 holds); for a switching graph the union of its phases.
    pub topology: Topology,
    /// The phases of a switching graph (`None`: the graph is fixed).
    pub schedule: Option<GraphSchedule>,
    /// An edge is usable only while its vehicles are within this distance (m).
    pub range: Option<f64>,
    /// The network the messages travel over (`None`: the ideal one).
    pub communication: Option<crate::comm::CommModel>,
    /// W = −L2⁻¹L1 (N×M) of `topology`, checked: ≥ 0 with unit row sums.
    pub weights: nalgebra::DMatrix<f64>,
    /// What the run is expected to show.
    pub claims: Claims,
}

impl Model {
    /// The followers' names, in scenario order.
    pub fn follower_names(&self) -> Vec<String> {
        self.topology.follower_names().to_vec()
    }

    /// The leaders' names, in scenario order.
    pub fn leader_names(&self) -> &[String] {
        self.topology.leader_names()
    }

    /// The index of follower `name`.
    pub fn follower_index(&self, name: &str) -> Option<usize> {
        self.followers.iter().position(|f| f.name == name)
    }

    /// True when every message of every step reaches every follower at once over a fixed
    /// graph: the network of the paper (no communication model, or an ideal one).
    pub fn ideal_network(&self) -> bool {
        self.schedule.is_none()
            && self.range.is_none()
            && self.communication.as_ref().map_or(true, |c| c.is_ideal())
    }

    /// The columns of `timeseries.csv` when nobody chooses them: the default groups, and the
    /// messages' ages on a network other than the ideal one.
    pub fn default_columns(&self) -> Vec<crate::recorder::ColumnGroup> {
        use crate::recorder::ColumnGroup;
        let mut groups = ColumnGroup::DEFAULT.to_vec();
        if !self.ideal_network() {
            groups.insert(groups.len() - 1, ColumnGroup::Links);
        }
        groups
    }

    /// When each follower and each leader sends (scenario order): the communication model's
    /// schedules, or every step.
    pub fn send_schedules(
        &self,
    ) -> (
        Vec<crate::comm::SendSchedule>,
        Vec<crate::comm::SendSchedule>,
    ) {
        use crate::comm::SendSchedule::Continuous;
        match &self.communication {
            Some(c) => (c.follower_send.clone(), c.leader_send.clone()),
            None => (
                vec![Continuous; self.followers.len()],
                vec![Continuous; self.leaders.len()],
            ),
        }
    }

    /// Per follower, its in-neighbours' names in graph order (the `links` columns).
    pub fn in_neighbour_names(&self) -> Vec<Vec<String>> {
        (0..self.topology.followers())
            .map(|k| {
                self.topology
                    .in_edges(k)
                    .iter()
                    .map(|e| self.topology.name(e.from).to_string())
                    .collect()
            })
            .collect()
    }

    /// W as N rows of M weights, row-major (row k is what follower k's η_d needs:
    /// [`weight_row`]).
    pub fn weights_row_major(&self) -> Vec<f64> {
        let w = &self.weights;
        (0..w.nrows())
            .flat_map(|k| (0..w.ncols()).map(move |j| w[(k, j)]))
            .collect()
    }
}

/// Follower k's row of W held row-major ([`Model::weights_row_major`]) for `m` leaders: its
/// weight on each leader, what its η_d = Σ_j w_kj φ_j needs.
#[inline]
pub fn weight_row(w: &[f64], m: usize, k: usize) -> &[f64] {
    &w[k * m..(k + 1) * m]
}

/// The distinct disturbance models among `models`, in order of first use, and the index of each
/// item's model among them. One model is one `Arc` (its data pointer: the vtable half of a `dyn`
/// pointer may differ between codegen units for the same object), so followers given the same
/// model share it, and its time part is computed once per step for all of them.
pub(crate) fn distinct_models<'a>(
    models: impl IntoIterator<Item = &'a Arc<dyn DisturbanceModel>>,
) -> (Vec<Arc<dyn DisturbanceModel>>, Vec<usize>) {
    let mut distinct: Vec<Arc<dyn DisturbanceModel>> = Vec::new();
    let index = models
        .into_iter()
        .map(|m| {
            let data = Arc::as_ptr(m) as *const ();
            match distinct
                .iter()
                .position(|d| Arc::as_ptr(d) as *const () == data)
            {
                Some(i) => i,
                None => {
                    distinct.push(m.clone());
                    distinct.len() - 1
                }
            }
        })
        .collect();
    (distinct, index)
}
