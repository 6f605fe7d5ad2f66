//! The evaluation report: metrics.json, frames.csv, the knee plot and overlay images.

use super::{EvalRun, FrameRecord, Pending};
use crate::track::Tracker;
use crate::Error;
use rig_config::Rig;
use std::path::{Path, PathBuf};

/// Writes a report directory as the evaluation runs.
pub struct ReportWriter {
    dir: PathBuf,
    fps: f64,
    csv: String,
    overlay_frames: [u64; OVERLAYS],
    formats: Vec<crate::capture::FrameFormat>,
    shapes: Vec<crate::body::PlacedShape>,
    model_mask: Vec<u8>,
    /// Overlay images written, for the summary.
    pub overlays: Vec<PathBuf>,
}

/// Frame sets drawn as overlays: evenly spread over the run.
const OVERLAYS: usize = 4;
/// Side of one view's tile in an overlay image, pixels.
const OVERLAY_TILE: u32 = 400;

impl ReportWriter {
    /// Creates `dir`.
    pub fn new(dir: &Path, rig: &Rig, frames: u64) -> Result<Self, Error> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let mut overlay_frames = [u64::MAX; OVERLAYS];
        for (k, f) in overlay_frames.iter_mut().enumerate() {
            *f = (frames.saturating_sub(1)) * (2 * k as u64 + 1) / (2 * OVERLAYS as u64);
        }
        let formats = rig
            .cameras
            .iter()
            .map(|c| crate::capture::FrameFormat {
                width: c.width,
                height: c.height,
                pixel_format: c.pixel_format,
            })
            .collect();
        Ok(ReportWriter {
            dir: dir.to_path_buf(),
            fps: rig.max_fps(),
            csv: String::new(),
            overlay_frames,
            formats,
            shapes: Vec::new(),
            model_mask: Vec::new(),
            overlays: Vec::new(),
        })
    }

    /// Called for every evaluated frame set.
    pub(super) fn frame(
        &mut self,
        record: &FrameRecord,
        tracker: &Tracker,
        pending: &[Pending],
        present: &[bool],
        truth: &crate::body::Pose,
    ) -> Result<(), Error> {
        if self.overlay_frames.contains(&record.frame) {
            self.overlay(record, tracker, pending, present)?;
        }
        use std::fmt::Write as _;
        let names = tracker.model().skeleton.dof_names();
        if self.csv.is_empty() {
            self.csv.push_str("frame,status,views_present,views_used,iterations,rms_px,overlap,track_ms,segment_ms,in_drop,knee_r_err_deg,knee_l_err_deg,elbow_r_err_deg,elbow_l_err_deg,joint_err_deg,mpjpe_mm,root_mm,prior_clip,prior_scale,prior_frame,prior_cost");
            for n in names {
                let _ = write!(self.csv, ",{n},{n}_true");
            }
            self.csv.push('\n');
        }
        let o = &record.output;
        let e = &record.errors;
        let _ = write!(
            self.csv,
            "{},{:?},{},{},{},{:.3},{:.4},{:.3},{:.3},{},{:.3},{:.3},{:.3},{:.3},{:.3},{:.2},{:.2}",
            record.frame,
            o.status,
            record.views_present,
            o.views_used,
            o.iterations,
            o.rms_px,
            o.overlap,
            record.track_ms,
            o.segment_ms,
            u8::from(record.in_drop),
            e.knee_deg[0],
            e.knee_deg[1],
            e.elbow_deg[0],
            e.elbow_deg[1],
            e.joint_deg,
            e.mpjpe_mm,
            e.root_mm
        );
        match tracker.prior().and_then(|p| p.current().map(|m| (p, m))) {
            Some((p, m)) => {
                let db = p.database();
                let copy = db.copies[m.copy];
                let _ = write!(
                    self.csv,
                    ",{},{:.2},{},{:.3}",
                    db.clips[copy.clip].name.replace(',', ";"),
                    copy.scale,
                    m.frame,
                    m.cost
                );
            }
            None => self.csv.push_str(",,,,"),
        }
        for (a, b) in o.pose.values().iter().zip(truth.values()) {
            let _ = write!(self.csv, ",{a:.5},{b:.5}");
        }
        self.csv.push('\n');
        Ok(())
    }

    /// Draws every camera's frame around the subject with the observed silhouette outline (red),
    /// the edges inside it (blue), the outline of the skin inside it (yellow) and the tracked
    /// model's outline (green), the views side by side, enlarged.
    fn overlay(
        &mut self,
        record: &FrameRecord,
        tracker: &Tracker,
        pending: &[Pending],
        present: &[bool],
    ) -> Result<(), Error> {
        use crate::capture::pixels::frame_to_rgb;
        let n = self.formats.len();
        let mut canvas = image::RgbImage::new(OVERLAY_TILE * n as u32, OVERLAY_TILE);
        tracker
            .model()
            .place_shapes(&record.output.pose, &mut self.shapes);
        for (c, view) in tracker.views().iter().enumerate() {
            let f = self.formats[c];
            let (fw, fh) = (f.width as usize, f.height as usize);
            let mut rgb = if present[c] {
                frame_to_rgb(&f, &pending[c].buf)
            } else {
                image::RgbImage::new(f.width, f.height)
            };
            self.model_mask.resize(fw * fh, 0);
            view.raster().silhouette(&self.shapes, &mut self.model_mask);
            let edge = |m: &[u8], x: usize, y: usize| {
                crate::segment::distance::is_boundary_pixel(m, fw, fh, x, y)
            };
            let (mut x0, mut y0, mut x1, mut y1) = (fw, fh, 0, 0);
            if view.usable {
                for &(x, y) in view.edges.points() {
                    rgb.put_pixel(u32::from(x), u32::from(y), image::Rgb([60, 120, 255]));
                }
                for &(x, y) in view.skin.points() {
                    rgb.put_pixel(u32::from(x), u32::from(y), image::Rgb([255, 220, 40]));
                }
            }
            for y in 0..fh {
                for x in 0..fw {
                    let observed = view.segmented && edge(&view.mask, x, y);
                    let model = edge(&self.model_mask, x, y);
                    if observed {
                        rgb.put_pixel(x as u32, y as u32, image::Rgb([255, 40, 40]));
                    }
                    if model {
                        rgb.put_pixel(x as u32, y as u32, image::Rgb([40, 255, 40]));
                    }
                    if observed || model {
                        (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x + 1), y1.max(y + 1));
                    }
                }
            }
            // A square around both outlines, with a margin.
            let (cx, cy) = if x1 > x0 {
                ((x0 + x1) / 2, (y0 + y1) / 2)
            } else {
                (fw / 2, fh / 2)
            };
            let side = (x1.saturating_sub(x0)).max(y1.saturating_sub(y0)).max(64) + 24;
            let side = side.min(fw).min(fh);
            let left = cx.saturating_sub(side / 2).min(fw - side);
            let top = cy.saturating_sub(side / 2).min(fh - side);
            let crop =
                image::imageops::crop_imm(&rgb, left as u32, top as u32, side as u32, side as u32)
                    .to_image();
            let tile = image::imageops::resize(
                &crop,
                OVERLAY_TILE,
                OVERLAY_TILE,
                image::imageops::FilterType::Nearest,
            );
            image::imageops::replace(&mut canvas, &tile, (c as u32 * OVERLAY_TILE) as i64, 0);
        }
        let path = self.dir.join(format!("overlay_{:05}.png", record.frame));
        canvas
            .save(&path)
            .map_err(|e| Error::io(&path, std::io::Error::other(e)))?;
        self.overlays.push(path);
        Ok(())
    }

    /// Writes the files that need the whole run.
    pub fn finish(&mut self, run: &EvalRun) -> Result<(), Error> {
        let csv = self.dir.join("frames.csv");
        std::fs::write(&csv, &self.csv).map_err(|e| Error::io(&csv, e))?;
        let plot = self.dir.join("knees.png");
        if !super::plot::knee_plot(run, self.fps, &plot)? {
            tracing::warn!(
                "{}: drawn without labels: no font found (install fonts-dejavu-core or set RIGTRACK_FONT to a .ttf file)",
                plot.display()
            );
        }
        let path = self.dir.join("metrics.json");
        let text = serde_json::to_string_pretty(&run.metrics.to_json()).unwrap_or_default();
        std::fs::write(&path, text + "\n").map_err(|e| Error::io(&path, e))
    }
}
