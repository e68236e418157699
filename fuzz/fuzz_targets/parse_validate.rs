//! Parse-and-validate must never panic, whatever the bytes: every bad input is an error.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Ok(v) = shoal_sim::Scenario::validated_from_toml(text) {
            // what validation promises the run loop
            assert!(v.simulation.steps >= 1 && v.simulation.record_stride >= 1);
            assert_eq!(v.followers.len(), v.topology.followers());
            assert_eq!(v.leaders.len(), v.topology.leaders());
            let w = v.topology.containment_weights().expect("validated W");
            for k in 0..w.nrows() {
                assert!((w.row(k).sum() - 1.0).abs() < 1e-6);
            }
            let _ = shoal_sim::check::conditions(&v, &shoal_sim::check::MuBound {
                mu: 0.0,
                leader: String::new(),
                t: 0.0,
                sample_interval: 1.0,
            });
        }
    }
});
