//! The per-pixel background model. Luma and chroma are modelled separately (YUYV: luma per
//! pixel, chroma per pixel pair; GREY: luma only) so that shadows, which darken luma but keep
//! chroma, and a global illumination gain, estimated every frame, are explained as background.
//! Output per pixel: log(p1 / p2) with p2 the background likelihood and p1 a uniform
//! foreground density. A histogram of the subject learned from confident foreground was tried
//! here and, with clothing close to the background, learned the wall's colour and fed false
//! positives back into itself (F1 0.06 after 60 frames). The subject's colour model lives in
//! the level set instead ([`super::foreground`]), where the model silhouette decides which
//! pixels may teach it.

use crate::capture::FrameFormat;
use multiversion::multiversion;
use rig_config::{PixelFormat, SegmentationSettings};

/// log p1 − log p2 at zero background cost: a uniform foreground density against the peak
/// of the background's (a tuned prior: it keeps 2 % of background pixels above 0 before the
/// mask's clean-up).
pub(crate) const BASE: f32 = 4.0;
/// Luma cost of a pixel explained as shadow (a uniform density over the shadow range).
const SHADOW_COST: f32 = 6.0;
/// Bins of the gain histogram over luma ratios 0.5 … 1.5.
const GAIN_BINS: usize = 200;
/// The gain is the median ratio over every this many pixels (about 5 800 of 640×480): its
/// sampling error (~0.0004) is a tenth of a bin, and each sample costs a cache miss, so more
/// samples buy nothing but time.
const GAIN_SAMPLE_STEP: usize = 53;
/// |log(p1/p2)| is clamped to this, bounding the evidence any single pixel carries.
pub const LLR_LIMIT: f32 = 20.0;

/// Rows are updated one in this many per frame, in turn.
const UPDATE_STRIDE: usize = 8;

/// First bytes of a saved background file.
const MAGIC: &[u8; 4] = b"RTBG";
/// Version of the saved background format.
const FILE_VERSION: u32 = 1;

fn format_code(f: PixelFormat) -> u32 {
    match f {
        PixelFormat::Yuyv => 1,
        PixelFormat::Grey => 2,
    }
}

/// A camera's background model and the buffers of its per-frame output.
pub struct BackgroundModel {
    format: FrameFormat,
    settings: SegmentationSettings,
    /// Luma mean and inverse variance per pixel.
    mean_y: Vec<f32>,
    inv_var_y: Vec<f32>,
    /// Chroma means and inverse variance per pixel pair (YUYV only).
    mean_u: Vec<f32>,
    mean_v: Vec<f32>,
    inv_var_c: Vec<f32>,
    /// Learning accumulators (sum, sum of squares) while learning.
    acc: Vec<[f64; 2]>,
    acc_c: Vec<[f64; 4]>,
    learned: u32,
    /// log(p1 / p2) per pixel of the last frame.
    pub llr: Vec<f32>,
    /// Illumination gain estimated for the last frame.
    pub gain: f32,
    /// Where a darker reading may be the subject's shadow (the floor near the volume).
    shadow_region: Vec<bool>,
    /// The luma inverse variance, negative where a shadow may fall: one array for classify to
    /// read instead of two (the stage is memory-bound).
    signed_inv_var_y: Vec<f32>,
    /// Which quarter of the rows the next update blends.
    update_phase: usize,
}

/// The pixels of `camera` whose ray meets the floor (y = 0) within `margin` metres of the
/// capture volume's footprint: the only places the subject's shadow can fall under a rig's
/// overhead lighting. Elsewhere darker means foreground.
pub fn floor_shadow_region(
    camera: &crate::geometry::PinholeCamera,
    volume: &rig_config::Volume,
    margin: f64,
) -> Vec<bool> {
    let (w, h) = (camera.width as usize, camera.height as usize);
    let mut out = vec![false; w * h];
    for y in 0..h {
        for x in 0..w {
            let ray = camera.unproject(glam::DVec2::new(x as f64 + 0.5, y as f64 + 0.5));
            if ray.direction.y < -1e-6 {
                let t = -ray.origin.y / ray.direction.y;
                let p = ray.origin + ray.direction * t;
                out[y * w + x] = p.x >= volume.min.x - margin
                    && p.x <= volume.max.x + margin
                    && p.z >= volume.min.z - margin
                    && p.z <= volume.max.z + margin;
            }
        }
    }
    out
}

impl BackgroundModel {
    /// An untrained model for frames of `format`; `shadow_region` (one flag per pixel, see
    /// [`floor_shadow_region`]) says where darkening may be a shadow.
    pub fn new(
        format: FrameFormat,
        settings: SegmentationSettings,
        shadow_region: Vec<bool>,
    ) -> Self {
        let n = format.pixel_count();
        let pairs = if format.pixel_format == PixelFormat::Yuyv {
            n / 2
        } else {
            0
        };
        BackgroundModel {
            format,
            settings,
            mean_y: vec![0.0; n],
            inv_var_y: vec![0.0; n],
            mean_u: vec![128.0; pairs],
            mean_v: vec![128.0; pairs],
            inv_var_c: vec![0.0; pairs],
            acc: vec![[0.0; 2]; n],
            acc_c: vec![[0.0; 4]; pairs],
            learned: 0,
            llr: vec![0.0; n],
            gain: 1.0,
            shadow_region: if shadow_region.len() == n {
                shadow_region
            } else {
                vec![true; n]
            },
            signed_inv_var_y: vec![0.0; n],
            update_phase: 0,
        }
    }

    /// The background's noise variances at pixel `i`, grey levels²: (luma, chroma; the
    /// chroma one is 1 for GREY). For the foreground colour model's densities.
    pub(crate) fn noise_variances(&self, i: usize) -> (f32, f32) {
        let var = |iv: Option<&f32>| iv.map_or(1.0, |&iv| 1.0 / iv.max(1e-6));
        (var(self.inv_var_y.get(i)), var(self.inv_var_c.get(i / 2)))
    }

    /// The frames this model is for: size and pixel format.
    pub fn format(&self) -> FrameFormat {
        self.format
    }

    /// True once `learn_frames` frames of the empty scene have been learned.
    pub fn is_ready(&self) -> bool {
        self.learned >= self.settings.learn_frames
    }

    /// Adds one frame of the empty scene to the statistics; finishes the model after
    /// `learn_frames` frames.
    pub fn learn(&mut self, frame: &[u8]) {
        if self.is_ready() || frame.len() < self.format.frame_bytes() {
            return;
        }
        let yuyv = self.format.pixel_format == PixelFormat::Yuyv;
        let step = self.format.pixel_format.bytes_per_pixel();
        for (i, a) in self.acc.iter_mut().enumerate() {
            let y = frame[i * step] as f64;
            a[0] += y;
            a[1] += y * y;
        }
        if yuyv {
            for (p, a) in self.acc_c.iter_mut().enumerate() {
                let (u, v) = (frame[4 * p + 1] as f64, frame[4 * p + 3] as f64);
                a[0] += u;
                a[1] += u * u;
                a[2] += v;
                a[3] += v * v;
            }
        }
        self.learned += 1;
        if self.is_ready() {
            self.finish_learning();
        }
    }

    fn finish_learning(&mut self) {
        let n = self.learned.max(1) as f64;
        let floor = self.settings.min_sigma * self.settings.min_sigma;
        for (i, a) in self.acc.iter().enumerate() {
            let mean = a[0] / n;
            let var = (a[1] / n - mean * mean).max(0.0) + floor;
            self.mean_y[i] = mean as f32;
            self.inv_var_y[i] = (1.0 / var) as f32;
        }
        for (p, a) in self.acc_c.iter().enumerate() {
            let (mu, mv) = (a[0] / n, a[2] / n);
            let var = 0.5 * ((a[1] / n - mu * mu).max(0.0) + (a[3] / n - mv * mv).max(0.0)) + floor;
            self.mean_u[p] = mu as f32;
            self.mean_v[p] = mv as f32;
            self.inv_var_c[p] = (1.0 / var) as f32;
        }
        self.sign_inverse_variances();
    }

    fn sign_inverse_variances(&mut self) {
        for ((s, &iv), &shadow) in self
            .signed_inv_var_y
            .iter_mut()
            .zip(&self.inv_var_y)
            .zip(&self.shadow_region)
        {
            *s = if shadow { -iv } else { iv };
        }
    }

    /// Estimates the global illumination gain: the median ratio of frame luma to model luma
    /// over a sparse grid (robust to the subject and shadows, which are a minority).
    fn estimate_gain(&self, frame: &[u8]) -> f32 {
        let step = self.format.pixel_format.bytes_per_pixel();
        let mut hist = [0u32; GAIN_BINS];
        let mut total = 0u32;
        for i in (0..self.mean_y.len()).step_by(GAIN_SAMPLE_STEP) {
            let m = self.mean_y[i];
            if m > 24.0 {
                let r = frame[i * step] as f32 / m;
                let b = ((r - 0.5) * GAIN_BINS as f32) as isize;
                if (0..GAIN_BINS as isize).contains(&b) {
                    hist[b as usize] += 1;
                    total += 1;
                }
            }
        }
        let mut seen = 0;
        for (b, &c) in hist.iter().enumerate() {
            seen += c;
            if seen * 2 >= total && total > 0 {
                return 0.5 + (b as f32 + 0.5) / GAIN_BINS as f32;
            }
        }
        1.0
    }

    /// Computes `llr` = log(p1 / p2) for every pixel of `frame`.
    pub fn classify(&mut self, frame: &[u8]) {
        let (w, h) = (self.format.width as usize, self.format.height as usize);
        self.classify_region(frame, (0, 0, w, h));
    }

    /// Computes `llr` = log(p1 / p2) for the pixels of `frame` inside `region` = (x0, y0, x1,
    /// y1) (exclusive ends, clipped to the image; YUYV widened to whole pixel pairs). Elsewhere
    /// `llr` keeps its old values: callers look inside the region only. The tracker classifies
    /// only around the predicted subject. Written branch-free over plain slices so the compiler
    /// vectorises it.
    pub fn classify_region(&mut self, frame: &[u8], region: (usize, usize, usize, usize)) {
        let (w, h) = (self.format.width as usize, self.format.height as usize);
        if frame.len() < self.format.frame_bytes() {
            return;
        }
        let (x0, y0) = (region.0.min(w) & !1, region.1.min(h));
        let (x1, y1) = ((region.2.min(w) + 1) & !1, region.3.min(h));
        let x1 = x1.min(w);
        if x1 <= x0 || y1 <= y0 {
            return;
        }
        let gain = self.estimate_gain(frame);
        self.gain = gain;
        let costs = LumaCost {
            gain,
            shadow_min_ratio: self.settings.shadow_min_ratio as f32,
        };
        for y in y0..y1 {
            let (a, b) = (y * w + x0, y * w + x1);
            if self.format.pixel_format == PixelFormat::Yuyv {
                let (pa, pb) = (a / 2, b / 2);
                classify_yuyv_row(
                    &frame[4 * pa..4 * pb],
                    &self.mean_y[a..b],
                    &self.signed_inv_var_y[a..b],
                    [
                        &self.mean_u[pa..pb],
                        &self.mean_v[pa..pb],
                        &self.inv_var_c[pa..pb],
                    ],
                    costs,
                    &mut self.llr[a..b],
                );
            } else {
                classify_grey_row(
                    &frame[a..b],
                    &self.mean_y[a..b],
                    &self.signed_inv_var_y[a..b],
                    costs,
                    &mut self.llr[a..b],
                );
            }
        }
    }

    /// Writes the learned model to `path`: `RTBG` magic, format version 1, width, height and
    /// pixel format (u32 little-endian each: 1 = YUYV, 2 = GREY), then the luma means and
    /// inverse variances per pixel and the chroma means and inverse variance per pixel pair
    /// (f32 little-endian arrays, in that order).
    pub fn save(&self, path: &std::path::Path) -> Result<(), crate::Error> {
        if !self.is_ready() {
            return Err(crate::Error::Unsupported(format!(
                "{}: the background is not learned yet ({} of {} frames)",
                path.display(),
                self.learned,
                self.settings.learn_frames
            )));
        }
        let mut bytes =
            Vec::with_capacity(20 + 4 * (2 * self.mean_y.len() + 3 * self.mean_u.len()));
        bytes.extend_from_slice(MAGIC);
        for v in [
            FILE_VERSION,
            self.format.width,
            self.format.height,
            format_code(self.format.pixel_format),
        ] {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        for array in [
            &self.mean_y,
            &self.inv_var_y,
            &self.mean_u,
            &self.mean_v,
            &self.inv_var_c,
        ] {
            for v in array.iter() {
                bytes.extend_from_slice(&v.to_le_bytes());
            }
        }
        std::fs::write(path, bytes).map_err(|e| crate::Error::io(path, e))
    }

    /// Replaces the statistics with a model saved by [`BackgroundModel::save`] for the same
    /// frame format; the model is then ready without learning.
    pub fn load(&mut self, path: &std::path::Path) -> Result<(), crate::Error> {
        let bytes = std::fs::read(path).map_err(|e| crate::Error::io(path, e))?;
        let bad = |what: String| {
            crate::Error::Unsupported(format!(
                "{}: not a usable background file: {what}",
                path.display()
            ))
        };
        if bytes.len() < 20 || &bytes[..4] != MAGIC {
            return Err(bad("missing the RTBG header".into()));
        }
        let word = |k: usize| {
            u32::from_le_bytes([
                bytes[4 + 4 * k],
                bytes[5 + 4 * k],
                bytes[6 + 4 * k],
                bytes[7 + 4 * k],
            ])
        };
        let (version, w, h, code) = (word(0), word(1), word(2), word(3));
        if version != FILE_VERSION {
            return Err(bad(format!(
                "format version {version}, this rigtrack reads {FILE_VERSION}"
            )));
        }
        let f = &self.format;
        if (w, h, code) != (f.width, f.height, format_code(f.pixel_format)) {
            let made_for = match code {
                1 => "YUYV",
                2 => "GREY",
                _ => "an unknown format",
            };
            return Err(bad(format!(
                "made for {w}x{h} {made_for}, the camera is {}x{} {}",
                f.width,
                f.height,
                f.pixel_format.name()
            )));
        }
        let (n, pairs) = (self.mean_y.len(), self.mean_u.len());
        let expected = 20 + 4 * (2 * n + 3 * pairs);
        if bytes.len() != expected {
            return Err(bad(format!("{} bytes, expected {expected}", bytes.len())));
        }
        let mut at = 20;
        for array in [
            &mut self.mean_y,
            &mut self.inv_var_y,
            &mut self.mean_u,
            &mut self.mean_v,
            &mut self.inv_var_c,
        ] {
            for v in array.iter_mut() {
                *v = f32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]]);
                at += 4;
            }
        }
        if self
            .mean_y
            .iter()
            .chain(&self.inv_var_y)
            .chain(&self.mean_u)
            .chain(&self.mean_v)
            .chain(&self.inv_var_c)
            .any(|v| !v.is_finite())
        {
            return Err(bad("non-finite values".into()));
        }
        self.sign_inverse_variances();
        self.learned = self.settings.learn_frames;
        Ok(())
    }

    /// Blends the background statistics slowly towards the frame where the final mask says
    /// background (following slow illumination changes and small scene changes).
    pub fn update(&mut self, frame: &[u8], mask: &[u8]) {
        let (w, h) = (self.format.width as usize, self.format.height as usize);
        self.update_region(frame, mask, (0, 0, w, h));
    }

    /// As [`update`](Self::update), inside `region` = (x0, y0, x1, y1) only (the part the
    /// tracker classified this frame; YUYV widened to whole pixel pairs).
    pub fn update_region(
        &mut self,
        frame: &[u8],
        mask: &[u8],
        region: (usize, usize, usize, usize),
    ) {
        let yuyv = self.format.pixel_format == PixelFormat::Yuyv;
        let a = self.settings.update_rate as f32;
        if a <= 0.0 || mask.len() < self.mean_y.len() || frame.len() < self.format.frame_bytes() {
            return;
        }
        let inv_gain = 1.0 / self.gain.max(1e-3);
        // An eighth of the rows per frame, in turn, at eight times the rate: the same time
        // constant for an eighth of the memory traffic.
        let phase = self.update_phase;
        self.update_phase = (phase + 1) % UPDATE_STRIDE;
        let a = (a * UPDATE_STRIDE as f32).min(1.0);
        let (w, h) = (self.format.width as usize, self.format.height as usize);
        let (x0, y0) = (region.0.min(w) & !1, region.1.min(h));
        let (x1, y1) = (((region.2.min(w) + 1) & !1).min(w), region.3.min(h));
        if x1 <= x0 {
            return;
        }
        // Rows whose index is `phase` modulo the stride, as over the whole image.
        let first = y0 + (phase + UPDATE_STRIDE - y0 % UPDATE_STRIDE) % UPDATE_STRIDE;
        for y in (first..y1).step_by(UPDATE_STRIDE) {
            let rows = y * w + x0..y * w + x1;
            let blend = Blend { rate: a, inv_gain };
            if yuyv {
                let pairs = rows.start / 2..rows.end / 2;
                update_yuyv_row(
                    &frame[2 * rows.start..2 * rows.end],
                    &mask[rows.clone()],
                    (&mut self.mean_y[rows.clone()], &self.inv_var_y[rows]),
                    (&mut self.mean_u[pairs.clone()], &mut self.mean_v[pairs]),
                    blend,
                );
            } else {
                update_grey_row(
                    &frame[rows.clone()],
                    &mask[rows.clone()],
                    (&mut self.mean_y[rows.clone()], &self.inv_var_y[rows]),
                    blend,
                );
            }
        }
    }
}

/// How one frame is blended into the background where it shows background.
#[derive(Debug, Clone, Copy)]
struct Blend {
    /// Blend weight per update.
    rate: f32,
    /// 1 / the frame's illumination gain (frames are blended in at the model's illumination).
    inv_gain: f32,
}

impl Blend {
    /// Branch-free: the blend weight is zero where the mask says foreground, and where the
    /// pixel is darker than the model by more than three deviations: that is the subject's
    /// shadow (which the mask calls background), and learning it would leave a ghost on the
    /// floor where the subject walked.
    #[inline(always)]
    fn luma(self, mean: &mut f32, m: u8, px: u8, inv_var: f32) {
        let y = px as f32 * self.inv_gain;
        let d = *mean - y;
        let shadow = d > 0.0 && d * d * inv_var > 9.0;
        let weight = self.rate * f32::from(u8::from(m == 0 && !shadow));
        *mean += weight * (y - *mean);
    }
}

/// Blends one row of YUYV pixels into the luma model (means, inverse variances) per pixel and
/// the chroma means (u, v) per pair, where `mask` is 0 (compiled for AVX2 and AVX-512 too).
#[multiversion(targets("x86_64+avx512f+avx512bw", "x86_64+avx2"))]
fn update_yuyv_row(
    frame: &[u8],
    mask: &[u8],
    luma: (&mut [f32], &[f32]),
    chroma: (&mut [f32], &mut [f32]),
    blend: Blend,
) {
    let (means, inv_var) = luma;
    for (((mean, &m), px), &iv) in means
        .iter_mut()
        .zip(mask)
        .zip(frame.chunks_exact(2))
        .zip(inv_var)
    {
        blend.luma(mean, m, px[0], iv);
    }
    let (mus, mvs) = chroma;
    // Indexing equal-length slices (not zipped chunks) lets the compiler vectorise the pairs.
    let pairs = mus
        .len()
        .min(mvs.len())
        .min(frame.len() / 4)
        .min(mask.len() / 2);
    let (mus, mvs) = (&mut mus[..pairs], &mut mvs[..pairs]);
    let (frame, mask) = (&frame[..4 * pairs], &mask[..2 * pairs]);
    for p in 0..pairs {
        let k = blend.rate * f32::from(u8::from((mask[2 * p] | mask[2 * p + 1]) == 0));
        mus[p] += k * (frame[4 * p + 1] as f32 - mus[p]);
        mvs[p] += k * (frame[4 * p + 3] as f32 - mvs[p]);
    }
}

/// Blends one row of GREY pixels into the luma model where `mask` is 0 (multiversioned as
/// [`update_yuyv_row`]).
#[multiversion(targets("x86_64+avx512f+avx512bw", "x86_64+avx2"))]
fn update_grey_row(frame: &[u8], mask: &[u8], luma: (&mut [f32], &[f32]), blend: Blend) {
    let (means, inv_var) = luma;
    for (((mean, &m), &px), &iv) in means.iter_mut().zip(mask).zip(frame).zip(inv_var) {
        blend.luma(mean, m, px, iv);
    }
}

/// The luma term of a pixel's background cost for one frame: Gaussian above the expected
/// value; below it, a shadow (where one can fall) costs at most [`SHADOW_COST`] down to
/// `shadow_min_ratio` of the expected luma, Gaussian beyond.
#[derive(Debug, Clone, Copy)]
struct LumaCost {
    /// The frame's illumination gain.
    gain: f32,
    /// The darkest a shadow makes the floor, as a fraction of its luma.
    shadow_min_ratio: f32,
}

impl LumaCost {
    /// The cost of luma `y` against model `mean` with `signed_inv_var` (negative where a
    /// shadow may fall). Branch-free, so the row loops vectorise.
    #[inline(always)]
    fn of(self, y: f32, mean: f32, signed_inv_var: f32) -> f32 {
        let inv_var = signed_inv_var.abs();
        let shadow = f32::from(u8::from(signed_inv_var < 0.0));
        let expected = self.gain * mean;
        let r = y - expected;
        let plain = r * r * inv_var;
        let below = (self.shadow_min_ratio * expected - y).max(0.0);
        let shadowed = plain.min(SHADOW_COST) + below * below * inv_var;
        let t = f32::from(u8::from(r < 0.0)) * shadow;
        plain + t * (shadowed - plain)
    }
}

/// log(p1 / p2) of one row of YUYV pixel pairs (`frame`: 4 bytes per pair) against the luma
/// model per pixel and the chroma model `[mean u, mean v, inverse variance]` per pair.
/// Compiled for AVX2 and AVX-512 too, chosen at run time (the same arithmetic, more lanes).
#[multiversion(targets("x86_64+avx512f+avx512bw", "x86_64+avx2"))]
fn classify_yuyv_row(
    frame: &[u8],
    mean_y: &[f32],
    signed_inv_var_y: &[f32],
    chroma: [&[f32]; 3],
    costs: LumaCost,
    llr: &mut [f32],
) {
    let [mu, mv, ivc] = chroma;
    let pairs = (frame.len() / 4)
        .min(mu.len())
        .min(mv.len())
        .min(ivc.len())
        .min(mean_y.len() / 2)
        .min(signed_inv_var_y.len() / 2)
        .min(llr.len() / 2);
    let (frame, mu, mv, ivc) = (
        &frame[..4 * pairs],
        &mu[..pairs],
        &mv[..pairs],
        &ivc[..pairs],
    );
    let (my, ivy) = (&mean_y[..2 * pairs], &signed_inv_var_y[..2 * pairs]);
    let llr = &mut llr[..2 * pairs];
    for p in 0..pairs {
        let o = 4 * p;
        let (y0, u, y1, v) = (
            frame[o] as f32,
            frame[o + 1] as f32,
            frame[o + 2] as f32,
            frame[o + 3] as f32,
        );
        let (du, dv) = (u - mu[p], v - mv[p]);
        let chroma = (du * du + dv * dv) * ivc[p];
        let l0 = costs.of(y0, my[2 * p], ivy[2 * p]);
        let l1 = costs.of(y1, my[2 * p + 1], ivy[2 * p + 1]);
        // The pair shares its chroma: at a silhouette edge it is a mix, so the chroma evidence
        // goes mostly to the pixel whose luma also departs from the background.
        let r = 2.0 / (l0 + l1 + 2.0);
        let w0 = ((l0 + 1.0) * r).clamp(0.25, 1.75);
        let w1 = ((l1 + 1.0) * r).clamp(0.25, 1.75);
        llr[2 * p] = (0.5 * (l0 + w0 * chroma) - BASE).clamp(-LLR_LIMIT, LLR_LIMIT);
        llr[2 * p + 1] = (0.5 * (l1 + w1 * chroma) - BASE).clamp(-LLR_LIMIT, LLR_LIMIT);
    }
}

/// log(p1 / p2) of one row of GREY pixels against the luma model (multiversioned as
/// [`classify_yuyv_row`]).
#[multiversion(targets("x86_64+avx512f+avx512bw", "x86_64+avx2"))]
fn classify_grey_row(
    frame: &[u8],
    mean_y: &[f32],
    signed_inv_var_y: &[f32],
    costs: LumaCost,
    llr: &mut [f32],
) {
    for (out, ((&y, &mean), &inv_var)) in llr
        .iter_mut()
        .zip(frame.iter().zip(mean_y).zip(signed_inv_var_y))
    {
        *out = (0.5 * costs.of(y as f32, mean, inv_var) - BASE).clamp(-LLR_LIMIT, LLR_LIMIT);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn format(pf: PixelFormat) -> FrameFormat {
        FrameFormat {
            width: 8,
            height: 4,
            pixel_format: pf,
        }
    }

    #[test]
    fn a_saved_background_loads_back_and_refuses_another_camera() {
        let settings = rig_config::default_rig().unwrap().segmentation;
        let f = format(PixelFormat::Yuyv);
        let mut a = BackgroundModel::new(f, settings, vec![false; 32]);
        let frame: Vec<u8> = (0..64).map(|i| (i * 7 % 200) as u8 + 20).collect();
        while !a.is_ready() {
            a.learn(&frame);
        }
        let dir = std::env::temp_dir().join(format!("rtbg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("cam.rtbg");
        a.save(&path).unwrap();
        let mut b = BackgroundModel::new(f, settings, vec![false; 32]);
        assert!(!b.is_ready());
        b.load(&path).unwrap();
        assert!(b.is_ready());
        a.classify(&frame);
        b.classify(&frame);
        assert_eq!(a.llr, b.llr);
        let mut grey = BackgroundModel::new(format(PixelFormat::Grey), settings, vec![false; 32]);
        let e = grey.load(&path).unwrap_err().to_string();
        assert!(
            e.contains("made for 8x4 YUYV, the camera is 8x4 GREY"),
            "{e}"
        );
        std::fs::write(&path, b"not a background").unwrap();
        assert!(b
            .load(&path)
            .unwrap_err()
            .to_string()
            .contains("missing the RTBG header"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
