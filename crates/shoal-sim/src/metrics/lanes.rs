//! The running metrics of the followers the fleet steps four at a time in lanes, folded in by
//! each lane set right after its step, from its outputs still in registers and cache: the same
//! operations in the same order as [`super::StepFlags::fold`] for one follower, per lane, so
//! the numbers are the same bit for bit, without writing the set's samples out at every step
//! and reading them back.

use super::{FollowerMetrics, StepFlags};
use shoal_core::lane::{F64x4, Lane, LaneMask, Mask4, Vec5Of};

/// What [`super::StepFlags::fold`] keeps per follower (in its [`FollowerMetrics`] and its last
/// time above the settle tolerance), for the four followers of one lane set.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct LaneMetrics {
    ec0: F64x4,
    final_ec: F64x4,
    iae_ec: F64x4,
    effort: F64x4,
    max_ec_after: F64x4,
    max_ee_after: F64x4,
    max_abs_tau: F64x4,
    max_abs_tau_after: F64x4,
    /// The last time ‖E_c‖ ≥ the settle tolerance; NaN where it never was.
    last_above: F64x4,
    saturated_after: [u64; 4],
    /// Where some |τ_i| > τ_max,i at some step.
    beyond: Mask4,
}

impl Default for LaneMetrics {
    /// Before the first step: what [`super::MetricsAccumulator::new`] gives each follower.
    fn default() -> Self {
        let nan = F64x4::splat(f64::NAN);
        let zero = F64x4::splat(0.0);
        LaneMetrics {
            ec0: nan,
            final_ec: nan,
            iae_ec: zero,
            effort: zero,
            max_ec_after: nan,
            max_ee_after: nan,
            max_abs_tau: zero,
            max_abs_tau_after: nan,
            last_above: nan,
            saturated_after: [0; 4],
            beyond: Mask4::default(),
        }
    }
}

/// ‖v‖ per lane: [`super::norm`] of each lane's 5-vector (the squares summed from 0 in index
/// order).
#[inline(always)]
fn norm(v: &Vec5Of<F64x4>) -> F64x4 {
    v.iter()
        .fold(F64x4::splat(0.0), |sum, x| sum + *x * *x)
        .sqrt()
}

impl LaneMetrics {
    /// Folds one step of the set's four followers in: their E_c, E_e, applied τ and saturated
    /// channels. Returns the saturated channel-samples of its first `real` lanes (the
    /// fleet-wide counts add them; a padded set's lane 3 copies lane 0 and is not counted).
    #[inline(always)]
    pub(crate) fn fold(
        &mut self,
        step: &StepFlags,
        (ec, ee, tau): (&Vec5Of<F64x4>, &Vec5Of<F64x4>, &Vec5Of<F64x4>),
        saturated: &[Mask4; 5],
        real: usize,
    ) -> u64 {
        let ec_norm = norm(ec);
        if step.first {
            self.ec0 = ec_norm;
        }
        let dt = F64x4::splat(step.dt);
        self.final_ec = ec_norm;
        self.iae_ec += ec_norm * dt;
        self.effort += norm(tau) * dt;
        if step.containment {
            self.max_ec_after = self.max_ec_after.max(ec_norm);
        }
        if step.estimation {
            self.max_ee_after = self.max_ee_after.max(norm(ee));
        }
        let above = F64x4::splat(step.settle_tolerance).le(ec_norm);
        self.last_above = F64x4::select(above, F64x4::splat(step.t), self.last_above);
        let mut tau_abs = F64x4::splat(0.0);
        for (x, &bound) in tau.iter().zip(step.tau_max.iter()) {
            let x_abs = x.abs();
            tau_abs = tau_abs.max(x_abs);
            self.beyond = self.beyond.or(F64x4::splat(bound).lt(x_abs));
        }
        self.max_abs_tau = self.max_abs_tau.max(tau_abs);
        if step.containment {
            self.max_abs_tau_after = self.max_abs_tau_after.max(tau_abs);
        }
        let n_sat: [u64; 4] =
            std::array::from_fn(|i| saturated.iter().map(|m| u64::from(m.lane(i))).sum());
        if step.saturation_counted {
            for (after, n) in self.saturated_after.iter_mut().zip(n_sat) {
                *after += n;
            }
        }
        n_sat.iter().take(real).sum()
    }

    /// Writes the four followers' metrics (of `followers` and `last_above`, at most four)
    /// as [`super::StepFlags::fold`] would have left them.
    pub(crate) fn write_into(
        &self,
        followers: &mut [FollowerMetrics],
        last_above: &mut [Option<f64>],
    ) {
        for (i, (fm, last)) in followers.iter_mut().zip(last_above).take(4).enumerate() {
            fm.ec0 = self.ec0.lane(i);
            fm.final_ec = self.final_ec.lane(i);
            fm.iae_ec = self.iae_ec.lane(i);
            fm.effort = self.effort.lane(i);
            fm.max_ec_after = self.max_ec_after.lane(i);
            fm.max_ee_after = self.max_ee_after.lane(i);
            fm.max_abs_tau = self.max_abs_tau.lane(i);
            fm.max_abs_tau_after = self.max_abs_tau_after.lane(i);
            fm.saturated_after = self.saturated_after[i];
            fm.within_bounds = !self.beyond.lane(i);
            let t = self.last_above.lane(i);
            *last = (!t.is_nan()).then_some(t);
        }
    }
}
