//! The commands' [`Progress`]: on a terminal, a bar for long work and a line per
//! stage; otherwise (cron, a pipe, a log file) no bar, only one line per stage on
//! stderr, so that a log reads as a list of what was done.

use crate::progress::Progress;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::sync::Mutex;

pub struct Terminal {
    interactive: bool,
    bar: Mutex<Option<ProgressBar>>,
    /// `META_CRASH_AT=<stage>:<session>`: abort when that stage of that session
    /// begins, as kill -9 would (no destructor runs). The crash tests' one hook, here
    /// in the command line so that the library's API carries none.
    crash_at: Option<(String, String)>,
    session: Mutex<String>,
}

impl Terminal {
    /// Bars only when stdout is a terminal (indicatif draws on stderr, but a user who
    /// redirects stdout is logging).
    pub fn new() -> Terminal {
        let crash_at = std::env::var("META_CRASH_AT")
            .ok()
            .and_then(|v| v.split_once(':').map(|(a, b)| (a.to_string(), b.to_string())));
        Terminal {
            interactive: std::io::stdout().is_terminal() && std::io::stderr().is_terminal(),
            bar: Mutex::new(None),
            crash_at,
            session: Mutex::new(String::new()),
        }
    }
}

impl Default for Terminal {
    fn default() -> Self {
        Terminal::new()
    }
}

impl Progress for Terminal {
    fn stage(&self, what: &str) {
        say_err!("meta: {what}");
        if let Some((stage, session)) = &self.crash_at
            && let Ok(mut current) = self.session.lock()
        {
            if let Some(s) = what.strip_prefix("session ") {
                *current = s.to_string();
            }
            if *current == *session && what.split_whitespace().next() == Some(stage.as_str()) {
                std::process::abort();
            }
        }
    }

    fn start(&self, what: &str, len: u64) {
        if !self.interactive || len == 0 {
            return;
        }
        let b = ProgressBar::new(len);
        if let Ok(style) = ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} ({eta})") {
            b.set_style(style.progress_chars("=> "));
        }
        b.set_message(what.to_string());
        if let Ok(mut slot) = self.bar.lock() {
            *slot = Some(b);
        }
    }

    fn step(&self) {
        if let Ok(slot) = self.bar.lock()
            && let Some(b) = slot.as_ref()
        {
            b.inc(1);
        }
    }

    fn done(&self) {
        if let Ok(mut slot) = self.bar.lock()
            && let Some(b) = slot.take()
        {
            b.finish_and_clear();
        }
    }
}
