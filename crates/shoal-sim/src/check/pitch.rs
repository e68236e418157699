//! Pitch authority: can a follower's saturated pitch input hold its pitch while it follows its
//! desired motion, and how much faster may it surge before it cannot?
//!
//! The pitch row of the model (docs/paper.md §1) is
//! m55 q̇ = s_M (m33 − m11) u w − d55 q − k_θ sin θ + τ_q + τ_d,q. Along the desired motion
//! (η_d = (W ⊗ I5) φ_L, its rate η̇_d, ν_d = J(η_d)⁻¹ η̇_d) holding q̇ = 0 takes
//! τ_q = −s_M (m33 − m11) u_d w_d + d55 q_d + k_θ sin θ_d − τ_d,q with the *true* plant's numbers.
//! What is left of τ_max,q is the margin a transient may spend. A follower that starts D metres
//! behind its desired point along its surge axis must out-run the fleet: at full thrust it gains
//! up to √(a_u D) m/s of surge (a_u = τ_max,u / m11, the peak of an accelerate-then-brake chase),
//! or at most Σ_i alpha_bound_i·|e_i| over x, y, z (e the surge axis) with the bounded virtual
//! control. With w_d ≠ 0 each m/s of extra surge costs |m33 − m11|·|w_d| N·m of the margin.
//!
//! The steady part is exact under the model (sampled over the horizon). The chase part is a
//! screening rule, not a proof: on the paper fleet's Monte Carlo study (docs/sweeps.md) it flags
//! every follower that pitched over, and false alarms for some that did not.

use crate::model::{weight_row, Model};
use crate::vehicle::desired;
use shoal_core::kinematics::Attitude;
use shoal_core::leader::{leader_state, LeaderState};
use shoal_core::params::VirtualControlForm;
use shoal_core::Vec5;

/// At most this many samples of the horizon per follower.
const MAX_SAMPLES: usize = 2_000;

/// The pitch authority of one follower.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PitchAuthority {
    /// The follower.
    pub follower: String,
    /// τ_max of the pitch channel (N·m).
    pub tau_q_max: f64,
    /// The largest |τ_q| its desired motion needs over the horizon (N·m).
    pub steady_moment: f64,
    /// When it is needed (s).
    pub steady_at: f64,
    /// τ_max,q − `steady_moment`: what a transient may spend (N·m; negative: the desired motion
    /// itself cannot be held).
    pub margin: f64,
    /// The extra surge speed (m/s) at which the margin is spent, at the start's desired heave
    /// (+∞ when the desired heave is 0).
    pub surge_headroom: f64,
    /// How far behind its desired point the follower starts, along its surge axis (m; ≤ 0:
    /// level with it or ahead).
    pub behind: f64,
    /// The extra surge the chase asks for (m/s): √(a_u · max(behind, 0)), at most
    /// Σ_i alpha_bound_i·|e_i| over x, y, z (e the surge axis) with the bounded virtual control.
    pub chase: f64,
    /// Whether the bound of the virtual control limits `chase`.
    pub chase_bounded: bool,
}

impl PitchAuthority {
    /// The desired motion can be held with saturated τ_q.
    pub fn steady_holds(&self) -> bool {
        self.margin > 0.0
    }

    /// The chase the start asks for stays within the margin.
    pub fn chase_holds(&self) -> bool {
        self.steady_holds() && self.chase < self.surge_headroom
    }
}

/// The leaders' states on a grid of the horizon (ψ unwrapped along it); a sample at which a
/// leader has no attitude (it moves vertically) is skipped.
fn leader_grid(v: &Model) -> Vec<(f64, Vec<LeaderState>)> {
    let horizon = v.simulation.horizon;
    let n = ((horizon / 0.05).ceil() as usize).clamp(1, MAX_SAMPLES);
    let mut psi_prev: Vec<Option<f64>> = vec![None; v.leaders.len()];
    let mut out = Vec::with_capacity(n + 1);
    for i in 0..=n {
        let t = horizon * i as f64 / n as f64;
        let states: Option<Vec<LeaderState>> = v
            .leaders
            .iter()
            .zip(psi_prev.iter_mut())
            .map(|(l, prev)| {
                let s = leader_state(&l.path.sample(t), t, *prev).ok()?;
                *prev = Some(s.phi[4]);
                Some(s)
            })
            .collect();
        if let Some(states) = states {
            out.push((t, states));
        }
    }
    out
}

/// Every follower's pitch authority (scenario order); empty when no sample of the horizon gives
/// every leader an attitude.
pub fn pitch_authority(v: &Model) -> Vec<PitchAuthority> {
    let grid = leader_grid(v);
    let Some((_, first)) = grid.first() else {
        return Vec::new();
    };
    let c = &v.controller;
    let w = v.weights_row_major();
    let m = v.leaders.len();
    let desired = |k: usize, states: &[LeaderState]| desired(weight_row(&w, m, k), states);
    let mut out = Vec::with_capacity(v.followers.len());
    for (k, f) in v.followers.iter().enumerate() {
        let m = &f.truth;
        let munk = (m.mass[2] - m.mass[0]).abs();
        let body =
            |eta: &Vec5, eta_dot: &Vec5| Attitude::of(eta).ok().map(|a| a.apply_inverse(eta_dot));
        let (mut steady, mut steady_at) = (0.0f64, 0.0);
        for (t, states) in &grid {
            let (eta_d, eta_d_dot) = desired(k, states);
            let Some(nu_d) = body(&eta_d, &eta_d_dot) else {
                continue;
            };
            let needed =
                m.hydro_and_restoring(&eta_d, &nu_d)[3] - f.disturbance.force(*t, &nu_d)[3];
            if needed.abs() > steady {
                steady = needed.abs();
                steady_at = *t;
            }
        }
        let margin = c.tau_max[3] - steady;
        let (eta_d0, eta_d0_dot) = desired(k, first);
        let (surge_axis, heave0) = match (Attitude::of(&eta_d0), body(&eta_d0, &eta_d0_dot)) {
            (Ok(a), Some(nu)) => (a.apply(&Vec5::new(1.0, 0.0, 0.0, 0.0, 0.0)), nu[2]),
            _ => (Vec5::zeros(), 0.0),
        };
        let offset = f.eta0 - eta_d0;
        let behind = -offset
            .fixed_rows::<3>(0)
            .dot(&surge_axis.fixed_rows::<3>(0));
        let full_thrust = (c.tau_max[0] / m.mass[0] * behind.max(0.0)).sqrt();
        // the largest surge the box |σ_i| ≤ alpha_bound_i of x, y, z adds: Σ v_i |e_i|
        let bound: f64 = (0..3).map(|i| c.alpha_bound[i] * surge_axis[i].abs()).sum();
        let chase_bounded = c.virtual_control == VirtualControlForm::Bounded && bound < full_thrust;
        let chase = if chase_bounded { bound } else { full_thrust };
        let per_surge = munk * heave0.abs();
        let surge_headroom = if per_surge > 0.0 {
            margin.max(0.0) / per_surge
        } else {
            f64::INFINITY
        };
        out.push(PitchAuthority {
            follower: f.name.clone(),
            tau_q_max: c.tau_max[3],
            steady_moment: steady,
            steady_at,
            margin,
            surge_headroom,
            behind,
            chase,
            chase_bounded,
        });
    }
    out
}
