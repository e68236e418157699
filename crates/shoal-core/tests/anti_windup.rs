//! The bounded auxiliary system along a saturated closed-loop run. Every step the controller
//! takes is redone here by hand: the linear part γ + dt(Δτ − H4γ) of (35), then, outside the
//! ball, ‖γ‖² lowered by 2S·dt with S = |e2ᵀBΔτ| + ½‖Δτ‖² computed from the step's own outputs,
//! down to the ball at most, without turning γ. With λmin(H4) > ½ (the proof's condition) the
//! bounded form never ends a step outside the ball (docs/anti-windup.md), so along the run
//! ‖γ‖ ≤ b at every step, the radial step acts on every saturated step and always lands on the
//! sphere; its partial branch (‖γ‖² − 2S·dt > b²) is pinned by the hand tests of the block.

use shoal_core::controller::{Controller, ControllerConfig, Measurement};
use shoal_core::disturbance::Disturbance;
use shoal_core::kinematics::Attitude;
use shoal_core::leader::LeaderState;
use shoal_core::params::{AuxiliaryVariant, ControllerParams};
use shoal_core::plant::{Integrator, Plant};
use shoal_core::vehicle::Preset;
use shoal_core::Vec5;

#[test]
fn bounded_auxiliary_system_steps_as_its_formula_along_a_saturated_run() {
    let b = 0.5;
    let gains = ControllerParams {
        b,
        tau_max: Vec5::repeat(60.0),
        // every channel its own H4 (all above ½): with an isotropic H4 the radial step onto
        // the ball would hide the H4 term, which only turns γ there
        h4: Vec5::new(1.0, 2.0, 3.0, 1.5, 0.8),
        auxiliary: AuxiliaryVariant::Bounded,
        ..ControllerParams::paper()
    };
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
    let (mut landed_on_ball, mut inside, mut saturated_steps) = (0, 0, 0);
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
        let gamma = out.gamma; // the γ that entered (34) this step
        let gamma_next = ctl.gamma(); // after (35)
        saturated_steps += usize::from(out.saturated.iter().any(|&s| s));
        assert!(
            gamma_next.norm() <= b * (1.0 + 1e-12),
            "step {n}: ‖γ‖ = {} left the ball of radius {b}",
            gamma_next.norm()
        );

        let delta_tau = out.tau_applied - out.tau_cmd;
        let att = Attitude::of(&meas.eta_earth).unwrap();
        let e2_b_dtau = out.e2.dot(&nominal.b_apply(&att, &delta_tau));
        let mut linear = [0.0; 5];
        for i in 0..5 {
            linear[i] = gamma[i] + dt * (delta_tau[i] - gains.h4[i] * gamma[i]);
        }
        let linear_r2: f64 = linear.iter().map(|v| v * v).sum();
        if linear_r2 > b * b {
            let dtau_sq: f64 = delta_tau.iter().map(|v| v * v).sum();
            let s = e2_b_dtau.abs() + 0.5 * dtau_sq;
            let expected_r2 = (linear_r2 - 2.0 * s * dt).max(b * b);
            assert!(
                (gamma_next.norm_squared() - expected_r2).abs() <= 1e-12 * expected_r2,
                "step {n}: ‖γₙ₊₁‖² = {} where max(‖γ'‖² − 2S·dt, b²) gives {expected_r2}",
                gamma_next.norm_squared()
            );
            landed_on_ball += usize::from(expected_r2 == b * b);
            let cos = gamma_next
                .iter()
                .zip(&linear)
                .map(|(a, l)| a * l)
                .sum::<f64>()
                / (gamma_next.norm() * linear_r2.sqrt());
            assert!(cos > 1.0 - 1e-12, "step {n}: the radial step turned γ");
        } else {
            inside += 1;
            for i in 0..5 {
                assert!(
                    (gamma_next[i] - linear[i]).abs() <= 1e-12 * (1.0 + linear[i].abs()),
                    "step {n}: inside the ball γ must follow −H4γ + Δτ (channel {i})"
                );
            }
        }
        plant
            .step(&out.tau_applied, &dist, t, dt, Integrator::Euler)
            .unwrap();
    }
    assert!(
        saturated_steps > 1000,
        "the run must saturate: {saturated_steps} steps"
    );
    assert!(
        landed_on_ball > 1000,
        "the radial step must act: it landed γ on the ball on {landed_on_ball} steps \
         ({inside} steps inside)"
    );
}
