//! `shoal compare FILE`: one scenario, several controller variants, one table.

use crate::output::write_atomic;
use crate::{load, BadInput, CompareArgs};
use anyhow::{Context, Result};
use shoal_sim::compare::{compare_until, to_csv, variant, Variant, VARIANTS};
use std::process::ExitCode;
use std::time::Instant;

fn fmt(v: f64, digits: usize) -> String {
    if v.is_nan() {
        "—".into()
    } else {
        format!("{v:.digits$}")
    }
}

pub fn cmd_compare(args: CompareArgs) -> Result<ExitCode> {
    let loaded = load(args.file.as_deref())?;
    if let Some(h) = args.horizon {
        let mut l = loaded;
        l.scenario.simulation.horizon = h;
        return run(args, l);
    }
    run(args, loaded)
}

fn run(args: CompareArgs, loaded: crate::Loaded) -> Result<ExitCode> {
    let model = loaded.validate()?;
    let variants: Vec<Variant> = match &args.variants {
        None => VARIANTS.to_vec(),
        Some(list) => list
            .split(',')
            .map(|n| {
                variant(n.trim()).ok_or_else(|| {
                    BadInput(format!(
                        "unknown variant {n:?}; known: {}",
                        VARIANTS
                            .iter()
                            .map(|v| v.name)
                            .collect::<Vec<_>>()
                            .join(", ")
                    ))
                })
            })
            .collect::<Result<_, _>>()?,
    };
    let after = model.claims.containment_after;
    let tol = model.claims.settle_tolerance;
    eprintln!(
        "shoal compare: {} — {} variants, {} s each",
        model.name,
        variants.len(),
        model.simulation.horizon
    );
    let started = Instant::now();
    let signals = crate::interrupt::Signals::install().context("catching SIGINT and SIGTERM")?;
    let stop = || signals.received().is_some();
    let results: Vec<_> = compare_until(&model, &variants, &stop);
    let wall = started.elapsed().as_secs_f64();
    if let Some(sig) = signals.received() {
        // the variants that finished, under OUT.interrupted
        let finished: Vec<_> = results.into_iter().flatten().collect();
        let name = args
            .out
            .file_name()
            .map_or("compare".into(), |n| n.to_string_lossy().into_owned());
        let kept = args.out.with_file_name(format!("{name}.interrupted"));
        std::fs::create_dir_all(&kept)
            .map_err(|e| BadInput(format!("cannot write {}: {e}", kept.display())))?;
        write_atomic(&kept.join("compare.csv"), to_csv(&finished)?)?;
        return Err(crate::Interrupted(
            sig,
            format!(
                "shoal compare was interrupted by {} after {} of {} variants; they are kept in {}",
                crate::interrupt::describe(sig).0,
                finished.len(),
                variants.len(),
                kept.join("compare.csv").display()
            ),
        )
        .into());
    }
    let results: Vec<_> = results.into_iter().flatten().collect();

    println!(
        "{:<12} {:>12} {:>14} {:>10} {:>10} {:>12} {:>12}  diverged",
        "variant",
        format!("settle<{tol}"),
        format!("maxEc t≥{after}"),
        "IAE",
        "sat. share",
        "∫‖τ‖dt",
        "maxEe"
    );
    for r in &results {
        let o = &r.outcome;
        println!(
            "{:<12} {:>12} {:>14} {:>10} {:>10} {:>12} {:>12}  {}",
            r.variant,
            o.settle_time
                .map_or("never".to_string(), |t| format!("{t:.2} s")),
            fmt(o.max_ec_after, 5),
            fmt(o.iae, 2),
            if o.saturated_share.is_nan() {
                "—".to_string()
            } else {
                format!("{:.2} %", 100.0 * o.saturated_share)
            },
            fmt(o.effort, 0),
            fmt(o.max_ee_after, 4),
            match &o.failure {
                Some(f) => format!("yes: {}", f.message),
                None => "no".into(),
            }
        );
    }

    let out = &args.out;
    std::fs::create_dir_all(out)
        .map_err(|e| BadInput(format!("cannot write {}: {e}", out.display())))?;
    let csv_path = out.join("compare.csv");
    write_atomic(&csv_path, to_csv(&results)?)?;
    let traces: Vec<shoal_plot::compare::Trace> = results
        .iter()
        .map(|r| (r.variant.as_str(), r.trace.as_slice()))
        .collect();
    if !args.no_figures {
        shoal_plot::compare::render_compare(out, &model.name, &traces, (1.5 * after).max(20.0))
            .context("rendering compare.png / compare.svg")?;
        let report = out.join("report.html");
        if report.exists() {
            insert_report_section(&report, &results, &out.join("compare.svg"), after, tol)?;
        }
    }
    eprintln!(
        "{} variants in {:.2} s wall; wrote {}",
        results.len(),
        wall,
        csv_path.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// Puts (or replaces) the comparison section of an existing report.html.
fn insert_report_section(
    report: &std::path::Path,
    results: &[shoal_sim::compare::VariantResult],
    svg: &std::path::Path,
    after: f64,
    tol: f64,
) -> Result<()> {
    use shoal_plot::report::escape;
    let html = std::fs::read_to_string(report)?;
    let mut sec = String::from("<!-- shoal-compare:begin --><h2>Controller variants</h2>\n<table><tr><th>variant</th><th>what</th>");
    sec.push_str(&format!(
        "<th>all ‖E_c‖ &lt; {tol} from</th><th>max ‖E_c‖, t ≥ {after} s</th><th>IAE</th><th>saturated share (%)</th><th>∫‖τ‖dt</th><th>diverged</th></tr>\n"
    ));
    for r in results {
        let o = &r.outcome;
        sec.push_str(&format!(
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            escape(&r.variant),
            escape(&r.description),
            o.settle_time.map_or("never".into(), |t| format!("{t:.2} s")),
            fmt(o.max_ec_after, 5),
            fmt(o.iae, 2),
            fmt(100.0 * o.saturated_share, 2),
            fmt(o.effort, 0),
            o.failure
                .as_ref()
                .map_or("no".to_string(), |f| escape(&f.message))
        ));
    }
    sec.push_str("</table>\n");
    if let Ok(text) = std::fs::read_to_string(svg) {
        if let Some(i) = text.find("<svg") {
            sec.push_str(&format!("<figure id=\"compare\">{}</figure>\n", &text[i..]));
        }
    }
    sec.push_str("<!-- shoal-compare:end -->");
    let html = match (
        html.find("<!-- shoal-compare:begin -->"),
        html.find("<!-- shoal-compare:end -->"),
    ) {
        (Some(a), Some(b)) => format!(
            "{}{}{}",
            &html[..a],
            sec,
            &html[b + "<!-- shoal-compare:end -->".len()..]
        ),
        _ => match html.find("<h2>Figures</h2>") {
            Some(i) => format!("{}{}\n{}", &html[..i], sec, &html[i..]),
            None => html.replace("</body>", &format!("{sec}\n</body>")),
        },
    };
    write_atomic(report, html)
}
