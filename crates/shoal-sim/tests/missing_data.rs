//! A follower whose data goes missing mid-run (a networked vehicle whose process died, until it
//! is heard from again): its cells in `timeseries.csv` are empty for those steps, every metric
//! leaves them out, the others' records are untouched, and its claims fail, naming the times.

use shoal_sim::fleet::Fleet;
use shoal_sim::metrics::{claims_table, ClaimStatus, RunMetrics};
use shoal_sim::recorder::{CsvSink, Sink};
use shoal_sim::run::Analysis;
use shoal_sim::{Model, Scenario};

fn paper(horizon: f64) -> Model {
    let mut s = Scenario::paper();
    s.simulation.horizon = horizon;
    s.validate().unwrap()
}

/// Steps `v` to its horizon; follower `k` is marked missing at the steps in `gap` (by step
/// number), through an analysis on a worker or inline.
fn analyse(
    v: &Model,
    k: usize,
    gap: std::ops::Range<u64>,
    worker: bool,
) -> (RunMetrics, String, f64) {
    analyse_gaps(v, k, &[gap], worker)
}

/// [`analyse`] with several gaps.
fn analyse_gaps(
    v: &Model,
    k: usize,
    gaps: &[std::ops::Range<u64>],
    worker: bool,
) -> (RunMetrics, String, f64) {
    let mut gap_iae = 0.0;
    let mut sink = CsvSink::new(Vec::new());
    let mut fleet = Fleet::new(v);
    fleet.set_parallel(false);
    let metrics = std::thread::scope(|scope| {
        let sink: &mut (dyn Sink + Send) = &mut sink;
        let mut analysis = if worker {
            Analysis::with_worker(v, sink, scope).unwrap()
        } else {
            Analysis::new(v, sink).unwrap()
        };
        for n in 0..=v.simulation.steps {
            let t = fleet.time();
            fleet.step().unwrap();
            let missing = gaps.iter().any(|g| g.contains(&n));
            analysis.set_absent(k, missing);
            if missing {
                gap_iae += fleet.samples()[k].ec.norm() * v.simulation.dt;
            }
            analysis
                .step(n, t, fleet.samples(), fleet.leader_states(), &[])
                .unwrap();
        }
        analysis.finish().unwrap()
    });
    (
        metrics,
        String::from_utf8(sink.into_inner()).unwrap(),
        gap_iae,
    )
}

/// The cells of follower `name` in a CSV row, by the header.
fn cells<'a>(header: &str, row: &'a str, name: &str) -> Vec<&'a str> {
    let prefix = format!("{name}.");
    header
        .split(',')
        .zip(row.split(','))
        .filter(|(h, _)| h.starts_with(&prefix))
        .map(|(_, c)| c)
        .collect()
}

#[test]
fn a_follower_missing_mid_run_has_empty_cells_and_leaves_the_others_untouched() {
    let v = paper(4.0);
    let k = 2; // F3
    let name = v.follower_names()[k].clone();
    let (full, full_csv, _) = analyse(&v, k, 0..0, false);
    for worker in [false, true] {
        // missing from t = 1 s to 2.5 s, both included
        let (m, csv, gap_iae) = analyse(&v, k, 1000..2501, worker);
        let lines: Vec<&str> = csv.lines().collect();
        let full_lines: Vec<&str> = full_csv.lines().collect();
        assert_eq!(lines.len(), full_lines.len(), "one row per recorded step");
        let header = lines[0];
        assert_eq!(header, full_lines[0]);
        let mut empty_rows = 0;
        for (row, full_row) in lines[1..].iter().zip(&full_lines[1..]) {
            let t: f64 = row.split(',').next().unwrap().parse().unwrap();
            let mine = cells(header, row, &name);
            assert!(!mine.is_empty());
            if (1.0 - 1e-9..=2.5 + 1e-9).contains(&t) {
                assert!(mine.iter().all(|c| c.is_empty()), "t = {t}: {mine:?}");
                empty_rows += 1;
            } else {
                assert_eq!(mine, cells(header, full_row, &name), "t = {t}");
            }
            assert_eq!(row.split(',').count(), header.split(',').count(), "t = {t}");
            for other in v.follower_names().iter().filter(|f| **f != name) {
                assert_eq!(
                    cells(header, row, other),
                    cells(header, full_row, other),
                    "{other} at t = {t}"
                );
            }
        }
        assert_eq!(empty_rows, 16, "rows at 1.0, 1.1, …, 2.5 s");
        let fm = &m.followers[k];
        assert_eq!(fm.missing.len(), 1, "{:?}", fm.missing);
        assert!((fm.missing[0][0] - 1.0).abs() < 1e-9, "{:?}", fm.missing);
        assert!((fm.missing[0][1] - 2.5).abs() < 1e-9, "{:?}", fm.missing);
        // the missing steps, and only they, are left out of F3's integrals
        let left_out = full.followers[k].iae_ec - fm.iae_ec;
        assert!(
            (left_out - gap_iae).abs() < 1e-9 * full.followers[k].iae_ec,
            "{left_out} left out of ∫‖E_c‖, the gap holds {gap_iae}"
        );
        assert!(fm.effort < full.followers[k].effort);
        // the others' metrics are those of the complete record
        for j in (0..v.topology.followers()).filter(|&j| j != k) {
            // (Debug: NaN, for a window the short run never reaches, equals itself there)
            assert_eq!(
                format!("{:?}", m.followers[j]),
                format!("{:?}", full.followers[j])
            );
        }
        assert!(full.followers.iter().all(|f| f.missing.is_empty()));
        // the claims: F3's data row fails, naming the gap
        let rows = claims_table(&v, &m);
        let data = rows
            .iter()
            .find(|r| r.quantity == format!("data of {name} at every step"))
            .expect("a row for the missing data");
        assert_eq!(data.status, ClaimStatus::Fail);
        assert!(data.measured.contains("1–2.5 s"), "{}", data.measured);
        assert!(!claims_table(&v, &full)
            .iter()
            .any(|r| r.quantity.starts_with("data of")));
    }
}

#[test]
fn a_follower_lost_to_the_end_fails_its_claims_and_never_settles() {
    let v = paper(45.0);
    let k = 3; // F4
    let name = v.follower_names()[k].clone();
    let (full, _, _) = analyse(&v, k, 0..0, false);
    let (m, csv, _) = analyse(&v, k, 30_000..u64::MAX, false);
    let fm = &m.followers[k];
    assert_eq!(fm.missing, vec![[30.0, 45.0]]);
    assert_eq!(fm.settle_time, None, "unknown at the end: not settled");
    assert!(fm.final_ec.is_nan() && fm.final_hull_distance.is_nan());
    assert!(full.followers[k].settle_time.is_some());
    let last = csv.lines().last().unwrap();
    let header = csv.lines().next().unwrap();
    assert!(cells(header, last, &name).iter().all(|c| c.is_empty()));
    let rows = claims_table(&v, &m);
    // the paper's containment claims start at 40 s: F4's fails for its gap, the others' pass
    let containment = |f: &str| {
        rows.iter()
            .find(|r| r.quantity.starts_with(&format!("max ‖E_c‖ {f},")))
            .unwrap()
            .clone()
    };
    let c = containment(&name);
    assert_eq!(c.status, ClaimStatus::Fail, "{c:?}");
    assert!(c.measured.contains("no data 30–45 s"), "{}", c.measured);
    let hull = rows
        .iter()
        .find(|r| r.quantity.starts_with("max distance to the leaders' hull"))
        .unwrap();
    assert_eq!(hull.status, ClaimStatus::Fail, "{hull:?}");
    assert!(hull.measured.contains(&name), "{}", hull.measured);
    // a gap before the claims' window fails the data row, not the claims of the window
    let (early, _, _) = analyse(&v, k, 1_000..2_501, false);
    let rows_early = claims_table(&v, &early);
    let row = |q: &str| {
        rows_early
            .iter()
            .find(|r| r.quantity.starts_with(q))
            .unwrap()
    };
    assert_eq!(row(&format!("data of {name}")).status, ClaimStatus::Fail);
    assert_eq!(
        row(&format!("max ‖E_c‖ {name},")).status,
        ClaimStatus::Pass,
        "{:?}",
        row(&format!("max ‖E_c‖ {name},"))
    );
    assert_eq!(
        row("max distance to the leaders' hull").status,
        ClaimStatus::Pass
    );
    for other in v.follower_names().iter().filter(|f| **f != name) {
        assert_eq!(
            containment(other).status,
            ClaimStatus::Pass,
            "{other}: {:?}",
            containment(other)
        );
    }
}

#[test]
fn two_gaps_are_two_and_a_gap_from_the_first_step_counts() {
    let v = paper(3.0);
    // missing at 0.5–1 s and 2–2.5 s: two gaps, not one from 0.5 to 2.5 s
    let (m, _, _) = analyse_gaps(&v, 1, &[500..1001, 2000..2501], false);
    assert_eq!(m.followers[1].missing, vec![[0.5, 1.0], [2.0, 2.5]]);
    // missing from t = 0 (a vehicle never heard from until 0.25 s)
    let (m, csv, _) = analyse(&v, 4, 0..251, false);
    assert_eq!(m.followers[4].missing, vec![[0.0, 0.25]]);
    assert!(
        m.followers[4].ec0.is_nan(),
        "no ‖E_c(0)‖ without data at t = 0"
    );
    let header = csv.lines().next().unwrap();
    let first = csv.lines().nth(1).unwrap();
    assert!(cells(header, first, "F5").iter().all(|c| c.is_empty()));
}

/// A follower's data missing in a run stepped as `shoal run` steps it
/// ([`Analysis::step_fleet`], the paper's first four followers in a lane set that folds their
/// metrics in): from the first missing step on, every follower is folded in per follower, from
/// the metrics its lane had reached; a gap from the first step keeps the lanes out. Either way
/// the metrics and the CSV are those of the same run with every follower stepped and folded in
/// alone.
#[test]
fn missing_data_in_a_run_folded_in_lanes_gives_the_per_follower_metrics() {
    let v = paper(4.0);
    let run = |lanes: bool, gap: &std::ops::Range<u64>| -> (String, String, usize) {
        let mut sink = CsvSink::new(Vec::new());
        let mut fleet = Fleet::new(&v);
        fleet.set_lanes(lanes);
        let mut analysis = Analysis::new(&v, &mut sink).unwrap();
        let mut ages = Vec::new();
        for n in 0..=v.simulation.steps {
            analysis.set_absent(1, gap.contains(&n));
            analysis.step_fleet(n, &mut fleet, &mut ages).unwrap();
        }
        let metrics = serde_json::to_string(&analysis.finish().unwrap()).unwrap();
        let csv = String::from_utf8(sink.into_inner()).unwrap();
        (metrics, csv, fleet.followers_in_lanes())
    };
    for gap in [1500..2500, 0..100] {
        let (metrics_lanes, csv_lanes, in_lanes) = run(true, &gap);
        let (metrics_alone, csv_alone, _) = run(false, &gap);
        assert_eq!(in_lanes, 4);
        assert_eq!(metrics_lanes, metrics_alone, "gap {gap:?}");
        assert!(csv_lanes == csv_alone, "gap {gap:?}: the CSV differs");
        assert!(metrics_lanes.contains("\"missing\":[["), "the gap is named");
    }
}
