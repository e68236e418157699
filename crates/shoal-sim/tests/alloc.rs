//! No allocation in the step loop: after a warm-up step, stepping a fleet allocates nothing.
//! (Alone in its test binary: the counting allocator sees every thread of the process.)

use shoal_sim::fleet::Fleet;
use shoal_sim::gen::{random_fleet, FleetSpec};
use shoal_sim::Scenario;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn stepping_allocates_nothing() {
    let fleets = [
        Scenario::paper(),
        random_fleet(&FleetSpec {
            followers: 200,
            leaders: 6,
            seed: 3,
            horizon: 10.0,
            mean_in_degree: 2.5,
        }),
    ];
    for s in fleets {
        let v = s.validate().unwrap();
        let mut fleet = Fleet::new(&v);
        // warm-up: buffers reach their capacity, and a small fleet's leader thread (which
        // computes chunks of 512 steps ahead) has started and filled its queue
        for _ in 0..2000 {
            fleet.step().unwrap();
        }
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        for _ in 0..2000 {
            fleet.step().unwrap();
        }
        let after = ALLOCATIONS.load(Ordering::Relaxed);
        assert_eq!(
            after - before,
            0,
            "{}: {} allocations in 2000 steps",
            s.name,
            after - before
        );
    }
}
