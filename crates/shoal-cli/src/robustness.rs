//! `shoal robustness FILE`: the fleet over a grid of networks (TDMA cycle, loss, latency,
//! hold or prediction), a heat map and the limits.

use crate::output::write_atomic;
use crate::{load, BadInput, RobustnessArgs};
use anyhow::{Context, Result};
use shoal_sim::comm::Compensation;
use shoal_sim::robustness::{limits, rows_to_csv, run_grid, Grid, Verdict};
use std::process::ExitCode;
use std::time::Instant;

fn list(flag: &str, text: &str, max: Option<f64>) -> Result<Vec<f64>> {
    let values = text
        .split(',')
        .map(|x| {
            let v: f64 = x
                .trim()
                .parse()
                .map_err(|_| BadInput(format!("--{flag}: {x:?} is not a number")))?;
            let ok = v.is_finite() && v >= 0.0 && max.map_or(true, |m| v <= m);
            if !ok {
                let range = max.map_or("≥ 0".to_string(), |m| format!("in [0, {m}]"));
                return Err(BadInput(format!("--{flag}: {v} must be {range}")));
            }
            Ok(v)
        })
        .collect::<Result<Vec<f64>, BadInput>>()?;
    Ok(values)
}

pub fn cmd_robustness(args: RobustnessArgs) -> Result<ExitCode> {
    let mut loaded = load(args.file.as_deref())?;
    if let Some(h) = args.horizon {
        loaded.scenario.simulation.horizon = h;
    }
    let model = loaded.validate()?;
    let grid = Grid {
        cycles: list("cycles", &args.cycles, None)?,
        losses: list("losses", &args.losses, Some(1.0))?,
        latencies: list("latencies", &args.latencies, None)?,
        compensations: if args.compensation.is_empty() {
            vec![Compensation::Hold, Compensation::Predict]
        } else {
            args.compensation.clone()
        },
    };
    let cells =
        grid.cycles.len() * grid.losses.len() * grid.latencies.len() * grid.compensations.len();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads.unwrap_or(0))
        .build()
        .context("starting the thread pool")?;
    eprintln!(
        "shoal robustness: {} — {cells} runs of {} s on {} threads",
        model.name,
        model.simulation.horizon,
        pool.current_num_threads()
    );
    let bar = crate::progress_bar(
        cells as u64,
        args.quiet,
        "{bar:40} {pos}/{len} runs  [{elapsed} < {eta}]",
    );
    let started = Instant::now();
    let rows = pool
        .install(|| {
            run_grid(&loaded.scenario, &grid, &|done, _| {
                bar.set_position(done as u64)
            })
        })
        .map_err(|e| {
            BadInput(format!(
                "in scenario {}: {}",
                loaded.source,
                e.locate_in(&loaded.text)
            ))
        })?;
    bar.finish_and_clear();
    let wall = started.elapsed().as_secs_f64();
    std::fs::create_dir_all(&args.out)
        .map_err(|e| BadInput(format!("cannot write {}: {e}", args.out.display())))?;
    write_atomic(&args.out.join("robustness.csv"), rows_to_csv(&rows)?)?;
    let lims = limits(&rows, &grid);
    write_atomic(
        &args.out.join("robustness_limits.json"),
        serde_json::to_string_pretty(&lims)?,
    )?;
    println!(
        "{:<12} {:>8} {:>8} {:>8} {:>14} {:>12} {:>12}  outcome",
        "compensation", "latency", "cycle", "loss", "max hull after", "final hull", "max ‖E_c‖"
    );
    for r in &rows {
        println!(
            "{:<12} {:>8} {:>8} {:>8} {:>14.3e} {:>12.3e} {:>12.4}  {}",
            format!("{:?}", r.compensation).to_lowercase(),
            r.latency,
            r.cycle,
            r.loss,
            r.max_hull_after,
            r.final_hull,
            r.max_ec_after,
            match (&r.failure, r.verdict) {
                (Some(f), _) => format!("failed: {f}"),
                (None, Verdict::NotEvaluated) =>
                    "not evaluated: the horizon ends before the containment time".into(),
                (None, v) => format!("{v:?}").to_lowercase(),
            }
        );
    }
    for l in &lims {
        if !l.evaluated {
            println!(
                "{} at latency {} s: limits not evaluated (some cell has no recorded step after the containment time, or is missing from the grid)",
                format!("{:?}", l.compensation).to_lowercase(),
                l.latency
            );
            continue;
        }
        println!(
            "{} at latency {} s: every follower stays inside the hull after the containment time up to a cycle of {} with no loss, and up to a loss of {} at a cycle of {} s",
            format!("{:?}", l.compensation).to_lowercase(),
            l.latency,
            l.longest_cycle.map_or("— (not even the shortest)".into(), |c| format!("{c} s")),
            l.highest_loss.map_or("— (not even the lowest)".into(), |p| p.to_string()),
            l.loss_at_cycle
        );
    }
    if !args.no_figures {
        shoal_plot::robustness::render_robustness(&args.out, &model.name, &rows)
            .context("rendering robustness.png / robustness.svg")?;
    }
    eprintln!(
        "{cells} runs in {wall:.1} s wall; wrote {}",
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
