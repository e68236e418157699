//! What every process of a networked fleet shares: the network plan (who listens where, who
//! connects to whom, credentials, clock mode), publishing with sequence numbers and an
//! incarnation, receiving through per-sender [`Link`]s, and the start barrier.

use crate::keys::{self, Topic};
use crate::link::LinkStats;
use crate::session::{fleet_acl, Credentials, NetOptions, SessionError};
use crate::wire::{Envelope, Payload, SCHEMA_VERSION};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::mpsc::{self, Receiver};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use zenoh::Wait;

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
    /// Enforce the fleet's access-control list at the router (needs authentication and a
    /// participant `router`: Zenoh's user/password authentication is one-way — the accepting
    /// side learns who connected — so only a router, which accepts every vehicle's session,
    /// knows who sent what).
    #[serde(default)]
    pub access_control: bool,
    /// A Zenoh configuration file (JSON5: TLS, a router, …) applied under these settings.
    #[serde(default)]
    pub zenoh_config: Option<PathBuf>,
    /// By participant name: every follower, `leaders` and `collector`.
    pub participants: BTreeMap<String, Participant>,
}

/// Errors of a networked process.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// The session.
    #[error(transparent)]
    Session(#[from] SessionError),
    /// A Zenoh operation failed.
    #[error("{what}: {message}")]
    Zenoh {
        /// What was being done.
        what: String,
        /// Zenoh's message.
        message: String,
    },
    /// The plan does not fit the scenario.
    #[error("network plan: {0}")]
    Plan(String),
    /// Inputs did not arrive in time (lock-step).
    #[error("{me} waited {waited:.1} s for step {step} and heard nothing from {}", silent.join(", "))]
    Timeout {
        /// Who waited.
        me: String,
        /// The step.
        step: u64,
        /// Seconds waited.
        waited: f64,
        /// The in-neighbours that are silent.
        silent: Vec<String>,
    },
    /// The vehicle itself failed.
    #[error(transparent)]
    Step(#[from] shoal_sim::fleet::StepError),
    /// Writing the outputs.
    #[error("writing the time series failed: {0}")]
    Io(#[from] std::io::Error),
}

pub(crate) fn zerr(what: impl Into<String>) -> impl FnOnce(zenoh::Error) -> NodeError {
    let what = what.into();
    move |e| NodeError::Zenoh {
        what,
        message: e.to_string(),
    }
}

impl NetPlan {
    /// Parses a plan (TOML).
    pub fn from_toml(text: &str) -> Result<Self, NodeError> {
        toml::from_str(text).map_err(|e| NodeError::Plan(e.to_string()))
    }

    /// As TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_default()
    }

    /// The session options of participant `name` in a fleet of these followers.
    pub fn options(&self, name: &str, followers: &[String]) -> Result<NetOptions, NodeError> {
        let p = self
            .participants
            .get(name)
            .ok_or_else(|| NodeError::Plan(format!("no participant {name:?} in the plan")))?;
        if self.access_control && self.dictionary_file.is_none() {
            return Err(NodeError::Plan(
                "access_control needs authentication: set dictionary_file".into(),
            ));
        }
        let is_router = p.role == crate::session::Role::Router;
        if self.access_control
            && !self
                .participants
                .values()
                .any(|p| p.role == crate::session::Role::Router)
        {
            return Err(NodeError::Plan(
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
            acl: (self.access_control && is_router)
                .then(|| fleet_acl(&self.fleet, followers, LEADERS)),
            zenoh_config: self.zenoh_config.clone(),
            block_when_congested: matches!(self.clock, ClockMode::LockStep { .. }),
        })
    }
}

/// How the processes of a fleet on one machine are connected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Topology {
    /// Peers, each listening on its own port and connecting to those started before it: a
    /// full mesh, no router (what the tests ask for).
    Mesh,
    /// Clients of one router, which can enforce access control.
    Router,
}

/// Lowest port handed out by [`free_loopback_ports`].
const PLAN_PORTS_FROM: u16 = 10_000;

/// The kernel's range of ephemeral ports (those it gives to `bind(0)` and to the local end of
/// every outgoing connection); Linux's default where it cannot be read.
fn ephemeral_ports() -> (u16, u16) {
    std::fs::read_to_string("/proc/sys/net/ipv4/ip_local_port_range")
        .ok()
        .and_then(|text| {
            let mut it = text.split_whitespace().map(|w| w.parse::<u16>().ok());
            Some((it.next()??, it.next()??))
        })
        .unwrap_or((32_768, 60_999))
}

/// `n` distinct loopback ports that are free now, for the participants of a plan to listen on
/// once it is handed to them.
///
/// They are taken below the kernel's ephemeral range: a port found by `bind(0)` and released
/// is soon reused by the kernel for the local end of some outgoing connection — on a busy
/// machine another test's or process's Zenoh session took one before its participant could
/// listen on it ("Address already in use", seen in CI). Below that range only an explicit
/// `bind` can take a port. The scan starts at a point that differs per process and per call,
/// and a port is never handed out twice by one process, so fleets planned at the same time do
/// not collide. Falls back to `bind(0)` if the ephemeral range leaves no room below it.
pub fn free_loopback_ports(n: usize) -> std::io::Result<Vec<u16>> {
    use std::collections::HashSet;
    use std::sync::Mutex;
    static HANDED_OUT: Mutex<Option<HashSet<u16>>> = Mutex::new(None);
    let (ephemeral_from, _) = ephemeral_ports();
    let span = ephemeral_from.saturating_sub(PLAN_PORTS_FROM) as u32;
    if (span as usize) < 4 * n.max(1) {
        let socks = (0..n)
            .map(|_| std::net::TcpListener::bind("127.0.0.1:0"))
            .collect::<std::io::Result<Vec<_>>>()?;
        return socks.iter().map(|s| Ok(s.local_addr()?.port())).collect();
    }
    let mut handed_out = HANDED_OUT.lock().unwrap_or_else(|e| e.into_inner());
    let handed_out = handed_out.get_or_insert_with(HashSet::new);
    let seed = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos())
        ^ std::process::id().wrapping_mul(2_654_435_761);
    // listeners held until all n are found, so that the n ports are distinct
    let mut held = Vec::with_capacity(n);
    for i in 0..span {
        if held.len() == n {
            break;
        }
        let port = PLAN_PORTS_FROM + ((seed.wrapping_add(i)) % span) as u16;
        if handed_out.contains(&port) {
            continue;
        }
        if let Ok(listener) = std::net::TcpListener::bind(("127.0.0.1", port)) {
            held.push((port, listener));
        }
    }
    if held.len() < n {
        return Err(std::io::Error::new(
            std::io::ErrorKind::AddrInUse,
            format!(
                "only {} of {n} free loopback ports below {ephemeral_from}",
                held.len()
            ),
        ));
    }
    let ports: Vec<u16> = held.into_iter().map(|(port, _)| port).collect();
    handed_out.extend(&ports);
    Ok(ports)
}

impl NetPlan {
    /// A plan for processes on this machine: `names` in start order (the collector, the
    /// leaders, the followers, anyone else), `passwords[i]` for `names[i]` when the fleet
    /// authenticates (then `dictionary_file` must hold the same pairs), access control at the
    /// router when `access_control` (and `topology` is [`Topology::Router`]).
    #[allow(clippy::too_many_arguments)]
    pub fn loopback(
        fleet: &str,
        names: &[String],
        passwords: Option<&[String]>,
        dictionary_file: Option<PathBuf>,
        clock: ClockMode,
        topology: Topology,
        access_control: bool,
    ) -> std::io::Result<NetPlan> {
        use crate::session::Role;
        let ports = free_loopback_ports(names.len() + 1)?;
        let ep = |p: u16| format!("tcp/127.0.0.1:{p}");
        let router = ep(ports[names.len()]);
        let mut participants = BTreeMap::new();
        for (i, name) in names.iter().enumerate() {
            let password = passwords.and_then(|p| p.get(i).cloned());
            let p = match topology {
                Topology::Mesh => Participant {
                    role: Role::Peer,
                    listen: vec![ep(ports[i])],
                    connect: ports[..i].iter().map(|&p| ep(p)).collect(),
                    password,
                },
                Topology::Router => Participant {
                    role: Role::Client,
                    listen: vec![],
                    connect: vec![router.clone()],
                    password,
                },
            };
            participants.insert(name.clone(), p);
        }
        if topology == Topology::Router {
            participants.insert(
                ROUTER.to_string(),
                Participant {
                    role: Role::Router,
                    listen: vec![router],
                    connect: vec![],
                    password: None,
                },
            );
        }
        Ok(NetPlan {
            fleet: fleet.to_string(),
            clock,
            multicast_scouting: false,
            dictionary_file,
            access_control,
            zenoh_config: None,
            participants,
        })
    }
}

/// Seconds since the Unix epoch.
pub fn unix_now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// A fresh incarnation number (time and process id: distinct across restarts).
pub fn new_incarnation() -> u64 {
    let nanos = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    nanos ^ (u64::from(std::process::id()) << 48)
}

/// Publishes one sender's messages with its incarnation and sequence numbers.
pub struct Outbox {
    publisher: zenoh::pubsub::Publisher<'static>,
    sender: String,
    incarnation: u64,
    seq: u64,
}

impl Outbox {
    /// A publisher of `sender`'s `topic`.
    pub fn new(
        session: &zenoh::Session,
        fleet: &str,
        topic: Topic,
        sender: &str,
        incarnation: u64,
    ) -> Result<Self, NodeError> {
        let key = keys::key(fleet, topic, sender).map_err(SessionError::from)?;
        let publisher = session
            .declare_publisher(key.clone())
            .wait()
            .map_err(zerr(format!("declaring the publisher of {key}")))?;
        Ok(Outbox {
            publisher,
            sender: sender.to_string(),
            incarnation,
            seq: 0,
        })
    }

    /// Sends one payload.
    pub fn send(&mut self, payload: Payload) -> Result<(), NodeError> {
        self.seq += 1;
        let bytes = Envelope {
            version: SCHEMA_VERSION,
            sender: self.sender.clone(),
            incarnation: self.incarnation,
            sent_unix: unix_now(),
            seq: self.seq,
            payload,
        }
        .encode();
        self.publisher
            .put(bytes)
            .wait()
            .map_err(zerr(format!("publishing {}'s message", self.sender)))
    }
}

/// A raw message as it arrived: which subscription, bytes, when.
pub struct Arrival {
    /// Index of the subscription (the order they were declared in).
    pub source: usize,
    /// The payload bytes.
    pub bytes: Vec<u8>,
    /// Arrival time, seconds since the Unix epoch.
    pub at_unix: f64,
}

/// Subscriptions whose messages all land in one channel, read by the process's own loop.
pub struct Inbox {
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    /// Arrivals, in order.
    pub rx: Receiver<Arrival>,
}

impl Inbox {
    /// Subscribes to `keys`; arrivals carry the index of their key.
    pub fn new(session: &zenoh::Session, keys: &[String]) -> Result<Self, NodeError> {
        let (tx, rx) = mpsc::channel();
        let mut subs = Vec::with_capacity(keys.len());
        for (source, key) in keys.iter().enumerate() {
            let tx = tx.clone();
            let sub = session
                .declare_subscriber(key.clone())
                .callback(move |sample| {
                    let _ = tx.send(Arrival {
                        source,
                        bytes: sample.payload().to_bytes().into_owned(),
                        at_unix: unix_now(),
                    });
                })
                .wait()
                .map_err(zerr(format!("subscribing to {key}")))?;
            subs.push(sub);
        }
        Ok(Inbox {
            _subscribers: subs,
            rx,
        })
    }
}

/// Declares `name` ready (a liveliness token, after its subscriptions), then waits until every
/// name of `all` is ready or `timeout` passes. A token of X seen here was declared after X's
/// subscriptions, over the same ordered link, so X's subscriptions are known here too: what
/// this process publishes from now on reaches X.
pub fn start_barrier(
    session: &zenoh::Session,
    fleet: &str,
    name: &str,
    all: &[String],
    timeout: Duration,
) -> Result<zenoh::liveliness::LivelinessToken, NodeError> {
    let token = session
        .liveliness()
        .declare_token(format!("shoal/{fleet}/ready/{name}"))
        .wait()
        .map_err(zerr("declaring the ready token"))?;
    let started = Instant::now();
    loop {
        let replies = session
            .liveliness()
            .get(format!("shoal/{fleet}/ready/*"))
            .timeout(Duration::from_millis(500))
            .wait()
            .map_err(zerr("querying who is ready"))?;
        let mut seen = std::collections::BTreeSet::new();
        while let Ok(reply) = replies.recv() {
            if let Ok(sample) = reply.result() {
                if let Some(n) = sample.key_expr().as_str().rsplit('/').next() {
                    seen.insert(n.to_string());
                }
            }
        }
        let missing: Vec<String> = all.iter().filter(|n| !seen.contains(*n)).cloned().collect();
        if missing.is_empty() {
            return Ok(token);
        }
        if started.elapsed() > timeout {
            return Err(NodeError::Timeout {
                me: name.to_string(),
                step: 0,
                waited: started.elapsed().as_secs_f64(),
                silent: missing,
            });
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The statistics of one incoming link, for reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinkReport {
    /// Receiver.
    pub to: String,
    /// Sender.
    pub from: String,
    /// Counters.
    pub stats: LinkStats,
    /// Steps at which this link's latest message was too old to use (real-time; the edge's
    /// term was left out of the estimator's sums).
    pub unused_steps: u64,
    /// One-way latency of the accepted messages (send to arrival in the receiver's callback).
    #[serde(default)]
    pub latency: Option<crate::link::Latency>,
}

#[cfg(test)]
mod port_tests {
    use super::*;

    #[test]
    fn plan_ports_are_distinct_free_and_outside_the_ephemeral_range() {
        let (ephemeral_from, _) = ephemeral_ports();
        let a = free_loopback_ports(12).unwrap();
        let b = free_loopback_ports(12).unwrap();
        let all: std::collections::HashSet<u16> = a.iter().chain(&b).copied().collect();
        assert_eq!(all.len(), 24, "a port handed out twice: {a:?} {b:?}");
        if ephemeral_from >= PLAN_PORTS_FROM + 100 {
            assert!(all
                .iter()
                .all(|&p| (PLAN_PORTS_FROM..ephemeral_from).contains(&p)));
        }
        // free: each can be listened on now
        for p in a {
            std::net::TcpListener::bind(("127.0.0.1", p)).unwrap();
        }
    }
}
