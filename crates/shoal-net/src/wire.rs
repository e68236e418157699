//! The wire format: every message is an [`Envelope`] — schema version, sender, the sender's
//! incarnation (a new one each time its process starts), per-sender sequence number, payload —
//! encoded with postcard (compact, varint, serde). Decoding never panics: any input is either a
//! message or a typed [`DecodeError`].

//!
//! The schema is this file alone: it depends on no runtime type of the project (conversions to
//! the simulator's types live in the crate's `convert` module), so that changing the runtime
//! cannot change the protocol by accident. docs/network.md documents it for other
//! implementations.

use crate::stats::LinkReport;
use serde::{Deserialize, Serialize};

/// The schema version this build writes and accepts.
pub const SCHEMA_VERSION: u16 = 2;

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
    /// True composite disturbance Q.
    pub q_true: [f64; 5],
    /// Its estimate ω3.
    pub qhat: [f64; 5],
    /// ‖γ‖.
    pub gamma_norm: f64,
}

impl TelemetryMsg {
    fn finite(&self) -> bool {
        [
            &self.eta_earth,
            &self.nu_body,
            &self.xhat1,
            &self.tau_applied,
            &self.tau_cmd,
            &self.q_true,
            &self.qhat,
        ]
        .iter()
        .all(|v| v.iter().all(|x| x.is_finite()))
            && self.t.is_finite()
            && self.gamma_norm.is_finite()
    }
}

/// A process's statistics of its incoming links, sent once at the end of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReportMsg {
    /// Time of the last step (s).
    pub t: f64,
    /// One entry per incoming link.
    pub links: Vec<LinkReport>,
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
            Payload::Leader(m) => m.t.is_finite() && finite(&m.phi) && finite(&m.phi_dot),
            Payload::Estimate(m) => m.t.is_finite() && finite(&m.xhat1) && finite(&m.xhat2),
            Payload::Telemetry(m) => m.finite(),
            Payload::Report(m) => m.t.is_finite(),
        };
        if !ok {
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
            }),
        }
    }

    #[test]
    fn round_trip_is_exact_and_compact() {
        let e = estimate_env(7);
        let bytes = e.encode().unwrap();
        assert_eq!(Envelope::decode(&bytes).unwrap(), e);
        // 10 f64 + t = 88 bytes of numbers, plus a few bytes of header
        assert!(bytes.len() < 110, "{} bytes", bytes.len());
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
}
