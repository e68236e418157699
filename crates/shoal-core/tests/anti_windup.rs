//! The bounded auxiliary system along a saturated closed-loop run: it keeps the inequality of the
//! paper's proof outside the ball, γᵀγ̇ ≤ −(λmin(H4) − ½)‖γ‖² − |e2ᵀBΔτ| (for the γ̇ of (35)
//! that it integrates there); a step never throws γ across the ball; it leaves the ball only on
//! saturated steps; and it stays finite. (docs/anti-windup.md)

use shoal_core::blocks::anti_windup::AuxiliarySystem;
use shoal_core::controller::{Controller, ControllerConfig, Measurement};
use shoal_core::disturbance::Disturbance;
use shoal_core::kinematics::Attitude;
use shoal_core::leader::LeaderState;
use shoal_core::params::{AuxiliaryVariant, ControllerParams};
use shoal_core::plant::{Integrator, Plant};
use shoal_core::vehicle::Preset;
use shoal_core::Vec5;

#[test]
fn bounded_auxiliary_system_keeps_the_proof_inequality_along_a_saturated_run() {
    let b = 0.5;
    let gains = ControllerParams {
        b,
        tau_max: Vec5::repeat(60.0),
        auxiliary: AuxiliaryVariant::Bounded,
        ..ControllerParams::paper()
    };
    let lambda_h4 = gains.h4.min();
    let nominal = Preset::PaperFit.params();
    let mut ctl = Controller::new(ControllerConfig {
        params: gains.clone(),
        nominal,
        leader_weights: vec![1.0],
        follower_weights: vec![],
    });
    let mut plant = Plant::new(
        Preset::DoPan.params(),
        Vec5::new(-30.0, 20.0, 10.0, 0.0, 0.0),
        Vec5::zeros(),
    );
    let dist = Disturbance::paper();
    let dt = 1e-3;
    let (mut outside_checked, mut discrete_checked, mut saturated_steps) = (0, 0, 0);
    let mut prev: Option<(f64, bool)> = None; // (‖γ‖ used last step, saturated last step)
    let mut prev_outside: Option<(Vec5, f64)> = None; // (γ_{n−1}, ‖Δτ_{n−1}‖) when on/outside
    for n in 0..60_000 {
        let t = n as f64 * dt;
        let leader = LeaderState {
            phi: Vec5::new(0.6 * t, 5.0 * (0.05 * t).sin(), 0.0, 0.0, 0.3),
            phi_dot: Vec5::new(0.6, 0.25 * (0.05 * t).cos(), 0.0, 0.0, 0.0),
        };
        let meas = Measurement {
            eta_earth: plant.eta_earth,
            nu_body: plant.nu_body,
        };
        let out = ctl.step(&meas, &[leader], &[], dt).unwrap();
        let gamma = out.gamma;
        assert!(
            gamma.iter().all(|v| v.is_finite()),
            "γ not finite at step {n}"
        );
        let saturated = out.saturated.iter().any(|&s| s);
        saturated_steps += usize::from(saturated);
        // leaving the ball needs saturation on the step that produced γ
        if let Some((g_prev, sat_prev)) = prev {
            if g_prev <= b && gamma.norm() > b * (1.0 + 1e-9) {
                assert!(sat_prev, "γ left the ball at step {n} without saturation");
            }
        }
        // a step from on/outside the ball never throws γ across it: it keeps its side and
        // grows by at most the drive dt‖Δτ‖
        if let Some((g_prev, dtau_prev_norm)) = prev_outside {
            assert!(
                gamma.dot(&g_prev) > 0.0,
                "γ jumped across the ball at step {n}"
            );
            assert!(
                gamma.norm() <= g_prev.norm().max(b) + dt * dtau_prev_norm + 1e-12,
                "γ grew faster than its drive at step {n}"
            );
            discrete_checked += 1;
        }
        let delta_tau = out.tau_applied - out.tau_cmd;
        let att = Attitude::of(&meas.eta_earth).unwrap();
        let e2_b_dtau = out.e2.dot(&nominal.b_apply(&att, &delta_tau));
        prev_outside = (gamma.norm() >= b * (1.0 - 1e-9)).then_some((gamma, delta_tau.norm()));
        if gamma.norm() >= b {
            let mut aux = AuxiliarySystem::new(gains.h4, gains.b, AuxiliaryVariant::Bounded);
            aux.gamma = gamma;
            let rate = aux.rate_outside(&delta_tau, e2_b_dtau);
            let rhs = -(lambda_h4 - 0.5) * gamma.norm_squared() - e2_b_dtau.abs();
            let lhs = gamma.dot(&rate);
            assert!(
                lhs <= rhs + 1e-9 * (1.0 + rhs.abs()),
                "step {n}: γᵀγ̇ = {lhs} > {rhs}"
            );
            outside_checked += 1;
        }
        prev = Some((gamma.norm(), saturated));
        plant
            .step(&out.tau_applied, &dist, t, dt, Integrator::Euler)
            .unwrap();
    }
    assert!(
        saturated_steps > 1000,
        "the run must saturate: {saturated_steps} steps"
    );
    assert!(
        outside_checked > 100,
        "too few steps on or outside the ball: {outside_checked}"
    );
    assert!(
        discrete_checked > 10,
        "too few discrete checks: {discrete_checked} (outside {outside_checked})"
    );
}
