//! Ctrl-C: the first press asks the run to stop after the points in flight
//! (a training in progress stops at its next step, nothing half-written is
//! kept); the finished points are already in the results file, and rerunning
//! the same command resumes. A second press exits at once.

use std::sync::atomic::{AtomicBool, Ordering};

static STOP: AtomicBool = AtomicBool::new(false);

/// Installs the Ctrl-C handler (once per process; later calls do nothing).
/// Only the commands that check [`requested`] (run, reproduce) install it;
/// the others keep the default, immediate, Ctrl-C.
pub fn install() {
    let _ = ctrlc::set_handler(|| {
        if STOP.swap(true, Ordering::SeqCst) {
            eprintln!("isac: interrupted again: exiting now");
            std::process::exit(130);
        }
        eprintln!("isac: stopping after the points in flight (Ctrl-C again to quit at once)");
    });
}

/// True once a stop was asked for.
pub fn requested() -> bool {
    STOP.load(Ordering::Relaxed)
}
