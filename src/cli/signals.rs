//! Ctrl-C (SIGINT), SIGTERM and SIGHUP end a run without leaving its staging folder
//! behind: a thread of its own takes them, removes what the run staged (the previous
//! results folder stays as it was) and ends the process by the same signal, so that the
//! caller sees how it ended.

#[cfg(unix)]
use std::io::Write;

/// The signals that end a run cleanly.
#[cfg(unix)]
const SIGNALS: [libc::c_int; 3] = [libc::SIGINT, libc::SIGTERM, libc::SIGHUP];

/// Takes the signals that end a run on a thread of their own. Must be called before any
/// other thread exists, since only the threads started after it leave the signals to
/// that thread. A signal the process was started ignoring (`nohup`, a background job) stays
/// ignored.
#[cfg(unix)]
pub fn clean_up_on_termination() {
    // SAFETY: sigset_t is plain data that sigemptyset initialises; sigaction with a null
    // new action only reads the current one; pthread_sigmask changes this thread's mask.
    let set = unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        for sig in SIGNALS {
            let mut old: libc::sigaction = std::mem::zeroed();
            let ignored = libc::sigaction(sig, std::ptr::null(), &mut old) == 0
                && old.sa_sigaction == libc::SIG_IGN;
            if !ignored {
                libc::sigaddset(&mut set, sig);
            }
        }
        if libc::pthread_sigmask(libc::SIG_BLOCK, &set, std::ptr::null_mut()) != 0 {
            return;
        }
        set
    };
    let spawned = std::thread::Builder::new()
        .name("signals".into())
        .spawn(move || wait_and_end(set));
    if spawned.is_err() {
        // No thread to take them: the signals act as they would without it.
        // SAFETY: as above.
        unsafe {
            libc::pthread_sigmask(libc::SIG_UNBLOCK, &set, std::ptr::null_mut());
        }
    }
}

#[cfg(not(unix))]
pub fn clean_up_on_termination() {}

/// Waits for one of the signals in `set`, removes the staged results and ends the
/// process by that signal.
#[cfg(unix)]
fn wait_and_end(set: libc::sigset_t) {
    let mut sig: libc::c_int = 0;
    // SAFETY: `set` is initialised and `sig` is a valid place for the answer.
    if unsafe { libc::sigwait(&set, &mut sig) } != 0 {
        // No signal to wait for: the signals act as they would without this thread.
        // SAFETY: changes this thread's mask; the others see the signals again once
        // this thread is gone.
        unsafe {
            libc::pthread_sigmask(libc::SIG_UNBLOCK, &set, std::ptr::null_mut());
        }
        return;
    }
    let discarded = kers_opt::report::discard_staged();
    let kept = if discarded > 0 {
        "; nothing written: the results folder is as it was before the run"
    } else {
        ""
    };
    // Below a progress line, if one is shown.
    let clear = if std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        "\r\x1b[K"
    } else {
        ""
    };
    // Nothing between sigwait and raise may panic: a hung-up terminal or a full disk
    // fails the write, and the process must end all the same.
    let _ = writeln!(
        std::io::stderr(),
        "{clear}error: stopped by {}{kept}",
        name(sig)
    );
    // SAFETY: restores the default action of a signal and unblocks it on this thread
    // only, then sends it to this thread, which ends the process.
    unsafe {
        libc::signal(sig, libc::SIG_DFL);
        libc::pthread_sigmask(libc::SIG_UNBLOCK, &set, std::ptr::null_mut());
        libc::raise(sig);
    }
    std::process::exit(128 + sig);
}

#[cfg(unix)]
fn name(sig: libc::c_int) -> &'static str {
    match sig {
        libc::SIGINT => "SIGINT (Ctrl-C)",
        libc::SIGTERM => "SIGTERM",
        _ => "SIGHUP",
    }
}
