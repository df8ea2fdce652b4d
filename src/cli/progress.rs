//! Progress bars on stderr, drawn only when stderr is a terminal, and neither `-q` nor `--json`
//! is given.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::sync::Mutex;

/// A [`relic::progress::Progress`] drawn with indicatif.
pub struct Bar {
    bar: Mutex<Option<ProgressBar>>,
    enabled: bool,
}

impl Bar {
    /// A bar that draws unless `quiet` (indicatif hides itself when stderr is not a terminal).
    pub fn new(quiet: bool) -> Self {
        Bar { bar: Mutex::new(None), enabled: !quiet }
    }

    /// Runs `work` as one phase named `what`: the bar shows its name and elapsed time.
    pub fn phase<T>(&self, what: &str, work: impl FnOnce() -> T) -> T {
        use relic::progress::Progress;
        self.start(what, 1);
        let out = work();
        self.advance(1);
        self.finish();
        out
    }
}

impl relic::progress::Progress for Bar {
    fn start(&self, what: &str, total: u64) {
        if !self.enabled {
            return;
        }
        let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
        // A phase of one unit has nothing to count: a spinner and its time, not a bar at 0 %.
        let style = if total <= 1 {
            ProgressStyle::with_template("{msg:>12} {spinner} {elapsed}")
        } else {
            ProgressStyle::with_template("{msg:>12} [{bar:30}] {percent:>3}% {elapsed}")
                .map(|s| s.progress_chars("=> "))
        };
        if let Ok(style) = style {
            bar.set_style(style);
        }
        bar.set_message(what.to_string());
        // Redrawn while a phase works, so its elapsed time moves.
        bar.enable_steady_tick(std::time::Duration::from_millis(250));
        if let Ok(mut b) = self.bar.lock() {
            *b = Some(bar);
        }
    }

    fn advance(&self, delta: u64) {
        if let Ok(b) = self.bar.lock() {
            if let Some(b) = b.as_ref() {
                b.inc(delta);
            }
        }
    }

    fn finish(&self) {
        if let Ok(mut b) = self.bar.lock() {
            if let Some(b) = b.take() {
                b.finish_and_clear();
            }
        }
    }
}
