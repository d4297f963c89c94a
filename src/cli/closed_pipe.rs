//! Output to a closed pipe (`quadmppi fly --help | head -1`) ends the program quietly.
//!
//! Rust ignores SIGPIPE, so a write to a pipe whose reader has gone fails, and `print!`
//! panics on the failure (exit 101, a backtrace). A command-line tool is expected to stop
//! without a word, as C tools do: the signal's default action is restored before anything
//! is printed.

/// Restores SIGPIPE's default action (end the process) on Unix; nothing elsewhere, where
/// there is no such signal.
pub(crate) fn end_quietly_on_closed_pipe() {
    #[cfg(unix)]
    // SAFETY: called first thing in `main`, before any thread starts; SIG_DFL is a valid
    // disposition for SIGPIPE.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}
