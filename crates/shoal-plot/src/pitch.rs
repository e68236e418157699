//! The pitch-over figure: one follower's pitch, pitch input and Munk moment in several runs of
//! the same set-up (e.g. the linear and the bounded virtual control), to show a pitch-over and
//! its repair side by side (docs/paper.md, "Pitching over").

use crate::data::{decimate, RunData};
use crate::figures::{d, follower_color, panel, Series};
use crate::PlotError;
use plotters::prelude::*;
use std::path::Path;

const MAX_POINTS: usize = 2400;

/// One panel: title, y label, series, horizontal lines.
type PanelSpec<'a> = (&'a str, &'a str, &'a [Series], &'a [(f64, &'a str)]);

/// Three panels over time for `vehicle` in each of `runs` (label, data): θ in degrees with the
/// ±90° singularity, the applied τ_q with ±`tau_q_max`, and the Munk moment `munk`·u·w
/// (`munk` = m33 − m11 of the plant) against the same bounds. Writes a PNG at `png`.
pub fn render_pitch_over(
    runs: &[(&str, &RunData)],
    vehicle: &str,
    munk: f64,
    tau_q_max: f64,
    png: &Path,
) -> Result<(), PlotError> {
    crate::register_fonts();
    let t_end = runs
        .iter()
        .filter_map(|(_, r)| r.time().last().copied())
        .fold(0.0, f64::max);
    if runs.is_empty() || t_end <= 0.0 {
        return Err(PlotError::Draw(
            "the pitch-over figure needs at least one run with samples".into(),
        ));
    }
    let mut theta = Vec::new();
    let mut tau_q = Vec::new();
    let mut moment = Vec::new();
    for (i, (label, r)) in runs.iter().enumerate() {
        let t = r.time();
        let color = follower_color(i);
        let deg: Vec<f64> = r
            .of(vehicle, "theta")?
            .iter()
            .map(|x| x.to_degrees())
            .collect();
        let (u, w) = (r.of(vehicle, "u")?, r.of(vehicle, "w")?);
        let m: Vec<f64> = u.iter().zip(w).map(|(u, w)| munk * u * w).collect();
        let series = |y: &[f64]| Series {
            label: label.to_string(),
            color,
            points: decimate(t, y, MAX_POINTS),
            dashed: false,
        };
        theta.push(series(&deg));
        tau_q.push(series(r.of(vehicle, "tau_q")?));
        moment.push(series(&m));
    }
    let root = BitMapBackend::new(png, (1000, 900)).into_drawing_area();
    d(root.fill(&WHITE))?;
    let areas = root.split_evenly((3, 1));
    let tr = (0.0, t_end);
    let bounds = [(tau_q_max, "±τ_max"), (-tau_q_max, "")];
    let panels: [PanelSpec; 3] = [
        (
            "pitch θ",
            "θ (°)",
            &theta,
            &[(90.0, "θ = 90°"), (-90.0, "")],
        ),
        ("applied pitch input τ_q", "τ_q (N·m)", &tau_q, &bounds),
        (
            "Munk moment (m33 − m11)·u·w",
            "moment (N·m)",
            &moment,
            &bounds,
        ),
    ];
    for (i, (area, (title, y_label, series, lines))) in areas.iter().zip(panels).enumerate() {
        let title = if i == 0 {
            format!("{vehicle}: {title}")
        } else {
            title.to_string()
        };
        panel(area, &title, y_label, series, None, lines, &[], tr, true)?;
    }
    d(root.present())?;
    if !png.exists() {
        return Err(PlotError::Draw(format!(
            "{} was not written",
            png.display()
        )));
    }
    Ok(())
}
