//! Pose errors against ground truth, per frame and summed over a run.

use crate::body::kinematics::forward_kinematics;
use crate::body::{BodyModel, JointKind, Pose, MAX_JOINTS};
use crate::track::icp::rotation_angle_between;
use glam::{DAffine3, DVec3};

/// The errors of one tracked pose.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FrameErrors {
    /// Right and left knee flexion errors, degrees (absolute).
    pub knee_deg: [f64; 2],
    /// Right and left elbow flexion errors, degrees (absolute).
    pub elbow_deg: [f64; 2],
    /// Mean absolute joint-angle error over every non-root joint with DoF, degrees (ball
    /// joints: the angle of the relative rotation).
    pub joint_deg: f64,
    /// Mean per-joint position error, millimetres.
    pub mpjpe_mm: f64,
    /// Root position error, millimetres.
    pub root_mm: f64,
    /// Mean over the joints of tracked minus true position (world x, y up, z), millimetres: a
    /// systematic shift of the whole body, which the per-joint distances do not show.
    pub offset_mm: [f64; 3],
    /// Position error of each joint (skeleton order; the rest 0), millimetres.
    pub joint_mm: [f64; MAX_JOINTS],
    /// Tracked and true knee flexion (right, left), degrees, for plots.
    pub knee_tracked_deg: [f64; 2],
    /// True knee flexion (right, left), degrees.
    pub knee_true_deg: [f64; 2],
}

/// Joint indices the headline metrics read.
#[derive(Debug, Clone, Copy)]
pub struct MetricJoints {
    knees: [usize; 2],
    elbows: [usize; 2],
}

impl MetricJoints {
    /// Looks the knees and elbows up by their DeepMimic names.
    pub fn of(model: &BodyModel) -> Option<Self> {
        let sk = &model.skeleton;
        let j = |n: &str| sk.joint_index(n);
        Some(MetricJoints {
            knees: [j("right_knee")?, j("left_knee")?],
            elbows: [j("right_elbow")?, j("left_elbow")?],
        })
    }
}

/// Errors of `tracked` (on the tracker's `model`) against `truth` (on the rendered body
/// `truth_model`, which differs in shape: joint positions are compared as they are).
pub fn frame_errors(
    model: &BodyModel,
    truth_model: &BodyModel,
    joints: &MetricJoints,
    tracked: &Pose,
    truth: &Pose,
) -> FrameErrors {
    let sk = &model.skeleton;
    let hinge = |pose: &Pose, j: usize| pose.values()[sk.joints()[j].dof_start];
    let mut e = FrameErrors::default();
    for k in 0..2 {
        let (t, g) = (
            hinge(tracked, joints.knees[k]),
            hinge(truth, joints.knees[k]),
        );
        e.knee_deg[k] = (t - g).abs().to_degrees();
        // Knee flexion is negative in the DeepMimic convention; plots show it positive.
        e.knee_tracked_deg[k] = -t.to_degrees();
        e.knee_true_deg[k] = -g.to_degrees();
        let (t, g) = (
            hinge(tracked, joints.elbows[k]),
            hinge(truth, joints.elbows[k]),
        );
        e.elbow_deg[k] = (t - g).abs().to_degrees();
    }
    let (mut sum, mut n) = (0.0, 0);
    for joint in sk.joints().iter().skip(1) {
        let s = joint.dof_start;
        let err = match joint.kind {
            JointKind::Ball => rotation_angle_between(
                DVec3::from_slice(&tracked.values()[s..s + 3]),
                DVec3::from_slice(&truth.values()[s..s + 3]),
            ),
            JointKind::Hinge { .. } => (tracked.values()[s] - truth.values()[s]).abs(),
            _ => continue,
        };
        sum += err.to_degrees();
        n += 1;
    }
    e.joint_deg = if n > 0 { sum / n as f64 } else { 0.0 };
    let mut a = [DAffine3::IDENTITY; MAX_JOINTS];
    let mut b = [DAffine3::IDENTITY; MAX_JOINTS];
    forward_kinematics(sk, tracked, &mut a);
    forward_kinematics(&truth_model.skeleton, truth, &mut b);
    let count = sk.joints().len().min(truth_model.skeleton.joints().len());
    let mut dist = 0.0;
    let mut offset = DVec3::ZERO;
    for k in 0..count {
        let v = a[k].translation - b[k].translation;
        let d = v.length();
        e.joint_mm[k] = 1000.0 * d;
        dist += d;
        offset += v;
    }
    e.mpjpe_mm = 1000.0 * dist / count.max(1) as f64;
    e.offset_mm = (1000.0 * offset / count.max(1) as f64).to_array();
    e.root_mm = 1000.0 * (tracked.root_translation() - truth.root_translation()).length();
    e
}

/// The p-th percentile (0–100) of `values` by nearest rank; 0 for none. Sorts `values`.
pub fn percentile(values: &mut [f64], p: f64) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    values.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
    let rank = ((p / 100.0) * values.len() as f64).ceil() as usize;
    values[rank.clamp(1, values.len()) - 1]
}

/// The mean of `values`, or `None` for none.
pub fn mean(values: impl Iterator<Item = f64>) -> Option<f64> {
    let (s, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    (n > 0).then(|| s / n as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::nominal_humanoid;
    use glam::DVec3;

    #[test]
    fn a_body_shifted_as_a_whole_is_an_offset_as_well_as_a_distance() {
        let model = nominal_humanoid().unwrap();
        let joints = MetricJoints::of(&model).unwrap();
        let truth = Pose::zero(&model.skeleton);
        let mut tracked = truth;
        tracked.set_root_translation(truth.root_translation() + DVec3::new(0.0, 0.02, -0.01));
        let e = frame_errors(&model, &model, &joints, &tracked, &truth);
        let shift = 1000.0 * DVec3::new(0.0, 0.02, -0.01).length();
        assert!((e.mpjpe_mm - shift).abs() < 1e-9, "{}", e.mpjpe_mm);
        for (got, want) in e.offset_mm.iter().zip([0.0, 20.0, -10.0]) {
            assert!((got - want).abs() < 1e-9, "{:?}", e.offset_mm);
        }
        // A limb out of place moves the mean offset by its share only.
        let mut bent = truth;
        let elbow = model.skeleton.dof_start_of("right_elbow").unwrap();
        bent.values_mut()[elbow] = 1.0;
        let e = frame_errors(&model, &model, &joints, &bent, &truth);
        assert!(e.mpjpe_mm > 0.0);
        let offset = DVec3::from_array(e.offset_mm).length();
        assert!(offset <= e.mpjpe_mm + 1e-9, "{offset} {}", e.mpjpe_mm);
    }
}
