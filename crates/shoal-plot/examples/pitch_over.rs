//! The pitch-over figure of docs/paper.md from saved runs (`scripts/pitch-over-figure.sh` makes
//! them):
//!
//! ```sh
//! cargo run --release -p shoal-plot --example pitch_over -- \
//!     VEHICLE MUNK TAU_Q_MAX OUT.png LABEL=timeseries.csv [LABEL=timeseries.csv …]
//! ```
//! MUNK is m33 − m11 of the vehicle's true plant (kg).

use shoal_plot::data::RunData;
use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: pitch_over VEHICLE MUNK TAU_Q_MAX OUT.png LABEL=timeseries.csv…";
    if args.len() < 5 {
        return Err(usage.into());
    }
    let munk: f64 = args[1]
        .parse()
        .map_err(|_| format!("MUNK {:?}: {usage}", args[1]))?;
    let tau_q_max: f64 = args[2]
        .parse()
        .map_err(|_| format!("TAU_Q_MAX {:?}: {usage}", args[2]))?;
    let mut runs = Vec::new();
    for a in &args[4..] {
        let (label, path) = a.split_once('=').ok_or(usage)?;
        runs.push((label.to_string(), RunData::from_csv(Path::new(path))?));
    }
    let refs: Vec<(&str, &RunData)> = runs.iter().map(|(l, r)| (l.as_str(), r)).collect();
    shoal_plot::pitch::render_pitch_over(&refs, &args[0], munk, tau_q_max, Path::new(&args[3]))?;
    eprintln!("wrote {}", args[3]);
    Ok(())
}
