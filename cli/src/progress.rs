//! A progress bar on stderr that appears only once work has taken more than a second (and only
//! when stderr is a terminal: indicatif hides it otherwise).

use std::sync::Mutex;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressState, ProgressStyle};

pub struct Progress {
    bar: ProgressBar,
    start: Instant,
    shown: bool,
}

impl Progress {
    /// A bar of `total` steps, hidden for its first second.
    pub fn new(total: u64, what: &str) -> Self {
        let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::hidden());
        if let Ok(style) =
            ProgressStyle::with_template("{msg:>12} [{bar:40}] {pos}/{len} ({elapsed})")
        {
            bar.set_style(style.progress_chars("=> "));
        }
        bar.set_message(what.to_string());
        Progress { bar, start: Instant::now(), shown: false }
    }

    /// A bar of `total` steps that also shows the steps per second, to 4 significant digits
    /// (indicatif's `{per_sec}` adds four decimals to every digit of the integer part).
    pub fn with_rate(total: u64, what: &str) -> Self {
        let p = Progress::new(total, what);
        if let Ok(style) = ProgressStyle::with_template(
            "{msg:>12} [{bar:40}] {human_pos}/{human_len} {rate} ({elapsed}, eta {eta})",
        ) {
            let rate = |s: &ProgressState, w: &mut dyn std::fmt::Write| {
                let _ = w.write_str(&nonexp_measure::readable::rate(s.per_sec()));
            };
            p.bar.set_style(style.with_key("rate", rate).progress_chars("=> "));
        }
        p
    }

    /// Advances by `n` steps and names the current phase.
    pub fn step(&mut self, n: u64, phase: &str) {
        if !self.shown && self.start.elapsed() > Duration::from_secs(1) {
            self.bar.set_draw_target(ProgressDrawTarget::stderr());
            self.shown = true;
        }
        self.bar.set_message(phase.to_string());
        self.bar.inc(n);
    }

    pub fn finish(self) {
        self.bar.finish_and_clear();
    }
}

/// Runs `work` with a bar of `total` steps named `what`, which `work` advances through the
/// callback it is given (from any thread).
pub fn with_bar<T>(total: u64, what: &str, work: impl FnOnce(&(dyn Fn(u64) + Sync)) -> T) -> T {
    let bar = Mutex::new(Progress::new(total, what));
    let out = work(&|n| bar.lock().map_or((), |mut b| b.step(n, what)));
    let _ = bar.into_inner().map(Progress::finish);
    out
}
