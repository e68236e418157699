//! Figures for `shoal run` and `shoal plot DIR`.

use crate::{BadInput, PlotArgs};
use anyhow::{Context, Result};
use shoal_plot::data::RunData;
use shoal_plot::{render_all, report, PlotConfig};
use shoal_sim::Scenario;
use std::path::Path;
use std::process::ExitCode;

/// Renders every figure, the animation (if `cfg.gif`) and `report.html` into `dir`.
pub fn render_into(
    dir: &Path,
    csv: &Path,
    summary: &serde_json::Value,
    scenario: &Scenario,
    cfg: &PlotConfig,
) -> Result<()> {
    let data = RunData::from_csv(csv).context("reading the time series back for the figures")?;
    let figures = render_all(&data, cfg, dir).context("rendering the figures")?;
    report::write_report(dir, summary, &scenario.to_toml()?, &figures, &[])
        .context("writing report.html")?;
    Ok(())
}

/// A saved run's directory: its timeseries.csv path, its summary.json and the scenario in it.
pub fn read_saved_run(dir: &Path) -> Result<(std::path::PathBuf, serde_json::Value, Scenario)> {
    let csv = dir.join("timeseries.csv");
    let summary_path = dir.join("summary.json");
    if !csv.is_file() || !summary_path.is_file() {
        return Err(BadInput(format!(
            "{} is not a shoal run directory (it needs timeseries.csv and summary.json)",
            dir.display()
        ))
        .into());
    }
    let text = std::fs::read_to_string(&summary_path)
        .with_context(|| format!("reading {}", summary_path.display()))?;
    let summary: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| BadInput(format!("{}: {e}", summary_path.display())))?;
    let scenario: Scenario = serde_json::from_value(summary["scenario"].clone()).map_err(|e| {
        BadInput(format!(
            "{}: the `scenario` entry: {e}",
            summary_path.display()
        ))
    })?;
    Ok((csv, summary, scenario))
}

pub fn cmd_plot(args: PlotArgs) -> Result<ExitCode> {
    let dir = &args.dir;
    let (csv, summary, scenario) = read_saved_run(dir)?;
    let mut cfg = PlotConfig::from_scenario(&scenario);
    cfg.gif = !args.no_gif;
    if let Some(spec) = &args.observer {
        let (f, ch) = spec.split_once(':').ok_or_else(|| {
            BadInput(format!(
                "--observer {spec:?}: expected FOLLOWER:CHANNEL, e.g. F3:x"
            ))
        })?;
        if !scenario.followers.iter().any(|x| x.name == f) {
            return Err(BadInput(format!("--observer: no follower {f:?} in this run")).into());
        }
        cfg.observer_follower = f.to_string();
        cfg.observer_channel = shoal_sim::scenario::channel_index(ch).ok_or_else(|| {
            BadInput(format!(
                "--observer: channel {ch:?} is not one of x, y, z, theta, psi"
            ))
        })?;
    }
    // render into a staging folder, then move the files over the old ones
    let staging = dir.join(format!(".plot-partial-{}", std::process::id()));
    std::fs::create_dir_all(&staging)
        .with_context(|| format!("cannot write into {}", dir.display()))?;
    let result = render_into(&staging, &csv, &summary, &scenario, &cfg);
    if let Err(e) = result {
        std::fs::remove_dir_all(&staging).ok();
        return Err(e);
    }
    let mut moved = 0;
    for entry in std::fs::read_dir(&staging)? {
        let entry = entry?;
        std::fs::rename(entry.path(), dir.join(entry.file_name()))
            .with_context(|| format!("moving {} into {}", entry.path().display(), dir.display()))?;
        moved += 1;
    }
    std::fs::remove_dir_all(&staging).ok();
    eprintln!("wrote {moved} files into {}", dir.display());
    Ok(ExitCode::SUCCESS)
}
