//! The supervisor's console: children's lines prefixed with their name, the supervisor's own
//! messages, and a live status line that stays at the bottom of a terminal.

use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

/// Shared by the log threads and the supervisor loop (behind a mutex).
#[derive(Debug)]
pub struct Console {
    tty: bool,
    status: String,
    status_shown: bool,
    last_plain_status: Option<Instant>,
    width: usize,
}

/// How often the status is printed as a plain line when stderr is not a terminal.
const PLAIN_STATUS_PERIOD: Duration = Duration::from_secs(5);

impl Console {
    /// A console on stderr; the status line is live only on a terminal.
    pub fn new() -> Self {
        Self {
            tty: std::io::stderr().is_terminal(),
            status: String::new(),
            status_shown: false,
            last_plain_status: None,
            width: 18,
        }
    }

    /// Widens the name column for these process names.
    pub fn fit_names<'a>(&mut self, names: impl IntoIterator<Item = &'a str>) {
        self.width = names.into_iter().map(str::len).max().unwrap_or(8).max(7);
    }

    fn clear_status(&mut self, err: &mut impl Write) {
        if self.tty && self.status_shown {
            let _ = write!(err, "\r\x1b[2K");
            self.status_shown = false;
        }
    }

    fn redraw_status(&mut self, err: &mut impl Write) {
        if self.tty && !self.status.is_empty() {
            let _ = write!(err, "{}", self.status);
            self.status_shown = true;
        }
        let _ = err.flush();
    }

    /// One line of a child's output.
    pub fn child_line(&mut self, name: &str, text: &str) {
        let mut err = std::io::stderr().lock();
        self.clear_status(&mut err);
        let _ = writeln!(err, "[{name:>width$}] {text}", width = self.width);
        self.redraw_status(&mut err);
    }

    /// One message of the supervisor itself.
    pub fn say(&mut self, text: &str) {
        let mut err = std::io::stderr().lock();
        self.clear_status(&mut err);
        let _ = writeln!(err, "[{:>width$}] {text}", "dexpipe", width = self.width);
        self.redraw_status(&mut err);
    }

    /// Replaces the status line (shown live on a terminal, every few seconds otherwise).
    pub fn status(&mut self, text: String) {
        if self.tty {
            let mut err = std::io::stderr().lock();
            self.clear_status(&mut err);
            self.status = text;
            self.redraw_status(&mut err);
        } else {
            let due = self
                .last_plain_status
                .is_none_or(|t| t.elapsed() >= PLAIN_STATUS_PERIOD);
            if due {
                self.last_plain_status = Some(Instant::now());
                self.say(&format!("status: {text}"));
            }
        }
    }

    /// Removes the status line (before the summary).
    pub fn finish(&mut self) {
        let mut err = std::io::stderr().lock();
        self.clear_status(&mut err);
        self.status.clear();
        let _ = err.flush();
    }
}

impl Default for Console {
    fn default() -> Self {
        Self::new()
    }
}
