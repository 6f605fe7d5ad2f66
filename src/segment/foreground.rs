//! The foreground colour model p1 of the level set's data term: the subject's colour near
//! each pixel, learned from the pixels deep inside the projected model silhouette.
//!
//! A global colour histogram of the subject fails on clothing that matches the room (it learns
//! the wall's colour and pulls the wall in). This model is local instead: at every pixel of the
//! level set's region, p1 is a Gaussian around the mean colour of the model's interior within a
//! small window, widened by the colours' spread there (shading) and by the sensor noise. Where
//! the subject locally looks like the background, the two densities agree and the evidence is
//! neutral, leaving the outline to the shape prior; where they differ, a pixel a few noise
//! deviations from the background is claimed by the subject instead of needing the uniform
//! density's margin. The uniform density stays in the mixture, so p1 never drops below it.

use super::background::BackgroundModel;
use rig_config::PixelFormat;

/// Half-width of the window the local subject colour is averaged over, pixels.
const WINDOW: usize = 5;
/// Interior pixels teach only when at least this far inside the model outline, pixels (the
/// model is a little off the real body at the outline).
const ERODE: usize = 1;
/// Teaching pixels a window needs before its colour is trusted.
const MIN_TEACHERS: f32 = 12.0;

/// Per-channel sums of the teaching pixels: count, Y, U, V, Y², U² + V².
const CHANNELS: usize = 6;

/// The local foreground colour model's buffers for one camera (allocated once; the default
/// is empty, owning no buffers).
#[derive(Default)]
pub struct LocalForeground {
    width: usize,
    height: usize,
    /// Model mask eroded horizontally, then vertically.
    eroded_rows: Vec<u8>,
    eroded: Vec<u8>,
    /// Running column sums of the teaching pixels over the window's rows, per channel.
    columns: Vec<[f32; CHANNELS]>,
    /// log(p1 / p2) with the local colour model inside the last region; stale elsewhere.
    pub llr: Vec<f32>,
}

impl LocalForeground {
    /// Buffers for `width` × `height` frames.
    pub fn new(width: usize, height: usize) -> Self {
        LocalForeground {
            width,
            height,
            eroded_rows: vec![0; width * height],
            eroded: vec![0; width * height],
            columns: vec![[0.0; CHANNELS]; width],
            llr: vec![0.0; width * height],
        }
    }

    /// Recomputes `llr` inside `region` = (x0, y0, x1, y1) (exclusive ends): the background
    /// model's log(p1/p2) with p1 the mixture of its uniform density and the local subject
    /// colour taught by `model_mask` (non-zero inside). `frame` is the frame `background` last
    /// classified. Pixels outside the region keep stale values: only the region is read.
    pub fn apply(
        &mut self,
        frame: &[u8],
        background: &BackgroundModel,
        model_mask: &[u8],
        region: (usize, usize, usize, usize),
    ) {
        let (w, h) = (self.width, self.height);
        let format = background.format();
        if format.width as usize != w
            || format.height as usize != h
            || frame.len() < format.frame_bytes()
            || model_mask.len() < w * h
            || background.llr.len() < w * h
        {
            return;
        }
        let (x0, y0) = (region.0.min(w), region.1.min(h));
        let (x1, y1) = (region.2.min(w), region.3.min(h));
        if x1 <= x0 || y1 <= y0 {
            return;
        }
        self.erode(model_mask, (x0, y0, x1, y1));
        let yuyv = format.pixel_format == PixelFormat::Yuyv;
        let colour = |i: usize| -> [f32; 3] {
            if yuyv {
                let p = 4 * (i / 2);
                [
                    frame[2 * i] as f32,
                    frame[p + 1] as f32,
                    frame[p + 3] as f32,
                ]
            } else {
                [frame[i] as f32, 128.0, 128.0]
            }
        };
        let teach = |i: usize, eroded: &[u8]| -> [f32; CHANNELS] {
            if eroded[i] == 0 {
                return [0.0; CHANNELS];
            }
            let [y, u, v] = colour(i);
            [1.0, y, u, v, y * y, u * u + v * v]
        };
        // Column sums over rows [y − WINDOW, y + WINDOW] ∩ region, slid down the region.
        let cols = &mut self.columns[..w];
        cols[x0..x1].fill([0.0; CHANNELS]);
        for yy in y0..(y0 + WINDOW).min(y1) {
            for (x, c) in cols.iter_mut().enumerate().take(x1).skip(x0) {
                add(c, &teach(yy * w + x, &self.eroded), 1.0);
            }
        }
        // The sums hold whole numbers, exact in f32 below 2^24 (a full window of U² + V² is at
        // most 121 · 130 050 ≈ 1.57·10^7): the row leaving is taken out before the row entering
        // is added, so no partial sum exceeds a window's.
        for y in y0..y1 {
            if y > y0 + WINDOW {
                let leave = y - WINDOW - 1;
                for (x, c) in cols.iter_mut().enumerate().take(x1).skip(x0) {
                    add(c, &teach(leave * w + x, &self.eroded), -1.0);
                }
            }
            let enter = y + WINDOW;
            if enter < y1 {
                for (x, c) in cols.iter_mut().enumerate().take(x1).skip(x0) {
                    add(c, &teach(enter * w + x, &self.eroded), 1.0);
                }
            }
            // Slide the window along the row over the column sums.
            let mut sum = [0.0f32; CHANNELS];
            for c in &cols[x0..(x0 + WINDOW).min(x1)] {
                add(&mut sum, c, 1.0);
            }
            for x in x0..x1 {
                if x > x0 + WINDOW {
                    add(&mut sum, &cols[x - WINDOW - 1], -1.0);
                }
                if x + WINDOW < x1 {
                    add(&mut sum, &cols[x + WINDOW], 1.0);
                }
                let i = y * w + x;
                let uniform = background.llr[i];
                self.llr[i] = if sum[0] >= MIN_TEACHERS {
                    let (var_y, var_c) = background.noise_variances(i);
                    uniform.max(local_llr(&sum, colour(i), uniform, var_y, var_c, yuyv))
                } else {
                    uniform
                };
            }
        }
    }

    /// `eroded` = `model_mask` eroded by a (2·ERODE + 1)² square inside `region`.
    fn erode(&mut self, model_mask: &[u8], region: (usize, usize, usize, usize)) {
        let w = self.width;
        let (x0, y0, x1, y1) = region;
        for y in y0..y1 {
            for x in x0..x1 {
                let (a, b) = (x.saturating_sub(ERODE), (x + ERODE + 1).min(w));
                let inside = b - a == 2 * ERODE + 1
                    && model_mask[y * w + a..y * w + b].iter().all(|&m| m != 0);
                self.eroded_rows[y * w + x] = u8::from(inside);
            }
        }
        for y in y0..y1 {
            let (a, b) = (y.saturating_sub(ERODE), (y + ERODE + 1).min(self.height));
            for x in x0..x1 {
                let inside =
                    b - a == 2 * ERODE + 1 && (a..b).all(|yy| self.eroded_rows[yy * w + x] != 0);
                self.eroded[y * w + x] = u8::from(inside);
            }
        }
    }
}

fn add(to: &mut [f32; CHANNELS], v: &[f32; CHANNELS], sign: f32) {
    for (t, x) in to.iter_mut().zip(v) {
        *t += sign * x;
    }
}

/// log(p1 / p2) with p1 the local Gaussian of the window's teaching colours: the background's
/// cost is recovered from its uniform-density `uniform_llr` (see [`BackgroundModel`]: llr =
/// ½·cost − BASE), the subject's is the colour's Mahalanobis distance from the window's mean
/// under the noise variances plus the window's own spread; the log ratio of the two densities'
/// normalisers keeps a wide (uncertain) subject density from claiming pixels for free.
fn local_llr(
    sum: &[f32; CHANNELS],
    c: [f32; 3],
    uniform_llr: f32,
    var_y: f32,
    var_c: f32,
    yuyv: bool,
) -> f32 {
    let n = sum[0];
    let (my, mu, mv) = (sum[1] / n, sum[2] / n, sum[3] / n);
    let spread_y = (sum[4] / n - my * my).max(0.0);
    let spread_c = (0.5 * (sum[5] / n - mu * mu - mv * mv)).max(0.0);
    let fy = var_y + spread_y;
    let mut cost_fg = (c[0] - my).powi(2) / fy;
    let mut normaliser = (var_y / fy).ln();
    if yuyv {
        let fc = var_c + spread_c;
        cost_fg += ((c[1] - mu).powi(2) + (c[2] - mv).powi(2)) / fc;
        normaliser += 2.0 * (var_c / fc).ln();
    }
    let cost_bg = 2.0 * (uniform_llr + super::background::BASE);
    (0.5 * (cost_bg - cost_fg) + 0.5 * normaliser)
        .clamp(-super::background::LLR_LIMIT, super::background::LLR_LIMIT)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::capture::FrameFormat;

    const W: usize = 80;
    const H: usize = 60;

    fn format() -> FrameFormat {
        FrameFormat {
            width: W as u32,
            height: H as u32,
            pixel_format: PixelFormat::Grey,
        }
    }

    /// Roughly Gaussian noise (σ ≈ 4 grey levels) from a sum of four uniforms.
    fn noise(state: &mut u64) -> f32 {
        let mut sum = 0.0;
        for _ in 0..4 {
            *state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            sum += (*state >> 40) as f32 / (1u64 << 24) as f32 - 0.5;
        }
        sum * 4.0 * 12f32.sqrt() / 2.0
    }

    fn disc() -> Vec<u8> {
        (0..W * H)
            .map(|i| {
                let (x, y) = ((i % W) as f32 - 40.0, (i / W) as f32 - 30.0);
                u8::from(x * x + y * y <= 15.0 * 15.0) * 255
            })
            .collect()
    }

    /// A background model learned on a flat grey room (luma 100), and a frame with a disc of
    /// luma `subject` in front of it.
    fn scene(subject: f32) -> (BackgroundModel, Vec<u8>, Vec<u8>) {
        let settings = rig_config::default_rig().unwrap().segmentation;
        let mut model = BackgroundModel::new(format(), settings, vec![false; W * H]);
        let mut state = 7u64;
        while !model.is_ready() {
            let frame: Vec<u8> = (0..W * H)
                .map(|_| (100.0 + noise(&mut state)).round() as u8)
                .collect();
            model.learn(&frame);
        }
        let mask = disc();
        let frame: Vec<u8> = mask
            .iter()
            .map(|&m| {
                let base = if m != 0 { subject } else { 100.0 };
                (base + noise(&mut state)).round() as u8
            })
            .collect();
        model.classify(&frame);
        (model, frame, mask)
    }

    fn claimed(llr: &[f32], mask: &[u8], inside: bool) -> f64 {
        let (mut n, mut positive) = (0, 0);
        for (l, &m) in llr.iter().zip(mask) {
            if (m != 0) == inside {
                n += 1;
                positive += usize::from(*l > 0.0);
            }
        }
        positive as f64 / n as f64
    }

    #[test]
    fn a_subject_a_few_noise_deviations_off_the_background_is_claimed() {
        // 10 grey levels is 2.5 σ: the uniform density needs more and misses most of the disc.
        let (model, frame, mask) = scene(110.0);
        let uniform = claimed(&model.llr, &mask, true);
        let mut fg = LocalForeground::new(W, H);
        fg.apply(&frame, &model, &mask, (0, 0, W, H));
        let local = claimed(&fg.llr, &mask, true);
        let outside = claimed(&fg.llr, &mask, false);
        assert!(uniform < 0.4, "uniform claims {uniform:.2} of the subject");
        assert!(
            local > 0.8,
            "local colour claims only {local:.2} of the subject"
        );
        assert!(outside < 0.05, "and {outside:.2} of the background");
    }

    #[test]
    fn where_the_subject_looks_like_the_background_the_evidence_stays_neutral() {
        let (model, frame, mask) = scene(100.0);
        let mut fg = LocalForeground::new(W, H);
        fg.apply(&frame, &model, &mask, (0, 0, W, H));
        // The mixture never makes a pixel less likely to be the subject than the uniform p1 did…
        assert!(fg.llr.iter().zip(&model.llr).all(|(l, u)| l >= u));
        // …and it does not claim a subject it cannot tell from the room.
        let inside = claimed(&fg.llr, &mask, true);
        assert!(inside < 0.6, "{inside:.2} claimed");
        let mean: f32 = fg.llr.iter().sum::<f32>() / (W * H) as f32;
        assert!(mean < 0.5, "mean evidence {mean:.2}");
    }

    /// The sliding sums against a direct sum over every pixel's window, on a YUYV frame with
    /// a ragged model mask and a region that clips windows on every side.
    #[test]
    fn the_sliding_window_sums_equal_direct_sums() {
        let (w, h) = (48usize, 40usize);
        let format = FrameFormat {
            width: w as u32,
            height: h as u32,
            pixel_format: PixelFormat::Yuyv,
        };
        let settings = rig_config::default_rig().unwrap().segmentation;
        let mut model = BackgroundModel::new(format, settings, vec![false; w * h]);
        let mut state = 11u64;
        let frame = |state: &mut u64, base: f32| -> Vec<u8> {
            (0..2 * w * h)
                .map(|_| (base + 6.0 * noise(state)).clamp(0.0, 255.0) as u8)
                .collect()
        };
        while !model.is_ready() {
            let f = frame(&mut state, 120.0);
            model.learn(&f);
        }
        let image = frame(&mut state, 135.0);
        model.classify(&image);
        let mask: Vec<u8> = (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as i64 - 24, (i / w) as i64 - 20);
                u8::from(x * x + 2 * y * y < 260 || (x + y) % 7 == 0) * 255
            })
            .collect();
        let region = (3, 2, 45, 37);
        let mut fg = LocalForeground::new(w, h);
        fg.apply(&image, &model, &mask, region);
        let inside = |x: i64, y: i64| {
            (0..w as i64).contains(&x)
                && (0..h as i64).contains(&y)
                && mask[y as usize * w + x as usize] != 0
        };
        let eroded = |x: i64, y: i64| {
            let e = ERODE as i64;
            (-e..=e).all(|dy| (-e..=e).all(|dx| inside(x + dx, y + dy)))
        };
        let colour = |i: usize| {
            let p = 4 * (i / 2);
            [
                image[2 * i] as f32,
                image[p + 1] as f32,
                image[p + 3] as f32,
            ]
        };
        let (x0, y0, x1, y1) = (
            region.0 as i64,
            region.1 as i64,
            region.2 as i64,
            region.3 as i64,
        );
        let r = WINDOW as i64;
        for y in y0..y1 {
            for x in x0..x1 {
                let mut sum = [0.0f32; CHANNELS];
                for yy in (y - r).max(y0)..(y + r + 1).min(y1) {
                    for xx in (x - r).max(x0)..(x + r + 1).min(x1) {
                        if eroded(xx, yy) {
                            let [cy, cu, cv] = colour(yy as usize * w + xx as usize);
                            add(
                                &mut sum,
                                &[1.0, cy, cu, cv, cy * cy, cu * cu + cv * cv],
                                1.0,
                            );
                        }
                    }
                }
                let i = y as usize * w + x as usize;
                let uniform = model.llr[i];
                let expected = if sum[0] >= MIN_TEACHERS {
                    let (var_y, var_c) = model.noise_variances(i);
                    uniform.max(local_llr(&sum, colour(i), uniform, var_y, var_c, true))
                } else {
                    uniform
                };
                assert_eq!(fg.llr[i], expected, "pixel ({x}, {y})");
            }
        }
    }

    #[test]
    fn pixels_outside_the_region_are_left_alone_and_bad_input_is_ignored() {
        let (model, frame, mask) = scene(110.0);
        let mut fg = LocalForeground::new(W, H);
        fg.llr.fill(-7.0);
        fg.apply(&frame, &model, &mask, (20, 10, 60, 50));
        assert_eq!(fg.llr[5 * W + 5], -7.0);
        assert_ne!(fg.llr[30 * W + 40], -7.0);
        // A short frame or an empty region changes nothing.
        let mut other = LocalForeground::new(W, H);
        other.llr.fill(-7.0);
        other.apply(&frame[..10], &model, &mask, (0, 0, W, H));
        other.apply(&frame, &model, &mask, (30, 30, 30, 40));
        assert!(other.llr.iter().all(|&l| l == -7.0));
    }
}
