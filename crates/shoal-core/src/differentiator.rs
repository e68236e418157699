//! The linear tracking differentiator (eq. 24, SPEC §4):
//!
//! ```text
//! α̇_d = α_t,     α̇_t = −ε_d² (α_d − α) − 2 ε_d α_t,     α_d(0) = α(0), α_t(0) = 0
//! ```
//! A critically damped second-order filter: α_d tracks α, α_t tracks α̇ with a lag of about
//! 2/ε_d, and α_t replaces the analytic derivative of the virtual control in (34).

use crate::Vec5;

/// State of the tracking differentiator (24).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrackingDifferentiator {
    /// α_d, the filtered α.
    pub alpha_d: Vec5,
    /// α_t, the estimate of α̇.
    pub alpha_t: Vec5,
    initialised: bool,
}

impl TrackingDifferentiator {
    /// A differentiator that initialises itself from the first α it sees.
    pub fn new() -> Self {
        Self::default()
    }

    /// Sets α_d = α and α_t = 0 on the first call (the paper's initial condition); no-op after.
    #[inline]
    pub fn initialise(&mut self, alpha: &Vec5) {
        if !self.initialised {
            self.alpha_d = *alpha;
            self.alpha_t = Vec5::zeros();
            self.initialised = true;
        }
    }

    /// One explicit Euler step of (24) driven by `alpha`.
    #[inline]
    pub fn advance(&mut self, eps_d: f64, alpha: &Vec5, dt: f64) {
        self.initialise(alpha);
        let alpha_t_dot = -(self.alpha_d - alpha) * (eps_d * eps_d) - self.alpha_t * (2.0 * eps_d);
        self.alpha_d += self.alpha_t * dt;
        self.alpha_t += alpha_t_dot * dt;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tracks_the_derivative_of_a_sinusoid() {
        // α = sin(ω t) with ω = 0.5 rad/s: after the transient, α_t ≈ ω cos(ω t). The filter
        // 1/(1 + s/ε)² has gain ≈ 1 − (ω/ε)² and phase lag 2ω/ε, so the error stays near
        // ω·2ω/ε ≈ 0.06 for ε = 8; require < 0.07 and that α_d follows α to < 0.13.
        let (omega, eps, dt) = (0.5, 8.0, 1e-3);
        let mut td = TrackingDifferentiator::new();
        let mut max_err_t: f64 = 0.0;
        let mut max_err_d: f64 = 0.0;
        for n in 0..30_000 {
            let t = n as f64 * dt;
            let alpha = Vec5::repeat((omega * t).sin());
            if t > 5.0 {
                max_err_t = max_err_t.max((td.alpha_t[0] - omega * (omega * t).cos()).abs());
                max_err_d = max_err_d.max((td.alpha_d[0] - alpha[0]).abs());
            }
            td.advance(eps, &alpha, dt);
        }
        assert!(max_err_t < 0.07, "α_t error {max_err_t}");
        assert!(max_err_d < 0.13, "α_d error {max_err_d}");
        // and it does get better with a faster filter
        let mut td = TrackingDifferentiator::new();
        let mut err_fast: f64 = 0.0;
        for n in 0..30_000 {
            let t = n as f64 * dt;
            if t > 5.0 {
                err_fast = err_fast.max((td.alpha_t[0] - omega * (omega * t).cos()).abs());
            }
            td.advance(40.0, &Vec5::repeat((omega * t).sin()), dt);
        }
        assert!(err_fast < max_err_t / 3.0, "ε = 40 gives {err_fast}");
    }

    #[test]
    fn starts_on_its_input_with_zero_rate() {
        let mut td = TrackingDifferentiator::new();
        let a0 = Vec5::new(1.0, 2.0, 3.0, 4.0, 5.0);
        td.initialise(&a0);
        assert_eq!(td.alpha_d, a0);
        assert_eq!(td.alpha_t, Vec5::zeros());
        td.initialise(&Vec5::zeros());
        assert_eq!(td.alpha_d, a0, "initialise is a no-op after the first call");
    }
}
