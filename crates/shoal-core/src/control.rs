//! The saturated control law (eq. 34) and the saturation of (3):
//!
//! ```text
//! τ_s = B⁻¹ (−H2 e2 − e1 − ω3 + α_t + H3 γ),     τ = sat(τ_s),     Δτ = τ − τ_s
//! sat(τ_s,i) = τ_max,i sgn(τ_s,i) if |τ_s,i| > τ_max,i, τ_s,i otherwise
//! ```

use crate::Vec5;

/// sat(·) of (3), componentwise. A NaN component stays NaN (callers check finiteness first).
#[inline]
pub fn saturate(tau_cmd: &Vec5, tau_max: &Vec5) -> Vec5 {
    tau_cmd.zip_map(tau_max, |t, m| if t.abs() > m { m.copysign(t) } else { t })
}

/// Which channels saturate: |τ_s,i| > τ_max,i.
#[inline]
pub fn saturated_channels(tau_cmd: &Vec5, tau_max: &Vec5) -> [bool; 5] {
    std::array::from_fn(|i| tau_cmd[i].abs() > tau_max[i])
}

/// The bracket of (34) in η-space: −H2 e2 − e1 − ω3 + α_t + H3 γ. Multiply by B⁻¹ for τ_s.
#[inline]
pub fn control_law_earth(
    h2: &Vec5,
    h3: &Vec5,
    e1: &Vec5,
    e2: &Vec5,
    omega3: &Vec5,
    alpha_t: &Vec5,
    gamma: &Vec5,
) -> Vec5 {
    -h2.component_mul(e2) - e1 - omega3 + alpha_t + h3.component_mul(gamma)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn saturation_never_exceeds_the_bound_and_is_identity_inside() {
        let tau_max = Vec5::new(300.0, 300.0, 150.0, 50.0, 1.0);
        // a deterministic sweep over magnitudes from 1e-6 to 1e6 and both signs
        let mut x = 0.123_456_789_f64;
        for _ in 0..10_000 {
            x = (x * 3.987_654_321).fract();
            let mag = 10f64.powf(12.0 * x - 6.0);
            let cmd = Vec5::new(mag, -mag, mag * 0.5, -mag * 2.0, mag * (x - 0.5));
            let tau = saturate(&cmd, &tau_max);
            let sat = saturated_channels(&cmd, &tau_max);
            for i in 0..5 {
                assert!(
                    tau[i].abs() <= tau_max[i],
                    "channel {i}: |{}| > {}",
                    tau[i],
                    tau_max[i]
                );
                assert_eq!(tau[i].signum(), cmd[i].signum());
                if sat[i] {
                    assert_eq!(tau[i].abs(), tau_max[i]);
                } else {
                    assert_eq!(tau[i], cmd[i]);
                }
            }
        }
        assert_eq!(saturate(&Vec5::repeat(f64::INFINITY), &tau_max), tau_max);
    }
}
