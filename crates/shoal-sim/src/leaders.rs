//! Where the fleet's leader states come from, step by step.
//!
//! The virtual leaders do not depend on the followers, so a small fleet (too small to step its
//! followers in parallel) can have them computed *ahead* on a second core while the main thread
//! steps the followers: [`LeaderFeed::ahead`]. Both feeds evaluate exactly the same
//! `Leader::state(n · dt)` in the same order, so the results are bit-identical (tested).
//!
//! The chunks circulate in a [`handoff`](crate::handoff) pool made once: the feed never
//! allocates while it runs.

use crate::handoff::{self, Drainer};
use shoal_core::leader::{Leader, LeaderState};
use shoal_core::CoreError;
use std::thread::JoinHandle;

/// Steps per chunk handed from the producer thread to the fleet.
const CHUNK_STEPS: usize = 512;
/// Chunks in flight (the producer is at most this many chunks ahead).
const CHUNKS_AHEAD: usize = 2;

/// A block of consecutive steps' leader states, `steps × leaders`, row-major.
struct Chunk {
    states: Vec<LeaderState>,
    /// Steps of `states` that were computed (all, unless a leader failed).
    steps: usize,
    /// The failure that ended the feed: (leader index, cause) at step `steps` of this chunk.
    error: Option<(usize, CoreError)>,
}

/// The source of the leader states of each step.
pub(crate) enum LeaderFeed {
    /// Evaluated on the calling thread, one step at a time.
    Inline(Vec<Leader>),
    /// Evaluated ahead on a producer thread, in chunks.
    Ahead(Box<Ahead>),
}

pub(crate) struct Ahead {
    m: usize,
    chunks: Drainer<Chunk>,
    /// The chunk being handed out.
    current: Option<Chunk>,
    /// Next step to hand out within `current`.
    pos: usize,
    producer: Option<JoinHandle<()>>,
}

impl LeaderFeed {
    /// A feed computing on a producer thread the states at t = n·dt, n = 0, 1, …
    /// If no thread can be started, the feed falls back to [`LeaderFeed::Inline`].
    pub(crate) fn ahead(leaders: Vec<Leader>, dt: f64) -> Self {
        let m = leaders.len();
        let mut moved = leaders.clone();
        // a fixed set of chunks circulates, made here: none once the feed runs
        let (filler, drainer) = handoff::pool((0..CHUNKS_AHEAD + 1).map(|_| Chunk {
            states: vec![LeaderState::default(); CHUNK_STEPS * m.max(1)],
            steps: 0,
            error: None,
        }));
        let producer = std::thread::Builder::new()
            .name("shoal-leaders".into())
            .spawn(move || {
                let mut n: u64 = 0;
                // `None`: the fleet hung up (run over or failed): stop
                while let Some(mut chunk) = filler.take_empty() {
                    chunk.steps = 0;
                    chunk.error = None;
                    'steps: for row in chunk.states.chunks_exact_mut(m.max(1)).take(CHUNK_STEPS) {
                        let t = n as f64 * dt;
                        for (j, (slot, leader)) in row.iter_mut().zip(&mut moved).enumerate() {
                            match leader.state(t) {
                                Ok(s) => *slot = s,
                                Err(cause) => {
                                    chunk.error = Some((j, cause));
                                    break 'steps;
                                }
                            }
                        }
                        chunk.steps += 1;
                        n += 1;
                    }
                    let failed = chunk.error.is_some();
                    if filler.send(chunk).is_err() || failed {
                        return;
                    }
                }
            });
        match producer {
            Ok(handle) => LeaderFeed::Ahead(Box::new(Ahead {
                m,
                chunks: drainer,
                current: None,
                pos: 0,
                producer: Some(handle),
            })),
            Err(_) => LeaderFeed::Inline(leaders),
        }
    }
    /// Writes the states of the next step into `out`; on failure, the failing leader's index.
    pub(crate) fn next(
        &mut self,
        t: f64,
        out: &mut [LeaderState],
    ) -> Result<(), (usize, CoreError)> {
        match self {
            LeaderFeed::Inline(leaders) => {
                for (j, leader) in leaders.iter_mut().enumerate() {
                    out[j] = leader.state(t).map_err(|cause| (j, cause))?;
                }
                Ok(())
            }
            LeaderFeed::Ahead(a) => a.next(out),
        }
    }
}

impl Ahead {
    fn next(&mut self, out: &mut [LeaderState]) -> Result<(), (usize, CoreError)> {
        loop {
            if let Some(chunk) = &self.current {
                if self.pos < chunk.steps {
                    let row = &chunk.states[self.pos * self.m..(self.pos + 1) * self.m];
                    out.copy_from_slice(row);
                    self.pos += 1;
                    return Ok(());
                }
                if let Some(err) = &chunk.error {
                    return Err(err.clone());
                }
            }
            if let Some(used) = self.current.take() {
                self.chunks.give_back(used);
            }
            match self.chunks.recv() {
                Some(chunk) => {
                    self.current = Some(chunk);
                    self.pos = 0;
                }
                // the producer only stops early after sending its failure, so this is a panic
                // in a path: re-raise it here
                None => match self.producer.take().map(JoinHandle::join) {
                    Some(Err(panic)) => std::panic::resume_unwind(panic),
                    _ => unreachable!("the leader producer stopped without a failure"),
                },
            }
        }
    }
}

impl Drop for Ahead {
    fn drop(&mut self) {
        // hang up first so that a producer waiting for an empty chunk wakes and returns
        self.chunks.close();
        if let Some(h) = self.producer.take() {
            let _ = h.join();
        }
    }
}
