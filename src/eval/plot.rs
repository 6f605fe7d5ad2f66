//! The knee plot of an evaluation (the seed's figures 5 and 10): both knee flexion angles,
//! tracked against ground truth over time, with drop windows shaded. Drawn with plotters into
//! a buffer and saved with `image`. Text needs a TrueType font: `$RIGTRACK_FONT`, or DejaVu
//! Sans where Debian puts it (package fonts-dejavu-core); without one the plot has no labels.

use super::EvalRun;
use crate::Error;
use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

/// Size of the plot, pixels.
const SIZE: (u32, u32) = (1200, 700);
/// The font family name the plot registers its font under.
const FAMILY: &str = "rigtrack-sans";

/// Registers a font for plot text once; true when one is available.
fn font_available() -> bool {
    static FONT: OnceLock<bool> = OnceLock::new();
    *FONT.get_or_init(|| {
        let candidates = [
            std::env::var("RIGTRACK_FONT").unwrap_or_default(),
            "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf".to_string(),
            "/usr/share/fonts/TTF/DejaVuSans.ttf".to_string(),
        ];
        for c in candidates.iter().filter(|c| !c.is_empty()) {
            if let Ok(bytes) = std::fs::read(c) {
                // The font lives for the rest of the process (plotters keeps a reference).
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font(FAMILY, FontStyle::Normal, bytes).is_ok() {
                    return true;
                }
            }
        }
        false
    })
}

fn plot_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::io(
        path,
        std::io::Error::other(format!("drawing the knee plot: {e}")),
    )
}

/// Writes the knee plot of `run` to `path` (PNG). Returns false when it had to go without
/// text for want of a font.
pub fn knee_plot(run: &EvalRun, fps: f64, path: &Path) -> Result<bool, Error> {
    let text = font_available();
    let mut buf = vec![255u8; (SIZE.0 * SIZE.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_error(path, e))?;
        let panels = root.split_evenly((2, 1));
        let t = |frame: u64| frame as f64 / fps.max(1e-9);
        let t_end = run.frames.last().map_or(1.0, |f| t(f.frame)).max(1.0 / fps);
        let (lo, hi) = run.frames.iter().fold((0.0f64, 30.0f64), |(lo, hi), f| {
            let v = [
                f.errors.knee_tracked_deg[0],
                f.errors.knee_tracked_deg[1],
                f.errors.knee_true_deg[0],
                f.errors.knee_true_deg[1],
            ];
            v.iter()
                .fold((lo, hi), |(lo, hi), &x| (lo.min(x), hi.max(x)))
        });
        for (k, (panel, side)) in panels.iter().zip(["right", "left"]).enumerate() {
            let mut builder = ChartBuilder::on(panel);
            builder.margin(12);
            if text {
                builder
                    .caption(
                        format!("{side} knee flexion: tracked (colour) and ground truth (black)"),
                        (FAMILY, 22),
                    )
                    .x_label_area_size(36)
                    .y_label_area_size(56);
            }
            let mut chart = builder
                .build_cartesian_2d(0.0..t_end, (lo - 5.0)..(hi + 5.0))
                .map_err(|e| plot_error(path, e))?;
            if text {
                chart
                    .configure_mesh()
                    .x_desc("time (s)")
                    .y_desc("flexion (deg)")
                    .label_style((FAMILY, 15))
                    .draw()
                    .map_err(|e| plot_error(path, e))?;
            }
            for &(a, b) in &run.drop_windows {
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(t(a), lo - 5.0), (t(b + 1), hi + 5.0)],
                        RGBColor(210, 210, 210).filled(),
                    )))
                    .map_err(|e| plot_error(path, e))?;
            }
            let colour = if k == 0 {
                RGBColor(200, 30, 30)
            } else {
                RGBColor(30, 60, 200)
            };
            chart
                .draw_series(LineSeries::new(
                    run.frames
                        .iter()
                        .map(|f| (t(f.frame), f.errors.knee_true_deg[k])),
                    BLACK.stroke_width(1),
                ))
                .map_err(|e| plot_error(path, e))?;
            chart
                .draw_series(LineSeries::new(
                    run.frames
                        .iter()
                        .map(|f| (t(f.frame), f.errors.knee_tracked_deg[k])),
                    colour.stroke_width(2),
                ))
                .map_err(|e| plot_error(path, e))?;
        }
        root.present().map_err(|e| plot_error(path, e))?;
    }
    image::RgbImage::from_raw(SIZE.0, SIZE.1, buf)
        .ok_or_else(|| plot_error(path, "buffer size"))?
        .save(path)
        .map_err(|e| Error::io(path, std::io::Error::other(e)))?;
    Ok(text)
}
