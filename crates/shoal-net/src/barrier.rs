//! The start barrier: every process of a fleet declares itself ready (after its subscriptions)
//! and waits for all the others.

use crate::error::{zerr, NodeError};
use std::time::{Duration, Instant};
use zenoh::Wait;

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
