//! Which motion a simulated rig performs: a BVH file (looped and placed in the volume), or by
//! default the procedural walk on a circle that fits the capture volume.

use super::{generate_gait, load_bvh_motion, GaitParams, Motion, Placement};
use crate::body::humanoid;
use crate::Error;
use rig_config::Rig;
use std::path::Path;

/// How to choose and place the motion.
#[derive(Debug, Clone, Default)]
pub struct MotionChoice<'a> {
    /// A BVH file; `None` for the procedural walk.
    pub file: Option<&'a Path>,
    /// Play a cyclic clip this many times (0 or 1: once).
    pub loops: usize,
    /// Keep the file's own coordinates instead of centring the motion in the volume.
    pub keep_coordinates: bool,
    /// Seconds of procedural walk to generate (ignored for files).
    pub duration: f64,
}

/// The motion for `rig` (on the tracker skeleton of its subject) and where it was placed.
pub fn rig_motion(rig: &Rig, choice: &MotionChoice<'_>) -> Result<(Motion, Placement), Error> {
    let body = humanoid(&rig.subject)?;
    let motion = match choice.file {
        Some(path) => {
            let m = load_bvh_motion(path, &body.skeleton, &rig.subject.bvh)?;
            if choice.loops > 1 {
                m.looped(&body.skeleton, choice.loops)
            } else {
                m
            }
        }
        None => {
            // A circle of radius 35 % of the volume's smaller side, walked at 1.2 m/s.
            let size = rig.volume.size();
            let radius = 0.35 * size.x.min(size.z);
            let p = GaitParams {
                turn_rate: 1.2 / radius.max(0.5),
                duration: choice.duration.max(1.0 / rig.max_fps()),
                fps: rig.max_fps(),
                ..GaitParams::walking()
            };
            generate_gait(&body, &p)?
        }
    };
    Ok(motion.placed(&rig.volume, choice.keep_coordinates))
}
