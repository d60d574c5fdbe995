//! A sweep's progress on stderr (a bar redrawn in place on a terminal, a plain line now and then otherwise) and its stop on Ctrl-C or a scheduler's SIGTERM: runs under way finish (what is waited for is said), none starts, the finished rows stay in the journal; a second signal ends it at once, its temporaries removed.

use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

static STOP: AtomicBool = AtomicBool::new(false);
/// A second signal came (or one came while no runs were under way): end now.
static NOW: AtomicBool = AtomicBool::new(false);
/// Whether the runs have begun and not ended: only then is there anything to wait for.
static RUNNING: AtomicBool = AtomicBool::new(false);
/// Runs under way, said by the first Ctrl-C.
static IN_FLIGHT: AtomicUsize = AtomicUsize::new(0);
/// Whether the thread that ends the process on [`NOW`] is there; without it the handler ends it.
static WATCHING: AtomicBool = AtomicBool::new(false);
/// The folders whose temporaries this process made are removed on the way out.
static CLEAN: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// Writes `bytes` to stderr from a signal handler (`write` is async-signal-safe; nothing allocates).
fn say(bytes: &[u8]) {
    // SAFETY: a plain write of a buffer that lives through the call to descriptor 2.
    unsafe { libc::write(2, bytes.as_ptr().cast(), bytes.len()) };
}

extern "C" fn on_signal(_: libc::c_int) {
    // Only async-signal-safe work here: atomics and `write`. The first signal while runs are under
    // way lets them finish; a second, or one before the runs or after them, means "now".
    if !RUNNING.load(Ordering::SeqCst) || STOP.swap(true, Ordering::SeqCst) {
        NOW.store(true, Ordering::SeqCst);
        if !WATCHING.load(Ordering::SeqCst) {
            // SAFETY: `_exit` is async-signal-safe; the journal's lines are flushed as each is written.
            unsafe { libc::_exit(130) };
        }
        return;
    }
    // "stopping: waiting for N runs under way …", the number written without allocating.
    let n = IN_FLIGHT.load(Ordering::SeqCst);
    let mut digits = [0u8; 20];
    let mut i = digits.len();
    let mut rest = n;
    loop {
        i -= 1;
        digits[i] = b'0' + (rest % 10) as u8;
        rest /= 10;
        if rest == 0 {
            break;
        }
    }
    say(b"\nstopping: waiting for ");
    say(&digits[i..]);
    say(if n == 1 { b" run under way" } else { b" runs under way" });
    say(b" to finish (their rows go to the journal, and no run starts); Ctrl-C again stops at once\n");
}

/// Asks for a clean stop on SIGINT (Ctrl-C) and SIGTERM (what Kubernetes and Slurm send first).
/// A second signal ends the process at once, its temporaries (`.….partial`) removed first; so
/// does a first one before the runs begin (reading inputs, which may wait) or after they end.
pub fn catch_stop_signals() {
    // The removal is no work for a signal handler (it reads folders): a thread waits for the
    // flag, does it, and ends the process.
    let watcher = std::thread::Builder::new().name("koparka-stop".into()).spawn(|| {
        while !NOW.load(Ordering::SeqCst) {
            std::thread::sleep(Duration::from_millis(20));
        }
        remove_temporaries();
        // SAFETY: ends the process without running destructors on other threads' data.
        unsafe { libc::_exit(130) };
    });
    WATCHING.store(watcher.is_ok(), Ordering::SeqCst);
    let handler = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
    // SAFETY: the handler only touches atomics and calls `write` and `_exit`, all async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, handler);
        libc::signal(libc::SIGTERM, handler);
    }
}

/// The temporaries this process made in the folders given to [`clean_on_stop`]: hidden, ending
/// `.partial`, with this process's id in their name (as `koparka_record::output` names them).
fn remove_temporaries() {
    let mine = format!(".{}-", std::process::id());
    let dirs = CLEAN.lock().map(|d| d.clone()).unwrap_or_default();
    for dir in dirs {
        let Ok(entries) = std::fs::read_dir(&dir) else { continue };
        for e in entries.filter_map(Result::ok) {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with('.') && name.ends_with(".partial") && name.contains(&mine) {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

/// The folders whose temporaries a stop "now" removes.
pub fn clean_on_stop(dirs: Vec<PathBuf>) {
    if let Ok(mut d) = CLEAN.lock() {
        *d = dirs;
    }
}

/// The runs begin: a first signal from now on waits for the runs under way.
pub fn runs_begin() {
    RUNNING.store(true, Ordering::SeqCst);
}

/// The runs are over: a signal from now on ends the process at once.
pub fn runs_end() {
    RUNNING.store(false, Ordering::SeqCst);
}

/// A run under way, counted while it lives.
pub struct UnderWay(());

impl Drop for UnderWay {
    fn drop(&mut self) {
        IN_FLIGHT.fetch_sub(1, Ordering::SeqCst);
    }
}

/// A run starts, unless a stop was asked for.
pub fn start_run() -> Option<UnderWay> {
    IN_FLIGHT.fetch_add(1, Ordering::SeqCst);
    let run = UnderWay(());
    (!stopping()).then_some(run)
}

/// Whether a stop was asked for.
pub fn stopping() -> bool {
    STOP.load(Ordering::SeqCst)
}

/// Asks for a stop as a signal would (the test hook `KOPARKA_SWEEP_STOP_AFTER` uses it).
pub fn stop() {
    STOP.store(true, Ordering::SeqCst);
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
