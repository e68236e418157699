//! `fleet.gif`: the fleet and the leaders' moving hull seen from above, in a window that follows
//! the leaders' centroid (the fleet travels hundreds of metres; the hull is tens of metres wide).
//! Frames are spaced quadratically in time, so the first seconds, where the followers converge,
//! get most of them.

use crate::data::RunData;
use crate::figures::{d, display_name, follower_color, leader_points};
use crate::geometry::convex_hull_2d;
use crate::{PlotConfig, PlotError};
use plotters::prelude::*;
use std::path::Path;

/// Frames in the animation.
pub const FRAMES: usize = 50;
/// Frame size (px).
pub const SIZE: (u32, u32) = (440, 380);

/// Writes the animation.
pub fn render_gif(data: &RunData, cfg: &PlotConfig, path: &Path) -> Result<(), PlotError> {
    crate::register_fonts();
    let n = data.len();
    let frames = FRAMES.min(n);
    // window half-width: the largest leader spread about the centroid and the followers' offsets
    let mut half: f64 = 1.0;
    let centroid = |row: usize| -> Result<(f64, f64), PlotError> {
        let pts = leader_points(data, row)?;
        let m = pts.len() as f64;
        Ok((
            pts.iter().map(|p| p.x).sum::<f64>() / m,
            pts.iter().map(|p| p.y).sum::<f64>() / m,
        ))
    };
    for row in (0..n).step_by((n / 200).max(1)) {
        let (cx, cy) = centroid(row)?;
        for v in data.leaders.iter().chain(data.followers.iter()) {
            half = half
                .max((data.of(v, "x")?[row] - cx).abs())
                .max((data.of(v, "y")?[row] - cy).abs());
        }
    }
    half *= 1.1;
    let file = std::fs::File::create(path).map_err(|e| PlotError::Io {
        path: path.to_path_buf(),
        source: e,
    })?;
    let mut encoder = d(gif::Encoder::new(file, SIZE.0 as u16, SIZE.1 as u16, &[]))?;
    d(encoder.set_repeat(gif::Repeat::Infinite))?;
    let mut buffer = vec![0u8; (SIZE.0 * SIZE.1 * 3) as usize];
    let trail = (n / frames).max(1);
    for f in 0..frames {
        // quadratic spacing in time: the convergence of the first seconds gets many frames
        let u = if frames > 1 {
            f as f64 / (frames - 1) as f64
        } else {
            0.0
        };
        let row = ((u * u) * (n - 1) as f64).round() as usize;
        let (cx, cy) = centroid(row)?;
        {
            let root = BitMapBackend::with_buffer(&mut buffer, SIZE).into_drawing_area();
            d(root.fill(&WHITE))?;
            let mut chart = d(ChartBuilder::on(&root)
                .caption(
                    format!(
                        "{} — t = {:.1} s (top view, following the leaders)",
                        cfg.title,
                        data.time()[row]
                    ),
                    ("sans-serif", 15),
                )
                .margin(8)
                .x_label_area_size(28)
                .y_label_area_size(40)
                .build_cartesian_2d(cx - half..cx + half, cy - half..cy + half))?;
            d(chart
                .configure_mesh()
                .light_line_style(RGBColor(238, 238, 238))
                .label_style(("sans-serif", 11))
                .draw())?;
            let pts = leader_points(data, row)?;
            let flat: Vec<(f64, f64)> = pts.iter().map(|p| (p.x, p.y)).collect();
            let mut poly: Vec<(f64, f64)> =
                convex_hull_2d(&flat).into_iter().map(|i| flat[i]).collect();
            if poly.len() >= 3 {
                d(chart.draw_series(std::iter::once(Polygon::new(
                    poly.clone(),
                    RGBColor(180, 200, 240).mix(0.5),
                ))))?;
            }
            if let Some(&first) = poly.first() {
                poly.push(first);
            }
            d(chart.draw_series(LineSeries::new(
                poly,
                ShapeStyle::from(&RGBColor(0, 70, 160)).stroke_width(2),
            )))?;
            d(chart.draw_series(
                flat.iter()
                    .map(|&p| TriangleMarker::new(p, 6, BLACK.filled())),
            ))?;
            for (k, fol) in data.followers.iter().enumerate() {
                let (x, y) = (data.of(fol, "x")?, data.of(fol, "y")?);
                let c = follower_color(k);
                let from = row.saturating_sub(trail);
                d(chart.draw_series(LineSeries::new(
                    (from..=row)
                        .map(|i| (x[i], y[i]))
                        .filter(|p| p.0.is_finite() && p.1.is_finite()),
                    c.mix(0.5),
                )))?;
                // a vehicle whose data is missing at this frame is not drawn
                if !(x[row].is_finite() && y[row].is_finite()) {
                    continue;
                }
                d(chart.draw_series(std::iter::once(Circle::new(
                    (x[row], y[row]),
                    4,
                    c.filled(),
                ))))?;
                if data.followers.len() <= 12 {
                    d(chart.draw_series(std::iter::once(Text::new(
                        display_name(fol),
                        (x[row], y[row]),
                        ("sans-serif", 11).into_font(),
                    ))))?;
                }
            }
            d(root.present())?;
        }
        // NeuQuant at its fastest setting (30): plotters' own GIF writer uses 10, which made
        // the animation cost as much as the whole 550 s simulation
        let mut frame = gif::Frame::from_rgb_speed(SIZE.0 as u16, SIZE.1 as u16, &buffer, 30);
        frame.delay = 10; // centiseconds
        d(encoder.write_frame(&frame))?;
    }
    Ok(())
}
