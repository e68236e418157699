//! The streaming recorder: `timeseries.csv`, one row per recorded step, written as it goes so
//! memory does not grow with the horizon.
//!
//! Columns (stable; documented in README): `time`, then per follower `NAME.` followed by
//! `x y z theta psi` (η), `u v w q r` (ν), `ec_norm` (‖E_c‖), `ee_norm` (‖E_e‖),
//! `tau_u … tau_r` (applied), `tau_cmd_u … tau_cmd_r` (commanded, before saturation),
//! `q_x … q_psi` (true composite disturbance Q, η-space), `qhat_x … qhat_psi` (its estimate ω3),
//! `gamma_norm` (‖γ‖), `hull_distance` (distance of (x, y, z) to the convex hull of the leaders'
//! positions, 0 inside); then per leader `NAME.x NAME.y NAME.z NAME.theta NAME.psi` (φ).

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

/// The column names for these followers and leaders.
pub fn columns(followers: &[String], leaders: &[String]) -> Vec<String> {
    let mut cols = vec!["time".to_string()];
    for f in followers {
        let mut push = |s: &str| cols.push(format!("{f}.{s}"));
        ETA_CHANNELS.iter().for_each(|c| push(c));
        NU_CHANNELS.iter().for_each(|c| push(c));
        push("ec_norm");
        push("ee_norm");
        NU_CHANNELS.iter().for_each(|c| push(&format!("tau_{c}")));
        NU_CHANNELS
            .iter()
            .for_each(|c| push(&format!("tau_cmd_{c}")));
        ETA_CHANNELS.iter().for_each(|c| push(&format!("q_{c}")));
        ETA_CHANNELS.iter().for_each(|c| push(&format!("qhat_{c}")));
        push("gamma_norm");
        push("hull_distance");
    }
    for l in leaders {
        ETA_CHANNELS
            .iter()
            .for_each(|c| cols.push(format!("{l}.{c}")));
    }
    cols
}

/// Writes `timeseries.csv` to any writer (buffer it).
pub struct CsvSink<W: Write> {
    out: W,
}

impl<W: Write> CsvSink<W> {
    /// A CSV sink on `out`.
    pub fn new(out: W) -> Self {
        CsvSink { out }
    }

    /// The writer back.
    pub fn into_inner(self) -> W {
        self.out
    }
}

impl<W: Write> Sink for CsvSink<W> {
    fn begin(&mut self, followers: &[String], leaders: &[String]) -> io::Result<()> {
        writeln!(self.out, "{}", columns(followers, leaders).join(","))
    }

    fn record(&mut self, step: &Recorded) -> io::Result<()> {
        let (t, followers, leaders) = (step.t, step.followers, step.leaders);
        let o = &mut self.out;
        let mut buf = ryu::Buffer::new();
        // ryu writes the shortest representation that reads back to the same f64 (as `{}` does,
        // three times faster); time is rounded to the nanosecond so 0.1-s rows read 12.3
        o.write_all(buf.format((t * 1e9).round() / 1e9).as_bytes())?;
        let mut put = |o: &mut W, v: f64| -> io::Result<()> {
            o.write_all(b",")?;
            o.write_all(buf.format(v).as_bytes())
        };
        for (s, &hull) in followers.iter().zip(step.hull_distance) {
            for &v in s.eta_earth.iter().chain(s.nu_body.iter()) {
                put(o, v)?;
            }
            put(o, s.ec.norm())?;
            put(o, s.ee.norm())?;
            for &v in s
                .tau_applied
                .iter()
                .chain(s.tau_cmd.iter())
                .chain(s.q_true.iter())
                .chain(s.qhat.iter())
            {
                put(o, v)?;
            }
            put(o, s.gamma_norm)?;
            put(o, hull)?;
        }
        for l in leaders {
            for &v in l.phi.iter() {
                put(o, v)?;
            }
        }
        o.write_all(b"\n")
    }

    fn finish(&mut self) -> io::Result<()> {
        self.out.flush()
    }
}
