//! Typed errors of the core math. They carry numbers, never vehicle names: the layer that owns
//! the names (the simulator, the agent) wraps them.

use crate::lane::{Lane, LaneFault, LaneMask, Vec5Of};

/// An error raised by a block of the scheme while stepping.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CoreError {
    /// docs/paper.md §1: J2(η) = diag(1, 1/cos θ) is singular at θ = ±90°.
    #[error("pitch θ = {theta_deg:.4}° reached the kinematic singularity at ±90° (J2 = diag(1, 1/cos θ) is undefined; past it the vehicle has pitched over)", theta_deg = theta.to_degrees())]
    SingularPitch {
        /// The offending pitch angle in radians.
        theta: f64,
    },
    /// A quantity became NaN or infinite.
    #[error("{quantity} is not finite ({value})")]
    NonFinite {
        /// What became non-finite, e.g. `"tau_cmd"` or `"nu_body"`.
        quantity: &'static str,
        /// The first non-finite component found.
        value: f64,
    },
    /// The caller handed the controller a different number of messages than it has neighbours.
    #[error("the inbox holds {got} {kind} messages but this follower has {expected} {kind} in-neighbours")]
    InboxMismatch {
        /// `"leader"` or `"follower"`.
        kind: &'static str,
        /// Messages received.
        got: usize,
        /// In-neighbours configured.
        expected: usize,
    },
    /// The centralised variant was stepped without its exact reference.
    #[error("the centralised reference variant needs (η_d, η̇_d) at every step")]
    MissingReference,
    /// A leader moving vertically has no defined heading ψ = atan2(ẏ, ẋ) (docs/paper.md §3).
    #[error("leader velocity is vertical at t = {t} s: heading ψ = atan2(ẏ, ẋ) is undefined")]
    VerticalLeader {
        /// Time of the singular sample.
        t: f64,
    },
}

impl CoreError {
    /// A short, stable name of the kind of failure (for tables and counts: a sweep's
    /// `failure` column), the same whatever the numbers in the message.
    pub fn kind(&self) -> &'static str {
        match self {
            CoreError::SingularPitch { .. } => "singular_pitch",
            CoreError::NonFinite { .. } => "non_finite",
            CoreError::InboxMismatch { .. } => "inbox_mismatch",
            CoreError::MissingReference => "missing_reference",
            CoreError::VerticalLeader { .. } => "vertical_leader",
        }
    }
}

/// Returns an error naming `quantity` when any component of `v` is NaN or infinite.
///
/// This runs several times per control step, so the common case is branch-free: 0·x is ±0
/// for every finite x and NaN for ±∞ and NaN, and a sum of such terms cannot overflow, so the
/// sum is zero exactly when every component is finite. Only otherwise is the offending
/// component looked for.
#[inline(always)]
pub fn ensure_finite(quantity: &'static str, v: &crate::Vec5) -> Result<(), CoreError> {
    ensure_finite_lanes(quantity, v).map_err(|f| f.error)
}

/// [`ensure_finite`] in every lane of a lane set's 5-vector: the error names the first lane with
/// a non-finite component.
#[inline(always)]
pub fn ensure_finite_lanes<T: Lane>(
    quantity: &'static str,
    v: &Vec5Of<T>,
) -> Result<(), LaneFault> {
    let probe = (v * T::splat(0.0)).sum();
    match probe.eq(T::splat(0.0)).not().first() {
        None => Ok(()),
        Some(lane) => Err(LaneFault {
            lane,
            error: non_finite(quantity, &crate::lane::lane5(v, lane)),
        }),
    }
}

#[cold]
#[inline(never)]
fn non_finite(quantity: &'static str, v: &crate::Vec5) -> CoreError {
    let value = v
        .iter()
        .copied()
        .find(|x| !x.is_finite())
        .unwrap_or(f64::NAN);
    CoreError::NonFinite { quantity, value }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Vec5;

    #[test]
    fn finite_vectors_pass_and_the_first_bad_component_is_named() {
        assert_eq!(
            ensure_finite("x", &Vec5::new(f64::MAX, -f64::MAX, 0.0, -0.0, 1e-310)),
            Ok(())
        );
        for (i, bad) in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY]
            .into_iter()
            .enumerate()
        {
            let mut v = Vec5::repeat(1.0);
            v[i + 1] = bad;
            v[4] = f64::NAN;
            match ensure_finite("tau_cmd", &v) {
                Err(CoreError::NonFinite { quantity, value }) => {
                    assert_eq!(quantity, "tau_cmd");
                    assert_eq!(value.to_bits(), bad.to_bits(), "component {}", i + 1);
                }
                other => panic!("{other:?} for {v}"),
            }
        }
    }

    /// The kinds are the stable names a sweep's `failure` column and its counts use.
    #[test]
    fn every_kind_has_its_stable_name() {
        let kinds = [
            (CoreError::SingularPitch { theta: 1.6 }, "singular_pitch"),
            (
                CoreError::NonFinite {
                    quantity: "nu_body",
                    value: f64::NAN,
                },
                "non_finite",
            ),
            (
                CoreError::InboxMismatch {
                    kind: "leader",
                    got: 1,
                    expected: 2,
                },
                "inbox_mismatch",
            ),
            (CoreError::MissingReference, "missing_reference"),
            (CoreError::VerticalLeader { t: 3.0 }, "vertical_leader"),
        ];
        for (e, name) in kinds {
            assert_eq!(e.kind(), name, "{e}");
        }
    }
}
