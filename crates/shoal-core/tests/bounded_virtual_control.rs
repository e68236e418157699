//! The bounded virtual control along a saturated closed-loop run: a follower starting 38 m from
//! its leader, thrust limited to ±150. At every step the feedback part of α stays within
//! `alpha_bound` per channel and (34)'s e1 term within alpha_bound / H1, and the vehicle's
//! speed stays near the leader's speed plus the bound; the linear form, from the same start, asks
//! for and reaches several times more.

use shoal_core::controller::{Controller, ControllerConfig, Measurement};
use shoal_core::disturbance::Disturbance;
use shoal_core::leader::LeaderState;
use shoal_core::params::{ControllerParams, VirtualControlForm};
use shoal_core::plant::{Integrator, Plant};
use shoal_core::vehicle::Preset;
use shoal_core::Vec5;

/// What one run shows: the largest |α_i − x̂2,i| per channel, the largest earth-frame speed
/// ‖(ẋ, ẏ, ż)‖ of the vehicle, and how many steps saturated and how many had the bound active.
struct Seen {
    feedback: Vec5,
    speed: f64,
    saturated_steps: usize,
    active_steps: usize,
}

fn run(form: VirtualControlForm, bound: Vec5) -> Seen {
    let gains = ControllerParams {
        tau_max: Vec5::repeat(150.0),
        virtual_control: form,
        alpha_bound: bound,
        ..ControllerParams::paper()
    };
    let h1 = gains.h1;
    let mut ctl = Controller::new(ControllerConfig {
        params: gains,
        nominal: Preset::PaperFit.params(),
        leader_weights: vec![1.0],
        follower_weights: vec![],
    });
    let mut plant = Plant::new(
        Preset::PaperFit.params(),
        Vec5::new(-30.0, 20.0, 10.0, 0.0, 0.0),
        Vec5::zeros(),
    );
    let dist = Disturbance::paper();
    let dt = 1e-3;
    let mut seen = Seen {
        feedback: Vec5::zeros(),
        speed: 0.0,
        saturated_steps: 0,
        active_steps: 0,
    };
    for n in 0..40_000 {
        let t = n as f64 * dt;
        let leader = LeaderState {
            phi: Vec5::new(0.6 * t, 0.0, 0.0, 0.0, 0.0),
            phi_dot: Vec5::new(0.6, 0.0, 0.0, 0.0, 0.0),
        };
        let meas = Measurement {
            eta_earth: plant.eta_earth,
            nu_body: plant.nu_body,
        };
        let out = ctl.step(&meas, &[leader], &[], dt).unwrap();
        let feedback = (out.estimate.xhat2 - out.alpha).abs();
        seen.feedback = seen.feedback.sup(&feedback);
        let active = (0..5).any(|i| (h1[i] * out.e1[i]).abs() > 0.5 * bound[i]);
        seen.active_steps += usize::from(active);
        seen.saturated_steps += usize::from(out.saturated.iter().any(|&s| s));
        let x2 = out.attitude.apply(&plant.nu_body);
        seen.speed = seen.speed.max(x2.fixed_rows::<3>(0).norm());
        plant
            .step(&out.tau_applied, &dist, t, dt, Integrator::Euler)
            .unwrap();
    }
    seen
}

#[test]
fn the_bounded_virtual_control_keeps_its_bound_at_every_step_of_a_saturated_run() {
    let bound = Vec5::new(0.8, 0.8, 0.8, 0.5, 0.5);
    let b = run(VirtualControlForm::Bounded, bound);
    assert!(
        b.saturated_steps > 500,
        "{} saturated steps",
        b.saturated_steps
    );
    assert!(
        b.active_steps > 5_000,
        "{} steps with the bound active",
        b.active_steps
    );
    for i in 0..5 {
        // x̂2 − α recomputes σ from α = x̂2 − σ: one rounding of x̂2's size
        assert!(
            b.feedback[i] <= bound[i] + 1e-12,
            "channel {i}: |α − x̂2| reached {} > {}",
            b.feedback[i],
            bound[i]
        );
    }
    let l = run(VirtualControlForm::Linear, bound);
    assert!(l.feedback.max() > 20.0, "linear feedback {}", l.feedback);
    // the speed: at most the leader's 0.6 m/s plus the bound's norm (the ρ term of (34) keeps
    // the overshoot beyond α small); the linear form is limited by its thrust only
    let limit = 0.6 + bound.fixed_rows::<3>(0).norm();
    assert!(b.speed <= limit, "bounded: {} m/s > {limit}", b.speed);
    assert!(
        l.speed > 1.25 * b.speed,
        "linear {} vs bounded {}",
        l.speed,
        b.speed
    );
}
