//! Eqs. (19)–(22): the virtual control law (21) and the tracking errors around it.
//!
//! ```text
//! e1 = x1 − x̂1                          (19)
//! α  = −H1 e1 + x̂̇1                      (21, as printed)   or   α = −H1 e1 + x̂2   (repair)
//! e2 = x2 − α                            (22, as printed)   or   e2 = x2 − α_d    (repair)
//! ```
//! x1 = η and x2 = η̇ = J(η)ν are the follower's own pose and velocity in the earth frame; x̂1,
//! x̂2 and x̂̇1 come from its estimator (9), α_d from the tracking differentiator (24).
//!
//! The printed α contains the estimator's δ1·sgn(·) switching term, which chatters at every
//! step; [`AlphaFeedforward::Xhat2`] feeds the smooth x̂2 forward instead (docs/paper.md).

use crate::blocks::estimator::{Estimate, EstimatorRates};
use crate::params::{AlphaFeedforward, E2Reference};
use crate::Vec5;

/// The virtual control: its gain H1 and the two options of its printed form. Stateless.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VirtualControl {
    h1: Vec5,
    feedforward: AlphaFeedforward,
    e2_reference: E2Reference,
}

/// e1 and α of one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VirtualCommand {
    /// e1 = x1 − x̂1 (19).
    pub e1: Vec5,
    /// α of (21).
    pub alpha: Vec5,
}

impl VirtualControl {
    /// The virtual control with diag(H1) = `h1`.
    pub fn new(h1: Vec5, feedforward: AlphaFeedforward, e2_reference: E2Reference) -> Self {
        VirtualControl {
            h1,
            feedforward,
            e2_reference,
        }
    }

    /// (19) and (21): e1 and α from the pose `x1_earth`, this step's estimate and its rates.
    #[inline]
    pub fn command(
        &self,
        x1_earth: &Vec5,
        estimate: &Estimate,
        rates: &EstimatorRates,
    ) -> VirtualCommand {
        let e1 = x1_earth - estimate.xhat1;
        let feedforward = match self.feedforward {
            AlphaFeedforward::Raw => rates.xhat1_dot,
            AlphaFeedforward::Xhat2 => estimate.xhat2,
        };
        VirtualCommand {
            e1,
            alpha: -self.h1.component_mul(&e1) + feedforward,
        }
    }

    /// (22): e2 = x2 − α, or x2 − α_d with [`E2Reference::AlphaD`].
    #[inline]
    pub fn velocity_error(&self, x2_earth: &Vec5, alpha: &Vec5, alpha_d: &Vec5) -> Vec5 {
        match self.e2_reference {
            E2Reference::Alpha => x2_earth - alpha,
            E2Reference::AlphaD => x2_earth - alpha_d,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alpha_is_the_h1_feedback_plus_the_chosen_feed_forward() {
        let h1 = Vec5::new(1.0, 2.0, 3.0, 4.0, 5.0);
        let x1 = Vec5::new(1.0, 1.0, 1.0, 1.0, 1.0);
        let est = Estimate {
            xhat1: Vec5::new(0.5, 2.0, 1.0, -1.0, 0.0),
            xhat2: Vec5::new(0.1, 0.2, 0.3, 0.4, 0.5),
        };
        let rates = EstimatorRates {
            xhat1_dot: Vec5::new(-5.0, 5.0, -5.0, 5.0, 0.0),
            xhat2_dot: Vec5::zeros(),
        };
        // e1 = [0.5, -1, 0, 2, 1]; −H1 e1 = [-0.5, 2, 0, -8, -5]
        let repaired = VirtualControl::new(h1, AlphaFeedforward::Xhat2, E2Reference::Alpha)
            .command(&x1, &est, &rates);
        assert_eq!(repaired.e1, Vec5::new(0.5, -1.0, 0.0, 2.0, 1.0));
        let expected = Vec5::new(-0.4, 2.2, 0.3, -7.6, -4.5);
        assert!(
            (repaired.alpha - expected).abs().max() < 1e-15,
            "{}",
            repaired.alpha
        );
        let raw = VirtualControl::new(h1, AlphaFeedforward::Raw, E2Reference::Alpha)
            .command(&x1, &est, &rates);
        assert_eq!(raw.alpha, Vec5::new(-5.5, 7.0, -5.0, -3.0, -5.0));
    }

    #[test]
    fn the_velocity_error_is_taken_against_the_chosen_reference() {
        let x2 = Vec5::repeat(1.0);
        let alpha = Vec5::repeat(0.25);
        let alpha_d = Vec5::repeat(0.75);
        let h1 = Vec5::repeat(5.0);
        let paper = VirtualControl::new(h1, AlphaFeedforward::Xhat2, E2Reference::Alpha);
        assert_eq!(
            paper.velocity_error(&x2, &alpha, &alpha_d),
            Vec5::repeat(0.75)
        );
        let repair = VirtualControl::new(h1, AlphaFeedforward::Xhat2, E2Reference::AlphaD);
        assert_eq!(
            repair.velocity_error(&x2, &alpha, &alpha_d),
            Vec5::repeat(0.25)
        );
    }
}
