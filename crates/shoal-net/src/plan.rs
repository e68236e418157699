//! The network plan: one file every process of a fleet reads — who listens where, who connects
//! to whom, credentials, the clock mode (docs/network.md).

use crate::session::{fleet_acl, AclIdentity, Credentials, NetOptions, TlsFiles};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// The user name of the leaders' process.
pub const LEADERS: &str = "leaders";
/// The user name of the telemetry collector.
pub const COLLECTOR: &str = "collector";
/// The name of the router participant (a fleet with access control has one).
pub const ROUTER: &str = "router";

/// Every process of a fleet that takes part in the start barrier: the followers, the leaders
/// and the collector.
pub fn participants(followers: &[String]) -> Vec<String> {
    let mut all = followers.to_vec();
    all.extend([LEADERS.to_string(), COLLECTOR.to_string()]);
    all
}

/// The participant name of follower `vehicle`'s plant process (`shoal plant`), for an agent
/// that drives a vehicle it does not simulate.
pub fn plant_name(vehicle: &str) -> String {
    format!("{vehicle}-plant")
}

/// How the fleet's processes keep time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "mode", rename_all = "snake_case", deny_unknown_fields)]
pub enum ClockMode {
    /// Step n starts when every input of step n has arrived: deterministic, equal to
    /// `shoal run`. A process waiting longer than `timeout` seconds fails, naming who is
    /// silent.
    LockStep {
        /// Seconds to wait for one step's inputs.
        timeout: f64,
    },
    /// Every process steps at its own fixed rate 1/dt from the common start time on the latest
    /// messages; a message older than `max_age` seconds is stale and not used.
    RealTime {
        /// The common t = 0, in seconds since the Unix epoch.
        start_unix: f64,
        /// Oldest usable message (s).
        max_age: f64,
    },
}

/// One participant's network settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Participant {
    /// Its Zenoh role: `peer` (default), `client` (through the router) or `router`.
    #[serde(default)]
    pub role: crate::session::Role,
    /// Endpoints it listens on.
    #[serde(default)]
    pub listen: Vec<String>,
    /// Endpoints it connects to.
    #[serde(default)]
    pub connect: Vec<String>,
    /// Its password (user name = participant name), when the fleet authenticates.
    #[serde(default)]
    pub password: Option<String>,
}

/// The network plan of a fleet: one file every process reads (`shoal fleet` writes it; a real
/// fleet's operator writes it by hand, see docs/network.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetPlan {
    /// The fleet's name (keys are `shoal/<fleet>/…`).
    pub fleet: String,
    /// The clock.
    pub clock: ClockMode,
    /// Multicast scouting (default off).
    #[serde(default)]
    pub multicast_scouting: bool,
    /// `user:password` file checked against incoming sessions (enables authentication).
    #[serde(default)]
    pub dictionary_file: Option<PathBuf>,
    /// Enforce the fleet's access-control list: with `tls`, at every process on the
    /// certificates' common names; otherwise at the router (needs authentication and a
    /// participant `router`: Zenoh's user/password authentication is one-way — the accepting
    /// side learns who connected — so only a router, which accepts every vehicle's session,
    /// knows who sent what).
    #[serde(default)]
    pub access_control: bool,
    /// A Zenoh configuration file (JSON5: TLS, a router, …) applied under these settings.
    #[serde(default)]
    pub zenoh_config: Option<PathBuf>,
    /// Mutual TLS on every link: the directory of `scripts/make-certs.sh` (`ca.pem`, and
    /// `NAME.pem` and `NAME.key` for every participant). With `access_control`, every process
    /// enforces the fleet's list on the certificates' common names — no router needed.
    #[serde(default)]
    pub tls: Option<PathBuf>,
    /// By participant name: every follower, `leaders` and `collector`.
    pub participants: BTreeMap<String, Participant>,
}

/// A plan that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// Not a plan (TOML or format error; the message has line and column).
    #[error("{0}")]
    Parse(#[from] toml::de::Error),
    /// The plan has no participant of this name.
    #[error("no participant {0:?} in the plan")]
    NoParticipant(String),
    /// The plan's settings do not go together.
    #[error("{0}")]
    Invalid(String),
}

impl NetPlan {
    /// Who takes part in the start barrier: [`participants`], and the plant processes the plan
    /// names ([`plant_name`]).
    pub fn barrier(&self, followers: &[String]) -> Vec<String> {
        let mut all = participants(followers);
        all.extend(
            followers
                .iter()
                .map(|f| plant_name(f))
                .filter(|p| self.participants.contains_key(p)),
        );
        all
    }

    /// Parses a plan (TOML).
    pub fn from_toml(text: &str) -> Result<Self, PlanError> {
        Ok(toml::from_str(text)?)
    }

    /// As TOML.
    pub fn to_toml(&self) -> Result<String, toml::ser::Error> {
        toml::to_string_pretty(self)
    }

    /// The session options of participant `name` in a fleet of these followers.
    pub fn options(&self, name: &str, followers: &[String]) -> Result<NetOptions, PlanError> {
        let p = self
            .participants
            .get(name)
            .ok_or_else(|| PlanError::NoParticipant(name.to_string()))?;
        let by_certificate = self.tls.is_some();
        if self.access_control && !by_certificate && self.dictionary_file.is_none() {
            return Err(PlanError::Invalid(
                "access_control needs authentication: set dictionary_file".into(),
            ));
        }
        let is_router = p.role == crate::session::Role::Router;
        if self.access_control
            && !by_certificate
            && !self
                .participants
                .values()
                .any(|p| p.role == crate::session::Role::Router)
        {
            return Err(PlanError::Invalid(
                "access_control is enforced by a router: add a participant with role = \"router\""
                    .into(),
            ));
        }
        Ok(NetOptions {
            role: p.role,
            fleet: self.fleet.clone(),
            listen: p.listen.clone(),
            connect: p.connect.clone(),
            multicast_scouting: self.multicast_scouting,
            credentials: p.password.as_ref().map(|password| Credentials {
                user: name.to_string(),
                password: password.clone(),
            }),
            dictionary_file: self.dictionary_file.clone(),
            acl: if by_certificate {
                self.access_control.then(|| {
                    fleet_acl(&self.fleet, followers, LEADERS, AclIdentity::CertCommonName)
                })
            } else {
                (self.access_control && is_router)
                    .then(|| fleet_acl(&self.fleet, followers, LEADERS, AclIdentity::Username))
            },
            zenoh_config: self.zenoh_config.clone(),
            tls: self.tls.as_ref().map(|dir| TlsFiles {
                root_ca_certificate: dir.join("ca.pem"),
                certificate: dir.join(format!("{name}.pem")),
                private_key: dir.join(format!("{name}.key")),
            }),
            block_when_congested: matches!(self.clock, ClockMode::LockStep { .. }),
        })
    }
}
