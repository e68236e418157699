//! `shoal sweep FILE` and `shoal sweep merge`.

use crate::{load, BadInput, SweepAction, SweepArgs};
use anyhow::{Context, Result};
use shoal_sim::sweep::{
    merge, rows_from_csv, rows_to_csv, run_sweep, summarise, Shard, SweepSummary,
};
use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

use crate::output::write_atomic;

fn print_summary(s: &SweepSummary) {
    println!(
        "{}: {} runs (shard {}/{}), {} diverged, {} never settled",
        s.scenario, s.runs, s.shard.index, s.shard.count, s.diverged, s.never_settled
    );
    if !s.failures.is_empty() {
        let kinds: Vec<String> = s.failures.iter().map(|(k, n)| format!("{n} {k}")).collect();
        let when = s.failed_at.as_ref().map_or(String::new(), |q| {
            format!(
                ", at t p05 {:.2} s, p50 {:.2} s, max {:.2} s",
                q.p05, q.p50, q.max
            )
        });
        println!(
            "  failures: {}{when} (sweep.csv: failed_vehicle, failed_at, failure)",
            kinds.join(", ")
        );
    }
    for (name, q) in [
        ("settle time (s)", &s.settle_time),
        ("max ‖E_c‖ after", &s.max_ec_after),
        ("saturated share", &s.saturated_share),
    ] {
        match q {
            Some(q) => println!(
                "  {name:<16} p05 {:.5}  p50 {:.5}  p95 {:.5}  max {:.5}  (n = {})",
                q.p05, q.p50, q.p95, q.max, q.n
            ),
            None => println!("  {name:<16} —"),
        }
    }
}

pub fn cmd_sweep(args: SweepArgs) -> Result<ExitCode> {
    if let Some(SweepAction::Merge { out, shards }) = args.action {
        return cmd_merge(&out, &shards);
    }
    let file = args.file.ok_or_else(|| {
        BadInput("shoal sweep needs a scenario FILE with a [sweep] section".into())
    })?;
    let mut loaded = load(Some(&file))?;
    args.controller.apply(&mut loaded.scenario);
    loaded.validate()?;
    let shard = match &args.shard {
        Some(s) => Shard::parse(s).map_err(|e| BadInput(e.to_string()))?,
        None => Shard::ALL,
    };
    let spec = shoal_sim::sweep::validate_spec(&loaded.scenario)
        .map_err(|e| BadInput(format!("in scenario {}: {e}", loaded.source)))?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads.unwrap_or(0))
        .build()
        .context("starting the thread pool")?;
    let mine = (0..spec.runs).filter(|&k| shard.owns(k)).count() as u64;
    eprintln!(
        "shoal sweep: {} — {} of {} runs (shard {}/{}) on {} threads",
        loaded.scenario.name,
        mine,
        spec.runs,
        shard.index,
        shard.count,
        pool.current_num_threads()
    );
    let bar = crate::progress_bar(
        mine,
        args.quiet,
        "{bar:40} {pos}/{len} runs  [{elapsed} < {eta}]",
    );
    let started = Instant::now();
    let rows = pool
        .install(|| {
            run_sweep(&loaded.scenario, shard, &|done, _| {
                bar.set_position(done as u64)
            })
        })
        .map_err(|e| BadInput(format!("in scenario {}: {e}", loaded.source)))?;
    bar.finish_and_clear();
    let wall = started.elapsed().as_secs_f64();
    let summary = summarise(&loaded.scenario.name, &spec, shard, &rows);
    std::fs::create_dir_all(&args.out)
        .map_err(|e| BadInput(format!("cannot write {}: {e}", args.out.display())))?;
    write_atomic(&args.out.join("sweep.csv"), rows_to_csv(&rows)?)?;
    write_atomic(
        &args.out.join("sweep_summary.json"),
        &serde_json::to_string_pretty(&summary)?,
    )?;
    print_summary(&summary);
    eprintln!(
        "{} runs in {:.2} s wall ({:.3} s per run, {} threads); wrote {}",
        rows.len(),
        wall,
        wall / rows.len().max(1) as f64,
        pool.current_num_threads(),
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}

fn cmd_merge(out: &Path, shards: &[std::path::PathBuf]) -> Result<ExitCode> {
    let mut parts = Vec::new();
    for dir in shards {
        let read = |name: &str| {
            std::fs::read_to_string(dir.join(name))
                .map_err(|e| BadInput(format!("{}: {e}", dir.join(name).display())))
        };
        let summary: SweepSummary = serde_json::from_str(&read("sweep_summary.json")?)
            .map_err(|e| BadInput(format!("{}: {e}", dir.join("sweep_summary.json").display())))?;
        let rows = rows_from_csv(&read("sweep.csv")?)
            .map_err(|e| BadInput(format!("{}: {e}", dir.join("sweep.csv").display())))?;
        parts.push((summary, rows));
    }
    let (summary, rows) = merge(&parts).map_err(|e| BadInput(e.to_string()))?;
    std::fs::create_dir_all(out)
        .map_err(|e| BadInput(format!("cannot write {}: {e}", out.display())))?;
    write_atomic(&out.join("sweep.csv"), rows_to_csv(&rows)?)?;
    write_atomic(
        &out.join("sweep_summary.json"),
        &serde_json::to_string_pretty(&summary)?,
    )?;
    print_summary(&summary);
    eprintln!("merged {} shards into {}", parts.len(), out.display());
    Ok(ExitCode::SUCCESS)
}
