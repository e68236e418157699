//! The wire format: every message is an [`Envelope`] — schema version, sender, the sender's
//! incarnation (a new one each time its process starts), per-sender sequence number, payload —
//! encoded with postcard (compact, varint, serde). Decoding never panics: any input is either a
//! message or a typed [`DecodeError`].

//!
//! The schema is this file alone: it depends on no runtime type of the project (conversions to
//! the simulator's types live in the crate's `convert` module), so that changing the runtime
//! cannot change the protocol by accident. docs/network.md documents it for other
//! implementations.

use crate::stats::{Latency, LinkReport};
use serde::{Deserialize, Serialize};

/// The schema version this build writes and accepts.
pub const SCHEMA_VERSION: u16 = 3;

/// Messages larger than this are refused before decoding (bytes).
pub const MAX_MESSAGE_BYTES: usize = 64 * 1024;

/// A leader's broadcast: φ and φ̇ at step `step` (time t).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LeaderMsg {
    /// Step index n.
    pub step: u64,
    /// Time t_n (s).
    pub t: f64,
    /// φ.
    pub phi: [f64; 5],
    /// φ̇.
    pub phi_dot: [f64; 5],
    /// φ̈, for receivers that predict a message forward over its age (zeros otherwise).
    pub phi_ddot: [f64; 5],
}

/// A follower's broadcast: its estimate at step `step`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EstimateMsg {
    /// Step index n.
    pub step: u64,
    /// Time t_n (s).
    pub t: f64,
    /// x̂1.
    pub xhat1: [f64; 5],
    /// x̂2.
    pub xhat2: [f64; 5],
    /// The sender's position (x, y, z, earth frame) at t_n: the distance a message travels
    /// and a range-limited graph's edges depend on it.
    pub position: [f64; 3],
}

/// A follower's telemetry at one step: what the vehicle knows of its `timeseries.csv` columns
/// (a collector that hears every leader adds η_d, hence E_c, E_e and the hull distance).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TelemetryMsg {
    /// Step index n.
    pub step: u64,
    /// Time t_n (s).
    pub t: f64,
    /// η at t_n.
    pub eta_earth: [f64; 5],
    /// ν at t_n.
    pub nu_body: [f64; 5],
    /// x̂1 used at t_n.
    pub xhat1: [f64; 5],
    /// τ applied.
    pub tau_applied: [f64; 5],
    /// τ_s commanded.
    pub tau_cmd: [f64; 5],
    /// Saturated channels, bit i for channel i.
    pub saturated: u8,
    /// True composite disturbance Q (NaN: unknown, a vehicle the agent does not simulate and
    /// that does not report it).
    pub q_true: [f64; 5],
    /// Its estimate ω3.
    pub qhat: [f64; 5],
    /// ‖γ‖.
    pub gamma_norm: f64,
    /// On a simulated network other than the ideal one: per in-edge (the graph's order) the
    /// age (s) of the newest message held, NaN before the first; empty otherwise.
    pub link_ages: Vec<f64>,
}

impl TelemetryMsg {
    fn finite(&self) -> bool {
        [
            &self.eta_earth,
            &self.nu_body,
            &self.xhat1,
            &self.tau_applied,
            &self.tau_cmd,
            &self.qhat,
        ]
        .iter()
        .all(|v| v.iter().all(|x| x.is_finite()))
            // Q is NaN where nobody knows it (a vehicle the agent does not simulate)
            && (self.q_true.iter().all(|x| x.is_finite()) || self.q_true.iter().all(|x| x.is_nan()))
            && self.t.is_finite()
            && self.gamma_norm.is_finite()
            // NaN: nothing received yet on that edge
            && self.link_ages.iter().all(|a| a.is_nan() || (a.is_finite() && *a >= 0.0))
    }
}

/// A vehicle's measured state at step `step`, for an agent that drives a vehicle it does not
/// simulate (`shoal agent --plant external`): published by the vehicle (or `shoal plant`, or
/// another simulator) under the vehicle's own name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeasurementMsg {
    /// Step index n.
    pub step: u64,
    /// Time t_n (s).
    pub t: f64,
    /// η at t_n (earth frame: x, y, z, θ, ψ).
    pub eta_earth: [f64; 5],
    /// ν at t_n (body frame: u, v, w, q, r).
    pub nu_body: [f64; 5],
    /// The true composite disturbance Q of the step that ended at t_n, when the sender knows
    /// it (a simulated plant; a real vehicle sends `None`).
    pub q_true: Option<[f64; 5]>,
}

/// An agent's command to its vehicle: τ to apply from t_n on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CommandMsg {
    /// Step index n (of the measurement it answers).
    pub step: u64,
    /// Time t_n (s).
    pub t: f64,
    /// τ = [X, Y, Z, M, N] (body frame), within the saturation bounds.
    pub tau: [f64; 5],
}

/// A process's statistics of its incoming links, sent once at the end of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReportMsg {
    /// Time of the last step (s).
    pub t: f64,
    /// One entry per incoming link.
    pub links: Vec<LinkReport>,
    /// Real time: how late the process's ticks started against the common clock (µs, the
    /// `Latency` statistics of the lateness); `None` in lock-step.
    pub tick_lateness: Option<Latency>,
}

impl ReportMsg {
    /// Every number finite: the time, the tick lateness, each link's latency and ages.
    fn finite(&self) -> bool {
        let latency = |l: &Option<Latency>| {
            l.as_ref().map_or(true, |l| {
                [l.p50_us, l.p99_us, l.max_us].iter().all(|x| x.is_finite())
            })
        };
        self.t.is_finite()
            && latency(&self.tick_lateness)
            && self.links.iter().all(|link| {
                latency(&link.latency)
                    && link
                        .model
                        .as_ref()
                        .map_or(true, |m| m.age_sum.is_finite() && m.age_max.is_finite())
            })
    }
}

/// What a message carries.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Payload {
    /// See [`ReportMsg`].
    Report(ReportMsg),
    /// See [`LeaderMsg`].
    Leader(LeaderMsg),
    /// See [`EstimateMsg`].
    Estimate(EstimateMsg),
    /// See [`TelemetryMsg`] (boxed: the largest payload by far).
    Telemetry(Box<TelemetryMsg>),
    /// See [`MeasurementMsg`].
    Measurement(MeasurementMsg),
    /// See [`CommandMsg`].
    Command(CommandMsg),
}

/// One message on the wire.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Envelope {
    /// Schema version (first on the wire, so a reader can refuse a newer schema).
    pub version: u16,
    /// Sender's vehicle name.
    pub sender: String,
    /// Drawn afresh each time the sender's process starts: a receiver that sees a new
    /// incarnation knows the sender restarted and its sequence numbers start over.
    pub incarnation: u64,
    /// The sender's wall clock when it sent this (s since the Unix epoch): one-way latency on
    /// one machine, or across machines whose clocks agree (NTP/PTP).
    pub sent_unix: f64,
    /// Per-sender sequence number, +1 per message (within one incarnation).
    pub seq: u64,
    /// The content.
    pub payload: Payload,
}

/// Why a message could not be encoded.
#[derive(Debug, thiserror::Error)]
#[error("encoding a message: {0}")]
pub struct EncodeError(#[from] postcard::Error);

/// Why bytes were not a message.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecodeError {
    /// Longer than [`MAX_MESSAGE_BYTES`].
    #[error("message of {0} bytes exceeds the {MAX_MESSAGE_BYTES}-byte limit")]
    Oversized(usize),
    /// Another schema version.
    #[error("schema version {0}, this build speaks {SCHEMA_VERSION}")]
    WrongVersion(u16),
    /// Not a valid encoding.
    #[error("malformed message: {0}")]
    Malformed(String),
    /// Decoded, but holds NaN or infinite numbers.
    #[error("message holds a non-finite number")]
    NonFinite,
}

impl Payload {
    /// The simulated time t_n the message speaks of (s).
    pub fn time(&self) -> f64 {
        match self {
            Payload::Leader(m) => m.t,
            Payload::Estimate(m) => m.t,
            Payload::Telemetry(m) => m.t,
            Payload::Report(m) => m.t,
            Payload::Measurement(m) => m.t,
            Payload::Command(m) => m.t,
        }
    }
}

impl Envelope {
    /// Encodes.
    pub fn encode(&self) -> Result<Vec<u8>, EncodeError> {
        Ok(postcard::to_stdvec(self)?)
    }

    /// Decodes, checking size, version and finiteness.
    pub fn decode(bytes: &[u8]) -> Result<Envelope, DecodeError> {
        if bytes.len() > MAX_MESSAGE_BYTES {
            return Err(DecodeError::Oversized(bytes.len()));
        }
        // the version is the first field: read it alone first, so that a future schema is
        // reported as such rather than as garbage
        let (version, _) = postcard::take_from_bytes::<u16>(bytes)
            .map_err(|e| DecodeError::Malformed(e.to_string()))?;
        if version != SCHEMA_VERSION {
            return Err(DecodeError::WrongVersion(version));
        }
        let env: Envelope =
            postcard::from_bytes(bytes).map_err(|e| DecodeError::Malformed(e.to_string()))?;
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        let ok = match &env.payload {
            Payload::Leader(m) => {
                m.t.is_finite() && finite(&m.phi) && finite(&m.phi_dot) && finite(&m.phi_ddot)
            }
            Payload::Estimate(m) => {
                m.t.is_finite() && finite(&m.xhat1) && finite(&m.xhat2) && finite(&m.position)
            }
            Payload::Telemetry(m) => m.finite(),
            Payload::Report(m) => m.finite(),
            Payload::Measurement(m) => {
                m.t.is_finite()
                    && finite(&m.eta_earth)
                    && finite(&m.nu_body)
                    && m.q_true.as_ref().map_or(true, |q| finite(q))
            }
            Payload::Command(m) => m.t.is_finite() && finite(&m.tau),
        };
        if !ok || !env.sent_unix.is_finite() {
            return Err(DecodeError::NonFinite);
        }
        Ok(env)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn estimate_env(seq: u64) -> Envelope {
        Envelope {
            version: SCHEMA_VERSION,
            sender: "F3".into(),
            incarnation: 99,
            sent_unix: 1.0e9,
            seq,
            payload: Payload::Estimate(EstimateMsg {
                step: 41,
                t: 0.041,
                xhat1: [1.0, -2.5, 3.25, 0.1, 1.2],
                xhat2: [0.5, 0.0, -0.25, 1e-3, 0.0],
                position: [10.0, -3.0, 2.5],
            }),
        }
    }

    #[test]
    fn round_trip_is_exact_and_compact() {
        let e = estimate_env(7);
        let bytes = e.encode().unwrap();
        assert_eq!(Envelope::decode(&bytes).unwrap(), e);
        // 13 f64 + t = 112 bytes of numbers, plus a few bytes of header
        assert!(bytes.len() < 135, "{} bytes", bytes.len());
    }

    #[test]
    fn bad_bytes_are_typed_errors_never_panics() {
        let bytes = estimate_env(1).encode().unwrap();
        // every truncation
        for n in 0..bytes.len() {
            assert!(
                Envelope::decode(&bytes[..n]).is_err(),
                "prefix of {n} bytes accepted"
            );
        }
        // wrong version
        let mut e = estimate_env(1);
        e.version = SCHEMA_VERSION + 1;
        assert_eq!(
            Envelope::decode(&e.encode().unwrap()),
            Err(DecodeError::WrongVersion(SCHEMA_VERSION + 1))
        );
        // oversized
        let big = vec![0u8; MAX_MESSAGE_BYTES + 1];
        assert_eq!(
            Envelope::decode(&big),
            Err(DecodeError::Oversized(MAX_MESSAGE_BYTES + 1))
        );
        // non-finite
        let mut e = estimate_env(1);
        if let Payload::Estimate(m) = &mut e.payload {
            m.xhat2[3] = f64::NAN;
        }
        assert_eq!(
            Envelope::decode(&e.encode().unwrap()),
            Err(DecodeError::NonFinite)
        );
        // a report whose statistics hold NaN (found by fuzzing wire_decode)
        let mut e = estimate_env(1);
        e.payload = Payload::Report(ReportMsg {
            t: 1.0,
            links: vec![],
            tick_lateness: Some(Latency {
                count: 3,
                p50_us: f64::NAN,
                p99_us: 1.0,
                max_us: 2.0,
            }),
        });
        assert_eq!(
            Envelope::decode(&e.encode().unwrap()),
            Err(DecodeError::NonFinite)
        );
        // a non-finite send stamp
        let mut e = estimate_env(1);
        e.sent_unix = f64::INFINITY;
        assert_eq!(
            Envelope::decode(&e.encode().unwrap()),
            Err(DecodeError::NonFinite)
        );
        // pseudo-random garbage
        let mut x = 0x9e3779b97f4a7c15u64;
        for len in 0..300 {
            let junk: Vec<u8> = (0..len)
                .map(|_| {
                    x ^= x << 13;
                    x ^= x >> 7;
                    x ^= x << 17;
                    x as u8
                })
                .collect();
            let _ = Envelope::decode(&junk); // must return, whatever it returns
        }
    }

    /// The layout docs/network.md gives for other implementations (and that
    /// examples/python/external_plant.py writes and reads), byte for byte.
    #[test]
    fn measurement_and_command_have_the_documented_layout() {
        let f64s = |v: &[f64]| -> Vec<u8> { v.iter().flat_map(|x| x.to_le_bytes()).collect() };
        let eta = [1.0, -2.0, 3.5, 0.1, -0.2];
        let nu = [0.5, 0.0, -0.25, 0.01, 0.02];
        let env = Envelope {
            version: SCHEMA_VERSION,
            sender: "F3".into(),
            incarnation: 300, // varint: 0xac 0x02
            sent_unix: 1.5,
            seq: 7,
            payload: Payload::Measurement(MeasurementMsg {
                step: 129, // varint: 0x81 0x01
                t: 0.129,
                eta_earth: eta,
                nu_body: nu,
                q_true: Some([0.0, 1.0, 2.0, 3.0, 4.0]),
            }),
        };
        let mut expected = vec![SCHEMA_VERSION as u8, 2, b'F', b'3', 0xac, 0x02];
        expected.extend(1.5f64.to_le_bytes());
        expected.extend([7, 4, 0x81, 0x01]); // seq, variant 4, step
        expected.extend(0.129f64.to_le_bytes());
        expected.extend(f64s(&eta));
        expected.extend(f64s(&nu));
        expected.push(1); // Some
        expected.extend(f64s(&[0.0, 1.0, 2.0, 3.0, 4.0]));
        assert_eq!(env.encode().unwrap(), expected);
        // a command built by hand decodes
        let tau = [10.0, -20.0, 0.0, 1.5, -3.0];
        let mut bytes = vec![SCHEMA_VERSION as u8, 2, b'F', b'3', 1];
        bytes.extend(0.0f64.to_le_bytes());
        bytes.extend([1, 5, 5]); // seq 1, variant 5, step 5
        bytes.extend(0.005f64.to_le_bytes());
        bytes.extend(f64s(&tau));
        let env = Envelope::decode(&bytes).unwrap();
        assert_eq!(
            env.payload,
            Payload::Command(CommandMsg {
                step: 5,
                t: 0.005,
                tau
            })
        );
    }
}
