//! `rigtrack stream`: a motion's poses over the outputs, flagged PREDICTED.

use super::common::{choose_motion, MotionArgs, OutputArgs, RigArg};
use rigtrack::Error;

/// `stream`'s options.
#[derive(clap::Args)]
pub struct StreamArgs {
    #[command(flatten)]
    pub rig: RigArg,
    #[command(flatten)]
    pub output: OutputArgs,
    /// Poses to send (default: the whole motion once).
    #[arg(long)]
    pub frames: Option<u64>,
    #[command(flatten)]
    pub motion: MotionArgs,
}

/// Streams the motion and reports what was written.
pub fn stream(args: &StreamArgs) -> Result<(), Error> {
    let rig = args.rig.load()?.rig;
    let outputs = args
        .output
        .sinks(&rig)?
        .unwrap_or_else(|| rig.outputs.clone());
    let motion = choose_motion(&rig, &args.motion)?;
    let summary = rigtrack::stream::stream_motion(&rig, &motion, &outputs, args.frames)?;
    eprintln!(
        "streamed {} poses (status PREDICTED): {} written, {} dropped",
        summary.poses, summary.sent, summary.dropped
    );
    Ok(())
}
