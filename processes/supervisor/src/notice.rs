//! What the supervision state machine tells the user: one typed notice per thing that happened
//! to a child or to the run, and why the run ended. Their `Display` is the console text.

use std::fmt;
use std::time::Duration;

use crate::child::Ending;
use crate::machine::REAP_TIMEOUT;

/// Why the supervisor killed a child that was running.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KillCause {
    /// It sent no heartbeat for `heartbeat_timeout_s`.
    Silent,
    /// It sent no first heartbeat within `startup_timeout_s`.
    NoStartupHeartbeat,
}

impl fmt::Display for KillCause {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            KillCause::Silent => "went silent",
            KillCause::NoStartupHeartbeat => "no heartbeat at startup",
        })
    }
}

/// How one run of a child ended, with why the supervisor killed it when it did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Exit {
    /// Its exit code or signal.
    pub ending: Ending,
    /// Set when the supervisor killed it.
    pub killed: Option<KillCause>,
}

impl fmt::Display for Exit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.killed {
            Some(cause) => write!(f, "{cause}, {}", self.ending),
            None => write!(f, "{}", self.ending),
        }
    }
}

/// Why a run ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum StopReason {
    /// SIGINT or SIGTERM reached the supervisor.
    Signal,
    /// The configured duration passed.
    Duration(Duration),
    /// A required process failed for good.
    RequiredFailed(String),
    /// A process could not be started.
    SpawnFailed {
        /// The process.
        process: String,
        /// Why.
        error: String,
    },
    /// Every source exited cleanly.
    SourcesFinished,
}

impl fmt::Display for StopReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StopReason::Signal => f.write_str("stop requested (signal)"),
            StopReason::Duration(d) => write!(f, "duration of {:.1} s reached", d.as_secs_f64()),
            StopReason::RequiredFailed(process) => write!(f, "required process {process} failed"),
            StopReason::SpawnFailed { process, error } => {
                write!(f, "cannot start {process}: {error}")
            }
            StopReason::SourcesFinished => f.write_str("every source finished"),
        }
    }
}

/// Something the user is told about a child or the run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Notice {
    /// A child sent its first heartbeat.
    Ready {
        /// The process.
        process: String,
        /// Its pid.
        pid: u32,
        /// Time from its start to that heartbeat.
        after: Duration,
    },
    /// A child ended and will be started again.
    Restarting {
        /// The process.
        process: String,
        /// The pid that ended.
        pid: u32,
        /// How it ended.
        exit: Exit,
        /// The delay before the restart; `None`: too long to represent, so never.
        backoff: Option<Duration>,
        /// Which restart this is, from 1.
        attempt: u32,
        /// `restart_limit`.
        limit: u32,
    },
    /// A child failed and is not restarted.
    Failed {
        /// The process.
        process: String,
        /// The pid that ended.
        pid: u32,
        /// How it ended.
        exit: Exit,
        /// Its policy would restart it, but it has used its `restart_limit`.
        limit_reached: bool,
    },
    /// A child exited cleanly and is not restarted.
    Finished {
        /// The process.
        process: String,
        /// The pid that ended.
        pid: u32,
        /// How it ended.
        exit: Exit,
    },
    /// A running child went silent: it is killed.
    Silent {
        /// The process.
        process: String,
        /// Its pid.
        pid: u32,
        /// Time since its last heartbeat.
        silent_for: Duration,
    },
    /// A starting child sent no heartbeat in time: it is killed.
    NoHeartbeat {
        /// The process.
        process: String,
        /// Its pid.
        pid: u32,
        /// `startup_timeout_s`.
        within: Duration,
    },
    /// The run is stopping.
    Stopping(StopReason),
    /// A child exited during the stop other than by exit code 0 or SIGTERM.
    StoppedWith {
        /// The process.
        process: String,
        /// How it ended.
        ending: Ending,
    },
    /// A child did not exit within the grace period after its SIGTERM: it gets SIGKILL.
    GraceOver {
        /// The process.
        process: String,
        /// Its pid.
        pid: u32,
        /// `grace_period_s`.
        grace: Duration,
    },
    /// A child sent SIGKILL at the end of its grace period was not reaped within
    /// [`REAP_TIMEOUT`]: the stop goes on without it.
    NotReaped {
        /// The process.
        process: String,
        /// Its pid.
        pid: u32,
    },
}

impl fmt::Display for Notice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Notice::Ready {
                process,
                pid,
                after,
            } => write!(
                f,
                "{process} is ready (pid {pid}, {:.0} ms)",
                after.as_secs_f64() * 1e3
            ),
            Notice::Restarting {
                process,
                pid,
                exit,
                backoff: Some(Duration::ZERO),
                attempt,
                limit,
            } => write!(
                f,
                "{process} (pid {pid}) ended: {exit}; restarting at once ({attempt} of {limit})"
            ),
            Notice::Restarting {
                process,
                pid,
                exit,
                backoff: Some(backoff),
                attempt,
                limit,
            } => write!(
                f,
                "{process} (pid {pid}) ended: {exit}; restarting in {:.2} s ({attempt} of {limit})",
                backoff.as_secs_f64()
            ),
            Notice::Restarting {
                process,
                pid,
                exit,
                backoff: None,
                attempt,
                limit,
            } => write!(
                f,
                "{process} (pid {pid}) ended: {exit}; restart {attempt} of {limit} never comes \
                 (its backoff is too long to represent)"
            ),
            Notice::Failed {
                process,
                pid,
                exit,
                limit_reached,
            } => write!(
                f,
                "{process} (pid {pid}) failed: {exit}{}",
                if *limit_reached {
                    " (restart limit reached)"
                } else {
                    ""
                }
            ),
            Notice::Finished { process, pid, exit } => {
                write!(f, "{process} (pid {pid}) finished: {exit}")
            }
            Notice::Silent {
                process,
                pid,
                silent_for,
            } => write!(
                f,
                "{process} (pid {pid}) silent for {:.1} s: killing it",
                silent_for.as_secs_f64()
            ),
            Notice::NoHeartbeat {
                process,
                pid,
                within,
            } => write!(
                f,
                "{process} (pid {pid}) sent no heartbeat within {:.1} s: killing it",
                within.as_secs_f64()
            ),
            Notice::Stopping(reason) => write!(f, "stopping: {reason}"),
            Notice::StoppedWith { process, ending } => {
                write!(f, "{process} stopped with {ending}")
            }
            Notice::GraceOver {
                process,
                pid,
                grace,
            } => write!(
                f,
                "{process} (pid {pid}) did not stop within the grace period of {:.1} s: SIGKILL",
                grace.as_secs_f64()
            ),
            Notice::NotReaped { process, pid } => write!(
                f,
                "{process} (pid {pid}) was not reaped {:.1} s after its SIGKILL: the stop goes \
                 on without it",
                REAP_TIMEOUT.as_secs_f64()
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // The integration tests and users read these lines; they are the texts of the supervisor
    // before its state machine.
    #[test]
    fn the_console_texts() {
        let exit = Exit {
            ending: Ending::Signal(libc::SIGKILL),
            killed: None,
        };
        let restarting = Notice::Restarting {
            process: "sink".into(),
            pid: 7,
            exit,
            backoff: Some(Duration::from_millis(500)),
            attempt: 1,
            limit: 3,
        };
        assert_eq!(
            restarting.to_string(),
            "sink (pid 7) ended: signal 9 (SIGKILL); restarting in 0.50 s (1 of 3)"
        );
        let ready = Notice::Ready {
            process: "sink".into(),
            pid: 7,
            after: Duration::from_millis(42),
        };
        assert_eq!(ready.to_string(), "sink is ready (pid 7, 42 ms)");
        let failed = Notice::Failed {
            process: "sink".into(),
            pid: 7,
            exit: Exit {
                ending: Ending::Signal(libc::SIGKILL),
                killed: Some(KillCause::Silent),
            },
            limit_reached: true,
        };
        assert_eq!(
            failed.to_string(),
            "sink (pid 7) failed: went silent, signal 9 (SIGKILL) (restart limit reached)"
        );
        assert_eq!(
            Notice::Stopping(StopReason::Signal).to_string(),
            "stopping: stop requested (signal)"
        );
        assert_eq!(
            StopReason::SourcesFinished.to_string(),
            "every source finished"
        );
        assert_eq!(
            StopReason::Duration(Duration::from_secs(8)).to_string(),
            "duration of 8.0 s reached"
        );
        let grace = Notice::GraceOver {
            process: "tap".into(),
            pid: 9,
            grace: Duration::from_secs(3),
        };
        assert!(grace
            .to_string()
            .contains("did not stop within the grace period of 3.0 s: SIGKILL"));
    }
}
