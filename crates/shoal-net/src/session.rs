//! Opening a Zenoh session the way a fleet's vehicle does: peer mode, explicit endpoints,
//! multicast scouting off unless asked for, optional user/password authentication and the
//! fleet's access-control list (only vehicle X may publish on X's keys), on top of an optional
//! Zenoh configuration file of the user's (TLS certificates, a router, …).

use crate::keys::{self, expr, Topic};
use serde_json::{json, Value};
use std::path::PathBuf;

/// Why a session could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// A setting Zenoh refused, with the key that held it.
    #[error("zenoh configuration {key}: {message}")]
    Config {
        /// The configuration key.
        key: String,
        /// Zenoh's message.
        message: String,
    },
    /// Zenoh could not open the session (an endpoint in use, a bad file, …).
    #[error("opening the zenoh session: {0}")]
    Open(String),
    /// A name that cannot be part of a key expression.
    #[error(transparent)]
    Name(#[from] keys::BadName),
}

/// A user name and password (Zenoh's `usrpwd` authentication; the user name is the subject
/// that access control rules name).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Credentials {
    /// User name: by convention the vehicle's name (`F3`), `leaders` or `collector`.
    pub user: String,
    /// Password.
    pub password: String,
}

/// A Zenoh session's role.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// Talks directly to the peers it is connected to (the loopback tests' mesh).
    #[default]
    Peer,
    /// Talks only through the router it connects to.
    Client,
    /// Routes for everyone connected to it, and enforces access control on what they send.
    Router,
}

impl Role {
    fn name(self) -> &'static str {
        match self {
            Role::Peer => "peer",
            Role::Client => "client",
            Role::Router => "router",
        }
    }
}

/// Everything a process needs to join the fleet's network.
#[derive(Debug, Clone, Default)]
pub struct NetOptions {
    /// The session's role.
    pub role: Role,
    /// The fleet's name (first segment of every key after `shoal/`).
    pub fleet: String,
    /// Endpoints this process listens on (`tcp/127.0.0.1:7447`).
    pub listen: Vec<String>,
    /// Endpoints of other processes (or of a router) to connect to.
    pub connect: Vec<String>,
    /// Multicast scouting (off for tests and for fleets with explicit endpoints).
    pub multicast_scouting: bool,
    /// This process's credentials, if the fleet authenticates.
    pub credentials: Option<Credentials>,
    /// The `user:password` file against which incoming sessions are checked.
    pub dictionary_file: Option<PathBuf>,
    /// The access-control list to enforce on incoming messages ([`fleet_acl`]).
    pub acl: Option<Value>,
    /// A Zenoh configuration file (JSON5) applied first; the settings above override it.
    pub zenoh_config: Option<PathBuf>,
    /// Mutual TLS on every link: this process's certificate and key, the fleet's authority.
    pub tls: Option<TlsFiles>,
    /// Leaders' states and estimates wait for a full queue instead of being dropped (lock-step:
    /// nothing may be lost); telemetry and reports always wait; everything is sent at once, not
    /// batched.
    pub block_when_congested: bool,
}

/// One process's files for mutual TLS (`scripts/make-certs.sh` makes test ones).
#[derive(Debug, Clone, PartialEq)]
pub struct TlsFiles {
    /// The fleet's certificate authority (PEM).
    pub root_ca_certificate: PathBuf,
    /// This process's certificate (PEM; subject CN = its participant name).
    pub certificate: PathBuf,
    /// Its private key (PEM).
    pub private_key: PathBuf,
}

/// Who an access-control list names as the sender of a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AclIdentity {
    /// The user name of user/password authentication (known only to the accepting side of a
    /// link: enforced by a router).
    Username,
    /// The common name of the certificate the other end of a mutual-TLS link presented (known
    /// to both sides: enforced by every peer of a mesh).
    CertCommonName,
}

fn list(v: &[String]) -> String {
    serde_json::to_string(v).unwrap_or_else(|_| "[]".into())
}

impl NetOptions {
    /// The Zenoh configuration these options describe.
    pub fn config(&self) -> Result<zenoh::Config, SessionError> {
        keys::check("fleet", &self.fleet)?;
        let mut c = match &self.zenoh_config {
            Some(path) => zenoh::Config::from_file(path).map_err(|e| SessionError::Config {
                key: path.display().to_string(),
                message: e.to_string(),
            })?,
            None => zenoh::Config::default(),
        };
        let mut set = |key: &str, value: String| {
            c.insert_json5(key, &value)
                .map_err(|e| SessionError::Config {
                    key: key.to_string(),
                    message: e.to_string(),
                })
        };
        set("mode", json!(self.role.name()).to_string())?;
        set(
            "scouting/multicast/enabled",
            self.multicast_scouting.to_string(),
        )?;
        if !self.listen.is_empty() {
            set("listen/endpoints", list(&self.listen))?;
        }
        if !self.connect.is_empty() {
            set("connect/endpoints", list(&self.connect))?;
        }
        // connect to every given endpoint before going on (retrying quickly: the other
        // processes of a fleet start at about the same time), but not forever
        set("connect/timeout_ms", "10000".into())?;
        set(
            "connect/retry",
            r#"{"period_init_ms": 20, "period_max_ms": 500, "period_increase_factor": 2}"#.into(),
        )?;
        if let Some(cred) = &self.credentials {
            set("transport/auth/usrpwd/user", json!(cred.user).to_string())?;
            set(
                "transport/auth/usrpwd/password",
                json!(cred.password).to_string(),
            )?;
        }
        if let Some(dict) = &self.dictionary_file {
            set(
                "transport/auth/usrpwd/dictionary_file",
                json!(dict.display().to_string()).to_string(),
            )?;
        }
        // A link's queue holds 2 batches of each priority by default, and a message sent
        // "express" is a batch of its own: the leaders process sends its 4 leaders' states in one
        // burst each tick, and a follower hearing all four lost the third and fourth whenever
        // the link's sender thread was not scheduled within the 1 ms Zenoh waits before
        // dropping (F3 <- L8 lost 486 of 3 000 on an idle 2-vCPU VM, F3 <- L6 76). 16, Zenoh's
        // largest, holds a tick's burst; a plan's own `zenoh_config` file decides its queues.
        if self.zenoh_config.is_none() {
            set("transport/link/tx/queue/size/data", "16".into())?;
        }
        // the control loop's messages (leaders' states, estimates, a vehicle's measurements and
        // commands): in lock-step nothing may be lost, in real time a fresh message beats a
        // queued one; telemetry and reports feed the outputs, so they always wait for the queue
        // rather than vanish
        let fleet = &self.fleet;
        let congestion = if self.block_when_congested {
            "block"
        } else {
            "drop"
        };
        set(
            "qos/publication",
            json!([
                {
                    "key_exprs": [
                        expr(fleet, Topic::Leader, "**"),
                        expr(fleet, Topic::Estimate, "**"),
                        expr(fleet, Topic::Measurement, "**"),
                        expr(fleet, Topic::Command, "**"),
                    ],
                    "config": {"congestion_control": congestion, "express": true},
                },
                {
                    "key_exprs": [expr(fleet, Topic::Telemetry, "**"), expr(fleet, Topic::Report, "**")],
                    "config": {"congestion_control": "block", "express": true},
                },
            ])
            .to_string(),
        )?;
        if let Some(tls) = &self.tls {
            if !cfg!(feature = "tls") {
                return Err(SessionError::Config {
                    key: "transport/link/tls".into(),
                    message: "this build has no TLS transport (cargo feature shoal-net/tls)".into(),
                });
            }
            for (file, what) in [
                (&tls.root_ca_certificate, "root_ca_certificate"),
                (&tls.certificate, "certificate"),
                (&tls.private_key, "private_key"),
            ] {
                if !file.is_file() {
                    return Err(SessionError::Config {
                        key: format!("tls {what}"),
                        message: format!("{} is not a readable file", file.display()),
                    });
                }
            }
            let path = |p: &PathBuf| json!(p.display().to_string()).to_string();
            set(
                "transport/link/tls/root_ca_certificate",
                path(&tls.root_ca_certificate),
            )?;
            set(
                "transport/link/tls/listen_certificate",
                path(&tls.certificate),
            )?;
            set(
                "transport/link/tls/listen_private_key",
                path(&tls.private_key),
            )?;
            set(
                "transport/link/tls/connect_certificate",
                path(&tls.certificate),
            )?;
            set(
                "transport/link/tls/connect_private_key",
                path(&tls.private_key),
            )?;
            set("transport/link/tls/enable_mtls", "true".into())?;
        }
        if let Some(acl) = &self.acl {
            set("access_control", acl.to_string())?;
        }
        Ok(c)
    }

    /// Opens the session.
    pub fn open(&self) -> Result<zenoh::Session, SessionError> {
        use zenoh::Wait;
        zenoh::open(self.config()?)
            .wait()
            .map_err(|e| SessionError::Open(e.to_string()))
    }
}

/// The access-control list of a fleet: anything not allowed is denied; every participant may
/// declare subscribers and liveliness tokens under `shoal/<fleet>/**` and publish outwards;
/// an incoming put on `estimate/X`, `telemetry/X` or `report/X` is accepted only from the user
/// `X`, and on `leader/*` only from the user `leaders_user`. Enforced by every receiving session, so a
/// rogue process — even one with valid credentials of another vehicle — cannot speak for X.
/// `by` says whether senders are named by their user names or their certificates' common names.
pub fn fleet_acl(fleet: &str, followers: &[String], leaders_user: &str, by: AclIdentity) -> Value {
    let names = match by {
        AclIdentity::Username => "usernames",
        AclIdentity::CertCommonName => "cert_common_names",
    };
    let all = format!("shoal/{fleet}/**");
    let mut rules = vec![
        json!({
            "id": "declarations",
            "messages": ["declare_subscriber", "declare_queryable", "query", "reply",
                         "liveliness_token", "liveliness_query", "declare_liveliness_subscriber"],
            "flows": ["ingress", "egress"],
            "permission": "allow",
            "key_exprs": [all],
        }),
        json!({
            "id": "publish-out",
            "messages": ["put"],
            "flows": ["egress"],
            "permission": "allow",
            "key_exprs": [all],
        }),
        json!({
            "id": "put-leaders",
            "messages": ["put"],
            "flows": ["ingress"],
            "permission": "allow",
            "key_exprs": [expr(fleet, Topic::Leader, "*"), expr(fleet, Topic::Report, leaders_user)],
        }),
    ];
    let mut subjects = vec![
        json!({"id": "anyone"}),
        json!({"id": "user-leaders", names: [leaders_user]}),
    ];
    let mut policies = vec![
        json!({"rules": ["declarations", "publish-out"], "subjects": ["anyone"]}),
        json!({"rules": ["put-leaders"], "subjects": ["user-leaders"]}),
    ];
    for f in followers {
        rules.push(json!({
            "id": format!("put-{f}"),
            "messages": ["put"],
            "flows": ["ingress"],
            "permission": "allow",
            "key_exprs": [
                expr(fleet, Topic::Estimate, f),
                expr(fleet, Topic::Telemetry, f),
                expr(fleet, Topic::Report, f),
                expr(fleet, Topic::Command, f),
            ],
        }));
        subjects.push(json!({"id": format!("user-{f}"), names: [f]}));
        policies.push(json!({"rules": [format!("put-{f}")], "subjects": [format!("user-{f}")]}));
        // the vehicle's plant process alone speaks for its measurements
        let plant = crate::plan::plant_name(f);
        rules.push(json!({
            "id": format!("put-{plant}"),
            "messages": ["put"],
            "flows": ["ingress"],
            "permission": "allow",
            "key_exprs": [
                expr(fleet, Topic::Measurement, f),
                expr(fleet, Topic::Report, &plant),
            ],
        }));
        subjects.push(json!({"id": format!("user-{plant}"), names: [plant]}));
        policies.push(
            json!({"rules": [format!("put-{plant}")], "subjects": [format!("user-{plant}")]}),
        );
    }
    json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn options_make_a_config_zenoh_accepts() {
        let opts = NetOptions {
            fleet: "paper".into(),
            listen: vec!["tcp/127.0.0.1:0".into()],
            connect: vec!["tcp/127.0.0.1:1".into()],
            credentials: Some(Credentials {
                user: "F3".into(),
                password: "secret".into(),
            }),
            acl: Some(fleet_acl(
                "paper",
                &["F1".into(), "F3".into()],
                "leaders",
                AclIdentity::Username,
            )),
            ..Default::default()
        };
        opts.config().unwrap();
        let by_certificate = NetOptions {
            acl: Some(fleet_acl(
                "paper",
                &["F1".into(), "F3".into()],
                "leaders",
                AclIdentity::CertCommonName,
            )),
            ..opts
        };
        by_certificate.config().unwrap();
    }

    #[test]
    fn missing_tls_files_are_named() {
        let opts = NetOptions {
            fleet: "paper".into(),
            tls: Some(TlsFiles {
                root_ca_certificate: "/nonexistent/ca.pem".into(),
                certificate: "/nonexistent/F3.pem".into(),
                private_key: "/nonexistent/F3.key".into(),
            }),
            ..Default::default()
        };
        let err = opts.config().unwrap_err().to_string();
        if cfg!(feature = "tls") {
            assert!(err.contains("/nonexistent/ca.pem"), "{err}");
        } else {
            assert!(err.contains("shoal-net/tls"), "{err}");
        }
    }

    #[test]
    fn a_fleet_name_unusable_in_keys_is_refused() {
        let opts = NetOptions {
            fleet: "a/b".into(),
            ..Default::default()
        };
        assert!(matches!(opts.config(), Err(SessionError::Name(_))));
    }
}
