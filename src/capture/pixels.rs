//! Pixel formats: BT.601 full-range RGB ↔ YUV, and conversion of YUYV / GREY frames to RGB
//! images for previews and overlays.

use super::FrameFormat;
use image::{GrayImage, RgbImage};
use rig_config::PixelFormat;

/// BT.601 full-range luma and chroma (U, V centred on 128) of an RGB colour (0–255).
pub fn rgb_to_yuv(r: f32, g: f32, b: f32) -> [f32; 3] {
    [
        0.299 * r + 0.587 * g + 0.114 * b,
        128.0 - 0.168_736 * r - 0.331_264 * g + 0.5 * b,
        128.0 + 0.5 * r - 0.418_688 * g - 0.081_312 * b,
    ]
}

/// RGB (0–255, clamped) of BT.601 full-range YUV.
pub fn yuv_to_rgb(y: f32, u: f32, v: f32) -> [u8; 3] {
    let (u, v) = (u - 128.0, v - 128.0);
    let r = y + 1.402 * v;
    let g = y - 0.344_136 * u - 0.714_136 * v;
    let b = y + 1.772 * u;
    [r, g, b].map(|c| c.round().clamp(0.0, 255.0) as u8)
}

/// An RGB image of a frame (`bytes` at least a full frame).
pub fn frame_to_rgb(format: &FrameFormat, bytes: &[u8]) -> RgbImage {
    let (w, h) = (format.width, format.height);
    let mut img = RgbImage::new(w, h);
    match format.pixel_format {
        PixelFormat::Grey => {
            for (i, p) in img.pixels_mut().enumerate() {
                let y = bytes.get(i).copied().unwrap_or(0);
                p.0 = [y, y, y];
            }
        }
        PixelFormat::Yuyv => {
            for (i, p) in img.pixels_mut().enumerate() {
                let pair = (i / 2) * 4;
                let y = bytes.get(i * 2).copied().unwrap_or(0) as f32;
                let u = bytes.get(pair + 1).copied().unwrap_or(128) as f32;
                let v = bytes.get(pair + 3).copied().unwrap_or(128) as f32;
                p.0 = yuv_to_rgb(y, u, v);
            }
        }
    }
    img
}

/// The luma plane of a frame as a grey image.
pub fn frame_luma(format: &FrameFormat, bytes: &[u8]) -> GrayImage {
    let step = format.pixel_format.bytes_per_pixel();
    let mut img = GrayImage::new(format.width, format.height);
    for (i, p) in img.pixels_mut().enumerate() {
        p.0 = [bytes.get(i * step).copied().unwrap_or(0)];
    }
    img
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yuv_round_trip_is_close() {
        for rgb in [
            [0.0, 0.0, 0.0],
            [255.0, 255.0, 255.0],
            [200.0, 120.0, 40.0],
            [30.0, 90.0, 220.0],
        ] {
            let [y, u, v] = rgb_to_yuv(rgb[0], rgb[1], rgb[2]);
            let back = yuv_to_rgb(y, u, v);
            for k in 0..3 {
                assert!(
                    (back[k] as f32 - rgb[k]).abs() <= 1.0,
                    "{rgb:?} -> {back:?}"
                );
            }
        }
    }
}
