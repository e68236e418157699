//! One follower's controller stepped by hand, as a vehicle or another simulator would: the
//! follower hears one leader that holds still, measures its own plant, and is driven to the
//! leader's pose by the paper's gains.
//!
//! `cargo run --release -p shoal-core --example one_controller`

use shoal_core::disturbance::Disturbance;
use shoal_core::plant::{Integrator, Plant};
use shoal_core::vehicle::Preset;
use shoal_core::{
    Controller, ControllerConfig, ControllerParams, CoreError, LeaderState, Measurement, Vec5,
};

fn main() -> Result<(), CoreError> {
    let dt = 1e-3;
    let leader = LeaderState {
        phi: Vec5::new(3.0, -2.0, 4.0, 0.1, 0.5), // [x, y, z, θ, ψ]
        phi_dot: Vec5::zeros(),
    };
    let mut controller = Controller::new(ControllerConfig {
        params: ControllerParams::paper(),
        nominal: Preset::PaperFit.params(),
        leader_weights: vec![1.0], // a_kj of the one in-neighbour leader
        follower_weights: vec![],  // no in-neighbour follower
    });
    let mut plant = Plant::new(Preset::PaperFit.params(), Vec5::zeros(), Vec5::zeros());
    for n in 0..=30_000 {
        let t = n as f64 * dt;
        let measurement = Measurement {
            eta_earth: plant.eta_earth,
            nu_body: plant.nu_body,
        };
        let out = controller.step(&measurement, &[leader], &[], dt)?;
        if n % 5_000 == 0 {
            println!(
                "t = {t:5.1} s   ‖η − φ‖ = {:.4}   τ = {:7.1?}",
                (plant.eta_earth - leader.phi).norm(),
                out.tau_applied.as_slice()
            );
        }
        plant.step(
            &out.tau_applied,
            &Disturbance::paper(),
            t,
            dt,
            Integrator::Euler,
        )?;
    }
    Ok(())
}
