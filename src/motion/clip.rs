//! A motion clip: poses at a fixed frame time, with resampling, looping and placement.

use crate::body::{JointKind, Pose, Skeleton};
use crate::geometry::rotation::{quat_to_rotvec, rotvec_to_quat};
use glam::{DQuat, DVec3};
use rig_config::Volume;

/// Poses sampled every `frame_time` seconds, frame 0 at t = 0.
#[derive(Debug, Clone, PartialEq)]
pub struct Motion {
    frame_time: f64,
    frames: Vec<Pose>,
}

/// Where a motion was put in the capture volume.
#[derive(Debug, Clone, PartialEq)]
pub struct Placement {
    /// Horizontal shift applied to the root (x, 0, z), metres.
    pub shift: DVec3,
    /// How far the root path leaves the volume on any side, metres (0 when inside).
    pub outside_by: f64,
    /// A sentence for the user when the motion leaves the volume.
    pub warning: Option<String>,
}

impl Motion {
    /// A motion from its frame time (seconds) and poses.
    pub fn new(frame_time: f64, frames: Vec<Pose>) -> Self {
        Motion { frame_time, frames }
    }

    /// Seconds per frame.
    pub fn frame_time(&self) -> f64 {
        self.frame_time
    }

    /// The poses.
    pub fn frames(&self) -> &[Pose] {
        &self.frames
    }

    /// Duration from the first to the last frame, seconds.
    pub fn duration(&self) -> f64 {
        self.frame_time * self.frames.len().saturating_sub(1) as f64
    }

    /// The pose at time `t` (seconds, clamped to the clip), interpolated: slerp for the root
    /// rotation and ball joints, linear for translations and hinges.
    pub fn sample(&self, skeleton: &Skeleton, t: f64) -> Pose {
        let Some(last) = self.frames.len().checked_sub(1) else {
            return Pose::zero(skeleton);
        };
        let x = (t / self.frame_time).clamp(0.0, last as f64);
        let i = (x.floor() as usize).min(last);
        let j = (i + 1).min(last);
        interpolate(skeleton, &self.frames[i], &self.frames[j], x - i as f64)
    }

    /// The motion resampled at `fps` frames per second over its whole duration.
    pub fn resampled(&self, skeleton: &Skeleton, fps: f64) -> Motion {
        let dt = 1.0 / fps;
        let n = (self.duration() / dt + 1e-9).floor() as usize + 1;
        let mut frames = Vec::with_capacity(n);
        for k in 0..n {
            let mut pose = self.sample(skeleton, k as f64 * dt);
            if let Some(prev) = frames.last() {
                make_continuous(skeleton, prev, &mut pose);
            }
            frames.push(pose);
        }
        Motion::new(dt, frames)
    }

    /// A cyclic clip played `times` times. Frames 0 … N−2 are played each time (frame N−1 has
    /// the phase of frame 0 and only ends the last interval); each repetition continues from
    /// where the last ended, carrying the root's horizontal displacement and heading change.
    pub fn looped(&self, skeleton: &Skeleton, times: usize) -> Motion {
        let n = self.frames.len();
        if times <= 1 || n < 2 {
            return self.clone();
        }
        let first = &self.frames[0];
        let last = &self.frames[n - 1];
        // The per-cycle horizontal rigid motion G = H_last · H_first⁻¹ (yaw about y + shift).
        let yaw_first = heading(first.root_rotation());
        let yaw_last = heading(last.root_rotation());
        let turn = DQuat::from_rotation_y(yaw_last - yaw_first);
        let p0 = horizontal(first.root_translation());
        let p1 = horizontal(last.root_translation());
        let mut frames = Vec::with_capacity((n - 1) * times + 1);
        let mut g_rot = DQuat::IDENTITY;
        let mut g_shift = DVec3::ZERO;
        for rep in 0..times {
            let end = if rep + 1 == times { n } else { n - 1 };
            for pose in &self.frames[..end] {
                let mut p = *pose;
                let t = pose.root_translation();
                let rel = horizontal(t) - p0;
                let moved = p0 + g_shift + g_rot * rel;
                p.set_root_translation(DVec3::new(moved.x, t.y, moved.z));
                p.set_root_rotation(quat_to_rotvec(g_rot * rotvec_to_quat(pose.root_rotation())));
                if let Some(prev) = frames.last() {
                    make_continuous(skeleton, prev, &mut p);
                }
                frames.push(p);
            }
            // C_{k+1} = C_k ∘ G: shift by the rotated per-cycle displacement, turn once more.
            g_shift += g_rot * (p1 - p0);
            g_rot *= turn;
        }
        Motion::new(self.frame_time, frames)
    }

    /// Centres the root path's horizontal extent on the volume's centre (unless
    /// `keep_coordinates`), and reports whether the path leaves the volume and by how much.
    pub fn placed(&self, volume: &Volume, keep_coordinates: bool) -> (Motion, Placement) {
        let (lo, hi) = self.frames.iter().fold(
            (DVec3::splat(f64::MAX), DVec3::splat(f64::MIN)),
            |(lo, hi), p| (lo.min(p.root_translation()), hi.max(p.root_translation())),
        );
        let shift = if keep_coordinates || self.frames.is_empty() {
            DVec3::ZERO
        } else {
            let c = volume.centre();
            let mid = (lo + hi) * 0.5;
            DVec3::new(c.x - mid.x, 0.0, c.z - mid.z)
        };
        let mut frames = self.frames.clone();
        for p in &mut frames {
            p.set_root_translation(p.root_translation() + shift);
        }
        let (lo, hi) = (lo + shift, hi + shift);
        let mut worst = 0.0f64;
        let mut worst_axis = String::new();
        for (amount, side) in [
            (volume.min.x - lo.x, "x below the minimum"),
            (hi.x - volume.max.x, "x above the maximum"),
            (volume.min.z - lo.z, "z below the minimum"),
            (hi.z - volume.max.z, "z above the maximum"),
        ] {
            if amount > worst {
                worst = amount;
                worst_axis = side.to_string();
            }
        }
        let warning = (worst > 0.0).then(|| {
            format!(
                "the motion's root path leaves the capture volume by up to {worst:.2} m ({worst_axis}); its horizontal extent is {:.2} x {:.2} m, the volume's {:.2} x {:.2} m",
                hi.x - lo.x,
                hi.z - lo.z,
                volume.size().x,
                volume.size().z
            )
        });
        (
            Motion::new(self.frame_time, frames),
            Placement {
                shift,
                outside_by: worst,
                warning,
            },
        )
    }
}

fn horizontal(v: DVec3) -> DVec3 {
    DVec3::new(v.x, 0.0, v.z)
}

/// Heading (yaw about +y) of a root rotation: the angle of its forward (+x) axis in the
/// ground plane.
pub fn heading(root_rotation: DVec3) -> f64 {
    let fwd = rotvec_to_quat(root_rotation) * DVec3::X;
    (-fwd.z).atan2(fwd.x)
}

/// Interpolates two poses at fraction `s` in [0, 1].
pub fn interpolate(skeleton: &Skeleton, a: &Pose, b: &Pose, s: f64) -> Pose {
    let mut out = *a;
    let (va, vb) = (a.values(), b.values());
    for joint in skeleton.joints() {
        let k = joint.dof_start;
        match joint.kind {
            JointKind::Root => {
                for i in 0..3 {
                    out.values_mut()[k + i] = va[k + i] + (vb[k + i] - va[k + i]) * s;
                }
                let r = slerp_rotvec(
                    DVec3::from_slice(&va[k + 3..k + 6]),
                    DVec3::from_slice(&vb[k + 3..k + 6]),
                    s,
                );
                out.values_mut()[k + 3..k + 6].copy_from_slice(&r.to_array());
            }
            JointKind::Ball => {
                let r = slerp_rotvec(
                    DVec3::from_slice(&va[k..k + 3]),
                    DVec3::from_slice(&vb[k..k + 3]),
                    s,
                );
                out.values_mut()[k..k + 3].copy_from_slice(&r.to_array());
            }
            JointKind::Hinge { .. } => out.values_mut()[k] = va[k] + (vb[k] - va[k]) * s,
            JointKind::Fixed => {}
        }
    }
    out
}

fn slerp_rotvec(a: DVec3, b: DVec3, s: f64) -> DVec3 {
    let (qa, qb) = (rotvec_to_quat(a), rotvec_to_quat(b));
    // Shortest arc: glam's slerp already flips qb when the dot product is negative.
    quat_to_rotvec(qa.slerp(qb, s))
}

/// Rewrites the rotation vectors of `pose` to the equivalents closest to `prev`'s.
pub fn make_continuous(skeleton: &Skeleton, prev: &Pose, pose: &mut Pose) {
    for joint in skeleton.joints() {
        let k = match joint.kind {
            JointKind::Root => joint.dof_start + 3,
            JointKind::Ball => joint.dof_start,
            _ => continue,
        };
        let p = DVec3::from_slice(&prev.values()[k..k + 3]);
        let r = DVec3::from_slice(&pose.values()[k..k + 3]);
        let angle = r.length();
        if angle > 1e-9 {
            let alt = r / angle * (angle - std::f64::consts::TAU);
            if (alt - p).length_squared() < (r - p).length_squared() {
                pose.values_mut()[k..k + 3].copy_from_slice(&alt.to_array());
            }
        }
    }
}
