//! The `rigtrack` command line: parses the arguments and hands them to the command's module
//! in [`cli`]; no command logic lives here.

mod cli;

/// Large allocations (all made at start-up) are mapped as they are made, so the first frame
/// sets do not pay the page faults ([`rigtrack::resident`]).
#[global_allocator]
static ALLOCATOR: rigtrack::resident::ResidentAllocator = rigtrack::resident::ResidentAllocator;

use clap::Parser;
use std::process::ExitCode;

/// Restores the default action for SIGPIPE, which Rust's runtime ignores: output piped into
/// `head` then ends the process quietly, like any Unix tool, instead of `println!` panicking on
/// the broken pipe.
fn default_sigpipe() {
    use nix::sys::signal::{signal, SigHandler, Signal};
    // SAFETY: called first thing in main, before any other thread exists, and installs the
    // kernel's default action (no Rust handler runs in signal context), so nothing can race
    // with or observe a half-installed handler.
    let _ = unsafe { signal(Signal::SIGPIPE, SigHandler::SigDfl) };
}

fn main() -> ExitCode {
    default_sigpipe();
    use std::io::IsTerminal;
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_target(false)
        .with_ansi(std::io::stderr().is_terminal())
        .init();
    cli::dispatch(cli::Cli::parse())
}
