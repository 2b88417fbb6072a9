//! What a person at the terminal sees while a command runs: progress bars and lines above them.

use indicatif::{ProgressBar, ProgressStyle};

/// Prints a line above the bar, or to stderr when the bar is hidden (not a terminal: a log file).
pub fn say(bar: &ProgressBar, line: String) {
    if bar.is_hidden() {
        eprintln!("{line}");
    } else {
        bar.println(line);
    }
}

/// A progress bar with the house style.
pub fn progress_bar(len: u64, template: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}
