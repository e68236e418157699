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
//! costs nothing measurable.

use std::collections::VecDeque;
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};

struct State<T> {
    full: VecDeque<T>,
    empty: VecDeque<T>,
    /// One end is gone.
    closed: bool,
}

struct Shared<T> {
    state: Mutex<State<T>>,
    changed: Condvar,
}

impl<T> Shared<T> {
    fn lock(&self) -> MutexGuard<'_, State<T>> {
        // no code panics while holding the lock, so a poisoned state is still consistent
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Waits until `pick` finds something or the pool closes.
    fn wait_for(&self, mut pick: impl FnMut(&mut State<T>) -> Option<T>) -> Option<T> {
        let mut state = self.lock();
        loop {
            if let Some(item) = pick(&mut state) {
                return Some(item);
            }
            if state.closed {
                return None;
            }
            state = self
                .changed
                .wait(state)
                .unwrap_or_else(PoisonError::into_inner);
        }
    }

    /// Queues `item` with `put` and wakes the other end; `Err(item)` if the pool is closed.
    fn put(&self, item: T, put: impl FnOnce(&mut State<T>, T)) -> Result<(), T> {
        let mut state = self.lock();
        if state.closed {
            return Err(item);
        }
        put(&mut state, item);
        drop(state);
        self.changed.notify_all();
        Ok(())
    }

    fn close(&self) {
        self.lock().closed = true;
        self.changed.notify_all();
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

/// A pool of `buffers`, all empty at first.
pub(crate) fn pool<T>(buffers: impl IntoIterator<Item = T>) -> (Filler<T>, Drainer<T>) {
    let empty: VecDeque<T> = buffers.into_iter().collect();
    let shared = Arc::new(Shared {
        state: Mutex::new(State {
            full: VecDeque::with_capacity(empty.len()),
            empty,
            closed: false,
        }),
        changed: Condvar::new(),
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
        self.shared
            .wait_for(|s| if s.closed { None } else { s.empty.pop_front() })
    }

    /// Sends a filled buffer; `Err` with it back if the drainer is gone.
    pub(crate) fn send(&self, full: T) -> Result<(), T> {
        self.shared.put(full, |s, b| s.full.push_back(b))
    }
}

impl<T> Drainer<T> {
    /// The next filled buffer, waiting for it if need be; `None` once the filler is gone and
    /// every buffer it sent has been received.
    pub(crate) fn recv(&self) -> Option<T> {
        self.shared.wait_for(|s| s.full.pop_front())
    }

    /// Hangs up now (as dropping does): the filler's waits return `None`.
    pub(crate) fn close(&self) {
        self.shared.close();
    }

    /// Returns a used buffer to be filled again (dropped if the filler is gone).
    pub(crate) fn give_back(&self, empty: T) {
        let _ = self.shared.put(empty, |s, b| s.empty.push_back(b));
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
        let (filler, drainer) = pool((0..3).map(|_| Vec::<u64>::with_capacity(4)));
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
    fn a_dropped_drainer_wakes_a_waiting_filler() {
        let (filler, drainer) = pool([1u8]);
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
        let (filler, drainer) = pool([0u8, 0]);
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
        let (filler, drainer) = pool([7u8]);
        let b = filler.take_empty().unwrap();
        drop(drainer);
        assert_eq!(filler.send(b), Err(7));
        assert_eq!(filler.take_empty(), None);
    }
}
