//! A saved run read back from `timeseries.csv`: the figures are drawn from this, so that
//! `shoal run` and `shoal plot DIR` render the very same pictures.

use crate::PlotError;
use std::collections::HashMap;
use std::path::Path;

/// The columns of a `timeseries.csv`, by name.
#[derive(Debug, Clone)]
pub struct RunData {
    /// Follower names, in column order.
    pub followers: Vec<String>,
    /// Leader names, in column order.
    pub leaders: Vec<String>,
    time: Vec<f64>,
    columns: HashMap<String, Vec<f64>>,
}

impl RunData {
    /// Reads `timeseries.csv`.
    pub fn from_csv(path: &Path) -> Result<Self, PlotError> {
        let file = std::fs::File::open(path).map_err(|e| PlotError::Io {
            path: path.to_path_buf(),
            source: e,
        })?;
        Self::from_reader(file, path)
    }

    /// Reads CSV text from any reader; `path` is used in error messages.
    pub fn from_reader(reader: impl std::io::Read, path: &Path) -> Result<Self, PlotError> {
        let bad = |what: String| PlotError::BadData {
            path: path.to_path_buf(),
            what,
        };
        let mut rdr = csv::ReaderBuilder::new()
            .has_headers(true)
            .from_reader(reader);
        let header: Vec<String> = rdr
            .headers()
            .map_err(|e| bad(e.to_string()))?
            .iter()
            .map(str::to_string)
            .collect();
        if header.first().map(String::as_str) != Some("time") {
            return Err(bad("the first column must be `time`".into()));
        }
        let mut followers = Vec::new();
        let mut leaders = Vec::new();
        for h in &header {
            if let Some(name) = h.strip_suffix(".ec_norm") {
                followers.push(name.to_string());
            }
        }
        for h in &header {
            if let Some(name) = h.strip_suffix(".psi") {
                if !followers.iter().any(|f| f == name) {
                    leaders.push(name.to_string());
                }
            }
        }
        let mut cols: Vec<Vec<f64>> = vec![Vec::new(); header.len()];
        for (row_no, rec) in rdr.records().enumerate() {
            let rec = rec.map_err(|e| bad(e.to_string()))?;
            if rec.len() != header.len() {
                return Err(bad(format!(
                    "row {} has {} fields, not {}",
                    row_no + 2,
                    rec.len(),
                    header.len()
                )));
            }
            for (c, field) in rec.iter().enumerate() {
                // an empty cell: the follower's data is missing at this step
                if field.is_empty() && c > 0 {
                    cols[c].push(f64::NAN);
                    continue;
                }
                let v: f64 = field.parse().map_err(|_| {
                    bad(format!(
                        "row {}, column {}: {field:?} is not a number",
                        row_no + 2,
                        header[c]
                    ))
                })?;
                cols[c].push(v);
            }
        }
        if cols[0].is_empty() {
            return Err(bad("no rows".into()));
        }
        let mut it = header.into_iter().zip(cols);
        let (_, time) = it.next().expect("time column");
        Ok(RunData {
            followers,
            leaders,
            time,
            columns: it.collect(),
        })
    }

    /// The time column.
    pub fn time(&self) -> &[f64] {
        &self.time
    }

    /// A column by full name (`F1.ec_norm`).
    pub fn column(&self, name: &str) -> Result<&[f64], PlotError> {
        self.columns
            .get(name)
            .map(Vec::as_slice)
            .ok_or_else(|| PlotError::MissingColumn(name.to_string()))
    }

    /// A vehicle's column (`vehicle.suffix`).
    pub fn of(&self, vehicle: &str, suffix: &str) -> Result<&[f64], PlotError> {
        self.column(&format!("{vehicle}.{suffix}"))
    }

    /// The columns whose names start with `prefix`, in name order.
    pub fn columns_with_prefix(&self, prefix: &str) -> Vec<(&str, &[f64])> {
        let mut cols: Vec<(&str, &[f64])> = self
            .columns
            .iter()
            .filter(|(name, _)| name.starts_with(prefix))
            .map(|(name, v)| (name.as_str(), v.as_slice()))
            .collect();
        cols.sort_by(|a, b| a.0.cmp(b.0));
        cols
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.time.len()
    }

    /// Whether there are no rows (never true for a parsed file).
    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }
}

/// Min/max decimation to at most about `max_points` points, keeping every local extreme of each
/// bucket (so peaks and saturation plateaus survive) and both ends.
pub fn decimate(t: &[f64], y: &[f64], max_points: usize) -> Vec<(f64, f64)> {
    let n = t.len().min(y.len());
    if n <= max_points || max_points < 4 {
        return t.iter().copied().zip(y.iter().copied()).take(n).collect();
    }
    let buckets = max_points / 2;
    let mut out = Vec::with_capacity(2 * buckets + 2);
    for b in 0..buckets {
        let lo = b * n / buckets;
        let hi = ((b + 1) * n / buckets).max(lo + 1).min(n);
        let (mut imin, mut imax) = (lo, lo);
        for i in lo..hi {
            if y[i] < y[imin] {
                imin = i;
            }
            if y[i] > y[imax] {
                imax = i;
            }
        }
        let (a, c) = if imin <= imax {
            (imin, imax)
        } else {
            (imax, imin)
        };
        out.push((t[a], y[a]));
        if c != a {
            out.push((t[c], y[c]));
        }
    }
    if out.last().map(|p| p.0) != Some(t[n - 1]) {
        out.push((t[n - 1], y[n - 1]));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimation_keeps_extremes_and_ends() {
        let t: Vec<f64> = (0..10_000).map(|i| i as f64).collect();
        let mut y: Vec<f64> = t.iter().map(|x| (x / 100.0).sin()).collect();
        y[4321] = 50.0;
        y[777] = -50.0;
        let d = decimate(&t, &y, 500);
        assert!(d.len() <= 502);
        assert!(d.contains(&(4321.0, 50.0)));
        assert!(d.contains(&(777.0, -50.0)));
        assert_eq!(d.first().unwrap().0, 0.0);
        assert_eq!(d.last().unwrap().0, 9999.0);
        assert!(d.windows(2).all(|w| w[0].0 < w[1].0));
    }

    #[test]
    fn bad_csv_is_an_error_naming_the_problem() {
        let p = Path::new("x.csv");
        let e = RunData::from_reader("t,a\n1,2\n".as_bytes(), p).unwrap_err();
        assert!(e.to_string().contains("time"));
        let e = RunData::from_reader("time,F1.ec_norm\n0,abc\n".as_bytes(), p).unwrap_err();
        assert!(e.to_string().contains("not a number"), "{e}");
        let d = RunData::from_reader(
            "time,F1.ec_norm,F1.psi,L6.psi\n0,1,0,0\n0.1,0.5,0,0\n".as_bytes(),
            p,
        )
        .unwrap();
        assert_eq!(d.followers, vec!["F1"]);
        assert_eq!(d.leaders, vec!["L6"]);
        assert_eq!(d.of("F1", "ec_norm").unwrap(), &[1.0, 0.5]);
        assert!(d.column("F9.x").is_err());
    }
}
