//! `shoal robustness`: how bad may the network be before the fleet leaves the hull? One run per
//! cell of a grid over the TDMA cycle, the loss probability, the latency and the receivers'
//! compensation, in parallel; every other setting is the scenario's (its `[communication]`
//! section, if any, keeps what the grid does not set: packet duration, jitter, age limit, seed).

use crate::comm::Compensation;
use crate::model::Model;
use crate::outcome::{csv_text, RunOutcome};
use crate::scenario::{CommunicationSpec, DelaySpec, LossSpec, Scenario, ScenarioError, SendSpec};
use rayon::prelude::*;
use serde::Serialize;
use shoal_core::topology::Node;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The axes of the grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// TDMA cycles (s); 0 means every vehicle sends every step.
    pub cycles: Vec<f64>,
    /// Bernoulli loss probabilities.
    pub losses: Vec<f64>,
    /// Fixed latencies (s), beside the travel time at the speed of sound.
    pub latencies: Vec<f64>,
    /// Hold or predict.
    pub compensations: Vec<Compensation>,
}

/// One cell of the grid and what came of it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GridRow {
    /// Hold or predict.
    pub compensation: Compensation,
    /// Latency (s).
    pub latency: f64,
    /// TDMA cycle (s), 0 for continuous.
    pub cycle: f64,
    /// Loss probability.
    pub loss: f64,
    /// max over followers of the distance to the leaders' hull over the recorded steps after
    /// the containment time (m).
    pub max_hull_after: f64,
    /// max over followers of the distance to the hull at the end (m).
    pub final_hull: f64,
    /// max over followers of max ‖E_c‖ after the containment time.
    pub max_ec_after: f64,
    /// Time from which every ‖E_c‖ stays below the settle tolerance (s).
    pub settle_time: Option<f64>,
    /// What came of the cell.
    pub verdict: Verdict,
    /// Which vehicle failed, when and why.
    pub failure: Option<String>,
}

/// What came of one cell of the grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// No failure, and every follower within the hull bound (default 1 cm) of the leaders'
    /// hull at every recorded step from the containment time on.
    Inside,
    /// Some follower farther than the bound at some recorded step after the containment time.
    Outside,
    /// The run failed (a follower pitched over, …).
    Failed,
    /// No recorded step after the containment time (the horizon ends before it): the cell
    /// says nothing, neither inside nor outside.
    NotEvaluated,
}

impl Verdict {
    /// The verdict of a run that did not fail, from its worst hull distance after the
    /// containment time (NaN: no step to judge) and the bound.
    pub fn of(failed: bool, max_hull_after: f64, bound: f64) -> Verdict {
        if failed {
            Verdict::Failed
        } else if max_hull_after.is_nan() {
            Verdict::NotEvaluated
        } else if max_hull_after <= bound {
            Verdict::Inside
        } else {
            Verdict::Outside
        }
    }
}

/// The columns of robustness.csv.
pub const CSV_COLUMNS: [&str; 10] = [
    "compensation",
    "latency",
    "cycle",
    "loss",
    "max_hull_after",
    "final_hull",
    "max_ec_after",
    "settle_time",
    "verdict",
    "failure",
];

/// How many vehicles someone hears: the slots of a TDMA cycle shared by followers and leaders.
pub fn heard_senders(v: &Model) -> usize {
    let t = &v.topology;
    let mut heard = vec![false; t.followers() + t.leaders()];
    for k in 0..t.followers() {
        for e in t.in_edges(k) {
            heard[match e.from {
                Node::Follower(i) => i,
                Node::Leader(j) => t.followers() + j,
            }] = true;
        }
    }
    heard.iter().filter(|&&h| h).count()
}

/// The scenario of one cell: the grid's settings written into its `[communication]`.
pub fn cell_scenario(
    s: &Scenario,
    slots: usize,
    compensation: Compensation,
    latency: f64,
    cycle: f64,
    loss: f64,
) -> Scenario {
    let mut s = s.clone();
    let mut c = s.communication.take().unwrap_or_else(|| CommunicationSpec {
        seed: 1,
        ..Default::default()
    });
    c.compensation = compensation;
    c.send = if cycle == 0.0 {
        SendSpec::Continuous
    } else {
        SendSpec::Tdma {
            slot: cycle / slots.max(1) as f64,
            order: None,
        }
    };
    c.delay = DelaySpec {
        latency: Some(latency),
        ..c.delay
    };
    c.loss = if loss == 0.0 {
        LossSpec::None
    } else {
        LossSpec::Bernoulli { p: loss }
    };
    // the leaders share the channel and the grid's loss
    c.leaders = None;
    c.links.clear();
    s.communication = Some(c);
    s
}

/// Runs every cell (in parallel; the rows come in grid order whatever the thread count);
/// `progress(done, total)` from worker threads. Every cell is validated before any runs.
pub fn run_grid(
    s: &Scenario,
    grid: &Grid,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<GridRow>, ScenarioError> {
    let slots = heard_senders(&s.validate()?);
    let mut cells = Vec::new();
    for &compensation in &grid.compensations {
        for &latency in &grid.latencies {
            for &cycle in &grid.cycles {
                for &loss in &grid.losses {
                    let cs = cell_scenario(s, slots, compensation, latency, cycle, loss);
                    cells.push(((compensation, latency, cycle, loss), cs.validate()?));
                }
            }
        }
    }
    let done = AtomicUsize::new(0);
    let total = cells.len();
    Ok(cells
        .into_par_iter()
        .map(|((compensation, latency, cycle, loss), v)| {
            let result = crate::run(&v, &mut crate::recorder::NullSink, &mut |_, _| {});
            let outcome = RunOutcome::of(&result);
            let (max_hull_after, final_hull) = match &result {
                Ok(m) => (
                    m.fleet_max(|f| f.max_hull_distance_after),
                    m.fleet_max(|f| f.final_hull_distance),
                ),
                Err(_) => (f64::NAN, f64::NAN),
            };
            let bound = v.claims.hull_bound.unwrap_or(0.01);
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
            GridRow {
                compensation,
                latency,
                cycle,
                loss,
                max_hull_after,
                final_hull,
                max_ec_after: outcome.max_ec_after,
                settle_time: outcome.settle_time,
                verdict: Verdict::of(outcome.failed(), max_hull_after, bound),
                failure: outcome.failure.map(|f| f.message),
            }
        })
        .collect())
}

/// robustness.csv: one row per cell.
pub fn rows_to_csv(rows: &[GridRow]) -> Result<String, csv::Error> {
    csv_text(rows, &CSV_COLUMNS)
}

/// Per compensation and latency: the longest cycle at which the fleet stays inside the hull
/// with no loss, and the highest loss at which it does at the shortest cycle of the grid with
/// messages actually scheduled (the smallest non-zero one, else continuous).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Limits {
    /// Hold or predict.
    pub compensation: Compensation,
    /// Latency (s).
    pub latency: f64,
    /// The longest cycle of the grid (s) at the lowest loss with every follower inside from the
    /// containment time on, and at every shorter cycle too; `None` if not even the shortest.
    pub longest_cycle: Option<f64>,
    /// The cycle the loss limit is taken at (s).
    pub loss_at_cycle: f64,
    /// The highest loss of the grid with every follower inside, and every lower loss too.
    pub highest_loss: Option<f64>,
    /// Whether every cell the two limits are read from was evaluated; when not, the limits
    /// say nothing (a horizon ending before the containment time leaves every cell
    /// [`Verdict::NotEvaluated`]).
    pub evaluated: bool,
}

/// The limits of a grid's rows.
pub fn limits(rows: &[GridRow], grid: &Grid) -> Vec<Limits> {
    let cell = |c: Compensation, lat: f64, cy: f64, p: f64| {
        rows.iter()
            .find(|r| r.compensation == c && r.latency == lat && r.cycle == cy && r.loss == p)
    };
    let mut cycles = grid.cycles.clone();
    cycles.sort_by(f64::total_cmp);
    let mut losses = grid.losses.clone();
    losses.sort_by(f64::total_cmp);
    let loss_at_cycle = cycles
        .iter()
        .copied()
        .find(|&c| c > 0.0)
        .or(cycles.first().copied())
        .unwrap_or(0.0);
    let mut out = Vec::new();
    for &c in &grid.compensations {
        for &lat in &grid.latencies {
            let zero_loss = losses.first().copied().unwrap_or(0.0);
            let longest_cycle = cycles
                .iter()
                .take_while(|&&cy| {
                    cell(c, lat, cy, zero_loss).is_some_and(|r| r.verdict == Verdict::Inside)
                })
                .last()
                .copied();
            let highest_loss = losses
                .iter()
                .take_while(|&&p| {
                    cell(c, lat, loss_at_cycle, p).is_some_and(|r| r.verdict == Verdict::Inside)
                })
                .last()
                .copied();
            let judged =
                |r: Option<&GridRow>| r.is_some_and(|r| r.verdict != Verdict::NotEvaluated);
            let evaluated = cycles.iter().all(|&cy| judged(cell(c, lat, cy, zero_loss)))
                && losses
                    .iter()
                    .all(|&p| judged(cell(c, lat, loss_at_cycle, p)));
            out.push(Limits {
                compensation: c,
                latency: lat,
                longest_cycle,
                loss_at_cycle,
                highest_loss,
                evaluated,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(compensation: Compensation, cycle: f64, loss: f64, verdict: Verdict) -> GridRow {
        GridRow {
            compensation,
            latency: 0.0,
            cycle,
            loss,
            max_hull_after: match verdict {
                Verdict::Inside => 0.0,
                Verdict::Outside => 1.0,
                _ => f64::NAN,
            },
            final_hull: 0.0,
            max_ec_after: 0.0,
            settle_time: None,
            verdict,
            failure: None,
        }
    }

    fn grid(cycles: &[f64], losses: &[f64]) -> Grid {
        Grid {
            cycles: cycles.to_vec(),
            losses: losses.to_vec(),
            latencies: vec![0.0],
            compensations: vec![Compensation::Hold],
        }
    }

    #[test]
    fn a_verdict_over_no_step_is_not_evaluated_and_a_failure_is_never_inside() {
        assert_eq!(Verdict::of(false, f64::NAN, 0.01), Verdict::NotEvaluated);
        assert_eq!(Verdict::of(true, 0.0, 0.01), Verdict::Failed);
        assert_eq!(Verdict::of(false, 0.01, 0.01), Verdict::Inside);
        assert_eq!(Verdict::of(false, 0.010001, 0.01), Verdict::Outside);
    }

    #[test]
    fn limits_stop_at_the_first_cell_outside_even_if_a_later_one_is_inside() {
        use Verdict::*;
        let h = Compensation::Hold;
        // given out of order: the limits sort the axes
        let g = grid(&[1.4, 0.0, 0.7], &[0.3, 0.0, 0.1]);
        let rows = vec![
            row(h, 0.0, 0.0, Inside),
            row(h, 0.7, 0.0, Inside),
            row(h, 1.4, 0.0, Failed),
            row(h, 0.7, 0.1, Outside),
            row(h, 0.7, 0.3, Inside),
        ];
        let l = &limits(&rows, &g)[0];
        assert_eq!(l.longest_cycle, Some(0.7));
        assert_eq!(l.loss_at_cycle, 0.7, "the smallest non-zero cycle");
        assert_eq!(
            l.highest_loss,
            Some(0.0),
            "0.1 is outside, so 0.3 does not count"
        );
        assert!(l.evaluated);
        // the shortest cycle outside: no limit at all
        let rows = vec![row(h, 0.0, 0.0, Outside), row(h, 0.7, 0.0, Inside)];
        let l = &limits(&rows, &grid(&[0.0, 0.7], &[0.0]))[0];
        assert_eq!(l.longest_cycle, None);
    }

    #[test]
    fn limits_over_unevaluated_or_missing_cells_say_so() {
        let h = Compensation::Hold;
        let g = grid(&[0.0, 0.7], &[0.0]);
        let rows = vec![
            row(h, 0.0, 0.0, Verdict::Inside),
            row(h, 0.7, 0.0, Verdict::NotEvaluated),
        ];
        assert!(!limits(&rows, &g)[0].evaluated);
        assert!(!limits(&rows[..1], &g)[0].evaluated, "a missing cell");
    }

    #[test]
    fn a_cell_writes_the_grid_into_the_communication_and_keeps_the_rest() {
        let mut s = Scenario::paper();
        s.communication = Some(CommunicationSpec {
            seed: 9,
            delay: DelaySpec {
                jitter: Some(0.05),
                ..Default::default()
            },
            ..Default::default()
        });
        let c = cell_scenario(&s, 7, Compensation::Predict, 0.5, 1.4, 0.3)
            .communication
            .unwrap_or_default();
        assert_eq!(c.seed, 9);
        assert_eq!(c.compensation, Compensation::Predict);
        assert_eq!(c.delay.latency, Some(0.5));
        assert_eq!(c.delay.jitter, Some(0.05), "the scenario's jitter is kept");
        assert_eq!(c.loss, LossSpec::Bernoulli { p: 0.3 });
        match c.send {
            SendSpec::Tdma { slot, .. } => assert!((slot - 0.2).abs() < 1e-12),
            other => panic!("a 1.4 s cycle of 7 slots should be TDMA, not {other:?}"),
        }
        let c = cell_scenario(&s, 7, Compensation::Hold, 0.0, 0.0, 0.0)
            .communication
            .unwrap_or_default();
        assert_eq!(c.send, SendSpec::Continuous);
        assert_eq!(c.loss, LossSpec::None);
    }

    #[test]
    fn the_paper_fleet_hears_its_seven_senders() {
        let v = Scenario::paper()
            .validate()
            .expect("the paper scenario is valid");
        // F2, F3, F4 and the four leaders; nobody listens to F1 or F5
        assert_eq!(heard_senders(&v), 7);
    }

    #[test]
    fn holding_messages_over_a_long_cycle_leaves_the_hull_where_every_step_stays_in() {
        let mut s = Scenario::paper();
        s.simulation.horizon = 60.0;
        let rows = run_grid(&s, &grid(&[0.0, 7.0], &[0.0]), &|_, _| {}).expect("valid grid");
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0].cycle, 0.0);
        assert_eq!(rows[0].verdict, Verdict::Inside, "{:?}", rows[0]);
        assert_ne!(rows[1].verdict, Verdict::Inside, "{:?}", rows[1]);
        assert_ne!(rows[1].verdict, Verdict::NotEvaluated, "{:?}", rows[1]);
    }

    #[test]
    fn a_horizon_before_the_containment_time_evaluates_nothing() {
        let mut s = Scenario::paper();
        s.simulation.horizon = 5.0;
        let g = grid(&[0.0], &[0.0]);
        let rows = run_grid(&s, &g, &|_, _| {}).expect("valid grid");
        assert_eq!(rows[0].verdict, Verdict::NotEvaluated);
        assert!(!limits(&rows, &g)[0].evaluated);
    }
}
