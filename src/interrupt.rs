//! Ctrl-C (SIGINT) and SIGTERM (Slurm's scancel and time limit) during a run: say how far it got and
//! how to go on, then end with the shell's code for an interrupt (130, or 143 for SIGTERM). What is
//! durable stays: a rerun of the same command resumes after the last complete batch.

use std::sync::OnceLock;
use std::sync::atomic::{AtomicI32, Ordering};

static SIGNAL: AtomicI32 = AtomicI32::new(0);
static MESSAGE: OnceLock<Box<dyn Fn() -> String + Send + Sync>> = OnceLock::new();

extern "C" fn on_signal(sig: libc::c_int) {
    // only an atomic store here: a signal handler may do little else safely
    SIGNAL.store(sig, Ordering::SeqCst);
}

/// Installs the handlers once; on a signal, a watcher thread prints `message()` on stderr and ends
/// the process. Later calls change nothing.
pub fn on_interrupt(message: impl Fn() -> String + Send + Sync + 'static) {
    if MESSAGE.set(Box::new(message)).is_err() {
        return;
    }
    // SAFETY: `on_signal` only stores into an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
    std::thread::spawn(|| {
        loop {
            std::thread::sleep(std::time::Duration::from_millis(50));
            let sig = SIGNAL.load(Ordering::SeqCst);
            if sig != 0 {
                let msg = MESSAGE.get().map(|m| m()).unwrap_or_default();
                eprintln!("\n{msg}");
                std::process::exit(128 + sig);
            }
        }
    });
}
