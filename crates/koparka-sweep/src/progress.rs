//! A sweep's progress on stderr (a bar redrawn in place on a terminal, a plain line now and then otherwise) and its stop on Ctrl-C or a scheduler's SIGTERM: runs under way finish, none starts, the finished rows stay in the journal.

use std::io::{IsTerminal, Write};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    // Only async-signal-safe work here: a second signal means "now", and ends the process.
    if STOP.swap(true, Ordering::SeqCst) {
        // SAFETY: `_exit` is async-signal-safe; the journal's lines are flushed as each is written.
        unsafe { libc::_exit(130) };
    }
}

/// Asks for a clean stop on SIGINT (Ctrl-C) and SIGTERM (what Kubernetes and Slurm send first).
pub fn catch_stop_signals() {
    let handler = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
    // SAFETY: the handler only touches an atomic and calls `_exit`, both async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, handler);
        libc::signal(libc::SIGTERM, handler);
    }
}

/// Whether a stop was asked for.
pub fn stopping() -> bool {
    STOP.load(Ordering::SeqCst)
}

/// Asks for a stop as a signal would (the test hook `KOPARKA_SWEEP_STOP_AFTER` uses it, and
/// Python's Ctrl-C).
pub fn stop() {
    STOP.store(true, Ordering::SeqCst);
}

/// Forgets a stop asked for before: a process that goes on after a stopped sweep (Python's) starts
/// its next sweep afresh.
pub fn clear_stop() {
    STOP.store(false, Ordering::SeqCst);
}

/// Runs done of the total, the rate and the time left, on stderr.
pub struct Progress {
    total: usize,
    skipped: usize,
    start: Instant,
    terminal: bool,
    state: Mutex<(usize, Instant)>,
}

/// How often a plain progress line is printed when stderr is not a terminal (a log file).
const LINE_EVERY: Duration = Duration::from_secs(10);

impl Progress {
    /// `total` runs, of which `skipped` were done before (a resumed sweep).
    pub fn new(total: usize, skipped: usize) -> Self {
        let terminal = std::io::stderr().is_terminal();
        let now = Instant::now();
        Self { total, skipped, start: now, terminal, state: Mutex::new((skipped, now)) }
    }

    /// One more run done.
    pub fn tick(&self) {
        let Ok(mut s) = self.state.lock() else { return };
        s.0 += 1;
        let now = Instant::now();
        let due = if self.terminal { now.duration_since(s.1) >= Duration::from_millis(100) } else { now.duration_since(s.1) >= LINE_EVERY };
        if due || s.0 == self.total {
            s.1 = now;
            self.show(s.0, s.0 == self.total);
        }
    }

    fn show(&self, done: usize, last: bool) {
        let secs = self.start.elapsed().as_secs_f64();
        let here = done - self.skipped;
        let rate = if secs > 0.0 { here as f64 / secs } else { 0.0 };
        let left = if rate > 0.0 { format!("{:.0} s left", (self.total - done) as f64 / rate) } else { "time left unknown".into() };
        let mut err = std::io::stderr().lock();
        if self.terminal {
            let width = 30;
            let filled = (done * width).checked_div(self.total).unwrap_or(width).min(width);
            let bar: String = "#".repeat(filled) + &"-".repeat(width - filled);
            let _ = write!(err, "\r[{bar}] {done}/{} runs, {rate:.1} runs/s, {left}   ", self.total);
            if last {
                let _ = writeln!(err);
            }
        } else {
            let _ = writeln!(err, "sweep: {done}/{} runs, {rate:.1} runs/s, {left}", self.total);
        }
    }

    /// Ends a bar drawn in place, so that what follows starts on its own line.
    pub fn finish(&self) {
        if let Ok(s) = self.state.lock()
            && self.terminal
            && s.0 < self.total
        {
            let _ = writeln!(std::io::stderr());
        }
    }
}
