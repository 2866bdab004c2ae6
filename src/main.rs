//! The `strapcal` command: the command line (`cli`, one module per
//! command) over the library. clap, indicatif and terminal handling live
//! here only.

use clap::FromArgMatches;

mod cli;
use std::process::ExitCode;

/// The system allocator, with one change: an allocation it refuses (out of
/// memory, `ulimit -v`) ends the process with one line on stderr and exit
/// code 1 — the exit code of a file system or machine refusing — instead
/// of Rust's abort (SIGABRT, exit 134, and a backtrace from the C runtime).
/// Nothing is published: temporaries of a killed run are recovered or
/// removed by the next run on the same target (`io::atomic`).
struct OneLineOnOom;

/// Write the out-of-memory line with no allocation: `write(2)` of a
/// stack buffer, then `_exit(1)`.
#[cold]
fn out_of_memory(size: usize) -> ! {
    // One line even when several threads fail at once: the first writes
    // and exits, the others wait for the exit (their signals are blocked,
    // so `pause` only returns when the process ends).
    static REPORTED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
    if REPORTED.swap(true, std::sync::atomic::Ordering::SeqCst) {
        #[cfg(unix)]
        loop {
            // SAFETY: pause(2) has no preconditions.
            unsafe {
                libc::pause();
            }
        }
        #[cfg(not(unix))]
        std::process::abort()
    }
    let mut buf = [0u8; 160];
    let mut n = 0;
    let mut put = |b: &[u8]| {
        for &c in b {
            if n < buf.len() {
                buf[n] = c;
                n += 1;
            }
        }
    };
    put(b"strapcal: error: out of memory: an allocation of ");
    let mut digits = [0u8; 20];
    let mut k = digits.len();
    let mut v = size;
    loop {
        k -= 1;
        digits[k] = b'0' + (v % 10) as u8;
        v /= 10;
        if v == 0 {
            break;
        }
    }
    put(&digits[k..]);
    put(b" bytes failed (raise the memory limit or use a smaller input)\n");
    #[cfg(unix)]
    // SAFETY: write(2) of an initialised stack buffer to fd 2, then
    // _exit(2): both async-signal-safe and allocation-free.
    unsafe {
        libc::write(2, buf.as_ptr().cast(), n);
        libc::_exit(1);
    }
    #[cfg(not(unix))]
    std::process::abort()
}

// SAFETY: every method forwards to `System` unchanged and only adds the
// exit when `System` returns null.
unsafe impl std::alloc::GlobalAlloc for OneLineOnOom {
    unsafe fn alloc(&self, layout: std::alloc::Layout) -> *mut u8 {
        let p = std::alloc::System.alloc(layout);
        if p.is_null() {
            out_of_memory(layout.size());
        }
        p
    }
    unsafe fn alloc_zeroed(&self, layout: std::alloc::Layout) -> *mut u8 {
        let p = std::alloc::System.alloc_zeroed(layout);
        if p.is_null() {
            out_of_memory(layout.size());
        }
        p
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: std::alloc::Layout) {
        std::alloc::System.dealloc(ptr, layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: std::alloc::Layout, new_size: usize) -> *mut u8 {
        let p = std::alloc::System.realloc(ptr, layout, new_size);
        if p.is_null() {
            out_of_memory(new_size);
        }
        p
    }
}

#[global_allocator]
static ALLOCATOR: OneLineOnOom = OneLineOnOom;

fn main() -> ExitCode {
    // Every way out goes through `io::atomic::exit`: it waits for a
    // publication or a signal being handled, so the exit code says whether
    // the output was published.
    let code = run_main();
    strapcal::io::atomic::exit(code)
}

fn run_main() -> u8 {
    // Die quietly on a closed pipe (`strapcal … | head`) like other Unix
    // tools, instead of panicking in `println!`.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any other
    // thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    strapcal::io::atomic::install_signal_cleanup();
    let parsed = cli::command()
        .try_get_matches()
        .and_then(|m| cli::Cli::from_arg_matches(&m));
    let cli = match parsed {
        Ok(cli) => cli,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(
                e.kind(),
                ErrorKind::DisplayHelp
                    | ErrorKind::DisplayVersion
                    | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
            ) {
                let _ = e.print();
                return 0;
            }
            // One line: the message, what is missing or unexpected, and
            // clap's suggestion.
            eprintln!("strapcal: error: {} (see --help)", cli::clap_error_line(&e));
            return 2;
        }
    };
    match cli::run(cli) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("strapcal: error: {e}");
            e.exit_code()
        }
    }
}
