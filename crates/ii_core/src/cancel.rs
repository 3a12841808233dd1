//! Stopping a batch from outside while it runs.

use std::sync::atomic::{AtomicBool, Ordering};

/// Steps of one trajectory between two calls of a [`Cancel`]'s poll: well under a
/// millisecond of work for any controller and method, and a negligible share of it.
pub const POLL_EVERY: u32 = 4096;

/// A request to stop a batch, set by another thread ([`Cancel::cancel`]) or found by a poll
/// that the running trajectories call now and then.
///
/// A poll lets a caller that runs a batch on its own thread (a one-row batch runs inline)
/// look for outside events, such as a pending Ctrl-C, without a second thread. It is called
/// from whichever thread integrates a trajectory, every [`POLL_EVERY`] steps of that
/// trajectory; once it returns `true` the batch stops as if cancelled.
pub struct Cancel<'a> {
    flag: AtomicBool,
    poll: Option<&'a (dyn Fn() -> bool + Sync)>,
}

impl Default for Cancel<'_> {
    fn default() -> Self {
        Self::new()
    }
}

impl<'a> Cancel<'a> {
    /// A request not yet made, without a poll.
    pub fn new() -> Self {
        Cancel {
            flag: AtomicBool::new(false),
            poll: None,
        }
    }

    /// A request not yet made, with a poll.
    pub fn with_poll(poll: &'a (dyn Fn() -> bool + Sync)) -> Self {
        Cancel {
            flag: AtomicBool::new(false),
            poll: Some(poll),
        }
    }

    /// Asks the batch to stop; every worker stops after its current step.
    pub fn cancel(&self) {
        self.flag.store(true, Ordering::Relaxed);
    }

    pub fn is_cancelled(&self) -> bool {
        self.flag.load(Ordering::Relaxed)
    }

    /// Whether this request has a poll; without one, [`Self::is_cancelled`] alone decides
    /// every check.
    pub(crate) fn polls(&self) -> bool {
        self.poll.is_some()
    }

    /// Whether the trajectory should stop after this step; `countdown` is the trajectory's
    /// own count of steps to its next poll.
    #[inline(always)]
    pub(crate) fn should_stop(&self, countdown: &mut u32) -> bool {
        if self.is_cancelled() {
            return true;
        }
        if let Some(poll) = self.poll {
            *countdown = countdown.saturating_sub(1);
            if *countdown == 0 {
                *countdown = POLL_EVERY;
                if poll() {
                    self.cancel();
                    return true;
                }
            }
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::AtomicU32;

    #[test]
    fn the_poll_runs_every_poll_every_steps_and_its_answer_cancels() {
        let calls = AtomicU32::new(0);
        let poll = || calls.fetch_add(1, Ordering::Relaxed) + 1 == 3;
        let c = Cancel::with_poll(&poll);
        let mut countdown = POLL_EVERY;
        let steps = (1..=10 * POLL_EVERY)
            .find(|_| c.should_stop(&mut countdown))
            .unwrap();
        assert_eq!(steps, 3 * POLL_EVERY);
        assert!(c.is_cancelled());
        assert_eq!(calls.load(Ordering::Relaxed), 3);
    }

    #[test]
    fn without_a_poll_only_the_flag_stops() {
        let c = Cancel::new();
        let mut countdown = POLL_EVERY;
        assert!(!(0..3 * POLL_EVERY).any(|_| c.should_stop(&mut countdown)));
        c.cancel();
        assert!(c.should_stop(&mut countdown));
    }
}
