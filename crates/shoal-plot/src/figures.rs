//! The figures: the paper's Figs. 4–8 regenerated from a run, plus the hull distance.
//! Each is drawn by a function generic over the plotters backend, and rendered as PNG and SVG.

use crate::data::{decimate, RunData};
use crate::geometry::{convex_hull_2d, hull_edges_3d};
use crate::{PlotConfig, PlotError};
use plotters::coord::Shift;
use plotters::prelude::*;
use shoal_core::Vec3;

/// Points per plotted series, at most (min/max decimation keeps peaks).
const MAX_POINTS: usize = 2400;

/// A figure's file stem and size in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FigureSpec {
    /// File stem (`fig5_containment_error`).
    pub name: &'static str,
    /// Width and height (px).
    pub size: (u32, u32),
    /// One sentence on what the figure shows.
    pub caption: &'static str,
}

/// Every static figure, in report order.
pub const FIGURES: [FigureSpec; 6] = [
    FigureSpec {
        name: "fig4_trajectories",
        size: (1600, 800),
        caption: "Fig. 4: the followers' and leaders' paths in 3-D (left) and from above (right), with the leaders' convex hull at t = 0, T/2 and T.",
    },
    FigureSpec {
        name: "fig5_containment_error",
        size: (1200, 900),
        caption: "Fig. 5: the containment error ‖E_c,k‖ = ‖η_k − η_d,k‖ of every follower, linear and logarithmic, with the claimed bound and time.",
    },
    FigureSpec {
        name: "fig6_estimation_error",
        size: (1200, 900),
        caption: "Fig. 6: the estimation error ‖E_e,k‖ = ‖x̂1,k − η_d,k‖ of the distributed estimator (9), with the claimed bound and time.",
    },
    FigureSpec {
        name: "fig7_disturbance_observer",
        size: (1200, 900),
        caption: "Fig. 7: one channel of the composite disturbance Q and its super-twisting estimate ω3 (26), and the error between them.",
    },
    FigureSpec {
        name: "fig8_control_inputs",
        size: (1200, 1400),
        caption: "Fig. 8: the five applied inputs of every follower with the ±τ_max bounds of the saturation.",
    },
    FigureSpec {
        name: "hull_distance",
        size: (1200, 900),
        caption: "Each follower's distance to the convex hull of the leaders' positions: 0 when inside, the containment objective measured geometrically.",
    },
];

/// The network figure, drawn when the run's `timeseries.csv` has the `links` columns.
pub const LINKS_FIGURE: FigureSpec = FigureSpec {
    name: "links",
    size: (1200, 900),
    caption: "The network: per follower, the age of the oldest message it holds from an in-neighbour (top), and how many in-neighbours it hears, i.e. holds a message from that is not too old to use (bottom).",
};

/// Maps any plotters error to ours.
pub(crate) fn d<T, E: std::fmt::Display>(r: Result<T, E>) -> Result<T, PlotError> {
    r.map_err(|e| PlotError::Draw(e.to_string()))
}

/// A distinct colour per follower (tab10), greys for leaders.
pub(crate) fn follower_color(k: usize) -> RGBColor {
    const TAB10: [RGBColor; 10] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
    ];
    TAB10[k % 10]
}

pub(crate) fn leader_color(j: usize) -> RGBColor {
    let g = [40u8, 90, 130, 170][j % 4];
    RGBColor(g, g, g)
}

/// The paper's notation for a name: `F1` → `F#1`, `L6` → `L#6`; other names stay as they are.
pub fn display_name(name: &str) -> String {
    let mut chars = name.chars();
    match chars.next() {
        Some(c @ ('F' | 'L'))
            if !chars.as_str().is_empty() && chars.as_str().chars().all(|d| d.is_ascii_digit()) =>
        {
            format!("{c}#{}", chars.as_str())
        }
        _ => name.to_string(),
    }
}

fn range_of<'a>(values: impl Iterator<Item = &'a f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-12 {
        return (lo - 0.5, hi + 0.5);
    }
    let pad = 0.04 * (hi - lo);
    (lo - pad, hi + pad)
}

pub(crate) struct Series {
    pub(crate) label: String,
    pub(crate) color: RGBColor,
    pub(crate) points: Vec<(f64, f64)>,
    pub(crate) dashed: bool,
}

/// A linear or logarithmic time-series panel with labelled series, horizontal bound lines and
/// vertical time markers.
#[allow(clippy::too_many_arguments)]
pub(crate) fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    y_label: &str,
    series: &[Series],
    log_floor: Option<f64>,
    hlines: &[(f64, &str)],
    vlines: &[(f64, &str)],
    t_range: (f64, f64),
    legend: bool,
) -> Result<(), PlotError> {
    let red = RGBColor(200, 0, 0);
    macro_rules! body {
        ($chart:ident, $map:expr) => {{
            $chart
                .configure_mesh()
                .x_desc("t (s)")
                .y_desc(y_label)
                .light_line_style(RGBColor(235, 235, 235))
                .label_style(("sans-serif", 16))
                .axis_desc_style(("sans-serif", 18))
                .draw()
                .map_err(|e| PlotError::Draw(e.to_string()))?;
            for s in series {
                // a missing sample (NaN) is left out: the line bridges the gap
                let pts = s
                    .points
                    .iter()
                    .filter(|p| p.1.is_finite())
                    .map(|&(t, y)| (t, $map(y)));
                // width 1: plotters' bitmap backend draws wider polylines with miter joins that
                // spike at every sharp zig-zag of a chattering signal
                let style = ShapeStyle::from(&s.color).stroke_width(1);
                let color = s.color;
                if s.dashed {
                    d($chart.draw_series(DashedLineSeries::new(pts, 8, 5, style)))?
                        .label(s.label.clone())
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
                } else {
                    d($chart.draw_series(LineSeries::new(pts, style)))?
                        .label(s.label.clone())
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
                }
            }
            for &(y, label) in hlines {
                let yv = $map(y);
                let drawn = d($chart.draw_series(DashedLineSeries::new(
                    vec![(t_range.0, yv), (t_range.1, yv)],
                    6,
                    4,
                    ShapeStyle::from(&red).stroke_width(2),
                )))?;
                if !label.is_empty() {
                    drawn
                        .label(label.to_string())
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], red));
                }
            }
            for &(t, label) in vlines {
                let (y0, y1) = ($chart.y_range().start, $chart.y_range().end);
                d($chart.draw_series(DashedLineSeries::new(
                    vec![(t, y0), (t, y1)],
                    6,
                    4,
                    ShapeStyle::from(&BLACK.mix(0.6)).stroke_width(1),
                )))?;
                d($chart.draw_series(std::iter::once(Text::new(
                    label.to_string(),
                    (t, y1),
                    ("sans-serif", 16).into_font(),
                ))))?;
            }
            if legend {
                d($chart
                    .configure_series_labels()
                    .position(SeriesLabelPosition::UpperRight)
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK.mix(0.5))
                    .label_font(("sans-serif", 16))
                    .draw())?;
            }
        }};
    }
    let all_y = series.iter().flat_map(|s| s.points.iter().map(|p| p.1));
    match log_floor {
        None => {
            let extra: Vec<f64> = hlines.iter().map(|h| h.0).collect();
            let (lo, hi) = range_of(all_y.collect::<Vec<_>>().iter().chain(extra.iter()));
            let mut chart = d(ChartBuilder::on(area)
                .caption(title, ("sans-serif", 22))
                .margin(12)
                .x_label_area_size(45)
                .y_label_area_size(80)
                .build_cartesian_2d(t_range.0..t_range.1, lo..hi))?;
            body!(chart, |y: f64| y);
        }
        Some(floor) => {
            let hi = all_y.filter(|v| v.is_finite()).fold(floor * 10.0, f64::max) * 2.0;
            let mut chart = d(ChartBuilder::on(area)
                .caption(title, ("sans-serif", 22))
                .margin(12)
                .x_label_area_size(45)
                .y_label_area_size(80)
                .build_cartesian_2d(t_range.0..t_range.1, (floor..hi).log_scale()))?;
            body!(chart, |y: f64| y.max(floor));
        }
    }
    Ok(())
}

fn t_range(data: &RunData) -> (f64, f64) {
    let t = data.time();
    let (a, b) = (t[0], t[t.len() - 1]);
    if b > a {
        (a, b)
    } else {
        (a, a + 1.0)
    }
}

fn follower_series(data: &RunData, suffix: &str) -> Result<Vec<Series>, PlotError> {
    data.followers
        .iter()
        .enumerate()
        .map(|(k, f)| {
            Ok(Series {
                label: display_name(f),
                color: follower_color(k),
                points: decimate(data.time(), data.of(f, suffix)?, MAX_POINTS),
                dashed: false,
            })
        })
        .collect()
}

/// Fig. 5 (`suffix = "ec_norm"`) and Fig. 6 (`"ee_norm"`): linear panel above, log panel below.
pub fn draw_error_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    data: &RunData,
    cfg: &PlotConfig,
    estimation: bool,
) -> Result<(), PlotError> {
    d(root.fill(&WHITE))?;
    let (suffix, what, after, bound) = if estimation {
        (
            "ee_norm",
            "estimation error ‖E_e,k‖",
            cfg.estimation_after,
            cfg.estimation_bound,
        )
    } else {
        (
            "ec_norm",
            "containment error ‖E_c,k‖",
            cfg.containment_after,
            cfg.containment_bound,
        )
    };
    let fig = if estimation { "Fig. 6" } else { "Fig. 5" };
    let series = follower_series(data, suffix)?;
    let (top, bottom) = root.split_vertically(root.dim_in_pixel().1 / 2);
    let tr = t_range(data);
    panel(
        &top,
        &format!("{fig} — {what} ({})", cfg.title),
        "‖E‖ (m, rad)",
        &series,
        None,
        &[],
        &[],
        tr,
        true,
    )?;
    let bound_label = bound.map(|b| format!("bound {b}"));
    let hl: Vec<(f64, &str)> = bound
        .iter()
        .zip(bound_label.iter())
        .map(|(&b, l)| (b, l.as_str()))
        .collect();
    let vlabel = format!(" t = {after} s");
    panel(
        &bottom,
        &format!("{fig} — {what}, log scale"),
        "‖E‖ (log)",
        &series,
        Some(1e-4),
        &hl,
        &[(after, vlabel.as_str())],
        tr,
        true,
    )
}

/// Fig. 7: Q of one follower and channel with its estimate ω3, and their difference.
pub fn draw_observer_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    data: &RunData,
    cfg: &PlotConfig,
) -> Result<(), PlotError> {
    d(root.fill(&WHITE))?;
    let f = &cfg.observer_follower;
    let ch = shoal_core::ETA_CHANNELS[cfg.observer_channel.min(4)];
    let q = data.of(f, &format!("q_{ch}"))?;
    let qhat = data.of(f, &format!("qhat_{ch}"))?;
    let t = data.time();
    let k = data.followers.iter().position(|x| x == f).unwrap_or(0);
    let series = vec![
        Series {
            label: format!("Q_{ch} of {} (true)", display_name(f)),
            color: BLACK,
            points: decimate(t, q, MAX_POINTS),
            dashed: false,
        },
        Series {
            label: format!("ω3,{ch} (estimate)"),
            color: follower_color(k),
            points: decimate(t, qhat, MAX_POINTS),
            dashed: true,
        },
    ];
    let err: Vec<f64> = q.iter().zip(qhat).map(|(a, b)| (a - b).abs()).collect();
    let err_series = vec![Series {
        label: format!("|ω3,{ch} − Q_{ch}|"),
        color: follower_color(k),
        points: decimate(t, &err, MAX_POINTS),
        dashed: false,
    }];
    let (top, bottom) = root.split_vertically(root.dim_in_pixel().1 / 2);
    let tr = t_range(data);
    let unit = if cfg.observer_channel < 3 {
        "m/s²"
    } else {
        "rad/s²"
    };
    panel(
        &top,
        &format!(
            "Fig. 7 — disturbance observer (26), {} channel {ch}",
            display_name(f)
        ),
        &format!("Q_{ch} ({unit})"),
        &series,
        None,
        &[],
        &[],
        tr,
        true,
    )?;
    let (hl_label, vl_label) = cfg
        .observer_claim
        .map_or((String::new(), String::new()), |(after, bound)| {
            (format!("bound {bound}"), format!(" t = {after} s"))
        });
    let mut hl: Vec<(f64, &str)> = Vec::new();
    let mut vl: Vec<(f64, &str)> = Vec::new();
    if let Some((after, bound)) = cfg.observer_claim {
        hl.push((bound, hl_label.as_str()));
        vl.push((after, vl_label.as_str()));
    }
    panel(
        &bottom,
        "observer error, log scale",
        &format!("error ({unit})"),
        &err_series,
        Some(1e-5),
        &hl,
        &vl,
        tr,
        true,
    )
}

/// Fig. 8: five panels, one per input channel, every follower, with ±τ_max; the legend sits in
/// a column of its own on the right so that it hides no data.
pub fn draw_inputs_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    data: &RunData,
    cfg: &PlotConfig,
) -> Result<(), PlotError> {
    d(root.fill(&WHITE))?;
    let (w, _) = root.dim_in_pixel();
    let (plots, legend_area) = root.split_horizontally(w - 150);
    let areas = plots.split_evenly((5, 1));
    let tr = t_range(data);
    let units = ["N", "N", "N", "N·m", "N·m"];
    for (i, area) in areas.iter().enumerate() {
        let ch = shoal_core::NU_CHANNELS[i];
        let series = follower_series(data, &format!("tau_{ch}"))?;
        let m = cfg.tau_max[i];
        let title = if i == 0 {
            format!("Fig. 8 — applied inputs τ ({})", cfg.title)
        } else {
            String::new()
        };
        panel(
            area,
            &title,
            &format!("τ_{ch} ({})", units[i]),
            &series,
            None,
            &[(m, ""), (-m, "")],
            &[],
            tr,
            false,
        )?;
    }
    let mut entries: Vec<(String, RGBColor)> = data
        .followers
        .iter()
        .enumerate()
        .map(|(k, f)| (display_name(f), follower_color(k)))
        .collect();
    entries.push(("±τ_max".into(), RGBColor(200, 0, 0)));
    for (i, (label, color)) in entries.iter().enumerate() {
        let y = 60 + 24 * i as i32;
        d(legend_area.draw(&PathElement::new(
            vec![(10, y), (40, y)],
            ShapeStyle::from(color).stroke_width(3),
        )))?;
        d(legend_area.draw(&Text::new(
            label.clone(),
            (48, y - 9),
            ("sans-serif", 16).into_font(),
        )))?;
    }
    Ok(())
}

/// The hull-distance figure.
pub fn draw_hull_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    data: &RunData,
    cfg: &PlotConfig,
) -> Result<(), PlotError> {
    d(root.fill(&WHITE))?;
    let series = follower_series(data, "hull_distance")?;
    let (top, bottom) = root.split_vertically(root.dim_in_pixel().1 / 2);
    let tr = t_range(data);
    panel(
        &top,
        &format!(
            "distance to the leaders' convex hull (0 = inside) — {}",
            cfg.title
        ),
        "distance (m)",
        &series,
        None,
        &[],
        &[],
        tr,
        true,
    )?;
    let zoom_end = (1.5 * cfg.containment_after).max(10.0).min(tr.1);
    let zoomed: Vec<Series> = series
        .iter()
        .map(|s| Series {
            label: s.label.clone(),
            color: s.color,
            points: s
                .points
                .iter()
                .copied()
                .filter(|p| p.0 <= zoom_end)
                .collect(),
            dashed: s.dashed,
        })
        .collect();
    let vlabel = format!(" t = {} s", cfg.containment_after);
    let vlines: Vec<(f64, &str)> = if cfg.containment_after <= zoom_end {
        vec![(cfg.containment_after, vlabel.as_str())]
    } else {
        Vec::new()
    };
    panel(
        &bottom,
        &format!("the first {zoom_end} s"),
        "distance (m)",
        &zoomed,
        None,
        &[],
        &vlines,
        (tr.0, zoom_end),
        true,
    )
}

/// The network figure (`LINKS_FIGURE`): message ages and usable in-neighbours per follower.
pub fn draw_links_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    data: &RunData,
    cfg: &PlotConfig,
) -> Result<(), PlotError> {
    d(root.fill(&WHITE))?;
    let t = data.time();
    let max_age = cfg.max_age.unwrap_or(f64::INFINITY);
    let (mut ages, mut heard) = (Vec::new(), Vec::new());
    for (k, f) in data.followers.iter().enumerate() {
        let cols = data.columns_with_prefix(&format!("{f}.age_"));
        if cols.is_empty() {
            continue;
        }
        let (mut oldest, mut usable) = (Vec::new(), Vec::new());
        for (row, &time) in t.iter().enumerate() {
            let held = cols.iter().map(|(_, c)| c[row]).filter(|a| !a.is_nan());
            if let Some(a) = held.clone().reduce(f64::max) {
                oldest.push((time, a));
            }
            usable.push((time, held.filter(|&a| a <= max_age).count() as f64));
        }
        let series = |points: Vec<(f64, f64)>| {
            let (ts, ys): (Vec<f64>, Vec<f64>) = points.into_iter().unzip();
            Series {
                label: display_name(f),
                color: follower_color(k),
                points: decimate(&ts, &ys, MAX_POINTS),
                dashed: false,
            }
        };
        ages.push(series(oldest));
        heard.push(series(usable));
    }
    let (top, bottom) = root.split_vertically(root.dim_in_pixel().1 / 2);
    let tr = t_range(data);
    let bound = format!(" max_age = {max_age} s");
    let hlines: Vec<(f64, &str)> = match cfg.max_age {
        Some(a) => vec![(a, bound.as_str())],
        None => Vec::new(),
    };
    panel(
        &top,
        &format!(
            "age of the oldest message held, per follower — {}",
            cfg.title
        ),
        "age (s)",
        &ages,
        None,
        &hlines,
        &[],
        tr,
        true,
    )?;
    panel(
        &bottom,
        "in-neighbours heard (a message young enough to use)",
        "in-neighbours",
        &heard,
        None,
        &[],
        &[],
        tr,
        true,
    )
}

/// Leader positions at a row.
pub(crate) fn leader_points(data: &RunData, row: usize) -> Result<Vec<Vec3>, PlotError> {
    data.leaders
        .iter()
        .map(|l| {
            Ok(Vec3::new(
                data.of(l, "x")?[row],
                data.of(l, "y")?[row],
                data.of(l, "z")?[row],
            ))
        })
        .collect()
}

/// Fig. 4: 3-D paths with the hull at t = 0, T/2, T (left); top view (right).
pub fn draw_trajectories_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    data: &RunData,
    cfg: &PlotConfig,
) -> Result<(), PlotError> {
    d(root.fill(&WHITE))?;
    let (left, right) = root.split_horizontally(root.dim_in_pixel().0 / 2);
    let n = data.len();
    let rows = [0, n / 2, n - 1];
    let stride = (n / MAX_POINTS).max(1);
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    let mut zs = Vec::new();
    let vehicles: Vec<&String> = data.followers.iter().chain(data.leaders.iter()).collect();
    for v in &vehicles {
        xs.extend_from_slice(data.of(v, "x")?);
        ys.extend_from_slice(data.of(v, "y")?);
        zs.extend_from_slice(data.of(v, "z")?);
    }
    let (x0, x1) = range_of(xs.iter());
    let (y0, y1) = range_of(ys.iter());
    let (z0, z1) = range_of(zs.iter());
    let path = |v: &str| -> Result<Vec<(f64, f64, f64)>, PlotError> {
        let (x, y, z) = (data.of(v, "x")?, data.of(v, "y")?, data.of(v, "z")?);
        let mut p: Vec<(f64, f64, f64)> = (0..n)
            .step_by(stride)
            .chain(std::iter::once(n - 1))
            .map(|i| (x[i], -z[i], y[i]))
            .collect();
        // a vehicle's missing samples (NaN) are left out
        p.retain(|q| q.0.is_finite() && q.1.is_finite() && q.2.is_finite());
        Ok(p)
    };

    // 3-D: plot axes (x, −z, y) so that "up" is up (NED has z down)
    {
        let mut chart = d(ChartBuilder::on(&left)
            .caption(
                format!("Fig. 4 — trajectories in 3-D ({})", cfg.title),
                ("sans-serif", 22),
            )
            .margin(20)
            .margin_left(70)
            .margin_bottom(50)
            .build_cartesian_3d(x0..x1, -z1..-z0, y0..y1))?;
        chart.with_projection(|mut pb| {
            pb.yaw = 0.7;
            pb.pitch = 0.3;
            pb.scale = 0.85;
            pb.into_matrix()
        });
        d(chart
            .configure_axes()
            .light_grid_style(RGBColor(230, 230, 230))
            .max_light_lines(3)
            .label_style(("sans-serif", 14))
            .draw())?;
        for (k, f) in data.followers.iter().enumerate() {
            let c = follower_color(k);
            d(chart.draw_series(LineSeries::new(
                path(f)?,
                ShapeStyle::from(&c).stroke_width(1),
            )))?
            .label(display_name(f))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
        }
        for (j, l) in data.leaders.iter().enumerate() {
            let c = leader_color(j);
            d(chart.draw_series(DashedLineSeries::new(
                path(l)?,
                6,
                4,
                ShapeStyle::from(&c).stroke_width(1),
            )))?
            .label(display_name(l))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
        }
        for (r, &row) in rows.iter().enumerate() {
            let pts = leader_points(data, row)?;
            let hull_color = [
                RGBColor(0, 100, 200),
                RGBColor(200, 120, 0),
                RGBColor(180, 0, 0),
            ][r];
            for (a, b) in hull_edges_3d(&pts) {
                let seg = [pts[a], pts[b]].map(|p| (p.x, -p.z, p.y));
                d(chart.draw_series(LineSeries::new(
                    seg,
                    ShapeStyle::from(&hull_color.mix(0.8)).stroke_width(2),
                )))?;
            }
        }
        d(chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.5))
            .label_font(("sans-serif", 15))
            .draw())?;
        d(left.draw(&Text::new(
            "axes: x (m) → right, −z (m, up; NED z is down), y (m) → depth; hulls at t = 0 (blue), T/2 (orange), T (red)",
            (10, left.dim_in_pixel().1 as i32 - 20),
            ("sans-serif", 14).into_font(),
        )))?;
    }

    // top view
    {
        let mut chart = d(ChartBuilder::on(&right)
            .caption("top view (x–y), hulls at t = 0, T/2, T", ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1))?;
        d(chart
            .configure_mesh()
            .x_desc("x (m, north)")
            .y_desc("y (m, east)")
            .light_line_style(RGBColor(235, 235, 235))
            .label_style(("sans-serif", 16))
            .axis_desc_style(("sans-serif", 18))
            .draw())?;
        for (k, f) in data.followers.iter().enumerate() {
            let c = follower_color(k);
            let p: Vec<(f64, f64)> = path(f)?.into_iter().map(|(x, _, y)| (x, y)).collect();
            d(chart.draw_series(LineSeries::new(p, ShapeStyle::from(&c).stroke_width(1))))?
                .label(display_name(f))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
        }
        for (j, l) in data.leaders.iter().enumerate() {
            let c = leader_color(j);
            let p: Vec<(f64, f64)> = path(l)?.into_iter().map(|(x, _, y)| (x, y)).collect();
            d(chart.draw_series(DashedLineSeries::new(
                p,
                6,
                4,
                ShapeStyle::from(&c).stroke_width(1),
            )))?
            .label(display_name(l))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
        }
        for (r, &row) in rows.iter().enumerate() {
            let pts = leader_points(data, row)?;
            let flat: Vec<(f64, f64)> = pts.iter().map(|p| (p.x, p.y)).collect();
            let mut poly: Vec<(f64, f64)> =
                convex_hull_2d(&flat).into_iter().map(|i| flat[i]).collect();
            if let Some(&first) = poly.first() {
                poly.push(first);
            }
            let hull_color = [
                RGBColor(0, 100, 200),
                RGBColor(200, 120, 0),
                RGBColor(180, 0, 0),
            ][r];
            d(chart.draw_series(LineSeries::new(
                poly,
                ShapeStyle::from(&hull_color).stroke_width(2),
            )))?;
        }
        d(chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.5))
            .label_font(("sans-serif", 15))
            .draw())?;
    }
    Ok(())
}
