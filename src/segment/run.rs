//! `rigtrack segment`: runs the segmentation stage (the same [`FrameSetStep`] as `run` and
//! `eval`, without tracking) on every camera of a rig, writes each view's mask as PNG, and
//! scores it against ground truth when the source has it.

use super::stage::{FrameIn, SegmentRequest, ViewState};
use super::MaskScore;
use crate::body::{humanoid, Pose};
use crate::capture::{CaptureError, FrameSource};
use crate::geometry::rotation::{quat_to_rotvec, rotvec_to_quat};
use crate::pipeline::FrameSetStep;
use crate::Error;
use firmware_host::MAX_CAMERAS;
use glam::{DQuat, DVec3};
use indicatif::{ProgressBar, ProgressStyle};
use rig_config::Rig;
use std::path::Path;

/// Which pose the level-set refinement's shape prior comes from: the ground truth of a
/// simulated source (for measuring the stage apart from the tracker).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Refine {
    /// Fast mask only.
    Off,
    /// The tracker's model at the true pose.
    TruePose,
    /// The tracker's model at the true pose moved by `metres` and turned by `degrees` (root).
    PerturbedPose {
        /// Root translation error, metres.
        metres: f64,
        /// Root rotation error, degrees.
        degrees: f64,
    },
}

/// Result for one camera.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraSegmentation {
    /// Camera id.
    pub id: String,
    /// Frames segmented (after learning the background).
    pub frames: u64,
    /// Fast-mask score against ground truth, when the source has it.
    pub score: Option<MaskScore>,
    /// Refined-mask score, when refinement ran and the source has ground truth.
    pub refined_score: Option<MaskScore>,
}

/// `pose` with its root moved by `metres` and turned by `degrees`; the direction and axis
/// change with `frame` so errors do not average out in one direction.
pub fn perturbed(pose: &Pose, frame: u64, metres: f64, degrees: f64) -> Pose {
    let mut p = *pose;
    let a = frame as f64 * 2.399_963; // the golden angle: directions spread evenly
    let dir = DVec3::new(a.cos(), 0.35 * (0.5 * a).sin(), a.sin()).normalize();
    p.set_root_translation(p.root_translation() + dir * metres);
    let axis = DVec3::new((0.7 * a).sin(), 1.0, (0.7 * a).cos()).normalize();
    let q = DQuat::from_axis_angle(axis, degrees.to_radians()) * rotvec_to_quat(p.root_rotation());
    p.set_root_rotation(quat_to_rotvec(q));
    p
}

/// Where backgrounds come from and go.
#[derive(Debug, Clone, Default)]
pub struct BackgroundFiles<'a> {
    /// Load `DIR/<camera>.rtbg` instead of learning.
    pub load: Option<&'a Path>,
    /// Save each learned background as `DIR/<camera>.rtbg`.
    pub save: Option<&'a Path>,
}

/// Where [`segment_rig`] writes its images.
#[derive(Debug, Clone, Copy, Default)]
pub struct MaskFiles<'a> {
    /// Masks as `DIR/<camera>/<sequence>.png` (255 = subject) under this directory, if given.
    pub dir: Option<&'a Path>,
    /// Also `DIR/<camera>/<sequence>-overlay.png`: the frame with the mask drawn on it (its
    /// errors against the ground truth when the source has it; see [`super::overlay`]).
    pub overlays: bool,
}

/// Learns each camera's background from its first `segmentation.learn_frames` frames (or
/// loads it), then segments up to `frames` frames, writing the images `out` asks for.
pub fn segment_rig(
    rig: &Rig,
    sources: &mut [Box<dyn FrameSource>],
    out: MaskFiles<'_>,
    frames: u64,
    refine: Refine,
    backgrounds: &BackgroundFiles<'_>,
    progress: bool,
) -> Result<Vec<CameraSegmentation>, Error> {
    let body = humanoid(&rig.subject)?;
    let mut step = FrameSetStep::new(rig)?;
    if let Some(dir) = backgrounds.load {
        step.load_backgrounds(rig, dir)?;
    }
    let mut request = SegmentRequest::default();
    let mut shapes = Vec::with_capacity(crate::body::raster::MAX_SHAPES);
    let mut results = Vec::with_capacity(sources.len());
    let bar = if progress {
        ProgressBar::new(frames * sources.len() as u64)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template("segmenting {bar:40} {pos}/{len} views ({per_sec})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    // Camera by camera: each source's frames in its own order, its own true pose as the prior.
    let sources_len = sources.len().min(MAX_CAMERAS);
    for (c, source) in sources.iter_mut().enumerate().take(MAX_CAMERAS) {
        let f = source.format();
        let id = source.camera_id().to_string();
        let dir = out.dir.map(|o| o.join(&id));
        if let Some(dir) = &dir {
            std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        }
        let mut saved = false;
        let mut buf = vec![0u8; f.frame_bytes()];
        let mut score: Option<MaskScore> = None;
        let mut refined_score: Option<MaskScore> = None;
        let mut done = 0;
        while done < frames {
            let meta = match source.next_frame(&mut buf) {
                Ok(m) => m,
                Err(CaptureError::EndOfStream { .. } | CaptureError::Timeout { .. }) => break,
                Err(e) => return Err(e.into()),
            };
            if meta.error_flag || meta.bytes_used < f.frame_bytes() {
                continue;
            }
            let prior = match refine {
                Refine::Off => None,
                Refine::TruePose => source.ground_truth_pose(),
                Refine::PerturbedPose { metres, degrees } => source
                    .ground_truth_pose()
                    .map(|p| perturbed(&p, meta.sequence, metres, degrees)),
            };
            request.shape_prior.clear();
            if let Some(pose) = prior {
                body.place_shapes(&pose, &mut shapes);
                request.shape_prior.extend(shapes.iter().copied());
            }
            let mut frame_slots: [Option<FrameIn<'_>>; MAX_CAMERAS] = [None; MAX_CAMERAS];
            frame_slots[c] = Some(FrameIn {
                pixels: &buf,
                sequence: meta.sequence,
                timestamp_us: meta.timestamp_us,
            });
            step.segment_only(&frame_slots[..sources_len], &request);
            let (state, refined) = (step.views()[c].state, step.views()[c].refined);
            let segmenter = &step.segmenters()[c];
            if state != ViewState::Segmented {
                // Learning: save the background once it is learned, before a frame updates it.
                if let (Some(dir), false) = (backgrounds.save, saved) {
                    if segmenter.is_ready() {
                        step.save_background(rig, c, dir)?;
                        saved = true;
                    }
                }
                continue;
            }
            if let (Some(dir), false) = (backgrounds.save, saved) {
                step.save_background(rig, c, dir)?;
                saved = true;
            }
            let segmenter = &step.segmenters()[c];
            if let Some(gt) = source.ground_truth_mask() {
                score
                    .get_or_insert_with(MaskScore::default)
                    .add(&MaskScore::compare(segmenter.fast_mask(), gt));
                if refined {
                    refined_score
                        .get_or_insert_with(MaskScore::default)
                        .add(&MaskScore::compare(segmenter.mask(), gt));
                }
            }
            let mask = segmenter.mask();
            if let Some(dir) = &dir {
                let path = dir.join(format!("{:06}.png", meta.sequence));
                image::GrayImage::from_raw(f.width, f.height, mask.to_vec())
                    .ok_or_else(|| Error::Unsupported("mask size mismatch".into()))?
                    .save(&path)
                    .map_err(|e| Error::io(&path, std::io::Error::other(e)))?;
                if out.overlays {
                    let path = dir.join(format!("{:06}-overlay.png", meta.sequence));
                    super::overlay::mask_overlay(&f, &buf, mask, source.ground_truth_mask())
                        .save(&path)
                        .map_err(|e| Error::io(&path, std::io::Error::other(e)))?;
                }
            }
            done += 1;
            bar.inc(1);
        }
        results.push(CameraSegmentation {
            id,
            frames: done,
            score,
            refined_score,
        });
    }
    bar.finish_and_clear();
    Ok(results)
}
