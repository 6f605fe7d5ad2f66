//! The subject's own recent motion as one more clip: a ring of the last few seconds of tracked
//! poses, matched against the newest frames at lags of at least [`MIN_LAG_S`]. People repeat
//! their motion (a walk or jog is a cycle), so one cycle back is a closer match for what comes
//! next than any clip of someone else; through a drop the prediction follows what the subject
//! did one cycle earlier. Only tracked poses enter the ring, never predictions. Sized once.

use super::database::{distance, pose_features};

/// Frames between the compared frames of a match against the ring: consecutive, so that a
/// track only a little longer than one cycle already has a full window one cycle back (the
/// database's stride of 3 would need 12 more frames of history).
pub const OWN_STRIDE: usize = 1;
use crate::body::{Pose, Skeleton};
use crate::motion::clip::interpolate;

/// Seconds of track the ring keeps: a few cycles of a walk (about 1.1 s each).
pub const RING_S: f64 = 4.0;
/// Shortest lag a match may have, seconds: shorter lags match the newest frames with
/// themselves (any motion is close to its own recent past) and leave no future to follow.
pub const MIN_LAG_S: f64 = 0.3;

/// A match of the newest tracked frames against the ring.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OwnMatch {
    /// Age of the matched frame in frames (0 = the newest tracked frame), fractional: a cycle
    /// is rarely a whole number of frames. The prediction steps from the pose at `age` to the
    /// one at `age − 1` (poses between two frames interpolated).
    pub age: f64,
    /// The lag found by the match (frames, fractional): once a drop has followed the ring up
    /// to the newest tracked frame, it steps back by this to go round the cycle again.
    pub period: f64,
    /// Σ_v ‖Θ_{t−kv} − Θ_{t−lag−kv}‖ at the best whole lag, radians (as
    /// [`super::Match::cost`]).
    pub cost: f32,
}

/// The ring of recent tracked poses and their feature vectors.
pub struct RecentTrack {
    dims: usize,
    match_frames: usize,
    min_lag: usize,
    poses: Vec<Pose>,
    features: Vec<f32>,
    /// Slot of the newest frame.
    head: usize,
    /// Frames in the ring.
    filled: usize,
}

impl RecentTrack {
    /// A ring of [`RING_S`] at `fps` for feature vectors of `dims` values, matching
    /// `match_frames` frames [`OWN_STRIDE`] apart.
    pub fn new(dims: usize, match_frames: usize, fps: f64) -> Self {
        let len = (RING_S * fps).round().max(8.0) as usize;
        let reach = (match_frames.max(1) - 1) * OWN_STRIDE;
        RecentTrack {
            dims,
            match_frames: match_frames.max(1),
            min_lag: ((MIN_LAG_S * fps).round() as usize).max(reach + 1),
            poses: vec![Pose::default(); len],
            features: vec![0.0; len * dims],
            head: 0,
            filled: 0,
        }
    }

    /// Forgets every frame (after the track is lost or re-initialised).
    pub fn clear(&mut self) {
        self.filled = 0;
    }

    /// Adds the newest tracked pose; `weights` are the database's feature weights.
    pub fn push(&mut self, pose: &Pose, weights: &[f32]) {
        let len = self.poses.len();
        self.head = (self.head + 1) % len;
        self.poses[self.head] = *pose;
        let d = self.dims;
        pose_features(
            pose,
            weights,
            &mut self.features[self.head * d..(self.head + 1) * d],
        );
        self.filled = (self.filled + 1).min(len);
    }

    fn slot(&self, age: usize) -> usize {
        let len = self.poses.len();
        (self.head + len - age % len) % len
    }

    fn feature(&self, age: usize) -> &[f32] {
        let s = self.slot(age) * self.dims;
        &self.features[s..s + self.dims]
    }

    /// The tracked pose `age` frames before the newest, if the ring holds it.
    pub fn pose(&self, age: usize) -> Option<&Pose> {
        (age < self.filled).then(|| &self.poses[self.slot(age)])
    }

    /// The pose `age` frames before the newest (fractional: interpolated between the two
    /// frames around it, rotations by slerp), if the ring holds both.
    pub fn pose_between(&self, skeleton: &Skeleton, age: f64) -> Option<Pose> {
        if age.is_nan() || age < 0.0 {
            return None;
        }
        let newer = age.floor() as usize;
        let s = age - newer as f64;
        let a = self.pose(newer)?;
        if s < 1e-9 {
            return Some(*a);
        }
        Some(interpolate(skeleton, a, self.pose(newer + 1)?, s))
    }

    fn cost(&self, lag: usize, bound: f32) -> f32 {
        let mut cost = 0.0f32;
        for v in 0..self.match_frames {
            let k = v * OWN_STRIDE;
            cost += distance(self.feature(k), self.feature(lag + k));
            if cost >= bound {
                break;
            }
        }
        cost
    }

    /// The lag whose frames best match the newest m (every lag from the shortest allowed to
    /// the oldest the ring can compare; a full scan of a few hundred candidates). `None` until
    /// the ring holds the shortest lag and a window, and when the best is the oldest lag the
    /// ring can compare: a cost still falling there means the track is shorter than the
    /// subject's cycle, and the match is not one cycle back.
    pub fn best(&self) -> Option<OwnMatch> {
        let reach = (self.match_frames - 1) * OWN_STRIDE;
        let oldest = self.filled.checked_sub(reach + 1)?;
        let mut best: Option<(usize, f32)> = None;
        for lag in self.min_lag..=oldest {
            let bound = best.map_or(f32::INFINITY, |b| b.1);
            let cost = self.cost(lag, bound);
            if cost < bound {
                best = Some((lag, cost));
            }
        }
        let (lag, cost) = best.filter(|b| b.0 < oldest)?;
        // The cycle between whole frames: the vertex of a parabola through the costs of the
        // neighbouring lags (the shortest lag has no shorter neighbour: taken whole).
        let lag_f = if lag > self.min_lag {
            let (before, after) = (
                self.cost(lag - 1, f32::INFINITY),
                self.cost(lag + 1, f32::INFINITY),
            );
            let curvature = before - 2.0 * cost + after;
            let offset = if curvature > 1e-6 {
                (0.5 * (before - after) / curvature).clamp(-0.5, 0.5)
            } else {
                0.0
            };
            lag as f64 + offset as f64
        } else {
            lag as f64
        };
        Some(OwnMatch {
            age: lag_f,
            period: lag_f,
            cost,
        })
    }
}

impl OwnMatch {
    /// Moves on one frame without an observation: towards the newest tracked frame, and round
    /// the cycle again once there.
    pub fn advance(&mut self) {
        self.age -= 1.0;
        if self.age < 1.0 {
            self.age += self.period.max(1.0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::{humanoid, BodyModel};

    /// The default body, its feature weights and an empty ring at 60 fps, windows of 5.
    fn empty_ring() -> (BodyModel, Vec<f32>, RecentTrack) {
        let rig = rig_config::default_rig().unwrap();
        let model = humanoid(&rig.subject).unwrap();
        let weights = super::super::database::feature_weights(&model.skeleton);
        let ring = RecentTrack::new(model.skeleton.dof_count() - 6, 5, 60.0);
        (model, weights, ring)
    }

    /// `frames` poses of a cycle `period` frames long on every joint value.
    fn push_cycle(
        model: &BodyModel,
        weights: &[f32],
        ring: &mut RecentTrack,
        frames: usize,
        period: f64,
    ) {
        for t in 0..frames {
            let mut p = Pose::zero(&model.skeleton);
            for (i, v) in p.values_mut().iter_mut().enumerate().skip(6) {
                *v = 0.4 * (std::f64::consts::TAU * t as f64 / period + i as f64).sin();
            }
            ring.push(&p, weights);
        }
    }

    #[test]
    fn a_periodic_track_matches_itself_one_period_back() {
        let (model, weights, mut ring) = empty_ring();
        let sk = &model.skeleton;
        // A 47-frame cycle (not a multiple of the database's stride).
        let period = 47.0;
        push_cycle(&model, &weights, &mut ring, 150, period);
        let m = ring.best().expect("a match");
        assert!((m.period - period).abs() < 0.05, "{m:?}");
        assert!(m.cost < 1e-4, "{m:?}");
        // Following it predicts the frame after the newest: the one a period after age - 1.
        let mut f = m;
        f.advance();
        assert_eq!(f.age, m.age - 1.0);
        let mut g = OwnMatch { age: 1.5, ..m };
        g.advance();
        assert_eq!(g.age, 0.5 + m.period);
        assert!(ring.pose(149).is_some() && ring.pose(240).is_none());
        assert!(ring.pose_between(sk, 148.5).is_some() && ring.pose_between(sk, 149.5).is_none());
    }

    #[test]
    fn a_cycle_between_whole_frames_is_found_between_them() {
        let (model, weights, mut ring) = empty_ring();
        let period = 44.444;
        push_cycle(&model, &weights, &mut ring, 120, period);
        let m = ring.best().expect("a match");
        // Two cycles back (88.89 frames) lie nearer a whole frame than one and may win.
        let cycles = (m.period / period).round();
        assert!(cycles >= 1.0, "{m:?}");
        assert!((m.period - cycles * period).abs() < 0.1, "{m:?}");
    }

    #[test]
    fn too_short_a_track_has_no_match() {
        let (model, weights, mut ring) = empty_ring();
        let still = Pose::zero(&model.skeleton);
        // The shortest lag (18 frames at 60 fps), a window of 5 and one older lag to show the
        // cost no longer falls need 24 frames.
        for _ in 0..23 {
            ring.push(&still, &weights);
        }
        assert!(ring.best().is_none());
        ring.push(&still, &weights);
        assert!(ring.best().is_some());
        ring.clear();
        assert!(ring.pose(0).is_none());
    }
}
