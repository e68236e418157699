//! `shoal export DIR --mcap FILE`: a saved run (its timeseries.csv and summary.json) as the
//! `run.mcap` that `shoal run --mcap` writes.

use crate::BadInput;
use anyhow::Result;
use std::path::PathBuf;
use std::process::ExitCode;

/// `shoal export`.
#[derive(clap::Args)]
pub struct ExportArgs {
    /// A saved run's directory (timeseries.csv and summary.json, as `shoal run` writes them).
    dir: PathBuf,
    /// Write the run as an MCAP file (Foxglove, rerun) here; needs a build with `--features
    /// mcap` (or `live`).
    #[arg(long, value_name = "FILE")]
    mcap: PathBuf,
}

#[cfg(not(feature = "mcap"))]
pub fn cmd_export(args: ExportArgs) -> Result<ExitCode> {
    let _ = (&args.dir, &args.mcap);
    Err(BadInput(
        "shoal export --mcap needs a build with the `mcap` feature (Rust ≥ 1.88): cargo build --release --features mcap".into(),
    )
    .into())
}

/// Replays the saved rows through the MCAP sink: the same messages as the run's own
/// `--mcap`, with each follower's desired point computed again from the leaders' φ and W.
#[cfg(feature = "mcap")]
pub fn cmd_export(args: ExportArgs) -> Result<ExitCode> {
    use crate::viewer::{McapSink, Numbers};
    use anyhow::Context;
    use shoal_core::leader::LeaderState;
    use shoal_core::{Vec3, Vec5};
    use shoal_plot::data::RunData;
    use shoal_sim::model::weight_row;
    use shoal_sim::recorder::{NullSink, Recorded, Sink};
    use shoal_sim::vehicle::desired_position;
    use shoal_sim::{ActiveGraph, FollowerSample};

    let (csv, _, scenario) = crate::plot::read_saved_run(&args.dir)?;
    let v = scenario.validate().map_err(|e| {
        BadInput(format!(
            "{}: the scenario in summary.json: {e}",
            args.dir.display()
        ))
    })?;
    let data = RunData::from_csv(&csv).map_err(|e| BadInput(format!("{}: {e}", csv.display())))?;
    let (followers, leaders) = (v.follower_names(), v.topology.leader_names().to_vec());
    if data.followers != followers || data.leaders != leaders {
        return Err(BadInput(format!(
            "{}: its vehicles ({}; {}) are not the scenario's ({}; {})",
            csv.display(),
            data.followers.join(", "),
            data.leaders.join(", "),
            followers.join(", "),
            leaders.join(", ")
        ))
        .into());
    }
    let col = |vehicle: &str, suffix: &str| {
        data.of(vehicle, suffix).map_err(|_| {
            BadInput(format!(
                "{}: no column {vehicle}.{suffix} (a run recorded with --columns lacks it)",
                csv.display()
            ))
        })
    };
    const ETA: [&str; 5] = ["x", "y", "z", "theta", "psi"];
    const NU: [&str; 5] = ["u", "v", "w", "q", "r"];
    let five = |vehicle: &str, names: [String; 5]| -> Result<[&[f64]; 5]> {
        let mut out: [&[f64]; 5] = [&[]; 5];
        for (o, n) in out.iter_mut().zip(&names) {
            *o = col(vehicle, n)?;
        }
        Ok(out)
    };
    struct Columns<'a> {
        eta: [&'a [f64]; 5],
        tau: [&'a [f64]; 5],
        tau_cmd: [&'a [f64]; 5],
        ec: &'a [f64],
        ee: &'a [f64],
        hull: &'a [f64],
    }
    let mut fc = Vec::new();
    for f in &followers {
        fc.push(Columns {
            eta: five(f, ETA.map(String::from))?,
            tau: five(f, NU.map(|c| format!("tau_{c}")))?,
            tau_cmd: five(f, NU.map(|c| format!("tau_cmd_{c}")))?,
            ec: col(f, "ec_norm")?,
            ee: col(f, "ee_norm")?,
            hull: col(f, "hull_distance")?,
        });
    }
    let lc = leaders
        .iter()
        .map(|l| five(l, ETA.map(String::from)))
        .collect::<Result<Vec<_>>>()?;

    // written beside the target, renamed into place once complete
    let name = args
        .mcap
        .file_name()
        .with_context(|| format!("--mcap {}: not a file name", args.mcap.display()))?
        .to_string_lossy()
        .into_owned();
    let partial = args.mcap.with_file_name(format!(".{name}.partial"));
    std::fs::remove_file(&partial).ok();
    let mut sink = McapSink::create(NullSink, &partial)
        .map_err(|e| BadInput(format!("cannot write {}: {e}", args.mcap.display())))?;
    let result = (|| -> Result<()> {
        sink.begin(&followers, &leaders)?;
        let (n_f, m) = (followers.len(), leaders.len());
        let mut graph = ActiveGraph::new(
            &v.topology,
            v.schedule.clone(),
            v.range,
            v.weights_row_major(),
        );
        let mut samples = vec![FollowerSample::default(); n_f];
        let mut states = vec![LeaderState::default(); m];
        let mut positions = vec![Vec3::zeros(); n_f];
        let mut numbers = vec![Numbers::default(); n_f];
        let mut hull = vec![0.0; n_f];
        let mut absent = vec![false; n_f];
        let at = |c: &[&[f64]; 5], i: usize| Vec5::from_fn(|r, _| c[r][i]);
        for (i, &t) in data.time().iter().enumerate() {
            for (s, c) in states.iter_mut().zip(&lc) {
                s.phi = at(c, i);
            }
            for k in 0..n_f {
                let c = &fc[k];
                let eta = at(&c.eta, i);
                absent[k] = eta.iter().any(|x| x.is_nan());
                if !absent[k] {
                    positions[k] = eta.fixed_rows::<3>(0).into_owned();
                }
                samples[k].vehicle.eta_earth = eta;
                let (tau, tau_cmd) = (at(&c.tau, i), at(&c.tau_cmd, i));
                hull[k] = c.hull[i];
                numbers[k] = Numbers {
                    ec_norm: c.ec[i],
                    ee_norm: c.ee[i],
                    hull_distance: c.hull[i],
                    tau,
                    tau_cmd,
                    saturated: tau
                        .iter()
                        .zip(tau_cmd.iter())
                        .filter(|(a, b)| a != b)
                        .count(),
                };
            }
            let n = (t / v.simulation.dt).round() as u64;
            graph.update(n, &states, &positions);
            let w = graph.w();
            for (k, s) in samples.iter_mut().enumerate() {
                s.eta_desired = desired_position(weight_row(w, m, k), &states);
            }
            let step = Recorded {
                t,
                followers: &samples,
                leaders: &states,
                hull_distance: &hull,
                link_ages: &[],
                absent: &absent,
            };
            sink.write(&step, &numbers);
        }
        sink.finish()?;
        Ok(())
    })();
    drop(sink);
    if let Err(e) = result {
        std::fs::remove_file(&partial).ok();
        return Err(e.context(format!("writing {}", args.mcap.display())));
    }
    std::fs::rename(&partial, &args.mcap)
        .with_context(|| format!("moving {} into place", args.mcap.display()))?;
    let size = std::fs::metadata(&args.mcap).map_or(0, |m| m.len());
    eprintln!(
        "wrote {} ({} rows, {:.1} MB)",
        args.mcap.display(),
        data.len(),
        size as f64 / 1e6
    );
    Ok(ExitCode::SUCCESS)
}
