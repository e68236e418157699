//! The parallel fleet step equals the serial one bit for bit.

use shoal_sim::fleet::Fleet;
use shoal_sim::gen::{random_fleet, FleetSpec};

#[test]
fn parallel_fleet_step_is_bit_identical_to_serial() {
    let s = random_fleet(&FleetSpec {
        followers: 3 * Fleet::PARALLEL_THRESHOLD,
        leaders: 5,
        seed: 11,
        horizon: 10.0,
        mean_in_degree: 2.5,
    });
    let v = s.validate().unwrap();
    let mut serial = Fleet::new(&v);
    serial.set_parallel(false);
    let mut parallel = Fleet::new(&v);
    parallel.set_parallel(true);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(4)
        .build()
        .unwrap();
    for n in 0..1500 {
        serial.step().unwrap();
        pool.install(|| parallel.step().unwrap());
        if n % 100 == 0 || n == 1499 {
            for (a, b) in serial.samples().iter().zip(parallel.samples()) {
                for (x, y) in a
                    .eta_earth
                    .iter()
                    .chain(a.nu_body.iter())
                    .chain(a.tau_applied.iter())
                    .chain(a.qhat.iter())
                    .chain(a.ee.iter())
                    .zip(
                        b.eta_earth
                            .iter()
                            .chain(b.nu_body.iter())
                            .chain(b.tau_applied.iter())
                            .chain(b.qhat.iter())
                            .chain(b.ee.iter()),
                    )
                {
                    assert_eq!(x.to_bits(), y.to_bits(), "step {n}");
                }
            }
        }
    }
}
