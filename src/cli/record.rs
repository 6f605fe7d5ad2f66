//! `rigtrack record`: a simulated rig's frames and ground truth, replayable.

use super::common::{choose_motion, MotionArgs, RigArg};
use rigtrack::Error;
use std::path::PathBuf;

/// `record`'s options.
#[derive(clap::Args)]
pub struct RecordArgs {
    #[command(flatten)]
    pub rig: RigArg,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Frame sets to record (default: the whole motion).
    #[arg(long)]
    pub frames: Option<u64>,
    /// Also write each camera's raw frames back to back to DIR/CAMERA/frames.raw (for
    /// `v4l2-ctl --stream-out-mmap --stream-from=FILE` into a V4L2 output device).
    #[arg(long)]
    pub raw: bool,
    #[command(flatten)]
    pub motion: MotionArgs,
}

/// Records the rig and says where.
pub fn record(args: &RecordArgs) -> Result<(), Error> {
    let loaded = args.rig.load()?;
    let rig = &loaded.rig;
    let motion = choose_motion(rig, &args.motion)?;
    let options = rigtrack::record::RecordOptions {
        frames: args.frames,
        progress: true,
        raw: args.raw,
    };
    let summary =
        rigtrack::record::record(rig, &loaded.text, &loaded.name, &motion, &args.out, options)?;
    println!(
        "recorded {} frame sets from {} cameras into {} (frames written per camera: {:?}, missing: {:?})",
        summary.frame_sets,
        rig.cameras.len(),
        args.out.display(),
        summary.frames_written,
        summary.frames_missing
    );
    println!(
        "rig file that replays the recording: {}",
        summary.rig_file.display()
    );
    Ok(())
}
