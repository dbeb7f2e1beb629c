//! What a run tells its user while it works: progress bars (indicatif) on a
//! terminal, plain log lines otherwise, nothing with `--quiet`.
//!
//! Bars are drawn only when stderr is a terminal; piped or redirected
//! output gets one line per event instead, so CI logs and `2> log.txt`
//! stay readable.

use std::io::IsTerminal;
use std::time::Duration;

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};

/// The reporter of a run; shared by every worker thread.
#[derive(Clone, Debug)]
pub struct Progress {
    multi: Option<MultiProgress>,
    quiet: bool,
}

impl Progress {
    /// True under `--quiet`: print nothing but errors.
    pub fn quiet(&self) -> bool {
        self.quiet
    }

    /// Bars if stderr is a terminal and not `quiet`, log lines otherwise.
    pub fn new(quiet: bool) -> Self {
        let bars = !quiet && std::io::stderr().is_terminal();
        Progress {
            multi: bars.then(|| MultiProgress::with_draw_target(ProgressDrawTarget::stderr())),
            quiet,
        }
    }

    /// A reporter that prints nothing (for library callers and tests).
    pub fn silent() -> Self {
        Progress {
            multi: None,
            quiet: true,
        }
    }

    /// True when bars are drawn.
    pub fn has_bars(&self) -> bool {
        self.multi.is_some()
    }

    /// A line for the user (above the bars when they are drawn).
    pub fn log(&self, msg: &str) {
        if self.quiet {
            return;
        }
        match &self.multi {
            Some(m) => {
                let _ = m.println(msg);
            }
            None => eprintln!("{msg}"),
        }
    }

    /// A warning: something was found and handled that the user should know of.
    pub fn warn(&self, msg: &str) {
        self.log(&format!("isac: warning: {msg}"));
    }

    /// A line only worth printing when no bar shows the same thing
    /// (e.g. every epoch of a training).
    pub fn detail(&self, msg: &str) {
        if self.multi.is_none() {
            self.log(msg);
        }
    }

    /// A bar of `len` steps labelled `prefix`; hidden without a terminal.
    /// `unit` names what is counted (e.g. "points", "steps").
    pub fn bar(&self, len: u64, prefix: String, unit: &str) -> ProgressBar {
        let Some(m) = &self.multi else {
            return ProgressBar::hidden();
        };
        let template = format!("{{prefix:<28}} [{{bar:30}}] {{pos}}/{{len}} {unit} {{elapsed}} (eta {{eta}}) {{msg}}");
        let style = ProgressStyle::with_template(&template)
            .expect("valid template")
            .progress_chars("=> ");
        let bar = m.add(ProgressBar::new(len).with_style(style).with_prefix(prefix));
        bar.enable_steady_tick(Duration::from_millis(250));
        bar
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_bars_when_quiet() {
        assert!(!Progress::new(true).has_bars());
        let p = Progress::silent();
        assert!(p.bar(10, "x".into(), "steps").is_hidden());
    }
}
