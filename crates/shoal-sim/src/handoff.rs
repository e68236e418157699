//! A fixed set of buffers circulating between two threads, without allocating.
//!
//! The [`Filler`] takes an empty buffer, fills it and sends it; the [`Drainer`] receives the full
//! buffers in order, uses them and gives them back. All the buffers exist from the start, and
//! both queues have room for all of them, so nothing allocates once the pool is made. When
//! either end is dropped (also while its thread unwinds from a panic) the pool closes: the other
//! end's waits return at once.
//!
//! Why not a channel crate: `std::sync::mpsc` and `crossbeam-channel` allocate the first time a
//! thread blocks on a channel (a thread-local waker context and the channel's waiter list), which
//! under load can happen at any step of a run (`tests/alloc.rs` caught it); `thingbuf`'s
//! blocking channel does not allocate but skips closing when its end is dropped during a panic,
//! so a panic on either thread would leave the other waiting forever (and a scoped thread would
//! never be joined). A mutex and a condition variable (futexes on Linux) do neither, and the
//! hand-overs here are rare (one per chunk of leader states, one per recorded step), so a lock
//! costs nothing measurable. What does cost is waking a waiting thread (a system call and two
//! context switches, several µs on a VM): an end only signals when the other waits, and a
//! drainer can ask to be woken only once a batch of buffers is full.

use std::collections::VecDeque;
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};

struct State<T> {
    full: VecDeque<T>,
    empty: VecDeque<T>,
    /// One end is gone.
    closed: bool,
    /// The filler waits for an empty buffer.
    filler_waits: bool,
    /// The drainer waits for full buffers.
    drainer_waits: bool,
    /// A waiting drainer is woken once this many buffers are full (or the filler has to wait,
    /// or closes): fewer wake-ups, each a system call and two context switches.
    batch: usize,
}

impl<T> State<T> {
    /// Whether the drainer waits and should be woken now.
    fn drainer_due(&self) -> bool {
        self.drainer_waits && (self.full.len() >= self.batch || self.filler_waits || self.closed)
    }
}

struct Shared<T> {
    state: Mutex<State<T>>,
    /// The filler waits on this one, the drainer on `drainer`.
    filler: Condvar,
    drainer: Condvar,
}

impl<T> Shared<T> {
    fn lock(&self) -> MutexGuard<'_, State<T>> {
        // no code panics while holding the lock, so a poisoned state is still consistent
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Waits on `cv` (the caller marks itself waiting before, and unmarks itself after; a
    /// waker unmarks it too, so that it is woken once).
    fn wait<'a>(&self, cv: &Condvar, state: MutexGuard<'a, State<T>>) -> MutexGuard<'a, State<T>> {
        cv.wait(state).unwrap_or_else(PoisonError::into_inner)
    }

    /// Wakes the drainer if it waits and is due (once: it is no longer marked waiting).
    fn wake_drainer_if_due(&self, state: &mut State<T>) {
        if state.drainer_due() {
            state.drainer_waits = false;
            self.drainer.notify_one();
        }
    }

    fn close(&self) {
        self.lock().closed = true;
        self.filler.notify_all();
        self.drainer.notify_all();
    }
}

/// The end that fills buffers.
pub(crate) struct Filler<T> {
    shared: Arc<Shared<T>>,
}

/// The end that uses the filled buffers, in the order they were sent.
pub(crate) struct Drainer<T> {
    shared: Arc<Shared<T>>,
}

/// A pool of `buffers`, all empty at first. A waiting drainer is woken when `batch` buffers
/// are full (clamped to 1..=the number of buffers), when the filler has to wait for an empty
/// one, or when the filler is gone: use 1 when the drainer needs each buffer at once.
pub(crate) fn pool<T>(
    buffers: impl IntoIterator<Item = T>,
    batch: usize,
) -> (Filler<T>, Drainer<T>) {
    let empty: VecDeque<T> = buffers.into_iter().collect();
    let shared = Arc::new(Shared {
        state: Mutex::new(State {
            full: VecDeque::with_capacity(empty.len()),
            batch: batch.clamp(1, empty.len().max(1)),
            empty,
            closed: false,
            filler_waits: false,
            drainer_waits: false,
        }),
        filler: Condvar::new(),
        drainer: Condvar::new(),
    });
    (
        Filler {
            shared: shared.clone(),
        },
        Drainer { shared },
    )
}

impl<T> Filler<T> {
    /// An empty buffer, waiting for one if need be; `None` once the drainer is gone.
    pub(crate) fn take_empty(&self) -> Option<T> {
        let sh = &*self.shared;
        let mut state = sh.lock();
        loop {
            if state.closed {
                return None;
            }
            if let Some(buf) = state.empty.pop_front() {
                return Some(buf);
            }
            state.filler_waits = true;
            sh.wake_drainer_if_due(&mut state);
            state = sh.wait(&sh.filler, state);
            state.filler_waits = false; // also after a spurious wake-up
        }
    }

    /// Hangs up now (as dropping does): the drainer receives what was sent, then `None`.
    pub(crate) fn close(&self) {
        self.shared.close();
    }

    /// Sends a filled buffer; `Err` with it back if the drainer is gone.
    pub(crate) fn send(&self, full: T) -> Result<(), T> {
        let sh = &*self.shared;
        let mut state = sh.lock();
        if state.closed {
            return Err(full);
        }
        state.full.push_back(full);
        sh.wake_drainer_if_due(&mut state);
        Ok(())
    }
}

impl<T> Drainer<T> {
    /// The next filled buffer, waiting for it if need be; `None` once the filler is gone and
    /// every buffer it sent has been received.
    pub(crate) fn recv(&self) -> Option<T> {
        let sh = &*self.shared;
        let mut state = sh.lock();
        loop {
            if let Some(buf) = state.full.pop_front() {
                return Some(buf);
            }
            if state.closed {
                return None;
            }
            state.drainer_waits = true;
            state = sh.wait(&sh.drainer, state);
            state.drainer_waits = false;
        }
    }

    /// Hangs up now (as dropping does): the filler's waits return `None`.
    pub(crate) fn close(&self) {
        self.shared.close();
    }

    /// Returns a used buffer to be filled again (dropped if the filler is gone).
    pub(crate) fn give_back(&self, empty: T) {
        let sh = &*self.shared;
        let mut state = sh.lock();
        if state.closed {
            return;
        }
        state.empty.push_back(empty);
        if state.filler_waits {
            state.filler_waits = false;
            sh.filler.notify_one();
        }
    }
}

impl<T> Drop for Filler<T> {
    fn drop(&mut self) {
        self.shared.close();
    }
}

impl<T> Drop for Drainer<T> {
    fn drop(&mut self) {
        self.shared.close();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buffers_arrive_in_order_and_are_reused() {
        let (filler, drainer) = pool((0..3).map(|_| Vec::<u64>::with_capacity(4)), 1);
        let producer = std::thread::spawn(move || {
            for n in 0..1000u64 {
                let mut b = filler.take_empty().expect("the drainer is alive");
                b.clear();
                b.push(n);
                filler.send(b).expect("the drainer is alive");
            }
        });
        let mut seen = Vec::new();
        while let Some(b) = drainer.recv() {
            assert_eq!(b.capacity(), 4, "a buffer from the pool, not a new one");
            seen.push(b[0]);
            drainer.give_back(b);
        }
        producer.join().unwrap();
        assert_eq!(seen, (0..1000).collect::<Vec<_>>());
    }

    #[test]
    fn a_batching_drainer_gets_every_buffer_in_order_and_the_last_partial_batch() {
        for batch in [1, 3, 4, 8] {
            let (filler, drainer) = pool((0..8).map(|_| 0u32), batch);
            let producer = std::thread::spawn(move || {
                for n in 0..1003u32 {
                    let _ = filler.take_empty().expect("the drainer is alive");
                    filler.send(n).expect("the drainer is alive");
                }
                // dropping the filler wakes the drainer for the last, partial, batch
            });
            let mut seen = Vec::new();
            while let Some(n) = drainer.recv() {
                seen.push(n);
                drainer.give_back(0);
            }
            producer.join().unwrap();
            assert_eq!(seen, (0..1003).collect::<Vec<_>>(), "batch {batch}");
        }
    }

    #[test]
    fn a_dropped_drainer_wakes_a_waiting_filler() {
        let (filler, drainer) = pool([1u8], 1);
        let b = filler.take_empty().unwrap();
        filler.send(b).unwrap();
        // the only buffer is full: the filler waits until the drainer goes
        let waiting = std::thread::spawn(move || filler.take_empty());
        std::thread::sleep(std::time::Duration::from_millis(20));
        drop(drainer);
        assert_eq!(waiting.join().unwrap(), None);
    }

    #[test]
    fn a_filler_panicking_closes_the_pool() {
        let (filler, drainer) = pool([0u8, 0], 1);
        let producer = std::thread::spawn(move || {
            let b = filler.take_empty().unwrap();
            filler.send(b).unwrap();
            panic!("a path failed");
        });
        // the sent buffer, then the end (not a wait forever)
        assert_eq!(drainer.recv(), Some(0));
        assert_eq!(drainer.recv(), None);
        assert!(producer.join().is_err());
    }

    #[test]
    fn a_closed_pool_refuses_buffers() {
        let (filler, drainer) = pool([7u8], 1);
        let b = filler.take_empty().unwrap();
        drop(drainer);
        assert_eq!(filler.send(b), Err(7));
        assert_eq!(filler.take_empty(), None);
    }
}
