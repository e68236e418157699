//! The helper threads of a small fleet's run (the leader feed, the recorder) do not preempt
//! the stepping thread.
//!
//! Woken by the stepping thread, a helper is often placed on the stepping thread's own CPU
//! (the scheduler's wake-affine choice) and preempts it there: in the paper run (`perf record
//! -e sched:sched_switch`) the stepping thread was preempted ≈ 95 times by the recorder while
//! the other CPU idled. Linux's `SCHED_BATCH` policy is the normal fair share, except that a
//! woken thread never preempts the running one: the helper waits for the stepping thread's
//! time slice to end, or for the idle CPU to pull it over, which is what happens.

/// Puts the calling thread under `SCHED_BATCH` (best effort: nothing happens where this is not
/// supported or not allowed; the results do not depend on it, only the wall time).
#[allow(unsafe_code)]
pub(crate) fn yield_to_the_stepping_thread() {
    #[cfg(target_os = "linux")]
    // SAFETY: plain system calls on the calling thread's own id; `param` outlives the call
    unsafe {
        let tid = libc::syscall(libc::SYS_gettid) as libc::pid_t;
        let param = libc::sched_param { sched_priority: 0 };
        libc::sched_setscheduler(tid, libc::SCHED_BATCH, &param);
    }
}

#[cfg(all(test, target_os = "linux"))]
#[allow(unsafe_code)]
mod tests {
    use super::*;

    fn policy_of_this_thread() -> libc::c_int {
        // SAFETY: a query on the calling thread's own id
        unsafe { libc::sched_getscheduler(libc::syscall(libc::SYS_gettid) as libc::pid_t) }
    }

    #[test]
    fn a_helper_runs_batch_and_the_thread_that_spawned_it_does_not() {
        let before = policy_of_this_thread();
        let helper = std::thread::spawn(|| {
            yield_to_the_stepping_thread();
            policy_of_this_thread()
        })
        .join()
        .unwrap();
        assert_eq!(helper, libc::SCHED_BATCH);
        assert_eq!(
            policy_of_this_thread(),
            before,
            "per thread, not per process"
        );
        assert_ne!(before, libc::SCHED_BATCH);
    }
}
