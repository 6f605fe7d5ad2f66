//! `rigtrack capture-check`: the cameras through the synchroniser, without tracking.

use super::common::{open_sources, stop_on_signals, MotionArgs, RigArg};
use rigtrack::Error;

/// `capture-check`'s options.
#[derive(clap::Args)]
pub struct CaptureCheckArgs {
    #[command(flatten)]
    pub rig: RigArg,
    /// Frame sets to capture.
    #[arg(long, default_value_t = 100)]
    pub frames: u64,
    /// Print the report as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub motion: MotionArgs,
}

/// Captures `frames` frame sets and prints the report.
pub fn capture_check(args: &CaptureCheckArgs) -> Result<(), Error> {
    let rig = args.rig.load()?.rig;
    let sources = open_sources(&rig, &args.motion)?;
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    stop_on_signals(&stop)?;
    let report = rigtrack::pipeline::check::capture_check(&rig, sources, args.frames, stop)?;
    if args.json {
        println!("{}", report.to_json());
    } else {
        print!("{}", report.to_text());
    }
    Ok(())
}
