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

/// An error and its causes on one line, each cause once: a library error whose message already quotes its
/// source (`"{path}: {source}"`) would otherwise print the source twice.
pub fn error_line(error: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in error.chain() {
        let part = cause.to_string();
        if text.contains(&part) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&part);
    }
    text.split_whitespace().collect::<Vec<_>>().join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A library error whose message names its source, as `thiserror`'s `"{path}: {source}"` does.
    #[derive(Debug)]
    struct Quoting(std::io::Error);

    impl std::fmt::Display for Quoting {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            write!(f, "/x/view-gain.json: {}", self.0)
        }
    }

    impl std::error::Error for Quoting {
        fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
            Some(&self.0)
        }
    }

    #[test]
    fn an_error_line_names_each_cause_once_on_one_line() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "No such file");
        let error = anyhow::Error::new(Quoting(io)).context("cannot load\nthe model");
        assert_eq!(
            error_line(&error),
            "cannot load the model: /x/view-gain.json: No such file"
        );
        let plain = anyhow::anyhow!("bad seed").context("--seed-start");
        assert_eq!(error_line(&plain), "--seed-start: bad seed");
    }
}
