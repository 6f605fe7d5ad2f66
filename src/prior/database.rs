//! The motion database of the seed's scaled motion dynamics: every clip resampled to the rig's
//! frame rate and copied at speed scales s ∈ [0.5, 2] (frame j of copy s is the clip at time
//! j·s / rate), each frame reduced to its joint values (rotation vectors for ball joints,
//! angles for hinges: a difference of two is a rotation that means something), with every
//! frame's distance to a few pivot poses for the exact search's bound. Built once at start-up.

use crate::body::{Pose, Skeleton};
use crate::motion::Motion;

/// Frames between the compared frames of a match: m frames three apart span 0.2 s at 60 fps,
/// enough for the speed (the scale) to show; consecutive frames would be 67 ms.
pub const MATCH_STRIDE: usize = 3;
/// Slowest and fastest speed scale.
pub const SCALE_RANGE: (f64, f64) = (0.5, 2.0);

/// One clip of the database.
#[derive(Debug, Clone)]
pub struct Clip {
    /// A name for reports (the file name).
    pub name: String,
    /// The clip at the rig's rate.
    pub motion: Motion,
}

/// One speed-scaled copy of a clip.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScaledCopy {
    /// Index of the clip.
    pub clip: usize,
    /// Speed scale s (2 = twice as fast).
    pub scale: f64,
    /// Index of the copy's first frame in the feature array.
    pub start: usize,
    /// Frames in the copy.
    pub len: usize,
}

/// The database: clips, copies, features and the pivot distances of the search's bound.
#[derive(Debug, Clone)]
pub struct MotionDatabase {
    /// Values per feature vector (the skeleton's joint DoF, root excluded).
    pub dims: usize,
    /// Weight of each feature value: the legs carry the phase of most motion and are seen
    /// best; the arms, and the spine and neck (spheres whose twist no silhouette shows), less.
    pub weights: Vec<f32>,
    /// Frames compared per match (m).
    pub match_frames: usize,
    /// The frame rate everything is at, frames per second.
    pub fps: f64,
    /// The clips.
    pub clips: Vec<Clip>,
    /// Every scaled copy.
    pub copies: Vec<ScaledCopy>,
    /// Feature vectors of every copy's frames, `dims` each, copy after copy.
    pub features: Vec<f32>,
    /// Pivot feature vectors, `dims` each ([`PIVOTS`] of them, spread by farthest-point
    /// sampling over the frames).
    pub pivots: Vec<f32>,
    /// Distance of every frame to every pivot: `pivot_distances[p * frames + f]`.
    pub pivot_distances: Vec<f32>,
    /// The same quantised to bytes (value × `pivot_scale`, rounded): the bound's pass reads
    /// these, sixteen to a vector register.
    pub pivot_bytes: Vec<u8>,
    /// Quanta per radian of `pivot_bytes` (255 over the largest pivot distance).
    pub pivot_scale: f32,
}

/// Pivots of the triangle-inequality bound.
pub const PIVOTS: usize = 4;

/// The weighted joint values of `pose` (everything after the 6 root values) as f32, into
/// `out`.
pub fn pose_features(pose: &Pose, weights: &[f32], out: &mut [f32]) {
    for ((o, &v), &w) in out
        .iter_mut()
        .zip(pose.values().iter().skip(6))
        .zip(weights)
    {
        *o = v as f32 * w;
    }
}

/// The feature weights of `skeleton`'s joint DoF (see [`MotionDatabase::weights`]).
pub fn feature_weights(skeleton: &Skeleton) -> Vec<f32> {
    let mut w = Vec::with_capacity(skeleton.dof_count());
    for joint in skeleton.joints().iter().skip(1) {
        let n = &joint.name;
        let weight = if n.contains("hip") || n.contains("knee") || n.contains("ankle") {
            1.0
        } else if n.contains("shoulder") || n.contains("elbow") {
            0.5
        } else {
            0.3
        };
        w.extend(std::iter::repeat_n(weight, joint.kind.dof_count()));
    }
    w
}

/// The speed scales from `step`: 0.5, 0.5 + step, …, up to 2.
pub fn scales(step: f64) -> impl Iterator<Item = f64> {
    let step = step.max(0.01);
    let n = ((SCALE_RANGE.1 - SCALE_RANGE.0) / step + 1e-9).floor() as usize + 1;
    (0..n).map(move |k| SCALE_RANGE.0 + step * k as f64)
}

impl MotionDatabase {
    /// Builds the database from `clips` (any frame rate) at `fps`, with speed scales every
    /// `scale_step` and matches of `match_frames` frames.
    pub fn new(
        skeleton: &Skeleton,
        clips: Vec<Clip>,
        fps: f64,
        scale_step: f64,
        match_frames: usize,
    ) -> Self {
        let dims = skeleton.dof_count().saturating_sub(6);
        let weights = feature_weights(skeleton);
        let m = match_frames.max(1);
        // Frames a match reaches back from its newest.
        let reach = (m - 1) * MATCH_STRIDE;
        let clips: Vec<Clip> = clips
            .into_iter()
            .filter(|c| !c.motion.frames().is_empty())
            .map(|c| {
                let motion = c.motion.resampled(skeleton, fps);
                // A short cyclic clip (it ends where it starts) is repeated to at least
                // SHORT_CLIP_S, so matches at the slow scales and near its end still have a
                // future to predict from.
                let motion = if motion.duration() < SHORT_CLIP_S && is_cyclic(&motion, &weights) {
                    let times = (SHORT_CLIP_S / motion.duration().max(1e-3)).ceil() as usize;
                    motion.looped(skeleton, times.clamp(2, 64))
                } else {
                    motion
                };
                Clip {
                    motion,
                    name: c.name,
                }
            })
            .collect();
        let mut copies = Vec::new();
        let mut features = Vec::new();
        let mut pose_f = vec![0f32; dims];
        for (ci, clip) in clips.iter().enumerate() {
            let duration = clip.motion.duration();
            for scale in scales(scale_step) {
                let len = (duration * fps / scale + 1e-9).floor() as usize + 1;
                if len < reach + 2 {
                    continue;
                }
                let start = features.len() / dims.max(1);
                for j in 0..len {
                    let t = (j as f64 * scale / fps).min(duration);
                    pose_features(&clip.motion.sample(skeleton, t), &weights, &mut pose_f);
                    features.extend_from_slice(&pose_f);
                }
                copies.push(ScaledCopy {
                    clip: ci,
                    scale,
                    start,
                    len,
                });
            }
        }
        let mut db = MotionDatabase {
            dims,
            weights,
            match_frames: m,
            fps,
            clips,
            copies,
            features,
            pivots: Vec::new(),
            pivot_distances: Vec::new(),
            pivot_bytes: Vec::new(),
            pivot_scale: 1.0,
        };
        db.build_pivots();
        db
    }

    /// Total frames over all copies.
    pub fn frame_count(&self) -> usize {
        self.copies.iter().map(|c| c.len).sum()
    }

    /// The feature vector of frame `j` of copy `c`.
    pub fn feature(&self, c: usize, j: usize) -> &[f32] {
        let i = (self.copies[c].start + j) * self.dims;
        &self.features[i..i + self.dims]
    }

    /// Frames a match reaches back from its newest frame: (m − 1) · [`MATCH_STRIDE`].
    pub fn reach(&self) -> usize {
        (self.match_frames - 1) * MATCH_STRIDE
    }

    /// Farthest-point pivots and every frame's distance to them.
    fn build_pivots(&mut self) {
        let d = self.dims;
        let n = self.features.len() / d.max(1);
        if n == 0 || d == 0 {
            return;
        }
        let mut nearest = vec![f32::INFINITY; n];
        let mut next = 0usize;
        for _ in 0..PIVOTS.min(n) {
            let pivot: Vec<f32> = self.features[next * d..(next + 1) * d].to_vec();
            let mut far = (0usize, -1.0f32);
            for (f, (near, frame)) in nearest
                .iter_mut()
                .zip(self.features.chunks_exact(d))
                .enumerate()
            {
                let dist = distance(frame, &pivot);
                self.pivot_distances.push(dist);
                *near = near.min(dist);
                if *near > far.1 {
                    far = (f, *near);
                }
            }
            self.pivots.extend_from_slice(&pivot);
            next = far.0;
        }
        let largest = self.pivot_distances.iter().fold(0.0f32, |a, &b| a.max(b));
        self.pivot_scale = if largest > 0.0 { 255.0 / largest } else { 1.0 };
        let scale = self.pivot_scale;
        self.pivot_bytes = self
            .pivot_distances
            .iter()
            .map(|&x| (x * scale).round().clamp(0.0, 255.0) as u8)
            .collect();
    }
}

/// Cyclic clips shorter than this (seconds) are repeated to this length.
const SHORT_CLIP_S: f64 = 6.0;

/// Weighted joint distance between a clip's first and last frame below which it counts as
/// cyclic, radians. Measured on the shared clips: jog 0.17, walk 0.37, run 0.70 (DeepMimic's
/// cycles end a phase step before the start), cartwheel 0.82.
const CYCLIC_RAD: f32 = 0.75;

/// True when `motion` ends close to where it starts (a walk or run cycle).
fn is_cyclic(motion: &Motion, weights: &[f32]) -> bool {
    let (Some(a), Some(b)) = (motion.frames().first(), motion.frames().last()) else {
        return false;
    };
    if motion.frames().len() < 10 {
        return false;
    }
    let (mut fa, mut fb) = (vec![0f32; weights.len()], vec![0f32; weights.len()]);
    pose_features(a, weights, &mut fa);
    pose_features(b, weights, &mut fb);
    distance(&fa, &fb) < CYCLIC_RAD
}

/// Euclidean distance of two feature vectors.
pub fn distance(a: &[f32], b: &[f32]) -> f32 {
    // Eight running sums: one sum would be a chain of dependent additions the compiler may
    // not reorder (f32 addition is not associative), eight fill a vector register.
    let mut acc = [0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail: f32 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| (x - y) * (x - y))
        .sum();
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            let d = x[k] - y[k];
            acc[k] += d * d;
        }
    }
    (acc.iter().sum::<f32>() + tail).sqrt()
}
