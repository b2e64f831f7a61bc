//! Thread priority of the loop's background work.
//!
//! The CNN only refines the world model; the frame thread decides. On a two-core machine a
//! CNN pass (one core for 100–400 ms) competes with the frame thread's perception, which
//! uses both cores through rayon: with equal priorities the scheduler shares the cores
//! evenly, and a decision waits for CPU the CNN is holding. [`background`] puts the calling
//! thread in Linux's `SCHED_IDLE` class (it runs only on CPU nothing else of normal priority
//! wants), falling back to the lowest nice value when that is refused. Lowering one's own
//! priority needs no privilege. On other systems it does nothing and says so.

/// Makes the calling thread background work (see the module doc). Returns whether the
/// priority was lowered.
pub fn background() -> bool {
    imp::background()
}

#[cfg(target_os = "linux")]
mod imp {
    pub fn background() -> bool {
        // SAFETY: `sched_setscheduler` and `setpriority` only read the arguments given;
        // pid / who 0 is the calling thread (Linux schedules threads, not processes).
        let param = libc::sched_param { sched_priority: 0 };
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_IDLE, &param) } == 0 {
            return true;
        }
        let idle_refused = std::io::Error::last_os_error();
        if unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, 19) } == 0 {
            tracing::debug!("SCHED_IDLE refused ({idle_refused}); thread at nice 19");
            return true;
        }
        tracing::warn!(
            "background priority refused ({idle_refused}; nice: {}): the CNN competes with \
             the frame thread at equal priority",
            std::io::Error::last_os_error()
        );
        false
    }
}

#[cfg(not(target_os = "linux"))]
mod imp {
    pub fn background() -> bool {
        tracing::debug!("background thread priority is implemented for Linux only");
        false
    }
}

#[cfg(all(test, target_os = "linux"))]
mod tests {
    #[test]
    fn a_thread_made_background_runs_in_the_idle_class_or_at_nice_19_and_others_do_not() {
        // SAFETY (both blocks): read the calling thread's policy and nice value.
        let read = || unsafe {
            (
                libc::sched_getscheduler(0),
                libc::getpriority(libc::PRIO_PROCESS, 0),
            )
        };
        let before = read();
        let (policy, nice) = std::thread::spawn(move || {
            assert!(super::background());
            read()
        })
        .join()
        .unwrap();
        assert!(
            policy == libc::SCHED_IDLE || (policy == libc::SCHED_OTHER && nice == 19),
            "policy {policy}, nice {nice}"
        );
        // The calling thread (the test's) is untouched.
        assert_eq!(read(), before);
    }
}
