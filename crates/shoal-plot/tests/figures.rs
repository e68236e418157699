//! Every figure is written, is a valid PNG/SVG of the expected size, and is not blank, for the
//! paper scenario and for a fleet with other numbers of followers and leaders (whose leaders are
//! collinear: a degenerate hull).

use shoal_plot::data::RunData;
use shoal_plot::figures::FIGURES;
use shoal_plot::{render_all, report, PlotConfig};
use shoal_sim::recorder::CsvSink;
use shoal_sim::{run, Scenario};
use std::collections::HashSet;
use std::io::BufWriter;
use std::path::Path;

fn simulate(s: &Scenario, dir: &Path) -> serde_json::Value {
    let v = s.validate().unwrap();
    let file = std::fs::File::create(dir.join("timeseries.csv")).unwrap();
    let mut sink = CsvSink::new(BufWriter::new(file));
    let m = run(&v, &mut sink, &mut |_, _| {}).unwrap();
    drop(sink);
    let rows = shoal_sim::metrics::claims_table(&v, &m);
    serde_json::json!({ "scenario": s, "claims": rows, "metrics": m, "wall_seconds": 0.1, "shoal_version": "test" })
}

fn check_png(path: &Path, size: (u32, u32)) {
    let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), size, "{}", path.display());
    let bytes = &buf[..info.buffer_size()];
    let px = info.color_type.samples();
    let colours: HashSet<&[u8]> = bytes.chunks(px).collect();
    assert!(
        colours.len() > 20,
        "{} looks blank: {} colours",
        path.display(),
        colours.len()
    );
    let non_white = bytes
        .chunks(px)
        .filter(|p| p.iter().take(3).any(|&c| c < 200))
        .count();
    assert!(
        non_white * 50 > bytes.len() / px,
        "{}: only {non_white} drawn pixels",
        path.display()
    );
}

fn check_svg(path: &Path, size: (u32, u32), must_contain: &[&str]) {
    let text = std::fs::read_to_string(path).unwrap();
    assert!(text.contains("<svg"), "{}", path.display());
    assert!(
        text.contains(&format!("width=\"{}\"", size.0)),
        "{}",
        path.display()
    );
    assert!(
        text.contains(&format!("height=\"{}\"", size.1)),
        "{}",
        path.display()
    );
    assert!(
        text.matches("<polyline").count() >= 3,
        "{} has no series",
        path.display()
    );
    for needle in must_contain {
        assert!(text.contains(needle), "{} lacks {needle:?}", path.display());
    }
}

fn render_and_check(s: &Scenario, followers: &[&str], leaders: &[&str]) {
    render_edited_and_check(s, followers, leaders, |csv| csv)
}

/// [`render_and_check`] on the run's CSV as `edit` leaves it.
fn render_edited_and_check(
    s: &Scenario,
    followers: &[&str],
    leaders: &[&str],
    edit: impl Fn(String) -> String,
) {
    let dir = tempfile::tempdir().unwrap();
    let summary = simulate(s, dir.path());
    let csv = dir.path().join("timeseries.csv");
    std::fs::write(&csv, edit(std::fs::read_to_string(&csv).unwrap())).unwrap();
    let data = RunData::from_csv(&dir.path().join("timeseries.csv")).unwrap();
    assert_eq!(data.followers.len(), followers.len());
    assert_eq!(data.leaders.len(), leaders.len());
    let cfg = PlotConfig::from_scenario(s);
    let figs = render_all(&data, &cfg, dir.path()).unwrap();
    assert_eq!(figs.len(), FIGURES.len());
    for f in &figs {
        check_png(&f.png, f.spec.size);
        let mut needles: Vec<&str> = followers.to_vec();
        if f.spec.name == "fig4_trajectories" {
            needles.extend_from_slice(leaders);
        }
        if f.spec.name == "fig8_control_inputs" {
            needles.push("±τ_max");
        }
        if f.spec.name == "fig7_disturbance_observer" {
            needles = vec!["ω3"];
        }
        check_svg(&f.svg, f.spec.size, &needles);
        let svg = std::fs::read_to_string(&f.svg).unwrap();
        assert!(!svg.contains("NaN"), "{} draws a NaN", f.svg.display());
    }
    let gif = std::fs::read(dir.path().join("fleet.gif")).unwrap();
    assert_eq!(&gif[..6], b"GIF89a");
    assert!(gif.len() < 2_000_000, "fleet.gif is {} bytes", gif.len());

    let html =
        report::write_report(dir.path(), &summary, &s.to_toml().unwrap(), &figs, &[]).unwrap();
    let html = std::fs::read_to_string(html).unwrap();
    for f in &figs {
        assert!(html.contains(&format!("<figure id=\"{}\">", f.spec.name)));
    }
    assert!(html.matches("<svg").count() >= FIGURES.len());
    assert!(html.contains("data:image/gif;base64,"));
    assert!(html.contains("<td>max |τ|, all followers, whole run</td>"));
    assert!(
        !html.contains("src=\"http") && !html.contains("href=\"http"),
        "report must not load anything"
    );
}

#[test]
fn paper_scenario_figures() {
    let mut s = Scenario::paper();
    s.simulation.horizon = 12.0;
    render_and_check(
        &s,
        &["F#1", "F#2", "F#3", "F#4", "F#5"],
        &["L#6", "L#7", "L#8", "L#9"],
    );
}

#[test]
fn other_fleet_with_collinear_leaders() {
    // 3 followers, 2 leaders: the "hull" is a segment
    let text = shoal_sim::PAPER_TOML;
    let mut s = Scenario::from_toml(text).unwrap();
    s.name = "pair".into();
    s.simulation.horizon = 8.0;
    s.leaders.truncate(2);
    s.followers.truncate(3);
    s.claims = Default::default();
    s.graph.edges = vec![
        "F1 <- L6".into(),
        "F2 <- F1, L7".into(),
        "F3 <- F2, F1".into(),
    ];
    render_and_check(&s, &["F#1", "F#2", "F#3"], &["L#6", "L#7"]);
}

#[test]
fn a_follower_whose_data_goes_missing_is_drawn_without_its_gap() {
    // F3's cells empty from t = 6 s on, as a fleet writes them for a vehicle lost mid-run
    let mut s = Scenario::paper();
    s.simulation.horizon = 12.0;
    let blank = |csv: String| {
        let mut lines = csv.lines();
        let header = lines.next().unwrap().to_string();
        let f3: Vec<bool> = header.split(',').map(|h| h.starts_with("F3.")).collect();
        let mut out = header.clone() + "\n";
        let mut blanked = 0;
        for line in lines {
            let t: f64 = line.split(',').next().unwrap().parse().unwrap();
            let cells: Vec<&str> = line
                .split(',')
                .zip(&f3)
                .map(|(c, &mine)| if mine && t >= 6.0 { "" } else { c })
                .collect();
            blanked += usize::from(t >= 6.0);
            out += &(cells.join(",") + "\n");
        }
        assert!(blanked > 50, "{blanked} rows blanked");
        out
    };
    render_edited_and_check(
        &s,
        &["F#1", "F#2", "F#3", "F#4", "F#5"],
        &["L#6", "L#7", "L#8", "L#9"],
        blank,
    );
    // the reader gives NaN for an empty cell, and only for it
    let dir = tempfile::tempdir().unwrap();
    simulate(&s, dir.path());
    let csv = dir.path().join("timeseries.csv");
    std::fs::write(&csv, blank(std::fs::read_to_string(&csv).unwrap())).unwrap();
    let data = RunData::from_csv(&csv).unwrap();
    let x3 = data.of("F3", "x").unwrap();
    let x1 = data.of("F1", "x").unwrap();
    let late = data.time().iter().filter(|&&t| t >= 6.0).count();
    assert_eq!(x3.iter().filter(|v| v.is_nan()).count(), late);
    assert!(x1.iter().all(|v| v.is_finite()));
}

#[test]
fn names_without_digits_are_shown_as_given() {
    assert_eq!(shoal_plot::figures::display_name("F12"), "F#12");
    assert_eq!(shoal_plot::figures::display_name("L6"), "L#6");
    assert_eq!(shoal_plot::figures::display_name("alpha"), "alpha");
    assert_eq!(shoal_plot::figures::display_name("F"), "F");
    assert_eq!(shoal_plot::figures::display_name("Fx1"), "Fx1");
}
