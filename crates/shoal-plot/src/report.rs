//! `report.html`: one self-contained page (no network; figures embedded as SVG, the animation
//! as a data URI) with the scenario's settings, the claims table and every figure.

use crate::{PlotError, Rendered};
use std::fmt::Write as _;
use std::path::Path;

/// HTML-escapes text.
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Extra sections a caller may add (e.g. a comparison table).
#[derive(Debug, Clone, Default)]
pub struct ExtraSection {
    /// Heading.
    pub title: String,
    /// Already-escaped HTML body.
    pub html: String,
}

fn base64(bytes: &[u8]) -> String {
    use base64::Engine as _;
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

/// Writes `report.html` into `dir` from `summary` (the run's summary.json), the scenario's
/// settings as TOML text, and the rendered figures (and `fleet.gif` if present in `dir`).
pub fn write_report(
    dir: &Path,
    summary: &serde_json::Value,
    settings_toml: &str,
    figures: &[Rendered],
    extra: &[ExtraSection],
) -> Result<std::path::PathBuf, PlotError> {
    let name = summary["scenario"]["name"].as_str().unwrap_or("run");
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>shoal — {}</title>\n<style>\
         body{{font-family:sans-serif;max-width:1250px;margin:2em auto;color:#222}}\
         table{{border-collapse:collapse}}td,th{{border:1px solid #bbb;padding:3px 8px;text-align:left}}\
         .pass{{color:#070}}.fail{{color:#b00;font-weight:bold}}.info{{color:#666}}\
         pre{{background:#f5f5f5;padding:1em;overflow:auto;max-height:30em}}figure{{margin:2em 0}}\
         svg{{max-width:100%;height:auto}}</style></head><body>\n",
        escape(name)
    );
    let _ = write!(
        h,
        "<h1>shoal run: {}</h1>\n<p>{}</p>\n<p>shoal {} — simulated in {:.2} s wall.</p>\n",
        escape(name),
        escape(summary["scenario"]["description"].as_str().unwrap_or("")),
        escape(summary["shoal_version"].as_str().unwrap_or("?")),
        summary["wall_seconds"].as_f64().unwrap_or(f64::NAN)
    );
    h.push_str("<h2>Claims</h2>\n<table><tr><th>quantity</th><th>expected</th><th>measured</th><th>result</th></tr>\n");
    for row in summary["claims"].as_array().into_iter().flatten() {
        let (class, verdict) = match row["pass"].as_bool() {
            Some(true) => ("pass", "pass"),
            Some(false) => ("fail", "FAIL"),
            None => ("info", "info"),
        };
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td class=\"{class}\">{verdict}</td></tr>",
            escape(row["quantity"].as_str().unwrap_or("")),
            escape(row["expected"].as_str().unwrap_or("")),
            escape(row["measured"].as_str().unwrap_or("")),
        );
    }
    h.push_str("</table>\n");
    for s in extra {
        let _ = write!(h, "<h2>{}</h2>\n{}\n", escape(&s.title), s.html);
    }
    h.push_str("<h2>Figures</h2>\n");
    for f in figures {
        let svg = std::fs::read_to_string(&f.svg).map_err(|e| PlotError::Io {
            path: f.svg.clone(),
            source: e,
        })?;
        let body = match svg.find("<svg") {
            Some(i) => &svg[i..],
            None => svg.as_str(),
        };
        let _ = writeln!(
            h,
            "<figure id=\"{}\">{}<figcaption>{}</figcaption></figure>",
            f.spec.name,
            body,
            escape(f.spec.caption)
        );
    }
    let gif = dir.join("fleet.gif");
    if let Ok(bytes) = std::fs::read(&gif) {
        let _ = writeln!(
            h,
            "<figure id=\"fleet\"><img alt=\"fleet animation\" src=\"data:image/gif;base64,{}\"><figcaption>The fleet and the leaders' hull from above, in a window that follows the leaders.</figcaption></figure>",
            base64(&bytes)
        );
    }
    let _ = write!(
        h,
        "<h2>Scenario</h2>\n<pre>{}</pre>\n</body></html>\n",
        escape(settings_toml)
    );
    let path = dir.join("report.html");
    std::fs::write(&path, h).map_err(|e| PlotError::Io {
        path: path.clone(),
        source: e,
    })?;
    Ok(path)
}
