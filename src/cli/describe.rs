//! `rigtrack describe`: a rig's cameras, coverage and body model.

use super::common::RigArg;
use std::process::ExitCode;

/// Prints the rig's summary; exit 1 when the rig is invalid.
pub fn describe(args: &RigArg) -> ExitCode {
    let result = args
        .load()
        .and_then(|loaded| rigtrack::summary::describe(&loaded.rig));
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
