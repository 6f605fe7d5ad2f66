//! `rigtrack segment`: runs the background model and fast mask on every camera of a rig,
//! writes each view's mask as PNG, and scores it against ground truth when the source has it.

use super::background::floor_shadow_region;
use super::{BackgroundModel, MaskCleaner, MaskScore};
use crate::capture::{CaptureError, FrameSource};
use crate::geometry::PinholeCamera;
use crate::Error;
use indicatif::{ProgressBar, ProgressStyle};
use rig_config::Rig;
use std::path::Path;

/// Result for one camera.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraSegmentation {
    /// Camera id.
    pub id: String,
    /// Frames segmented (after learning the background).
    pub frames: u64,
    /// Score against ground truth, when the source has it.
    pub score: Option<MaskScore>,
}

/// Learns each camera's background from its first `segmentation.learn_frames` frames, then
/// segments up to `frames` frames, writing `out/<camera>/<sequence>.png`.
pub fn segment_rig(rig: &Rig, sources: &mut [Box<dyn FrameSource>], out: &Path, frames: u64, progress: bool) -> Result<Vec<CameraSegmentation>, Error> {
    let mut results = Vec::with_capacity(sources.len());
    let bar = if progress { ProgressBar::new(frames * sources.len() as u64) } else { ProgressBar::hidden() };
    bar.set_style(ProgressStyle::with_template("segmenting {bar:40} {pos}/{len} views ({per_sec})").unwrap_or_else(|_| ProgressStyle::default_bar()));
    for (c, source) in sources.iter_mut().enumerate() {
        let f = source.format();
        let id = source.camera_id().to_string();
        let dir = out.join(&id);
        std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
        let region = floor_shadow_region(&PinholeCamera::from_rig(&rig.cameras[c]), &rig.volume, 1.0);
        let mut model = BackgroundModel::new(f, rig.segmentation, region);
        let mut cleaner = MaskCleaner::new(f.width as usize, f.height as usize);
        let mut buf = vec![0u8; f.frame_bytes()];
        let mut mask = vec![0u8; f.pixel_count()];
        let mut score: Option<MaskScore> = None;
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
            model.classify(&buf);
            cleaner.run(&model.llr, rig.segmentation.threshold as f32, rig.segmentation.min_blob_area, &mut mask);
            model.update(&buf, &mask);
            if let Some(gt) = source.ground_truth_mask() {
                score.get_or_insert_with(MaskScore::default).add(&MaskScore::compare(&mask, gt));
            }
            let path = dir.join(format!("{:06}.png", meta.sequence));
            image::GrayImage::from_raw(f.width, f.height, mask.clone())
                .ok_or_else(|| Error::Unsupported("mask size mismatch".into()))?
                .save(&path)
                .map_err(|e| Error::io(&path, std::io::Error::other(e)))?;
            done += 1;
            bar.inc(1);
        }
        results.push(CameraSegmentation { id, frames: done, score });
    }
    bar.finish_and_clear();
    Ok(results)
}
