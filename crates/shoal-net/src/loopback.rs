//! Plans for a fleet whose processes all run on this machine: free loopback ports and the
//! participants' endpoints (what `shoal fleet` and the tests use).

use crate::plan::{ClockMode, NetPlan, Participant, ROUTER};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// How the processes of a fleet on one machine are connected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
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
    /// router when `access_control` (and `layout` is [`Layout::Router`]).
    #[allow(clippy::too_many_arguments)]
    pub fn loopback(
        fleet: &str,
        names: &[String],
        passwords: Option<&[String]>,
        dictionary_file: Option<PathBuf>,
        clock: ClockMode,
        layout: Layout,
        access_control: bool,
    ) -> std::io::Result<NetPlan> {
        use crate::session::Role;
        let ports = free_loopback_ports(names.len() + 1)?;
        let ep = |p: u16| format!("tcp/127.0.0.1:{p}");
        let router = ep(ports[names.len()]);
        let mut participants = BTreeMap::new();
        for (i, name) in names.iter().enumerate() {
            let password = passwords.and_then(|p| p.get(i).cloned());
            let p = match layout {
                Layout::Mesh => Participant {
                    role: Role::Peer,
                    listen: vec![ep(ports[i])],
                    connect: ports[..i].iter().map(|&p| ep(p)).collect(),
                    password,
                },
                Layout::Router => Participant {
                    role: Role::Client,
                    listen: vec![],
                    connect: vec![router.clone()],
                    password,
                },
            };
            participants.insert(name.clone(), p);
        }
        if layout == Layout::Router {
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
            tls: None,
            participants,
        })
    }

    /// The same plan over mutual TLS with the certificates in `dir` (`scripts/make-certs.sh`
    /// DIR and every participant's name): every `tcp/` endpoint becomes `tls/`.
    pub fn with_tls(mut self, dir: PathBuf) -> NetPlan {
        let tls = |e: &mut String| {
            if let Some(rest) = e.strip_prefix("tcp/") {
                *e = format!("tls/{rest}");
            }
        };
        for p in self.participants.values_mut() {
            p.listen.iter_mut().for_each(tls);
            p.connect.iter_mut().for_each(tls);
        }
        self.tls = Some(dir);
        self
    }
}

#[cfg(test)]
mod tests {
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
