//! `rigtrack preview`: one frame of every simulated camera as PNG.

use super::common::{choose_motion, MotionArgs, RigArg, SubjectArgs};
use rigtrack::Error;
use std::path::PathBuf;

/// `preview`'s options.
#[derive(clap::Args)]
pub struct PreviewArgs {
    #[command(flatten)]
    pub rig: RigArg,
    /// Output directory (one CAMERA_ID.png per camera).
    #[arg(long)]
    pub out: PathBuf,
    /// Frame to render, counted at the camera rate.
    #[arg(long, default_value_t = 0)]
    pub frame: u64,
    /// Scale of the written images (0.5 = half size).
    #[arg(long, default_value_t = 1.0)]
    pub scale: f64,
    #[command(flatten)]
    pub subject: SubjectArgs,
    #[command(flatten)]
    pub motion: MotionArgs,
}

/// Renders the frame and lists the files written.
pub fn preview(args: &PreviewArgs) -> Result<(), Error> {
    let mut rig = args.rig.load()?.rig;
    args.subject.apply(&mut rig)?;
    if !(args.scale > 0.0 && args.scale <= 4.0) {
        return Err(Error::Unsupported(format!(
            "--scale must be within 0 ... 4 (got {})",
            args.scale
        )));
    }
    let motion = choose_motion(&rig, &args.motion)?;
    let world = std::sync::Arc::new(rigtrack::capture::sim::SimWorld::new(&rig, &motion)?);
    for path in rigtrack::preview::write_previews(&world, args.frame, args.scale, &args.out)? {
        println!("wrote {}", path.display());
    }
    Ok(())
}
