//! The streaming recorder: `timeseries.csv`, one row per recorded step, written as it goes so
//! memory does not grow with the horizon.
//!
//! Columns (stable; documented in docs/outputs.md): `time`, then per follower `NAME.` followed by
//! `x y z theta psi` (η), `u v w q r` (ν), `ec_norm` (‖E_c‖), `ee_norm` (‖E_e‖),
//! `tau_u … tau_r` (applied), `tau_cmd_u … tau_cmd_r` (commanded, before saturation),
//! `q_x … q_psi` (true composite disturbance Q, η-space), `qhat_x … qhat_psi` (its estimate ω3),
//! `gamma_norm` (‖γ‖), `hull_distance` (distance of (x, y, z) to the convex hull of the leaders'
//! positions, 0 inside), and, on a network other than the ideal one, `age_SENDER` per
//! in-neighbour (the age of the newest message held, s); then per leader `NAME.x NAME.y NAME.z
//! NAME.theta NAME.psi` (φ).

use crate::fleet::FollowerSample;
use shoal_core::leader::LeaderState;
use shoal_core::{ETA_CHANNELS, NU_CHANNELS};
use std::io::{self, Write};

/// One recorded step, as handed to a [`Sink`].
#[derive(Debug, Clone, Copy)]
pub struct Recorded<'a> {
    /// Simulated time.
    pub t: f64,
    /// Per follower.
    pub followers: &'a [FollowerSample],
    /// Per leader.
    pub leaders: &'a [LeaderState],
    /// Per follower: distance of its position to the convex hull of the leaders' positions (m).
    pub hull_distance: &'a [f64],
    /// Per follower, per in-edge (graph order), flattened: the age (s) of the newest message
    /// held; empty on the ideal network.
    pub link_ages: &'a [f64],
    /// Per follower: whether its data is missing at this step (a networked vehicle lost, not
    /// heard from since); empty when every follower's data is there. A sink writes such a
    /// follower's cells empty.
    pub absent: &'a [bool],
}

impl Recorded<'_> {
    /// Whether follower k's data is missing at this step.
    #[inline]
    pub fn is_absent(&self, k: usize) -> bool {
        self.absent.get(k).copied().unwrap_or(false)
    }
}

/// Where recorded steps go.
pub trait Sink {
    /// Called once before the first row with the follower and leader names.
    fn begin(&mut self, followers: &[String], leaders: &[String]) -> io::Result<()>;
    /// One recorded step.
    fn record(&mut self, step: &Recorded) -> io::Result<()>;
    /// Called after the last row.
    fn finish(&mut self) -> io::Result<()>;
}

/// A boxed sink is a sink (to choose a chain of sinks at run time).
impl<S: Sink + ?Sized> Sink for Box<S> {
    fn begin(&mut self, followers: &[String], leaders: &[String]) -> io::Result<()> {
        (**self).begin(followers, leaders)
    }
    fn record(&mut self, step: &Recorded) -> io::Result<()> {
        (**self).record(step)
    }
    fn finish(&mut self) -> io::Result<()> {
        (**self).finish()
    }
}

/// A sink that records nothing (metrics only).
pub struct NullSink;

impl Sink for NullSink {
    fn begin(&mut self, _: &[String], _: &[String]) -> io::Result<()> {
        Ok(())
    }
    fn record(&mut self, _: &Recorded) -> io::Result<()> {
        Ok(())
    }
    fn finish(&mut self) -> io::Result<()> {
        Ok(())
    }
}

/// A group of `timeseries.csv` columns, selectable with `shoal run --columns`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColumnGroup {
    /// `x y z theta psi`
    Eta,
    /// `u v w q r`
    Nu,
    /// `ec_norm ee_norm`
    Errors,
    /// `tau_u … tau_r`
    Tau,
    /// `tau_cmd_u … tau_cmd_r`
    TauCmd,
    /// `q_x … q_psi`
    Q,
    /// `qhat_x … qhat_psi`
    Qhat,
    /// `gamma_norm`
    Gamma,
    /// `hull_distance`
    Hull,
    /// `age_SENDER` per in-neighbour (a network other than the ideal one)
    Links,
    /// the leaders' `x y z theta psi`
    Leaders,
}

impl ColumnGroup {
    /// Every group, in file order.
    pub const ALL: [ColumnGroup; 11] = [
        ColumnGroup::Eta,
        ColumnGroup::Nu,
        ColumnGroup::Errors,
        ColumnGroup::Tau,
        ColumnGroup::TauCmd,
        ColumnGroup::Q,
        ColumnGroup::Qhat,
        ColumnGroup::Gamma,
        ColumnGroup::Hull,
        ColumnGroup::Links,
        ColumnGroup::Leaders,
    ];

    /// The groups written by default: all but `links`, which only a network other than the
    /// ideal one has (a run adds it there).
    pub const DEFAULT: [ColumnGroup; 10] = [
        ColumnGroup::Eta,
        ColumnGroup::Nu,
        ColumnGroup::Errors,
        ColumnGroup::Tau,
        ColumnGroup::TauCmd,
        ColumnGroup::Q,
        ColumnGroup::Qhat,
        ColumnGroup::Gamma,
        ColumnGroup::Hull,
        ColumnGroup::Leaders,
    ];

    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            ColumnGroup::Eta => "eta",
            ColumnGroup::Nu => "nu",
            ColumnGroup::Errors => "errors",
            ColumnGroup::Tau => "tau",
            ColumnGroup::TauCmd => "tau_cmd",
            ColumnGroup::Q => "q",
            ColumnGroup::Qhat => "qhat",
            ColumnGroup::Gamma => "gamma",
            ColumnGroup::Hull => "hull",
            ColumnGroup::Links => "links",
            ColumnGroup::Leaders => "leaders",
        }
    }

    /// Parses a comma-separated list (`eta,errors,tau`).
    pub fn parse_list(list: &str) -> Result<Vec<ColumnGroup>, UnknownColumnGroup> {
        list.split(',')
            .map(|n| {
                let n = n.trim();
                ColumnGroup::ALL
                    .iter()
                    .copied()
                    .find(|g| g.name() == n)
                    .ok_or_else(|| UnknownColumnGroup(n.to_string()))
            })
            .collect()
    }
}

/// A name that is not a [`ColumnGroup`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown column group {0:?}; known: {known}", known = ColumnGroup::ALL.map(|g| g.name()).join(", "))]
pub struct UnknownColumnGroup(pub String);

/// The column names for these followers and leaders (the default groups).
pub fn columns(followers: &[String], leaders: &[String]) -> Vec<String> {
    columns_of(followers, leaders, &ColumnGroup::DEFAULT, &[])
}

/// The column names of the chosen groups, in file order; `senders[k]` names follower k's
/// in-neighbours in graph order (the `links` group; may be empty without it).
pub fn columns_of(
    followers: &[String],
    leaders: &[String],
    groups: &[ColumnGroup],
    senders: &[Vec<String>],
) -> Vec<String> {
    let has = |g| groups.contains(&g);
    let mut cols = vec!["time".to_string()];
    // `owner.prefix_channel`, each name built once (not through `format!`: a fleet of 10 000
    // followers has 600 000 of them)
    let name = |owner: &str, prefix: &str, channel: &str| {
        let mut s = String::with_capacity(owner.len() + 1 + prefix.len() + channel.len());
        s.extend([owner, ".", prefix, channel]);
        s
    };
    for (k, f) in followers.iter().enumerate() {
        let mut push = |prefix: &str, channels: &[&str]| {
            cols.extend(channels.iter().map(|c| name(f, prefix, c)));
        };
        if has(ColumnGroup::Eta) {
            push("", &ETA_CHANNELS);
        }
        if has(ColumnGroup::Nu) {
            push("", &NU_CHANNELS);
        }
        if has(ColumnGroup::Errors) {
            push("", &["ec_norm", "ee_norm"]);
        }
        if has(ColumnGroup::Tau) {
            push("tau_", &NU_CHANNELS);
        }
        if has(ColumnGroup::TauCmd) {
            push("tau_cmd_", &NU_CHANNELS);
        }
        if has(ColumnGroup::Q) {
            push("q_", &ETA_CHANNELS);
        }
        if has(ColumnGroup::Qhat) {
            push("qhat_", &ETA_CHANNELS);
        }
        if has(ColumnGroup::Gamma) {
            push("", &["gamma_norm"]);
        }
        if has(ColumnGroup::Hull) {
            push("", &["hull_distance"]);
        }
        if has(ColumnGroup::Links) {
            for s in senders.get(k).map_or(&[][..], |v| v.as_slice()) {
                push("age_", &[s.as_str()]);
            }
        }
    }
    if has(ColumnGroup::Leaders) {
        for l in leaders {
            cols.extend(ETA_CHANNELS.iter().map(|c| name(l, "", c)));
        }
    }
    cols
}

/// Writes `timeseries.csv` to any writer (buffer it).
pub struct CsvSink<W: Write> {
    out: W,
    groups: [bool; 11],
    /// Per follower, its in-neighbours' names (the `links` group).
    senders: Vec<Vec<String>>,
    /// The row being written (reused).
    row: Vec<u8>,
    /// Per follower, where its message ages end in a row's ages.
    age_ends: Vec<usize>,
    /// A large fleet's row, formatted in parts on rayon's pool (reused).
    parts: Vec<Vec<u8>>,
}

/// From this many followers a row is formatted on rayon's pool (when the caller is on it).
const PARALLEL_ROW_FOLLOWERS: usize = 256;
/// Followers per part of a row formatted in parallel.
const FOLLOWERS_PER_PART: usize = 128;

/// Writes numbers in their shortest round-trip decimal form (the fewest digits that read back
/// to the same f64, as `{}` does): Żmij's algorithm (the `zmij` crate, serde_json's), 1.5×
/// as fast as ryu's on this project's values, with its exponents written as ryu writes them,
/// without a `+` (`1e16`, `2.5e-8`), so the files are the same byte for byte.
#[derive(Default)]
struct Decimal(zmij::Buffer);

impl Decimal {
    /// Magnitudes from which zmij writes an exponent with its sign (`1e+16`).
    const PLUS_FROM: f64 = 1e16;

    /// Appends a comma if `comma` (a cell), then v.
    #[inline]
    fn write_after(&mut self, o: &mut Vec<u8>, comma: bool, v: f64) {
        let s = self.0.format(v).as_bytes();
        if v.abs() >= Self::PLUS_FROM {
            if let Some(plus) = s.iter().position(|&b| b == b'+') {
                o.extend_from_slice(&b","[..usize::from(comma)]);
                o.extend_from_slice(&s[..plus]);
                o.extend_from_slice(&s[plus + 1..]);
                return;
            }
        }
        // `CELL` commas grown at once, the number put in after the first if `comma` by
        // fixed-size copies, then cut to its length: appending each number's few bytes with
        // `extend_from_slice` was a call to memcpy per number, a fifth of a row's instructions
        let at = o.len() + usize::from(comma);
        o.extend_from_slice(&[b','; CELL]);
        if copy_short(&mut o[at..], s) {
            o.truncate(at + s.len());
        } else {
            o.truncate(at);
            o.extend_from_slice(s);
        }
    }

    /// Appends v.
    #[inline]
    fn write(&mut self, o: &mut Vec<u8>, v: f64) {
        self.write_after(o, false, v);
    }
}

/// The longest number [`Decimal`] writes, 24 bytes (`-2.2250738585072014e-308`), and its comma:
/// the most bytes of one CSV cell.
const CELL: usize = 25;

/// `,v` with v in its shortest round-trip form.
#[inline]
fn put(o: &mut Vec<u8>, buf: &mut Decimal, v: f64) {
    buf.write_after(o, true, v);
}

/// Copies `src` to the start of `dst` by two overlapping copies of a fixed size (16, 8 or 4
/// bytes, or byte by byte below 4), which compile to a few moves; false (nothing copied)
/// when `src` is longer than 24 bytes or than `dst`.
#[inline(always)]
fn copy_short(dst: &mut [u8], src: &[u8]) -> bool {
    let n = src.len();
    if n > 24 || n > dst.len() {
        return false;
    }
    if n >= 16 {
        dst[..16].copy_from_slice(&src[..16]);
        dst[n - 16..n].copy_from_slice(&src[n - 16..]);
    } else if n >= 8 {
        dst[..8].copy_from_slice(&src[..8]);
        dst[n - 8..n].copy_from_slice(&src[n - 8..]);
    } else if n >= 4 {
        dst[..4].copy_from_slice(&src[..4]);
        dst[n - 4..n].copy_from_slice(&src[n - 4..]);
    } else {
        for (d, s) in dst.iter_mut().zip(src) {
            *d = *s;
        }
    }
    true
}

/// What a follower's cells of one row are made of.
struct Cells<'a> {
    groups: [bool; 11],
    step: &'a Recorded<'a>,
    age_ends: &'a [usize],
}

impl Cells<'_> {
    /// Follower k's cells, each after a comma.
    fn of(&self, o: &mut Vec<u8>, buf: &mut Decimal, k: usize) {
        let [eta, nu, errors, tau, tau_cmd, q, qhat, gamma, hull_on, links_on, _] = self.groups;
        let (s, hull) = (&self.step.followers[k], self.step.hull_distance[k]);
        let ages = &self.step.link_ages
            [k.checked_sub(1).map_or(0, |j| self.age_ends[j])..self.age_ends[k]];
        if self.step.is_absent(k) {
            // the follower's data is missing: its cells are empty, its ages skipped
            let cells = 5 * (u8::from(eta) + u8::from(nu)) as usize
                + 2 * usize::from(errors)
                + 5 * [tau, tau_cmd, q, qhat].iter().filter(|&&on| on).count()
                + usize::from(gamma)
                + usize::from(hull_on)
                + if links_on { ages.len() } else { 0 };
            o.extend(std::iter::repeat(b',').take(cells));
            return;
        }
        for (on, v) in [(eta, &s.vehicle.eta_earth), (nu, &s.vehicle.nu_body)] {
            if on {
                for &x in v.iter() {
                    put(o, buf, x);
                }
            }
        }
        if errors {
            put(o, buf, s.ec.norm());
            put(o, buf, s.ee.norm());
        }
        for (on, v) in [
            (tau, &s.vehicle.tau_applied),
            (tau_cmd, &s.vehicle.tau_cmd),
            (q, &s.vehicle.q_true),
            (qhat, &s.vehicle.qhat),
        ] {
            if on {
                for &x in v.iter() {
                    put(o, buf, x);
                }
            }
        }
        if gamma {
            put(o, buf, s.vehicle.gamma_norm);
        }
        if hull_on {
            put(o, buf, hull);
        }
        if links_on {
            for &a in ages {
                put(o, buf, a);
            }
        }
    }
}

impl<W: Write> CsvSink<W> {
    /// A CSV sink on `out` with the default columns.
    pub fn new(out: W) -> Self {
        Self::with_columns(out, &ColumnGroup::DEFAULT)
    }

    /// A CSV sink writing only the chosen column groups.
    pub fn with_columns(out: W, groups: &[ColumnGroup]) -> Self {
        let mut g = [false; 11];
        for (i, grp) in ColumnGroup::ALL.iter().enumerate() {
            g[i] = groups.contains(grp);
        }
        CsvSink {
            out,
            groups: g,
            senders: Vec::new(),
            row: Vec::new(),
            age_ends: Vec::new(),
            parts: Vec::new(),
        }
    }

    /// Names the in-neighbours of every follower, in graph order, for the `links` group.
    pub fn with_senders(mut self, senders: Vec<Vec<String>>) -> Self {
        self.senders = senders;
        self
    }

    /// The writer back.
    pub fn into_inner(self) -> W {
        self.out
    }

    fn chosen(&self) -> Vec<ColumnGroup> {
        ColumnGroup::ALL
            .iter()
            .zip(self.groups)
            .filter(|(_, on)| *on)
            .map(|(g, _)| *g)
            .collect()
    }
}

impl<W: Write> Sink for CsvSink<W> {
    fn begin(&mut self, followers: &[String], leaders: &[String]) -> io::Result<()> {
        let groups = self.chosen();
        let columns = columns_of(followers, leaders, &groups, &self.senders);
        // room for the longest row (`CELL` bytes a number), so that recording allocates
        // nothing once begun
        let n = followers.len();
        self.row.reserve(columns.len() * CELL + 1);
        self.age_ends.reserve(n);
        if n >= PARALLEL_ROW_FOLLOWERS {
            let per_follower = (columns.len() - 1) / n.max(1)
                + self.senders.iter().map(Vec::len).max().unwrap_or(0);
            self.parts.resize_with(n.div_ceil(FOLLOWERS_PER_PART), || {
                Vec::with_capacity(FOLLOWERS_PER_PART * per_follower * CELL)
            });
        }
        writeln!(self.out, "{}", columns.join(","))
    }

    fn record(&mut self, step: &Recorded) -> io::Result<()> {
        let n = step.followers.len().min(step.hull_distance.len());
        // each follower's message ages: the next as many as it has senders (fewer where the
        // slice ends)
        self.age_ends.clear();
        let mut end = 0;
        for k in 0..n {
            end += self
                .senders
                .get(k)
                .map_or(0, Vec::len)
                .min(step.link_ages.len() - end);
            self.age_ends.push(end);
        }
        let mut buf = Decimal::default();
        // time is rounded to the nanosecond so 0.1-s rows read 12.3
        let mut row = std::mem::take(&mut self.row);
        row.clear();
        buf.write(&mut row, (step.t * 1e9).round() / 1e9);
        let cells = Cells {
            groups: self.groups,
            step,
            age_ends: &self.age_ends,
        };
        if crate::fleet::spread_over_the_pool(n, PARALLEL_ROW_FOLLOWERS) {
            // a large fleet's step loop runs on rayon's pool (its other threads would wait for
            // this one): each task formats a run of followers, written in order
            use rayon::prelude::*;
            self.out.write_all(&row)?;
            self.parts
                .resize_with(n.div_ceil(FOLLOWERS_PER_PART), Vec::new);
            self.parts.par_iter_mut().enumerate().for_each(|(c, part)| {
                part.clear();
                let mut buf = Decimal::default();
                let from = c * FOLLOWERS_PER_PART;
                (from..n.min(from + FOLLOWERS_PER_PART)).for_each(|k| cells.of(part, &mut buf, k));
            });
            for part in &self.parts {
                self.out.write_all(part)?;
            }
            row.clear();
        } else {
            (0..n).for_each(|k| cells.of(&mut row, &mut buf, k));
        }
        let [.., leaders_on] = self.groups;
        if leaders_on {
            for l in step.leaders {
                for &v in l.phi.iter() {
                    put(&mut row, &mut buf, v);
                }
            }
        }
        row.push(b'\n');
        let written = self.out.write_all(&row);
        self.row = row;
        written
    }

    fn finish(&mut self) -> io::Result<()> {
        self.out.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::Decimal;
    use rand::{Rng, SeedableRng};

    /// Every number is written as ryu writes it: random bit patterns (every exponent,
    /// subnormals, NaN, ±∞), values of every decade from 1e−20 to 1e20, and the neighbours of
    /// the magnitudes where the notation changes (1e−5, 1e16 and their f64 neighbours).
    #[test]
    fn numbers_are_written_as_ryu_writes_them() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut values: Vec<f64> = (0..200_000).map(|_| f64::from_bits(rng.gen())).collect();
        values.extend((0..200_000).map(|i| {
            let decade = 10f64.powi(i % 41 - 20);
            (rng.gen::<f64>() - 0.5) * decade
        }));
        for edge in [1e-5, 1e-4, 1e15, 1e16, 1e17, 5e-324, f64::MAX] {
            let bits = f64::to_bits(edge);
            for b in bits.saturating_sub(3)..=bits + 3 {
                values.extend([f64::from_bits(b), -f64::from_bits(b)]);
            }
        }
        values.extend([
            0.0,
            -0.0,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            0.1,
            12.3,
        ]);
        // 10.5, 100.5, …: numbers of every length from four characters on
        values.extend((1..16).flat_map(|d| [10f64.powi(d) + 0.5, -10f64.powi(d) - 0.5]));
        let (mut ours, mut ryu) = (Decimal::default(), ryu::Buffer::new());
        let (mut with_exponent, mut lengths) = (0, [0usize; 25]);
        for v in values {
            let want = ryu.format(v);
            let mut o = Vec::new();
            ours.write(&mut o, v);
            assert_eq!(std::str::from_utf8(&o).unwrap(), want, "{v:e}");
            // after other bytes (a row's time after nothing, a number after a cell)
            let mut o = b"7".to_vec();
            ours.write(&mut o, v);
            assert_eq!(
                std::str::from_utf8(&o).unwrap(),
                format!("7{want}"),
                "{v:e}"
            );
            with_exponent += usize::from(want.contains('e'));
            // a cell after others: its comma and the same digits, whatever their length
            let mut cell = b"12.5".to_vec();
            super::put(&mut cell, &mut ours, v);
            assert_eq!(std::str::from_utf8(&cell).unwrap(), format!("12.5,{want}"));
            lengths[want.len()] += 1;
        }
        // every length a number is written in, from "0.0" to 24 characters
        assert!(lengths[3..=24].iter().all(|&n| n > 0), "{lengths:?}");
        assert!(
            with_exponent > 100_000,
            "{with_exponent} exponent forms compared"
        );
    }
}
