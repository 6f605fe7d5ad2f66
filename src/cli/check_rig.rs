//! `rigtrack check-rig`: validates rig files.

use std::path::PathBuf;
use std::process::ExitCode;

/// `check-rig`'s options.
#[derive(clap::Args)]
pub struct CheckRigArgs {
    /// Rig files (TOML).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
}

/// Prints `ok: FILE (N cameras)` per valid file (then a `warning:` line for each calibration
/// that cannot be right, [`rig_config::rig_warnings`]) and every problem of the others; exit 1
/// when any is invalid.
pub fn check_rigs(args: &CheckRigArgs) -> ExitCode {
    let mut all_ok = true;
    for file in &args.files {
        match rig_config::load_rig(file) {
            Ok(rig) => {
                println!("ok: {} ({} cameras)", file.display(), rig.cameras.len());
                for w in rig_config::rig_warnings(&rig) {
                    println!("warning: {}: {w}", file.display());
                }
            }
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
