//! Overlay figures of `shoal compare`: the fleet's worst containment error and mean input norm
//! over time, one line per controller variant.

use crate::data::decimate;
use crate::figures::{d, follower_color, panel, Series};
use crate::PlotError;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// One variant's trace: name and (t, max ‖E_c‖, mean ‖τ‖) rows.
pub type Trace<'a> = (&'a str, &'a [(f64, f64, f64)]);

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    traces: &[Trace],
    zoom_end: f64,
) -> Result<(), PlotError> {
    d(root.fill(&WHITE))?;
    let (top, bottom) = root.split_vertically(root.dim_in_pixel().1 / 2);
    let series = |col: usize, until: f64| -> Vec<Series> {
        traces
            .iter()
            .enumerate()
            .filter(|(_, (_, tr))| !tr.is_empty())
            .map(|(i, (name, tr))| {
                let (t, y): (Vec<f64>, Vec<f64>) = tr
                    .iter()
                    .filter(|r| r.0 <= until)
                    .map(|r| (r.0, if col == 1 { r.1 } else { r.2 }))
                    .unzip();
                Series {
                    label: name.to_string(),
                    color: follower_color(i),
                    points: decimate(&t, &y, 2400),
                    dashed: i >= 10,
                }
            })
            .collect()
    };
    let t_end = traces
        .iter()
        .filter_map(|(_, tr)| tr.last().map(|r| r.0))
        .fold(1.0, f64::max);
    panel(
        &top,
        &format!("{title}: worst containment error max_k ‖E_c,k‖ per variant"),
        "max ‖E_c‖ (log)",
        &series(1, f64::INFINITY),
        Some(1e-4),
        &[],
        &[],
        (0.0, t_end),
        true,
    )?;
    let z = zoom_end.min(t_end);
    panel(
        &bottom,
        &format!("mean input norm mean_k ‖τ_k‖, first {z} s"),
        "‖τ‖ (N, N·m)",
        &series(2, z),
        None,
        &[],
        &[],
        (0.0, z),
        true,
    )
}

/// Writes `compare.png` and `compare.svg` into `dir`.
pub fn render_compare(
    dir: &Path,
    title: &str,
    traces: &[Trace],
    zoom_end: f64,
) -> Result<Vec<PathBuf>, PlotError> {
    crate::register_fonts();
    let size = (1200, 900);
    let png = dir.join("compare.png");
    let svg = dir.join("compare.svg");
    {
        let root = BitMapBackend::new(&png, size).into_drawing_area();
        draw(&root, title, traces, zoom_end)?;
        d(root.present())?;
    }
    {
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        draw(&root, title, traces, zoom_end)?;
        d(root.present())?;
    }
    Ok(vec![png, svg])
}
