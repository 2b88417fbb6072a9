//! What a person sees while a command runs: progress bars and lines above them on a terminal; on anything
//! else (a log file, a batch job's output) periodic progress lines, so that a long job shows life.

use std::io::{IsTerminal, Write};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle, TermLike};

/// Seconds between two progress lines when stderr is not a terminal (`VPUSH_PROGRESS_SECONDS` overrides).
const LOG_EVERY_S: u64 = 30;

/// Whether progress goes to stderr as lines rather than as a bar.
fn logs_progress() -> bool {
    !std::io::stderr().is_terminal()
}

/// Prints a line above the bar, or to stderr as a line of its own when there is no bar to print above.
pub fn say(bar: &ProgressBar, line: String) {
    if bar.is_hidden() || logs_progress() {
        eprintln!("{line}");
    } else {
        bar.println(line);
    }
}

/// A progress bar with the house style; off a terminal, the same text as a line on stderr at most every
/// `LOG_EVERY_S` seconds (and the first state at once).
pub fn progress_bar(len: u64, template: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    if logs_progress() {
        let every = std::env::var("VPUSH_PROGRESS_SECONDS")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(LOG_EVERY_S);
        bar.set_draw_target(ProgressDrawTarget::term_like(Box::new(ProgressLog {
            every: Duration::from_secs(every),
            last: Mutex::new(None),
        })));
    }
    bar
}

/// A terminal stand-in that turns redraws of the bar into occasional lines on stderr.
#[derive(Debug)]
struct ProgressLog {
    every: Duration,
    last: Mutex<Option<Instant>>,
}

impl TermLike for ProgressLog {
    fn width(&self) -> u16 {
        100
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

    fn write_line(&self, line: &str) -> std::io::Result<()> {
        let now = Instant::now();
        let mut last = self.last.lock().unwrap_or_else(|e| e.into_inner());
        let due = last.is_none_or(|t| now.duration_since(t) >= self.every);
        if due && !line.trim().is_empty() {
            *last = Some(now);
            writeln!(std::io::stderr(), "{}", line.trim_end())?;
        }
        Ok(())
    }

    fn write_str(&self, s: &str) -> std::io::Result<()> {
        self.write_line(s)
    }

    fn clear_line(&self) -> std::io::Result<()> {
        Ok(())
    }

    fn flush(&self) -> std::io::Result<()> {
        std::io::stderr().flush()
    }
}
