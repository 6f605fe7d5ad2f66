//! Real-time scheduling for the threads on the latency path (tracking and output): SCHED_FIFO
//! at the rig's `tracker.realtime_priority`, so a compile, a browser or the simulated cameras'
//! rendering on the same cores waits for a frame set instead of the other way round.
//!
//! The priority is asked for, never required: without root or CAP_SYS_NICE (or an `rtprio`
//! limit) the run goes on at normal priority and says why. The kernel's real-time throttling
//! (`/proc/sys/kernel/sched_rt_runtime_us`, 95 % by default) keeps a runaway thread from
//! locking up the machine.

use thread_priority::{
    set_thread_priority_and_policy, thread_native_id, RealtimeThreadSchedulePolicy, ThreadPriority,
    ThreadPriorityValue, ThreadSchedulePolicy,
};

/// Why the calling thread could not be given real-time priority.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RealtimeError {
    /// The priority is outside 1 … 99.
    #[error("real-time priority {0} is outside 1 ... 99")]
    OutOfRange(u8),
    /// The operating system refused (usually EPERM: no permission).
    #[error(
        "the system refused real-time priority {priority} ({reason}); run as root, give the \
         binary CAP_SYS_NICE (sudo setcap cap_sys_nice+ep PATH), or raise rtprio in \
         /etc/security/limits.conf; set tracker.realtime_priority = 0 to stop asking"
    )]
    Refused {
        /// The priority asked for.
        priority: u8,
        /// The operating system's reason.
        reason: String,
    },
}

/// Schedules the calling thread SCHED_FIFO at `priority` (1 … 99).
pub fn make_current_thread_realtime(priority: u8) -> Result<(), RealtimeError> {
    if !(1..=99).contains(&priority) {
        return Err(RealtimeError::OutOfRange(priority));
    }
    let value =
        ThreadPriorityValue::try_from(priority).map_err(|_| RealtimeError::OutOfRange(priority))?;
    set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::Crossplatform(value),
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    )
    .map_err(|e| RealtimeError::Refused {
        priority,
        reason: match e {
            thread_priority::Error::OS(code) => std::io::Error::from_raw_os_error(code).to_string(),
            other => other.to_string(),
        },
    })
}

/// What a run got when it asked for real-time priority, for its start-up line and summary.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RealtimeOutcome {
    /// The rig asks for normal scheduling (`tracker.realtime_priority = 0`).
    Off,
    /// Frames are taken as fast as they go (`--replay-speed max`): no deadline, so no
    /// real-time priority.
    NotLive,
    /// Every thread on the latency path runs SCHED_FIFO at this priority.
    Granted(u8),
    /// The request was refused; the run goes on at normal priority.
    Refused(RealtimeError),
}

impl RealtimeOutcome {
    /// The priority in force, 0 when normal scheduling.
    pub fn priority(&self) -> u8 {
        match self {
            RealtimeOutcome::Granted(p) => *p,
            _ => 0,
        }
    }

    /// One line for the start of a run.
    pub fn describe(&self) -> String {
        match self {
            RealtimeOutcome::Off => "normal scheduling (tracker.realtime_priority = 0)".into(),
            RealtimeOutcome::NotLive => {
                "normal scheduling (as fast as it goes: no deadline to keep)".into()
            }
            RealtimeOutcome::Granted(p) => {
                format!("tracking and output at real-time priority {p} (SCHED_FIFO)")
            }
            RealtimeOutcome::Refused(e) => format!("normal; {e}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use thread_priority::{thread_schedule_policy, ThreadSchedulePolicy};

    #[test]
    fn priorities_outside_fifo_range_are_refused_before_asking() {
        for p in [0, 100, 255] {
            assert_eq!(
                make_current_thread_realtime(p),
                Err(RealtimeError::OutOfRange(p))
            );
        }
    }

    /// On a thread of its own (the test harness's threads keep their policy): either the
    /// thread now runs SCHED_FIFO, or the refusal says how to get permission. Which one
    /// depends on who runs the test; both are checked.
    #[test]
    fn a_granted_request_changes_the_policy_and_a_refusal_explains_itself() {
        let (result, policy) = std::thread::spawn(|| {
            let r = make_current_thread_realtime(5);
            (r, thread_schedule_policy().expect("the policy can be read"))
        })
        .join()
        .expect("the thread ran");
        match result {
            Ok(()) => assert_eq!(
                policy,
                ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo)
            ),
            Err(e) => {
                assert!(matches!(e, RealtimeError::Refused { priority: 5, .. }));
                assert!(e.to_string().contains("CAP_SYS_NICE"), "{e}");
                assert!(matches!(policy, ThreadSchedulePolicy::Normal(_)));
            }
        }
    }
}
