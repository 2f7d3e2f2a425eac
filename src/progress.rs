//! Where progress goes: an indicatif bar on a terminal; when stderr is not a terminal (a log
//! file, CI, a pipe), plain text lines at most every [`PLAIN_EVERY_S`] seconds, so a long run
//! still says how far it is; nothing when progress is switched off.

use indicatif::{ProgressDrawTarget, TermLike};
use std::io::{IsTerminal, Write};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Seconds between plain progress lines.
pub const PLAIN_EVERY_S: f64 = 10.0;

/// Plain lines for a non-terminal stderr.
#[derive(Debug)]
struct PlainLines {
    last: Mutex<Option<Instant>>,
}

impl TermLike for PlainLines {
    fn width(&self) -> u16 {
        120
    }
    fn move_cursor_up(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn move_cursor_down(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn move_cursor_right(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn move_cursor_left(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn write_line(&self, s: &str) -> std::io::Result<()> {
        self.write_str(s)
    }
    fn write_str(&self, s: &str) -> std::io::Result<()> {
        let mut last = self.last.lock().expect("progress lock");
        if s.trim().is_empty() || last.is_some_and(|t| t.elapsed() < Duration::from_secs_f64(PLAIN_EVERY_S)) {
            return Ok(());
        }
        *last = Some(Instant::now());
        writeln!(std::io::stderr(), "{}", s.trim_end())
    }
    fn clear_line(&self) -> std::io::Result<()> {
        Ok(())
    }
    fn flush(&self) -> std::io::Result<()> {
        std::io::stderr().flush()
    }
}

/// The draw target of a progress bar: the terminal, plain lines, or hidden (`show` false).
pub fn target(show: bool) -> ProgressDrawTarget {
    if !show {
        ProgressDrawTarget::hidden()
    } else if std::io::stderr().is_terminal() {
        ProgressDrawTarget::stderr()
    } else {
        ProgressDrawTarget::term_like_with_hz(Box::new(PlainLines { last: Mutex::new(None) }), 1)
    }
}
