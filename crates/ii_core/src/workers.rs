//! The worker threads of the batch runner.
//!
//! One pool serves the whole process, sized to the largest thread count asked for so far; a
//! call asking for fewer threads runs that many jobs on it. (A pool per distinct thread count
//! would keep every one of them alive, and a process trying 1..k threads would hold k(k+1)/2
//! idle threads.) Jobs take the next task from a shared queue, so a thread that finishes
//! early takes more work; which thread runs a task never changes its result.

use std::sync::{Arc, Mutex, MutexGuard, OnceLock};

/// The pool and what it was built for.
#[derive(Default)]
struct Slot {
    current: Option<(u32, Arc<rayon::ThreadPool>)>,
}

impl Slot {
    /// A pool of at least `min_threads` for process `pid`: the current one if it will do,
    /// else a new one that replaces it (the old one ends its threads once the calls still
    /// using it return).
    ///
    /// The process id matters: a child created by `fork` inherits the parent's pool object
    /// but none of its threads, and using it would hang, so a forked child builds a pool of
    /// its own (rayon's global pool is not used for the same reason).
    fn get(&mut self, pid: u32, min_threads: usize) -> Arc<rayon::ThreadPool> {
        if let Some((p, pool)) = &self.current {
            if *p == pid && pool.current_num_threads() >= min_threads {
                return pool.clone();
            }
        }
        let pool = Arc::new(
            rayon::ThreadPoolBuilder::new()
                .num_threads(min_threads)
                .thread_name(|i| format!("ii_core-{i}"))
                .build()
                .expect("failed to start worker threads"),
        );
        self.current = Some((pid, pool.clone()));
        pool
    }
}

/// The process's pool, with at least `min_threads` threads.
fn pool(min_threads: usize) -> Arc<rayon::ThreadPool> {
    static POOL: OnceLock<Mutex<Slot>> = OnceLock::new();
    lock(POOL.get_or_init(Default::default)).get(std::process::id(), min_threads)
}

/// A lock that stays usable after a panic in another holder (the data is a plain queue).
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// `work(task)` for every task on at most `threads` threads; the results in task order.
///
/// With one thread or one task everything runs on the calling thread, which spares a small
/// batch the pool's wake-up latency. A panic in `work` is re-raised on the calling thread
/// once the other jobs have stopped.
pub(crate) fn map_tasks<T, R, F>(threads: usize, tasks: Vec<T>, work: F) -> Vec<R>
where
    T: Send,
    R: Send,
    F: Fn(T) -> R + Sync,
{
    let n = tasks.len();
    if threads <= 1 || n <= 1 {
        return tasks.into_iter().map(work).collect();
    }
    let queue = Mutex::new(tasks.into_iter().enumerate());
    let done: Mutex<Vec<(usize, R)>> = Mutex::new(Vec::with_capacity(n));
    let jobs = threads.min(n);
    pool(threads).scope(|s| {
        for _ in 0..jobs {
            s.spawn(|_| loop {
                let next = lock(&queue).next();
                let Some((i, task)) = next else { break };
                let r = work(task);
                lock(&done).push((i, r));
            });
        }
    });
    let mut done = done.into_inner().unwrap_or_else(|e| e.into_inner());
    done.sort_unstable_by_key(|&(i, _)| i);
    done.into_iter().map(|(_, r)| r).collect()
}

/// Panics inside a job on the pool. Only for tests of the bindings (see `batch`).
pub(crate) fn panic_in_job(threads: usize) {
    map_tasks(threads.max(2), (0..4usize).collect(), |i| {
        if i == 3 {
            panic!("deliberate panic in worker item {i}");
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_back_in_task_order_whatever_the_threads() {
        for threads in [1, 2, 3, 8] {
            let out = map_tasks(threads, (0..100u64).collect(), |i| i * i);
            assert_eq!(out, (0..100u64).map(|i| i * i).collect::<Vec<_>>());
        }
    }

    #[test]
    fn exactly_the_asked_threads_run_at_once() {
        use std::sync::atomic::{AtomicUsize, Ordering};
        use std::sync::Condvar;
        let (now, peak) = (AtomicUsize::new(0), AtomicUsize::new(0));
        let (met, all_met) = (Mutex::new(0usize), Condvar::new());
        map_tasks(3, (0..60).collect(), |i: i32| {
            let k = now.fetch_add(1, Ordering::SeqCst) + 1;
            peak.fetch_max(k, Ordering::SeqCst);
            if i < 3 {
                // The first three tasks wait for each other: they can all be in here at once
                // only if three threads run them. The timeout bounds a hang; it measures
                // nothing (a pool of two would reach here with a peak of two).
                let mut n = lock(&met);
                *n += 1;
                all_met.notify_all();
                let wait = std::time::Duration::from_secs(60);
                drop(all_met.wait_timeout_while(n, wait, |n| *n < 3));
            }
            now.fetch_sub(1, Ordering::SeqCst);
        });
        assert_eq!(*lock(&met), 3);
        assert_eq!(peak.load(Ordering::SeqCst), 3, "peak concurrency");
    }

    #[test]
    fn a_pool_is_reused_until_more_threads_or_another_process_ask() {
        let mut slot = Slot::default();
        let a = slot.get(7, 2);
        assert!(Arc::ptr_eq(&a, &slot.get(7, 1)) && Arc::ptr_eq(&a, &slot.get(7, 2)));
        let b = slot.get(7, 5);
        assert!(!Arc::ptr_eq(&a, &b) && Arc::ptr_eq(&b, &slot.get(7, 3)));
        assert_eq!(b.current_num_threads(), 5);
        let c = slot.get(8, 1);
        assert!(!Arc::ptr_eq(&b, &c));
    }

    #[test]
    fn a_panicking_task_reaches_the_caller_and_the_pool_still_works() {
        let r = std::panic::catch_unwind(|| panic_in_job(2));
        assert!(r.is_err());
        assert_eq!(map_tasks(2, vec![1, 2, 3], |x| x + 1), vec![2, 3, 4]);
    }
}
