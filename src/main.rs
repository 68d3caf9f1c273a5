//! `falltool`: parse the command line, set what belongs to the whole process, dispatch, map
//! the result to an exit status.

use std::process::ExitCode;

use clap::Parser;
use falltool::cli::{Cli, Command, dispatch};
use falltool::commands::Outcome;

fn main() -> ExitCode {
    let cli = Cli::parse();
    process_settings(&cli);
    match dispatch(cli) {
        Ok(Outcome::Success) => ExitCode::SUCCESS,
        Ok(Outcome::CheckFailed(why)) => {
            say(&format!("check failed: {why}"));
            ExitCode::from(1)
        }
        // The reader of stdout went away (`| head`): nothing is wrong with the run, and there
        // is no one to tell; end quietly, as ripgrep does.
        Err(err) if broken_pipe(&err) => ExitCode::SUCCESS,
        Err(err) => {
            let mut text = format!("error: {err}");
            for cause in err.chain().skip(1) {
                text += &format!("\n  caused by: {cause}");
            }
            say(&text);
            ExitCode::from(2)
        }
    }
}

/// A line on stderr; a stderr that cannot be written (full, closed) must not turn an exit
/// status into a panic.
fn say(text: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr().lock(), "{text}");
}

fn broken_pipe(err: &anyhow::Error) -> bool {
    use std::io::ErrorKind::BrokenPipe;
    err.chain().any(|cause| {
        let io = cause.downcast_ref::<std::io::Error>().map(|e| e.kind());
        // The JSON summary's writer wraps the io error in its own.
        let json = (cause.downcast_ref::<serde_json::Error>()).and_then(|e| e.io_error_kind());
        io == Some(BrokenPipe) || json == Some(BrokenPipe)
    })
}

/// Environment and allocator settings: process-wide, so made here, before any thread starts,
/// rather than by the library.
fn process_settings(cli: &Cli) {
    if !matches!(cli.command, Command::FlClient(_)) {
        remove_staging_on_signals();
    }
    if let Command::FlClient(_) = cli.command {
        // A node interrupted by Ctrl-C or a service manager finishes the message in hand, then
        // deactivates instead of leaving the SuperLink to time it out.
        extern "C" fn leave(_: libc::c_int) {
            falltool::commands::fl_client::INTERRUPTED
                .store(true, std::sync::atomic::Ordering::SeqCst);
        }
        // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
        unsafe {
            libc::signal(libc::SIGINT, leave as *const () as libc::sighandler_t);
            libc::signal(libc::SIGTERM, leave as *const () as libc::sighandler_t);
        }
        one_malloc_arena();
    }
    if let Command::FlSim(_) | Command::FlTrainLocal(_) | Command::FlClient(_) = cli.command {
        // candle's own matmuls (the dense layers) read RAYON_NUM_THREADS on every call; at
        // fl-sim's and fl-train-local's sizes a second thread costs them more than it gains
        // (measured), so they run on one, and --threads goes to the LSTM layers' batch rows
        // (cl) or to the clients of a round (fl), on fl-sim's own pool.
        // SAFETY: single-threaded here (no pool or worker has been started yet).
        unsafe { std::env::set_var("RAYON_NUM_THREADS", "1") };
        keep_freed_memory();
    }
}

/// A node lives for months and must hold its memory flat. When its heartbeat thread and its
/// compute thread meet in malloc, glibc gives one of them a second arena, and that arena's
/// memory stayed resident after `malloc_trim` (a one-off step of 20–35 MB, at a run chosen by
/// timing, in the soak test). The heartbeat allocates little; with `--threads` above 1 the
/// compute threads share the arena too (not measured).
fn one_malloc_arena() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only changes allocator parameters; called before any other thread starts.
    unsafe {
        libc::mallopt(libc::M_ARENA_MAX, 1);
    }
}

/// Training frees and re-allocates the same multi-megabyte tensors every batch (candle allocates
/// each op's result afresh). glibc serves such sizes with mmap and trims the heap top on free, so
/// every reuse page-faults the memory in again; keeping freed memory in the process avoids that.
fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only changes allocator parameters; called before any other thread starts.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
    }
}

/// Ctrl-C and SIGTERM remove the staging folders of the outputs being written, then exit
/// 130 / 143 as a shell reports them: the handler only writes the signal's number to a pipe
/// (async-signal-safe); a thread does the removal.
fn remove_staging_on_signals() {
    use std::sync::atomic::{AtomicI32, Ordering};
    static WRITE_END: AtomicI32 = AtomicI32::new(-1);
    extern "C" fn on_signal(signal: libc::c_int) {
        let byte = signal as u8;
        // SAFETY: write(2) is async-signal-safe; the pipe outlives the process's handlers.
        unsafe {
            libc::write(
                WRITE_END.load(Ordering::Relaxed),
                (&byte as *const u8).cast(),
                1,
            )
        };
    }
    let mut fds = [0 as libc::c_int; 2];
    // SAFETY: pipe(2) fills the two descriptors, which stay open for the process's life.
    if unsafe { libc::pipe(fds.as_mut_ptr()) } != 0 {
        return;
    }
    WRITE_END.store(fds[1], Ordering::Relaxed);
    let read_end = fds[0];
    std::thread::spawn(move || {
        let mut byte = 0u8;
        // SAFETY: a blocking read of one byte into a local.
        if unsafe { libc::read(read_end, (&mut byte as *mut u8).cast(), 1) } == 1 {
            falltool::io::atomic::remove_staging_folders();
            std::process::exit(128 + i32::from(byte));
        }
    });
    // SAFETY: the handler only stores a byte into a pipe.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
}
