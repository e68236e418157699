//! No allocation in the step loop: after a warm-up, stepping a fleet below the parallel threshold
//! allocates nothing, a larger one only rayon's queue blocks (one per 63 steps, whatever its
//! size), and the run loop's analysis (metrics, hull distances, CSV rows) nothing, inline or on
//! the recorder thread.
//! (One test alone in its binary: the counting allocator sees every thread of the process, and
//! with a second test the harness's main thread would be printing the first one's result while
//! the second is counting.)

// a counting global allocator must implement the unsafe `GlobalAlloc`
#![allow(unsafe_code)]

use shoal_sim::fleet::Fleet;
use shoal_sim::gen::{random_fleet, FleetSpec};
use shoal_sim::recorder::CsvSink;
use shoal_sim::run::Analysis;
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
fn stepping_and_the_analysis_allocate_nothing() {
    stepping_allocates_nothing();
    the_analysis_allocates_nothing_inline_or_on_the_recorder_thread();
}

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
        // above the parallel threshold the followers are stepped by rayon's pool: the same
        // allocations (one per 63 steps) at twice and eight times the threshold
        random_fleet(&FleetSpec {
            followers: 2 * Fleet::PARALLEL_THRESHOLD,
            leaders: 6,
            seed: 5,
            horizon: 10.0,
            mean_in_degree: 2.5,
        }),
        random_fleet(&FleetSpec {
            followers: 8 * Fleet::PARALLEL_THRESHOLD,
            leaders: 6,
            seed: 7,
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
        let made = after - before;
        if v.topology.followers() < Fleet::PARALLEL_THRESHOLD {
            assert_eq!(made, 0, "{}: {made} allocations in 2000 steps", s.name);
        } else {
            // A step on rayon's pool is entered from outside it: one job pushed on the pool's
            // injector queue, which allocates one block per 63 pushes (freed as the queue moves
            // on). That is the whole allocation of a parallel step, whatever the fleet's size.
            assert!(
                (1..=2000 / 63 + 2).contains(&made),
                "{}: {made} allocations in 2000 steps, where rayon's injector makes one per 63",
                s.name
            );
            // Stepped from one of the pool's own threads, as `shoal_sim::run` steps such a
            // fleet, a step's fork-join is work stealing between the pool's deques: nothing is
            // injected, and nothing allocated.
            let made = rayon::scope(|_| {
                for _ in 0..2000 {
                    fleet.step().unwrap();
                }
                let before = ALLOCATIONS.load(Ordering::Relaxed);
                for _ in 0..2000 {
                    fleet.step().unwrap();
                }
                ALLOCATIONS.load(Ordering::Relaxed) - before
            });
            assert_eq!(
                made, 0,
                "{}: {made} allocations in 2000 steps on the pool",
                s.name
            );
        }
    }
}

/// Allocations made by `steps` steps of a run (the fleet's and their analysis',
/// [`Analysis::step_fleet`]), after as many warm-up steps.
fn analysed_steps_allocations(fleet: &mut Fleet, analysis: &mut Analysis, steps: u64) -> usize {
    let mut n = 0;
    let mut ages = Vec::new();
    let mut step = |fleet: &mut Fleet, analysis: &mut Analysis| {
        analysis.step_fleet(n, fleet, &mut ages).unwrap();
        n += 1;
    };
    for _ in 0..steps {
        step(fleet, analysis);
    }
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    for _ in 0..steps {
        step(fleet, analysis);
    }
    ALLOCATIONS.load(Ordering::Relaxed) - before
}

fn the_analysis_allocates_nothing_inline_or_on_the_recorder_thread() {
    let v = Scenario::paper().validate().unwrap();
    assert!(
        v.simulation.record_stride > 1 && v.simulation.record_stride < 200,
        "rows are recorded"
    );
    // inline
    let mut sink = CsvSink::new(std::io::sink());
    let mut fleet = Fleet::new(&v);
    let mut analysis = Analysis::new(&v, &mut sink).unwrap();
    let inline = analysed_steps_allocations(&mut fleet, &mut analysis, 2000);
    analysis.finish().unwrap();
    assert_eq!(
        inline, 0,
        "inline analysis: {inline} allocations in 2000 steps"
    );
    // on the worker (a recorded step every record_stride steps, so 2000 steps fill every slot
    // of its queue during the warm-up)
    let mut sink = CsvSink::new(std::io::sink());
    let mut fleet = Fleet::new(&v);
    let worker = std::thread::scope(|scope| {
        let mut analysis = Analysis::with_worker(&v, &mut sink, scope).unwrap();
        let allocations = analysed_steps_allocations(&mut fleet, &mut analysis, 2000);
        analysis.finish().unwrap();
        allocations
    });
    assert_eq!(
        worker, 0,
        "analysis on the recorder thread: {worker} allocations in 2000 steps"
    );
}
