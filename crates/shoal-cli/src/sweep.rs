//! `shoal sweep FILE` and `shoal sweep merge`.

use crate::{load, BadInput, SweepAction, SweepArgs};
use anyhow::{Context, Result};
use shoal_sim::sweep::{
    merge, rows_from_csv, rows_to_csv, run_seeds, shard_seeds, summarise, Shard, SweepSummary,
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
    let seeds = shard_seeds(&spec, shard);
    let interrupted_dir = sibling(&args.out, "interrupted");
    let kept = if args.resume {
        resumed_rows(
            &args.out,
            &interrupted_dir,
            &loaded.scenario.name,
            &spec,
            shard,
            &seeds,
        )?
    } else {
        Vec::new()
    };
    let have: std::collections::BTreeSet<u64> = kept.iter().map(|r| r.seed).collect();
    let todo: Vec<u64> = seeds
        .iter()
        .copied()
        .filter(|k| !have.contains(k))
        .collect();
    eprintln!(
        "shoal sweep: {} — {} of {} runs (shard {}/{}) on {} threads{}",
        loaded.scenario.name,
        todo.len(),
        spec.runs,
        shard.index,
        shard.count,
        pool.current_num_threads(),
        if kept.is_empty() {
            String::new()
        } else {
            format!(", {} resumed", kept.len())
        }
    );
    let bar = crate::progress_bar(
        todo.len() as u64,
        args.quiet,
        "{bar:40} {pos}/{len} runs  [{elapsed} < {eta}]",
    );
    let signals = crate::interrupt::Signals::install().context("catching SIGINT and SIGTERM")?;
    let started = Instant::now();
    let new_rows = pool
        .install(|| {
            run_seeds(
                &loaded.scenario,
                &spec,
                &todo,
                &|| signals.received().is_some(),
                &|done, _| bar.set_position(done as u64),
            )
        })
        .map_err(|e| BadInput(format!("in scenario {}: {e}", loaded.source)))?;
    bar.finish_and_clear();
    let wall = started.elapsed().as_secs_f64();
    let ran = new_rows.len();
    let mut rows = kept;
    rows.extend(new_rows);
    rows.sort_by_key(|r| r.seed);
    let summary = summarise(&loaded.scenario.name, &spec, shard, &rows);
    if let Some(sig) = signals.received().filter(|_| rows.len() < seeds.len()) {
        write_sweep(&interrupted_dir, &rows, &summary)?;
        let (name, _) = crate::interrupt::describe(sig);
        return Err(crate::Interrupted(
            sig,
            format!(
                "the sweep was interrupted by {name} after {} of {} runs; they are kept in {} (`--resume` runs the rest)",
                rows.len(),
                seeds.len(),
                interrupted_dir.display()
            ),
        )
        .into());
    }
    write_sweep(&args.out, &rows, &summary)?;
    if interrupted_dir.is_dir() {
        std::fs::remove_dir_all(&interrupted_dir).ok();
    }
    print_summary(&summary);
    eprintln!(
        "{} runs in {:.2} s wall ({:.3} s per run, {} threads); wrote {}",
        ran,
        wall,
        wall / ran.max(1) as f64,
        pool.current_num_threads(),
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// `DIR.suffix` beside `dir`.
fn sibling(dir: &Path, suffix: &str) -> std::path::PathBuf {
    let name = dir
        .file_name()
        .map_or_else(|| "sweep".into(), |n| n.to_string_lossy().into_owned());
    dir.with_file_name(format!("{name}.{suffix}"))
}

/// sweep.csv and sweep_summary.json into `dir`, each written whole or not at all.
fn write_sweep(
    dir: &Path,
    rows: &[shoal_sim::sweep::SweepRow],
    summary: &SweepSummary,
) -> Result<()> {
    std::fs::create_dir_all(dir)
        .map_err(|e| BadInput(format!("cannot write {}: {e}", dir.display())))?;
    write_atomic(&dir.join("sweep.csv"), rows_to_csv(rows)?)?;
    write_atomic(
        &dir.join("sweep_summary.json"),
        &serde_json::to_string_pretty(summary)?,
    )
}

/// The sweep_summary.json and sweep.csv of a sweep's output directory; a file that is missing
/// or malformed is bad input naming it.
fn read_sweep(dir: &Path) -> Result<(SweepSummary, Vec<shoal_sim::sweep::SweepRow>)> {
    let read = |name: &str| {
        std::fs::read_to_string(dir.join(name))
            .map_err(|e| BadInput(format!("{}: {e}", dir.join(name).display())))
    };
    let summary: SweepSummary = serde_json::from_str(&read("sweep_summary.json")?)
        .map_err(|e| BadInput(format!("{}: {e}", dir.join("sweep_summary.json").display())))?;
    let rows = rows_from_csv(&read("sweep.csv")?)
        .map_err(|e| BadInput(format!("{}: {e}", dir.join("sweep.csv").display())))?;
    Ok((summary, rows))
}

/// The rows `--resume` keeps: those of `OUT.interrupted/` if an interrupted sweep left it, else
/// of `OUT/`, after checking that they belong to this sweep (the same scenario name, `[sweep]`
/// section and shard, every seed one of the shard's).
fn resumed_rows(
    out: &Path,
    interrupted: &Path,
    name: &str,
    spec: &shoal_sim::scenario::SweepSpec,
    shard: Shard,
    seeds: &[u64],
) -> Result<Vec<shoal_sim::sweep::SweepRow>> {
    let Some(dir) = [interrupted, out]
        .into_iter()
        .find(|d| d.join("sweep.csv").is_file())
    else {
        eprintln!(
            "shoal sweep: --resume: nothing to resume (neither {} nor {} holds a sweep.csv); running every seed",
            interrupted.display(),
            out.display()
        );
        return Ok(Vec::new());
    };
    let (summary, rows) = read_sweep(dir).context("--resume")?;
    if summary.scenario != name || &summary.spec != spec || summary.shard != shard {
        return Err(BadInput(format!(
            "--resume: {} holds another sweep (scenario {:?}, shard {}/{}, or another [sweep] section)",
            dir.display(),
            summary.scenario,
            summary.shard.index,
            summary.shard.count
        ))
        .into());
    }
    if let Some(w) = rows.windows(2).find(|w| w[0].seed >= w[1].seed) {
        return Err(BadInput(format!(
            "--resume: {}: seed {} after seed {} (rows in increasing seed order, each once)",
            dir.join("sweep.csv").display(),
            w[1].seed,
            w[0].seed
        ))
        .into());
    }
    if let Some(r) = rows.iter().find(|r| seeds.binary_search(&r.seed).is_err()) {
        return Err(BadInput(format!(
            "--resume: {} has a row for seed {}, which this sweep does not draw",
            dir.join("sweep.csv").display(),
            r.seed
        ))
        .into());
    }
    eprintln!(
        "shoal sweep: resuming from {} ({} runs done)",
        dir.display(),
        rows.len()
    );
    Ok(rows)
}

fn cmd_merge(out: &Path, shards: &[std::path::PathBuf]) -> Result<ExitCode> {
    let mut parts = Vec::new();
    for dir in shards {
        parts.push(read_sweep(dir)?);
    }
    let (summary, rows) = merge(&parts).map_err(|e| BadInput(e.to_string()))?;
    write_sweep(out, &rows, &summary)?;
    print_summary(&summary);
    eprintln!("merged {} shards into {}", parts.len(), out.display());
    Ok(ExitCode::SUCCESS)
}
