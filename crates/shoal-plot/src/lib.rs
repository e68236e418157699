//! # shoal-plot — figures, animation and report of a shoal run
//!
//! Everything is drawn from a run's saved `timeseries.csv` ([`data::RunData`]), so `shoal run` and
//! `shoal plot DIR` produce the same pictures. Text is rendered with a bundled DejaVu Sans
//! (Bitstream Vera licence, `fonts/DejaVu-LICENSE.txt`) through plotters' `ab_glyph` backend: no
//! system font or library is needed.

pub mod compare;
pub mod data;
pub mod figures;
pub mod geometry;
pub mod gif;
pub mod pitch;
pub mod report;
pub mod robustness;

use figures::{d, FigureSpec, FIGURES};
use plotters::prelude::*;
use shoal_sim::Scenario;
use std::path::{Path, PathBuf};
use std::sync::Once;

/// Errors of plotting.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The time series is malformed.
    #[error("{}: {what}", path.display())]
    BadData {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
    /// A column the figure needs is absent.
    #[error("timeseries.csv has no column {0:?}")]
    MissingColumn(String),
    /// The drawing backend failed.
    #[error("drawing failed: {0}")]
    Draw(String),
    /// `summary.json` is unreadable.
    #[error("summary.json: {0}")]
    Summary(String),
}

/// What the figures need to know beyond the time series.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotConfig {
    /// Shown in titles.
    pub title: String,
    /// Input bounds per channel.
    pub tau_max: [f64; 5],
    /// Containment claim time (s).
    pub containment_after: f64,
    /// Containment bound, if claimed.
    pub containment_bound: Option<f64>,
    /// Estimation claim time (s).
    pub estimation_after: f64,
    /// Estimation bound, if claimed.
    pub estimation_bound: Option<f64>,
    /// Follower of Fig. 7.
    pub observer_follower: String,
    /// η channel of Fig. 7 (0 = x … 4 = psi).
    pub observer_channel: usize,
    /// The observer claim's (time, bound), marked in Fig. 7 when it is the claimed channel.
    pub observer_claim: Option<(f64, f64)>,
    /// Write `fleet.gif`.
    pub gif: bool,
    /// The network's age limit (s), marked in the network figure.
    pub max_age: Option<f64>,
}

impl PlotConfig {
    /// From a scenario: its claims set the marked times and bounds; Fig. 7 shows the claimed
    /// observer channel, or the first follower's x channel.
    pub fn from_scenario(s: &Scenario) -> Self {
        let cl = &s.claims;
        let tau = s.controller.tau_max;
        let (observer_follower, observer_channel, observer_claim) = match &cl.observer {
            Some(o) => (
                o.follower.clone(),
                shoal_sim::scenario::channel_index(&o.channel).unwrap_or(0),
                Some((o.after, o.bound)),
            ),
            None => (
                s.followers
                    .first()
                    .map(|f| f.name.clone())
                    .unwrap_or_default(),
                0,
                None,
            ),
        };
        PlotConfig {
            title: s.name.clone(),
            tau_max: [tau[0], tau[1], tau[2], tau[3], tau[4]],
            containment_after: cl.containment_time(),
            containment_bound: cl.containment_bound,
            estimation_after: cl.estimation_time(),
            estimation_bound: cl.estimation_bound,
            observer_follower,
            observer_channel,
            observer_claim,
            gif: true,
            max_age: s.communication.as_ref().and_then(|c| c.max_age),
        }
    }
}

static FONT: Once = Once::new();

/// Registers the bundled font as plotters' "sans-serif" (once per process).
pub fn register_fonts() {
    FONT.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../fonts/DejaVuSans.ttf");
        // cannot fail for the bundled file; a failure would only leave text unrendered
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, bytes);
        let _ = plotters::style::register_font("sans-serif", FontStyle::Bold, bytes);
    });
}

fn draw_spec<DB: DrawingBackend>(
    spec: &FigureSpec,
    root: &plotters::drawing::DrawingArea<DB, plotters::coord::Shift>,
    data: &data::RunData,
    cfg: &PlotConfig,
) -> Result<(), PlotError> {
    match spec.name {
        "fig4_trajectories" => figures::draw_trajectories_figure(root, data, cfg),
        "fig5_containment_error" => figures::draw_error_figure(root, data, cfg, false),
        "fig6_estimation_error" => figures::draw_error_figure(root, data, cfg, true),
        "fig7_disturbance_observer" => figures::draw_observer_figure(root, data, cfg),
        "fig8_control_inputs" => figures::draw_inputs_figure(root, data, cfg),
        "hull_distance" => figures::draw_hull_figure(root, data, cfg),
        "links" => figures::draw_links_figure(root, data, cfg),
        other => Err(PlotError::Draw(format!("unknown figure {other}"))),
    }
}

/// A rendered figure.
#[derive(Debug, Clone, PartialEq)]
pub struct Rendered {
    /// The spec.
    pub spec: FigureSpec,
    /// The PNG.
    pub png: PathBuf,
    /// The SVG.
    pub svg: PathBuf,
}

/// Renders every figure of [`FIGURES`] as PNG and SVG into `dir`, and `fleet.gif` if asked.
pub fn render_all(
    data: &data::RunData,
    cfg: &PlotConfig,
    dir: &Path,
) -> Result<Vec<Rendered>, PlotError> {
    register_fonts();
    let mut out = Vec::new();
    let network = data
        .followers
        .iter()
        .any(|f| !data.columns_with_prefix(&format!("{f}.age_")).is_empty());
    let specs = FIGURES
        .iter()
        .chain(network.then_some(&figures::LINKS_FIGURE));
    for spec in specs {
        let png = dir.join(format!("{}.png", spec.name));
        let svg = dir.join(format!("{}.svg", spec.name));
        {
            let root = BitMapBackend::new(&png, spec.size).into_drawing_area();
            draw_spec(spec, &root, data, cfg)?;
            d(root.present())?;
        }
        {
            let root = SVGBackend::new(&svg, spec.size).into_drawing_area();
            draw_spec(spec, &root, data, cfg)?;
            d(root.present())?;
        }
        for p in [&png, &svg] {
            if !p.exists() {
                return Err(PlotError::Draw(format!("{} was not written", p.display())));
            }
        }
        out.push(Rendered {
            spec: *spec,
            png,
            svg,
        });
    }
    if cfg.gif {
        gif::render_gif(data, cfg, &dir.join("fleet.gif"))?;
    }
    Ok(out)
}
