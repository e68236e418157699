//! Recorded steps handed to a worker thread (`Analysis::with_worker`, what `run` does when a
//! core is idle) give the same rows and metrics as recording on the stepping thread, and a sink
//! that fails on the worker stops the run with its error.

use shoal_sim::fleet::Fleet;
use shoal_sim::metrics::RunMetrics;
use shoal_sim::recorder::{CsvSink, Recorded, Sink};
use shoal_sim::run::Analysis;
use shoal_sim::{Model, Scenario};
use std::io;

fn paper(horizon: f64, record_every: f64) -> Model {
    let mut s = Scenario::paper();
    s.simulation.horizon = horizon;
    s.simulation.record_every = record_every;
    s.validate().unwrap()
}

/// Steps `v` to its horizon through an analysis on a worker or inline.
fn analyse(v: &Model, sink: &mut (dyn Sink + Send), worker: bool) -> io::Result<RunMetrics> {
    let mut fleet = Fleet::new(v);
    fleet.set_parallel(false);
    std::thread::scope(|scope| {
        let mut analysis = if worker {
            Analysis::with_worker(v, sink, scope)?
        } else {
            Analysis::new(v, sink)?
        };
        for n in 0..=v.simulation.steps {
            let t = fleet.time();
            fleet.step().unwrap();
            analysis.step(n, t, fleet.samples(), fleet.leader_states(), &[])?;
        }
        analysis.finish()
    })
}

#[test]
fn rows_recorded_on_a_worker_equal_rows_recorded_inline_byte_for_byte() {
    // every step recorded for the first seconds (the queue is full most of the time), then at
    // the paper's 10 Hz
    for record_every in [0.001, 0.1] {
        let v = paper(if record_every < 0.01 { 3.0 } else { 30.0 }, record_every);
        let mut inline = CsvSink::new(Vec::new());
        let m_inline = analyse(&v, &mut inline, false).unwrap();
        let mut worker = CsvSink::new(Vec::new());
        let m_worker = analyse(&v, &mut worker, true).unwrap();
        let (a, b) = (inline.into_inner(), worker.into_inner());
        let rows = a.iter().filter(|&&c| c == b'\n').count();
        assert_eq!(
            rows as u64,
            v.simulation.steps / v.simulation.record_stride + 2,
            "header + rows"
        );
        assert!(a == b, "CSVs differ (record_every = {record_every})");
        assert_eq!(json(&m_inline), json(&m_worker));
        assert!(m_worker
            .followers
            .iter()
            .all(|f| f.final_hull_distance.is_finite()));
    }
}

/// Metrics as summary.json writes them: equal text is equal metrics, NaN (a window without
/// samples, `null`) included, which `==` on floats would call different.
fn json(m: &RunMetrics) -> String {
    serde_json::to_string(m).unwrap()
}

/// Fails with "disk full" at its `fail_at`-th row.
struct FullDisk {
    rows: usize,
    fail_at: usize,
    finished: bool,
}

impl Sink for FullDisk {
    fn begin(&mut self, _: &[String], _: &[String]) -> io::Result<()> {
        Ok(())
    }
    fn record(&mut self, _: &Recorded) -> io::Result<()> {
        self.rows += 1;
        if self.rows >= self.fail_at {
            return Err(io::Error::other("disk full"));
        }
        Ok(())
    }
    fn finish(&mut self) -> io::Result<()> {
        self.finished = true;
        Ok(())
    }
}

#[test]
fn a_sink_failing_on_the_worker_stops_the_run_with_its_error() {
    let v = paper(60.0, 0.1);
    for worker in [false, true] {
        let mut sink = FullDisk {
            rows: 0,
            fail_at: 50,
            finished: false,
        };
        let err = analyse(&v, &mut sink, worker).unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::Other, "{err}");
        assert_eq!(err.to_string(), "disk full");
        assert_eq!(sink.rows, 50, "no row after the failing one");
        assert!(!sink.finished);
    }
    // and through `run`, whichever way it records on this machine
    let mut sink = FullDisk {
        rows: 0,
        fail_at: 50,
        finished: false,
    };
    let err = shoal_sim::run(&v, &mut sink, &mut |_, _| {}).unwrap_err();
    assert!(matches!(err, shoal_sim::run::RunError::Io(_)), "{err}");
    assert!(err.to_string().contains("disk full"), "{err}");
}

/// Steps `v` through an analysis on a worker or inline until the fleet fails; the number of
/// steps handed to the analysis and the failure.
fn analyse_until_failure(v: &Model, sink: &mut (dyn Sink + Send), worker: bool) -> (u64, String) {
    let mut fleet = Fleet::new(v);
    std::thread::scope(|scope| {
        let mut analysis = if worker {
            Analysis::with_worker(v, sink, scope).unwrap()
        } else {
            Analysis::new(v, sink).unwrap()
        };
        let mut n = 0;
        loop {
            let t = fleet.time();
            if let Err(e) = fleet.step() {
                drop(analysis); // the scope joins the worker
                return (n, e.to_string());
            }
            analysis
                .step(n, t, fleet.samples(), fleet.leader_states(), &[])
                .unwrap();
            n += 1;
        }
    })
}

#[test]
fn a_run_that_fails_keeps_every_step_before_the_failure_on_a_worker_as_inline() {
    // A 0.5 s Euler step on this plant (m/d ≈ 1.7 s, gains H1 = 5) is unstable: the loop blows
    // up after a few dozen steps; the rows of the steps before the failure must all reach the sink,
    // also those still queued for a worker when the run stops.
    let mut s = Scenario::paper();
    s.simulation.dt = 0.5;
    s.simulation.record_every = 0.5;
    let v = s.validate().unwrap();
    let rows = |csv: &[u8]| csv.iter().filter(|&&c| c == b'\n').count() as u64 - 1;
    let mut inline = CsvSink::new(Vec::new());
    let (failed_at, _) = analyse_until_failure(&v, &mut inline, false);
    assert!(
        failed_at >= 2 && failed_at < v.simulation.steps,
        "failed at step {failed_at}"
    );
    let inline = inline.into_inner();
    assert_eq!(
        rows(&inline),
        failed_at,
        "a row per step before the failure"
    );
    for worker in [true, false] {
        // through a worker, and through `run` (a worker when the machine has a second core)
        let mut sink = CsvSink::new(Vec::new());
        let err = if worker {
            analyse_until_failure(&v, &mut sink, true).1
        } else {
            shoal_sim::run(&v, &mut sink, &mut |_, _| {})
                .unwrap_err()
                .to_string()
        };
        assert!(err.contains(" failed at t = "), "{err}");
        let csv = sink.into_inner();
        assert!(csv == inline, "worker = {worker}: {} rows", rows(&csv));
    }
}

#[test]
fn run_skips_unrecorded_diagnostics_and_writes_the_same_rows_and_metrics() {
    // `run` computes the true Q and ‖γ‖ only on recorded steps and for the observer claim's
    // follower (after its time); stepping every step with all diagnostics must give the same
    // bytes and the same metrics, the observer's maximum error included (paper: F3 after 20 s)
    let v = paper(30.0, 0.1);
    let mut full = CsvSink::new(Vec::new());
    let m_full = analyse(&v, &mut full, false).unwrap();
    let mut skipping = CsvSink::new(Vec::new());
    let m_skipping = shoal_sim::run(&v, &mut skipping, &mut |_, _| {}).unwrap();
    assert!(full.into_inner() == skipping.into_inner(), "CSVs differ");
    assert_eq!(json(&m_full), json(&m_skipping));
    assert!(m_full
        .observer_max_error
        .is_some_and(|e| e > 0.0 && e.is_finite()));
}

#[test]
fn diagnostics_change_no_state_and_are_nan_where_skipped() {
    use shoal_sim::fleet::Diagnostics;
    let v = paper(2.0, 0.1);
    let (mut all, mut one) = (Fleet::new(&v), Fleet::new(&v));
    all.set_parallel(false);
    one.set_parallel(false);
    for n in 0..2000 {
        all.step().unwrap();
        let choice = if n % 3 == 0 {
            Diagnostics::None
        } else {
            Diagnostics::One(2)
        };
        one.step_with(choice).unwrap();
        for (k, (a, b)) in all.samples().iter().zip(one.samples()).enumerate() {
            let (a, b) = (&a.vehicle, &b.vehicle);
            assert_eq!(
                (a.eta_earth, a.nu_body, a.xhat1),
                (b.eta_earth, b.nu_body, b.xhat1)
            );
            assert_eq!((a.tau_applied, a.qhat), (b.tau_applied, b.qhat));
            // the followers asked for, written out (not `choice.includes(k)`, the code tested)
            if choice == Diagnostics::One(2) && k == 2 {
                assert_eq!(
                    (a.q_true, a.gamma_norm),
                    (b.q_true, b.gamma_norm),
                    "step {n}"
                );
            } else {
                assert!(b.q_true.iter().all(|x| x.is_nan()) && b.gamma_norm.is_nan());
            }
        }
    }
}

/// A fleet names its followers and leaders as the scenario does, in its order (the names a
/// caller stepping a fleet by hand labels its columns with).
#[test]
fn a_fleet_names_its_vehicles_in_the_scenarios_order() {
    let mut s = Scenario::paper();
    s.followers.swap(0, 4);
    let v = s.validate().unwrap();
    let fleet = Fleet::new(&v);
    let followers: Vec<&str> = fleet.follower_names().collect();
    assert_eq!(followers, ["F5", "F2", "F3", "F4", "F1"]);
    assert_eq!(fleet.leader_names(), ["L6", "L7", "L8", "L9"]);
}

/// A large fleet's step loop runs on rayon's pool, and there the metrics' update, the hull
/// distances and the CSV row are spread over the pool's threads; off the pool each is one
/// loop. Fed the same steps of 1 100 generated followers (some of them missing for a while,
/// at either side of a task's boundary), both give the same rows byte for byte and the same
/// metrics.
#[test]
fn a_large_fleets_rows_and_metrics_are_the_same_spread_over_the_pool_as_in_one_loop() {
    use shoal_sim::gen::{random_fleet, FleetSpec};
    let mut s = random_fleet(&FleetSpec {
        followers: 1_100,
        leaders: 5,
        seed: 7,
        horizon: 0.012,
        mean_in_degree: 2.5,
    });
    s.simulation.record_every = 0.003;
    let v = s.validate().unwrap();
    let mut fleet = Fleet::new(&v);
    fleet.set_parallel(false);
    let steps: Vec<_> = (0..=v.simulation.steps)
        .map(|_| {
            let t = fleet.time();
            fleet.step().unwrap();
            (t, fleet.samples().to_vec(), fleet.leader_states().to_vec())
        })
        .collect();
    let missing = [0, 255, 256, 1_023, 1_024, 1_099];
    let analyse = || {
        let mut sink = CsvSink::new(Vec::new());
        let mut analysis = Analysis::new(&v, &mut sink).unwrap();
        for (n, (t, samples, leaders)) in steps.iter().enumerate() {
            for &k in &missing {
                analysis.set_absent(k, (4..9).contains(&n) && k % 2 == n % 2);
            }
            analysis.step(n as u64, *t, samples, leaders, &[]).unwrap();
        }
        let metrics = analysis.finish().unwrap();
        (sink.into_inner(), metrics)
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let (csv_pool, metrics_pool) = pool.install(analyse);
    let (csv_loop, metrics_loop) = std::thread::scope(|s| s.spawn(analyse).join().unwrap());
    let rows = csv_loop.iter().filter(|&&c| c == b'\n').count();
    assert_eq!(rows, 1 + 5, "header + rows at 0, 3, 6, 9, 12 ms");
    assert!(csv_pool == csv_loop, "the rows differ");
    assert_eq!(json(&metrics_pool), json(&metrics_loop));
    // and each follower's own missing steps are its own: every other step of 4 … 8
    for (k, f) in metrics_pool.followers.iter().enumerate() {
        let expected: Vec<[f64; 2]> = if missing.contains(&k) {
            (4..9)
                .filter(|n| n % 2 == k % 2)
                .map(|n| [steps[n].0; 2])
                .collect()
        } else {
            Vec::new()
        };
        assert_eq!(f.missing, expected, "follower {k}");
    }
}
