//! Preview images: one frame of every camera of a simulated rig as RGB PNGs (optionally
//! scaled down), so a person sees what the tracker sees.

use crate::capture::pixels::frame_to_rgb;
use crate::capture::sim::SimWorld;
use crate::capture::{CaptureError, FrameSource};
use crate::Error;
use image::imageops::{resize, FilterType};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Renders frame `frame` of every camera of `world` into `out/<id>.png`, scaled by `scale`.
pub fn write_previews(
    world: &Arc<SimWorld>,
    frame: u64,
    scale: f64,
    out: &Path,
) -> Result<Vec<PathBuf>, Error> {
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let mut written = Vec::new();
    let mut shapes = crate::capture::sim::RenderScratch::default();
    for (c, source) in world.sources().into_iter().enumerate() {
        let f = source.format();
        let mut buf = vec![0u8; f.frame_bytes()];
        let mut mask = vec![0u8; f.pixel_count()];
        if frame >= world.frame_count(c) {
            return Err(CaptureError::EndOfStream {
                camera: source.camera_id().to_string(),
            }
            .into());
        }
        world.render_frame(c, frame, &mut shapes, &mut buf, &mut mask);
        let rgb = frame_to_rgb(&f, &buf);
        let (w, h) = (
            ((f.width as f64) * scale).round().max(1.0) as u32,
            ((f.height as f64) * scale).round().max(1.0) as u32,
        );
        let img = if (scale - 1.0).abs() > 1e-9 {
            resize(&rgb, w, h, FilterType::Triangle)
        } else {
            rgb
        };
        let path = out.join(format!("{}.png", source.camera_id()));
        img.save(&path)
            .map_err(|e| Error::io(&path, std::io::Error::other(e)))?;
        written.push(path);
    }
    Ok(written)
}
