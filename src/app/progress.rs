//! Progress bars of the commands: on stderr when it is a terminal and the command is not
//! quiet, hidden otherwise.

use crate::sim::SimObserver;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;

/// A progress bar on stderr when it is a terminal and not `quiet`, else a hidden one.
pub fn bar(quiet: bool) -> ProgressBar {
    if quiet || !std::io::stderr().is_terminal() {
        ProgressBar::hidden()
    } else {
        ProgressBar::with_draw_target(Some(0), ProgressDrawTarget::stderr())
    }
}

/// A progress bar following a simulation, in tenths of simulated seconds.
pub struct SimProgress(pub ProgressBar);

impl SimProgress {
    /// A simulation's bar ([`bar`]), labelled "simulating".
    pub fn new(quiet: bool) -> SimProgress {
        let b = bar(quiet);
        if let Ok(style) =
            ProgressStyle::with_template("simulating {bar:40} {msg} [{elapsed_precise}, eta {eta}]")
        {
            b.set_style(style);
        }
        SimProgress(b)
    }

    /// Removes the bar from the terminal.
    pub fn finish(&self) {
        self.0.finish_and_clear();
    }
}

impl SimObserver for SimProgress {
    fn on_progress(&mut self, t: f64, total: f64) {
        self.0.set_length((total * 10.0) as u64);
        self.0.set_message(format!("{total:.0} s"));
        self.0.set_position((t * 10.0) as u64);
    }
}
