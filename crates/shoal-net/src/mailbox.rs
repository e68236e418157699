//! Publishing and receiving: an [`Outbox`] stamps one sender's messages with its incarnation and
//! sequence numbers, an [`Inbox`] gathers the arrivals of several subscriptions into one channel
//! read by the process's own loop, and [`wait_for`] is the one lock-step wait on it.

use crate::error::{zerr, NodeError};
use crate::keys::{self, Topic};
use crate::session::SessionError;
use crate::wire::{Envelope, Payload, SCHEMA_VERSION};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use zenoh::Wait;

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
        .encode()?;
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

/// Waits on `inbox` until `done(state)` holds, handing every arrival to `take(state, arrival)`;
/// gives up after `timeout` (returning how long it waited). The lock-step wait of every
/// process: an agent for its in-neighbours' messages of a step, the leaders for the slowest
/// follower.
pub(crate) fn wait_for<S>(
    inbox: &Inbox,
    timeout: Duration,
    state: &mut S,
    mut take: impl FnMut(&mut S, Arrival),
    mut done: impl FnMut(&mut S) -> bool,
) -> Result<(), Duration> {
    let started = Instant::now();
    loop {
        while let Ok(a) = inbox.rx.try_recv() {
            take(state, a);
        }
        if done(state) {
            return Ok(());
        }
        let left = timeout.saturating_sub(started.elapsed());
        match inbox.rx.recv_timeout(left) {
            Ok(a) => take(state, a),
            Err(RecvTimeoutError::Timeout | RecvTimeoutError::Disconnected) => {
                if done(state) {
                    return Ok(());
                }
                return Err(started.elapsed());
            }
        }
    }
}
