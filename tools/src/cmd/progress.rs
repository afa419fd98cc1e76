//! Progress on stderr for every subcommand that may run longer than a second: a spinner with
//! the elapsed time, or a bar with a count. indicatif draws only on a terminal, so piped
//! output (and JSON on stdout) stays clean.

use std::borrow::Cow;
use std::time::Duration;

use indicatif::{ProgressBar, ProgressFinish, ProgressStyle};

/// A spinner showing `message` and the elapsed time until it is finished or dropped (then
/// cleared). Print with `bar.suspend(|| println!(..))`: `bar.println` prints nothing when the
/// bar is hidden.
pub fn spinner(message: impl Into<Cow<'static, str>>) -> ProgressBar {
    let bar = ProgressBar::new_spinner().with_finish(ProgressFinish::AndClear);
    bar.set_style(
        ProgressStyle::with_template("{spinner} {msg} ({elapsed})")
            .unwrap_or_else(|_| ProgressStyle::default_spinner()),
    );
    bar.set_message(message);
    bar.enable_steady_tick(Duration::from_millis(100));
    bar
}

/// A bar of `len` steps of `unit` (e.g. `frames`), showing `message`.
pub fn bar(len: u64, message: impl Into<Cow<'static, str>>, unit: &str) -> ProgressBar {
    let bar = ProgressBar::new(len).with_finish(ProgressFinish::AndClear);
    let template = format!("{{spinner}} {{msg}} [{{bar:30}}] {{pos}}/{{len}} {unit} ({{elapsed}})");
    bar.set_style(
        ProgressStyle::with_template(&template)
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_message(message);
    bar.enable_steady_tick(Duration::from_millis(100));
    bar
}
