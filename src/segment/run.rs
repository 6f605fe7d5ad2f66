//! `rigtrack segment`: runs the background model and fast mask on every camera of a rig,
//! writes each view's mask as PNG, and scores it against ground truth when the source has it.

use super::background::floor_shadow_region;
use super::{BackgroundModel, LevelSet, MaskCleaner, MaskScore};
use crate::body::raster::ShapeRaster;
use crate::body::{humanoid, Pose};
use crate::capture::{CaptureError, FrameSource};
use crate::geometry::rotation::{quat_to_rotvec, rotvec_to_quat};
use crate::geometry::PinholeCamera;
use crate::Error;
use glam::{DQuat, DVec3};
use indicatif::{ProgressBar, ProgressStyle};
use rig_config::Rig;
use std::path::Path;

/// Which pose the level-set refinement's shape prior comes from. Until the tracker exists,
/// only the ground truth of a simulated source can supply one (for measuring the stage).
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
    for (c, source) in sources.iter_mut().enumerate() {
        let f = source.format();
        let id = source.camera_id().to_string();
        let dir = out.dir.map(|o| o.join(&id));
        if let Some(dir) = &dir {
            std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        }
        let region =
            floor_shadow_region(&PinholeCamera::from_rig(&rig.cameras[c]), &rig.volume, 1.0);
        let mut model = BackgroundModel::new(f, rig.segmentation, region);
        if let Some(dir) = backgrounds.load {
            model.load(&dir.join(format!("{id}.rtbg")))?;
        }
        let mut saved = false;
        let mut cleaner = MaskCleaner::new(f.width as usize, f.height as usize);
        let mut buf = vec![0u8; f.frame_bytes()];
        let mut mask = vec![0u8; f.pixel_count()];
        let mut score: Option<MaskScore> = None;
        let mut refined_score: Option<MaskScore> = None;
        let (w, h) = (f.width as usize, f.height as usize);
        let raster = (refine != Refine::Off)
            .then(|| ShapeRaster::new(&PinholeCamera::from_rig(&rig.cameras[c])));
        let mut level_set = LevelSet::new(w, h, rig.segmentation.level_set_half_resolution);
        let mut silhouette = vec![0u8; w * h];
        let mut refined = vec![0u8; w * h];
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
            if !model.is_ready() {
                model.learn(&buf);
                continue;
            }
            if let (Some(dir), false) = (backgrounds.save, saved) {
                std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
                model.save(&dir.join(format!("{id}.rtbg")))?;
                saved = true;
            }
            model.classify(&buf);
            cleaner.run(
                &model.llr,
                rig.segmentation.threshold as f32,
                rig.segmentation.min_blob_area,
                &mut mask,
            );
            model.update(&buf, &mask);
            if let Some(gt) = source.ground_truth_mask() {
                score
                    .get_or_insert_with(MaskScore::default)
                    .add(&MaskScore::compare(&mask, gt));
            }
            let prior = match refine {
                Refine::Off => None,
                Refine::TruePose => source.ground_truth_pose(),
                Refine::PerturbedPose { metres, degrees } => source
                    .ground_truth_pose()
                    .map(|p| perturbed(&p, meta.sequence, metres, degrees)),
            };
            if let (Some(pose), Some(raster)) = (prior, raster.as_ref()) {
                body.place_shapes(&pose, &mut shapes);
                raster.silhouette(&shapes, &mut silhouette);
                level_set.refine_with_colour(
                    &buf,
                    &model,
                    &silhouette,
                    &rig.segmentation,
                    &mut refined,
                );
                if let Some(gt) = source.ground_truth_mask() {
                    refined_score
                        .get_or_insert_with(MaskScore::default)
                        .add(&MaskScore::compare(&refined, gt));
                }
                mask.copy_from_slice(&refined);
            }
            if let Some(dir) = &dir {
                let path = dir.join(format!("{:06}.png", meta.sequence));
                image::GrayImage::from_raw(f.width, f.height, mask.clone())
                    .ok_or_else(|| Error::Unsupported("mask size mismatch".into()))?
                    .save(&path)
                    .map_err(|e| Error::io(&path, std::io::Error::other(e)))?;
                if out.overlays {
                    let path = dir.join(format!("{:06}-overlay.png", meta.sequence));
                    super::overlay::mask_overlay(&f, &buf, &mask, source.ground_truth_mask())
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
