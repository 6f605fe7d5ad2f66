//! Level-set refinement with a shape prior, the seed's segmentation energy
//! E(Φ) = −∫ H(Φ) log p1 + (1 − H(Φ)) log p2 + ν|∇H(Φ)| dx + λ∫(Φ − Φ0)² dx,
//! by a bounded number of narrow-band steps of the gradient flow
//! ∂tΦ = H'(Φ)(log p1/p2 + ν κ) + 2λ(Φ0 − Φ), κ = div(∇Φ/|∇Φ|).
//! Φ0 is the signed distance (pixels, positive inside) of the projected model silhouette at the
//! predicted pose, and Φ starts there; the shape term keeps a limb whose colour matches the
//! background. Optionally at half resolution. All buffers are allocated once.

use super::{BackgroundModel, DistanceTransform, LocalForeground};
use rig_config::SegmentationSettings;

/// Half-width of the narrow band, pixels at the working resolution.
const BAND: f32 = 6.0;
/// Width ε of the smoothed Heaviside's derivative H'(Φ) = ε / (π(ε² + Φ²)), pixels.
const EPSILON: f32 = 2.0;
/// Time step of the explicit update.
const TAU: f32 = 0.8;
/// The data term is clamped symmetrically: background pixels sit near −2.5 and subject pixels
/// saturate high, so an unclamped mean over a mixed boundary block would push the outline out.
const DATA_LIMIT: f32 = 5.0;

/// Level-set buffers for one camera.
pub struct LevelSet {
    full_width: usize,
    full_height: usize,
    /// Working region: origin in full-resolution pixels, size in working pixels.
    roi_x: usize,
    roi_y: usize,
    width: usize,
    height: usize,
    scale: usize,
    phi: Vec<f32>,
    phi0: Vec<f32>,
    data: Vec<f32>,
    next: Vec<f32>,
    model: Vec<u8>,
    inverse: Vec<u8>,
    dt_inside: DistanceTransform,
    dt_outside: DistanceTransform,
    /// The foreground colour density of [`refine_with_colour`](Self::refine_with_colour).
    colour: LocalForeground,
}

impl LevelSet {
    /// Buffers for frames of `width` × `height` (halved when `half_resolution`).
    pub fn new(width: usize, height: usize, half_resolution: bool) -> Self {
        let scale = if half_resolution { 2 } else { 1 };
        let (w, h) = (width.div_ceil(scale), height.div_ceil(scale));
        let n = w * h;
        LevelSet {
            full_width: width,
            full_height: height,
            roi_x: 0,
            roi_y: 0,
            width: w,
            height: h,
            scale,
            phi: vec![0.0; n],
            phi0: vec![0.0; n],
            data: vec![0.0; n],
            next: vec![0.0; n],
            model: vec![0; n],
            inverse: vec![0; n],
            dt_inside: DistanceTransform::new(w, h),
            dt_outside: DistanceTransform::new(w, h),
            colour: LocalForeground::new(width, height),
        }
    }

    /// Refines: `llr` (log p1/p2 per full-resolution pixel), `model_mask` (the projected
    /// model silhouette at the predicted pose, full resolution, non-zero inside). Writes the
    /// refined mask (255 inside) at full resolution into `out`.
    pub fn refine(
        &mut self,
        llr: &[f32],
        model_mask: &[u8],
        settings: &SegmentationSettings,
        out: &mut [u8],
    ) {
        let region = self.region(model_mask);
        self.run(llr, model_mask, region, settings, out);
    }

    /// As [`refine`](Self::refine), with log(p1/p2) from `background` (which last classified
    /// `frame`) and p1 the subject's local colour in `frame`, taught by the model's interior
    /// (see [`LocalForeground`]).
    pub fn refine_with_colour(
        &mut self,
        frame: &[u8],
        background: &BackgroundModel,
        model_mask: &[u8],
        settings: &SegmentationSettings,
        out: &mut [u8],
    ) {
        let region = self.region(model_mask);
        // Out of `self` while the level set runs on its log-likelihood ratios (a move of its
        // buffers, not a copy).
        let mut colour = std::mem::take(&mut self.colour);
        let llr = match region {
            Some(r) => {
                colour.apply(frame, background, model_mask, r);
                &colour.llr
            }
            None => &background.llr,
        };
        self.run(llr, model_mask, region, settings, out);
        self.colour = colour;
    }

    /// The flow inside `region` (from [`region`](Self::region); `None`: an empty model).
    fn run(
        &mut self,
        llr: &[f32],
        model_mask: &[u8],
        region: Option<(usize, usize, usize, usize)>,
        settings: &SegmentationSettings,
        out: &mut [u8],
    ) {
        let (fw, fh) = (self.full_width, self.full_height);
        if llr.len() < fw * fh || model_mask.len() < fw * fh || out.len() < fw * fh {
            return;
        }
        out[..fw * fh].fill(0);
        let Some((x0, y0, x1, y1)) = region else {
            return;
        };
        self.roi_x = x0;
        self.roi_y = y0;
        self.width = (x1 - x0).div_ceil(self.scale);
        self.height = (y1 - y0).div_ceil(self.scale);
        self.downsample(llr, settings.threshold as f32, model_mask, fw, fh);
        self.signed_distance();
        let n = self.width * self.height;
        self.phi[..n].copy_from_slice(&self.phi0[..n]);
        let nu = settings.level_set_nu as f32;
        let lambda = settings.level_set_lambda as f32;
        for _ in 0..settings.level_set_steps {
            self.step(nu, lambda);
        }
        self.upsample(out, fw, fh);
    }

    /// The full-resolution region the level set works in for `model_mask` (non-zero inside):
    /// the model's bounding box grown by the narrow band, as (x0, y0, x1, y1) with exclusive
    /// ends; `None` for an empty model. Only `llr` inside it is read.
    pub fn region(&self, model_mask: &[u8]) -> Option<(usize, usize, usize, usize)> {
        let (fw, fh) = (self.full_width, self.full_height);
        if model_mask.len() < fw * fh {
            return None;
        }
        let (mut x0, mut y0, mut x1, mut y1) = (fw, fh, 0, 0);
        for y in 0..fh {
            let row = &model_mask[y * fw..(y + 1) * fw];
            if let (Some(a), Some(b)) = (
                row.iter().position(|&m| m != 0),
                row.iter().rposition(|&m| m != 0),
            ) {
                x0 = x0.min(a);
                x1 = x1.max(b + 1);
                y0 = y0.min(y);
                y1 = y1.max(y + 1);
            }
        }
        if x1 <= x0 {
            return None;
        }
        let grow = (BAND as usize + 2) * self.scale;
        Some((
            x0.saturating_sub(grow),
            y0.saturating_sub(grow),
            (x1 + grow).min(fw),
            (y1 + grow).min(fh),
        ))
    }

    /// Working-resolution data term, log(p1/p2) above the rig's decision `threshold` (the mean
    /// of each scale×scale block), and model mask (a block is inside when most of it is).
    fn downsample(&mut self, llr: &[f32], threshold: f32, model: &[u8], fw: usize, fh: usize) {
        let s = self.scale;
        for y in 0..self.height {
            for x in 0..self.width {
                let (mut sum, mut inside, mut n) = (0.0f32, 0u32, 0u32);
                for dy in 0..s {
                    for dx in 0..s {
                        let (xx, yy) = (self.roi_x + x * s + dx, self.roi_y + y * s + dy);
                        if xx < fw && yy < fh {
                            let i = yy * fw + xx;
                            sum += (llr[i] - threshold).clamp(-DATA_LIMIT, DATA_LIMIT);
                            inside += u32::from(model[i] != 0);
                            n += 1;
                        }
                    }
                }
                let j = y * self.width + x;
                self.data[j] = if n > 0 { sum / n as f32 } else { 0.0 };
                self.model[j] = u8::from(2 * inside > n.max(1));
                self.inverse[j] = u8::from(self.model[j] == 0);
            }
        }
    }

    /// Φ0: distance to the outside for inside pixels, minus distance to the inside for
    /// outside pixels, clamped to the band (so far pixels keep the model's side).
    fn signed_distance(&mut self) {
        let (w, h) = (self.width, self.height);
        self.dt_inside.compute_sized(&self.inverse, w, h);
        self.dt_outside.compute_sized(&self.model, w, h);
        for i in 0..w * h {
            let v = if self.model[i] != 0 {
                self.dt_inside.dist2[i].sqrt() - 0.5
            } else {
                -(self.dt_outside.dist2[i].sqrt() - 0.5)
            };
            self.phi0[i] = v.clamp(-BAND, BAND);
        }
    }

    /// One explicit step of the flow inside the narrow band.
    fn step(&mut self, nu: f32, lambda: f32) {
        let (w, h) = (self.width, self.height);
        let n = w * h;
        self.next[..n].copy_from_slice(&self.phi[..n]);
        for y in 1..h.saturating_sub(1) {
            for x in 1..w.saturating_sub(1) {
                let i = y * w + x;
                let p = self.phi[i];
                if p.abs() >= BAND {
                    continue;
                }
                let (l, r, u, d) = (
                    self.phi[i - 1],
                    self.phi[i + 1],
                    self.phi[i - w],
                    self.phi[i + w],
                );
                let (ul, ur, dl, dr) = (
                    self.phi[i - w - 1],
                    self.phi[i - w + 1],
                    self.phi[i + w - 1],
                    self.phi[i + w + 1],
                );
                let px = 0.5 * (r - l);
                let py = 0.5 * (d - u);
                let pxx = r - 2.0 * p + l;
                let pyy = d - 2.0 * p + u;
                let pxy = 0.25 * (dr - dl - ur + ul);
                let g2 = px * px + py * py;
                let kappa =
                    (pxx * py * py - 2.0 * px * py * pxy + pyy * px * px) / (g2 * g2.sqrt() + 1e-6);
                let dirac = EPSILON / (std::f32::consts::PI * (EPSILON * EPSILON + p * p));
                let force = dirac * (self.data[i] + nu * kappa.clamp(-1.0, 1.0))
                    + 2.0 * lambda * (self.phi0[i] - p);
                self.next[i] = (p + TAU * force).clamp(-BAND, BAND);
            }
        }
        std::mem::swap(&mut self.phi, &mut self.next);
    }

    /// Full-resolution mask of Φ > 0, Φ interpolated bilinearly between working pixels (so a
    /// half-resolution level set still places the outline to a fraction of a pixel).
    fn upsample(&self, out: &mut [u8], fw: usize, fh: usize) {
        let s = self.scale as f32;
        let (w, h) = (self.width, self.height);
        let (rx, ry) = (self.roi_x, self.roi_y);
        let (rw, rh) = ((w * self.scale).min(fw - rx), (h * self.scale).min(fh - ry));
        for y in 0..rh {
            let fy = ((y as f32 + 0.5) / s - 0.5).clamp(0.0, (h - 1) as f32);
            let y0 = fy.floor() as usize;
            let y1 = (y0 + 1).min(h - 1);
            let ty = fy - y0 as f32;
            for x in 0..rw {
                let fx = ((x as f32 + 0.5) / s - 0.5).clamp(0.0, (w - 1) as f32);
                let x0 = fx.floor() as usize;
                let x1 = (x0 + 1).min(w - 1);
                let tx = fx - x0 as f32;
                let top = self.phi[y0 * w + x0] * (1.0 - tx) + self.phi[y0 * w + x1] * tx;
                let bottom = self.phi[y1 * w + x0] * (1.0 - tx) + self.phi[y1 * w + x1] * tx;
                out[(ry + y) * fw + rx + x] = if top * (1.0 - ty) + bottom * ty > 0.0 {
                    255
                } else {
                    0
                };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn disc(w: usize, h: usize, cx: f32, cy: f32, r: f32) -> Vec<u8> {
        (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f32 + 0.5, (i / w) as f32 + 0.5);
                u8::from((x - cx).powi(2) + (y - cy).powi(2) <= r * r) * 255
            })
            .collect()
    }

    fn errors(a: &[u8], b: &[u8]) -> usize {
        a.iter()
            .zip(b)
            .filter(|(x, y)| (**x != 0) != (**y != 0))
            .count()
    }

    #[test]
    fn the_data_pulls_an_offset_model_towards_the_true_outline() {
        let (w, h) = (80, 60);
        let truth = disc(w, h, 40.0, 30.0, 15.0);
        let model = disc(w, h, 43.0, 30.0, 13.0);
        let llr: Vec<f32> = truth
            .iter()
            .map(|&t| if t != 0 { 3.0 } else { -3.0 })
            .collect();
        let settings = rig_config::default_rig().unwrap().segmentation;
        let mut out = vec![0u8; w * h];
        let mut ls = LevelSet::new(w, h, false);
        ls.refine(&llr, &model, &settings, &mut out);
        let before = errors(&model, &truth);
        let after = errors(&out, &truth);
        assert!(after * 2 < before, "errors {before} -> {after}");
    }

    #[test]
    fn the_shape_prior_keeps_a_part_the_data_cannot_see() {
        let (w, h) = (80, 60);
        let truth = disc(w, h, 40.0, 30.0, 15.0);
        // The data sees nothing in the left third of the disc (colour like the background).
        let llr: Vec<f32> = (0..w * h)
            .map(|i| {
                if truth[i] != 0 && i % w > 30 {
                    3.0
                } else {
                    -3.0
                }
            })
            .collect();
        let settings = rig_config::default_rig().unwrap().segmentation;
        let mut out = vec![0u8; w * h];
        LevelSet::new(w, h, false).refine(&llr, &truth, &settings, &mut out);
        // Deep inside the hidden part the model's side holds.
        assert_eq!(out[30 * w + 30], 255);
        assert!(errors(&out, &truth) < 60, "{}", errors(&out, &truth));
    }

    #[test]
    fn the_rig_threshold_moves_the_level_sets_decision_as_it_moves_the_fast_masks() {
        let (w, h) = (80, 60);
        let truth = disc(w, h, 40.0, 30.0, 15.0);
        let model = disc(w, h, 40.0, 30.0, 12.0);
        // Weak evidence for the subject: above a threshold of 0, below one of 2.
        let llr: Vec<f32> = truth
            .iter()
            .map(|&t| if t != 0 { 1.0 } else { -3.0 })
            .collect();
        let mut settings = rig_config::default_rig().unwrap().segmentation;
        let mut area = |threshold: f64| {
            settings.threshold = threshold;
            let mut out = vec![0u8; w * h];
            LevelSet::new(w, h, false).refine(&llr, &model, &settings, &mut out);
            out.iter().filter(|&&m| m != 0).count()
        };
        let (low, high) = (area(0.0), area(2.0));
        let model_area = model.iter().filter(|&&m| m != 0).count();
        assert!(low > model_area, "{low} vs the model's {model_area}");
        assert!(high < model_area, "{high} vs the model's {model_area}");
    }

    #[test]
    fn an_empty_model_gives_an_empty_mask() {
        let (w, h) = (20, 10);
        let mut out = vec![7u8; w * h];
        let settings = rig_config::default_rig().unwrap().segmentation;
        LevelSet::new(w, h, true).refine(&vec![5.0; w * h], &vec![0; w * h], &settings, &mut out);
        assert!(out.iter().all(|&m| m == 0));
    }
}
