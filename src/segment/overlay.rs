//! Overlay images of a mask on its frame, for `rigtrack segment --overlay`: what a person
//! looks at to see where the segmentation goes wrong on their rig.

use super::distance::is_boundary_pixel;
use crate::capture::pixels::frame_to_rgb;
use crate::capture::FrameFormat;
use image::{Rgb, RgbImage};

/// Subject pixels the mask missed (with ground truth).
pub const MISSED: Rgb<u8> = Rgb([255, 40, 40]);
/// Mask pixels that are not the subject (with ground truth).
pub const FALSE_POSITIVE: Rgb<u8> = Rgb([40, 110, 255]);
/// The mask's outline (without ground truth).
pub const OUTLINE: Rgb<u8> = Rgb([40, 255, 40]);

/// `frame` (in `format`) with `mask` (non-zero = subject) drawn on it. With `truth` (the exact
/// mask of a simulated source) the errors are painted: missed subject pixels red, false
/// positives blue, the correct ones left as they are; without it, the mask's outline in
/// green. A frame or mask of the wrong size gives a black image of the format's size.
pub fn mask_overlay(
    format: &FrameFormat,
    frame: &[u8],
    mask: &[u8],
    truth: Option<&[u8]>,
) -> RgbImage {
    let (w, h) = (format.width as usize, format.height as usize);
    if frame.len() < format.frame_bytes() || mask.len() < w * h {
        return RgbImage::new(format.width, format.height);
    }
    let mut rgb = frame_to_rgb(format, frame);
    let truth = truth.filter(|t| t.len() >= w * h);
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let colour = match truth {
                Some(t) => match (mask[i] != 0, t[i] != 0) {
                    (false, true) => Some(MISSED),
                    (true, false) => Some(FALSE_POSITIVE),
                    _ => None,
                },
                None => is_boundary_pixel(mask, w, h, x, y).then_some(OUTLINE),
            };
            if let Some(c) = colour {
                rgb.put_pixel(x as u32, y as u32, c);
            }
        }
    }
    rgb
}

#[cfg(test)]
mod tests {
    use super::*;
    use rig_config::PixelFormat;

    #[test]
    fn errors_are_painted_against_the_truth_and_the_outline_without_it() {
        let format = FrameFormat {
            width: 8,
            height: 6,
            pixel_format: PixelFormat::Grey,
        };
        let frame = vec![100u8; 48];
        let mut truth = vec![0u8; 48];
        let mut mask = vec![0u8; 48];
        for y in 1..5 {
            for x in 2..6 {
                truth[y * 8 + x] = 255;
                mask[y * 8 + x + 1] = 255; // one column to the right
            }
        }
        let img = mask_overlay(&format, &frame, &mask, Some(&truth));
        assert_eq!(*img.get_pixel(2, 2), MISSED);
        assert_eq!(*img.get_pixel(6, 2), FALSE_POSITIVE);
        assert_eq!(*img.get_pixel(4, 2), Rgb([100, 100, 100]));
        let img = mask_overlay(&format, &frame, &mask, None);
        assert_eq!(*img.get_pixel(3, 1), OUTLINE);
        assert_eq!(*img.get_pixel(4, 2), Rgb([100, 100, 100]));
        // A short frame is no frame: black, not a panic.
        let img = mask_overlay(&format, &frame[..10], &mask, None);
        assert_eq!(*img.get_pixel(4, 2), Rgb([0, 0, 0]));
    }
}
