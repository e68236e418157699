//! The heat maps of `shoal robustness`: one panel per receivers' compensation and latency, the
//! TDMA cycle across, the loss probability up, each cell coloured by the worst distance to the
//! leaders' hull after the containment time (a cross where the run failed).

use crate::figures::d;
use crate::PlotError;
use plotters::prelude::*;
use shoal_sim::robustness::{GridRow, Verdict};
use std::path::{Path, PathBuf};

/// The colour of a worst hull distance (m): green inside, yellow to red farther out.
fn colour(distance: f64, failed: bool) -> RGBColor {
    if failed || distance.is_nan() {
        return RGBColor(70, 70, 70);
    }
    match distance {
        d if d <= 1e-6 => RGBColor(26, 152, 80),
        d if d <= 0.01 => RGBColor(145, 207, 96),
        d if d <= 0.1 => RGBColor(254, 224, 139),
        d if d <= 1.0 => RGBColor(252, 141, 89),
        _ => RGBColor(215, 48, 39),
    }
}

fn label(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else {
        format!("{v}")
    }
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    rows: &[GridRow],
) -> Result<(), PlotError> {
    d(root.fill(&WHITE))?;
    let mut panels: Vec<(String, f64)> = Vec::new();
    for r in rows {
        let key = (format!("{:?}", r.compensation).to_lowercase(), r.latency);
        if !panels.contains(&key) {
            panels.push(key);
        }
    }
    let mut cycles: Vec<f64> = Vec::new();
    let mut losses: Vec<f64> = Vec::new();
    for r in rows {
        if !cycles.contains(&r.cycle) {
            cycles.push(r.cycle);
        }
        if !losses.contains(&r.loss) {
            losses.push(r.loss);
        }
    }
    cycles.sort_by(f64::total_cmp);
    losses.sort_by(f64::total_cmp);
    let (head, body) = root.split_vertically(70);
    d(head.draw(&Text::new(
        format!("{title}: worst distance to the leaders' hull after the containment time"),
        (20, 10),
        ("sans-serif", 22).into_font(),
    )))?;
    d(head.draw(&Text::new(
        "green: inside (≤ 1 µm) · light green ≤ 1 cm · yellow ≤ 10 cm · orange ≤ 1 m · red > 1 m · grey: × the run failed, n/e not evaluated",
        (20, 42),
        ("sans-serif", 15).into_font(),
    )))?;
    let cols = panels.len().clamp(1, 2);
    let nrows = panels.len().div_ceil(cols).max(1);
    let areas = body.split_evenly((nrows, cols));
    for ((comp, lat), area) in panels.iter().zip(areas) {
        let mut chart = d(ChartBuilder::on(&area)
            .caption(
                format!("compensation = {comp}, latency = {lat} s"),
                ("sans-serif", 18),
            )
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..cycles.len() as f64, 0.0..losses.len() as f64))?;
        let xs = cycles.clone();
        let ys = losses.clone();
        d(chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("TDMA cycle (s; 0 = every step)")
            .y_desc("loss probability")
            .x_labels(cycles.len() * 2 + 1)
            .y_labels(losses.len() * 2 + 1)
            .x_label_formatter(&move |x| {
                let i = x.floor() as usize;
                if (x - i as f64 - 0.5).abs() < 0.25 && i < xs.len() {
                    label(xs[i])
                } else {
                    String::new()
                }
            })
            .y_label_formatter(&move |y| {
                let i = y.floor() as usize;
                if (y - i as f64 - 0.5).abs() < 0.25 && i < ys.len() {
                    label(ys[i])
                } else {
                    String::new()
                }
            })
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .draw())?;
        for r in rows.iter().filter(|r| {
            format!("{:?}", r.compensation).to_lowercase() == *comp && r.latency == *lat
        }) {
            let (Some(i), Some(j)) = (
                cycles.iter().position(|&c| c == r.cycle),
                losses.iter().position(|&p| p == r.loss),
            ) else {
                continue;
            };
            let (x, y) = (i as f64, j as f64);
            d(chart.draw_series(std::iter::once(Rectangle::new(
                [(x + 0.03, y + 0.03), (x + 0.97, y + 0.97)],
                colour(r.max_hull_after, r.verdict == Verdict::Failed).filled(),
            ))))?;
            let text = if r.verdict == Verdict::Failed {
                "×".to_string()
            } else if r.verdict == Verdict::NotEvaluated {
                "n/e".to_string()
            } else if r.max_hull_after <= 1e-6 {
                "in".to_string()
            } else {
                format!("{:.2}", r.max_hull_after)
            };
            d(chart.draw_series(std::iter::once(Text::new(
                text,
                (x + 0.38, y + 0.6),
                ("sans-serif", 14).into_font().color(&BLACK),
            ))))?;
        }
    }
    Ok(())
}

/// Writes `robustness.png` and `robustness.svg` into `dir`.
pub fn render_robustness(
    dir: &Path,
    title: &str,
    rows: &[GridRow],
) -> Result<Vec<PathBuf>, PlotError> {
    crate::register_fonts();
    let size = (1400, 1000);
    let png = dir.join("robustness.png");
    let svg = dir.join("robustness.svg");
    {
        let root = BitMapBackend::new(&png, size).into_drawing_area();
        draw(&root, title, rows)?;
        d(root.present())?;
    }
    {
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        draw(&root, title, rows)?;
        d(root.present())?;
    }
    Ok(vec![png, svg])
}
