//! The `rigtrack` command line.

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

/// rigtrack: real-time markerless motion capture for lab camera rigs.
#[derive(Parser)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Validate rig files: prints `ok: FILE (N cameras)` or every problem with file:line:column.
    /// Exit status 0 when all are valid, 1 when any is not.
    CheckRig {
        /// Rig files (TOML).
        #[arg(required = true)]
        files: Vec<PathBuf>,
    },
    /// Summarise a rig: cameras, coverage of the capture volume, the body model.
    Describe {
        /// Rig file (TOML); the embedded default rig when omitted.
        #[arg(long)]
        rig: Option<PathBuf>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Some(Command::CheckRig { files }) => check_rigs(&files),
        Some(Command::Describe { rig }) => describe(rig),
        None => {
            println!(
                "rigtrack {}: no command given, describing the embedded default rig (sim-4cam).",
                env!("CARGO_PKG_VERSION")
            );
            println!("Tracking is not built yet; see `rigtrack --help` for what is.\n");
            describe(None)
        }
    }
}

fn check_rigs(files: &[PathBuf]) -> ExitCode {
    let mut all_ok = true;
    for file in files {
        match rig_config::load_rig(file) {
            Ok(rig) => println!("ok: {} ({} cameras)", file.display(), rig.cameras.len()),
            Err(e) => {
                all_ok = false;
                eprintln!("{e}");
            }
        }
    }
    if all_ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}

fn describe(rig: Option<PathBuf>) -> ExitCode {
    let loaded = match &rig {
        Some(path) => rig_config::load_rig(path),
        None => rig_config::default_rig(),
    };
    let result = loaded
        .map_err(rigtrack::Error::from)
        .and_then(|r| rigtrack::summary::describe(&r));
    match result {
        Ok(text) => {
            print!("{text}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("{e}");
            ExitCode::from(1)
        }
    }
}
