//! Initialisation from start poses no walk has, on the realistic subject (the MakeHuman mesh)
//! and both default rigs: leaning sideways with the arms raised, crouching, one leg raised,
//! arms crossed. The poses are made by hand and differ from the initialiser's own base
//! stances (other angles, the other leg, turned, off the volume's centre). Each must give the
//! initialisation's pose within 10 frame sets, within 50 mm MPJPE of the truth. (Its
//! provisional poses before that, DEGRADED, are printed, not judged: they are the best so far.)

use firmware_host::PoseStatus;
use glam::DVec3;
use rigtrack::body::{humanoid, BodyModel, Pose};
use rigtrack::capture::sim::SimWorld;
use rigtrack::capture::FrameSource;
use rigtrack::eval::metrics::{frame_errors, MetricJoints};
use rigtrack::motion::Motion;
use rigtrack::segment::FrameIn;
use std::sync::Arc;

/// A pose from (joint, values) settings on the zero pose, turned by `heading` radians and
/// standing with its lowest shape on the floor at (x, z).
fn stance(body: &BodyModel, settings: &[(&str, [f64; 3])], heading: f64, x: f64, z: f64) -> Pose {
    let sk = &body.skeleton;
    let mut p = Pose::zero(sk);
    for (name, v) in settings {
        let j = sk.joint_index(name).unwrap();
        let joint = &sk.joints()[j];
        let n = joint.kind.dof_count().min(3);
        let s = joint.dof_start + if n == 6 { 3 } else { 0 };
        let n = if n == 6 { 3 } else { n };
        p.values_mut()[s..s + n].copy_from_slice(&v[..n]);
    }
    let q = glam::DQuat::from_rotation_y(heading)
        * rigtrack::geometry::rotation::rotvec_to_quat(p.root_rotation());
    p.set_root_rotation(rigtrack::geometry::rotation::quat_to_rotvec(q));
    p.clamp_to_limits(sk);
    let mut shapes = Vec::new();
    body.place_shapes(&p, &mut shapes);
    let lowest = shapes.iter().map(|s| s.lowest_y()).fold(f64::MAX, f64::min);
    p.set_root_translation(DVec3::new(x, -lowest, z));
    p
}

/// The hand-made start poses: (name, settings, heading, x, z).
type Start = (&'static str, Vec<(&'static str, [f64; 3])>, f64, f64, f64);

fn starts() -> Vec<Start> {
    vec![
        (
            "leaning with the arms raised",
            vec![
                ("root", [-0.12, 0.0, 0.0]),
                ("chest", [-0.3, 0.0, 0.1]),
                ("right_shoulder", [-2.2, 0.0, 0.3]),
                ("left_shoulder", [2.4, 0.0, 0.2]),
                ("right_elbow", [0.5, 0.0, 0.0]),
                ("left_elbow", [0.3, 0.0, 0.0]),
            ],
            0.7,
            0.3,
            -0.2,
        ),
        (
            "crouching",
            vec![
                ("chest", [0.0, 0.0, -0.35]),
                ("right_hip", [0.1, 0.0, 1.3]),
                ("left_hip", [-0.1, 0.0, 1.3]),
                ("right_knee", [-1.7, 0.0, 0.0]),
                ("left_knee", [-1.7, 0.0, 0.0]),
                ("right_ankle", [0.0, 0.0, 0.35]),
                ("left_ankle", [0.0, 0.0, 0.35]),
                ("right_shoulder", [0.0, 0.0, 0.9]),
                ("left_shoulder", [0.0, 0.0, 0.9]),
                ("right_elbow", [0.6, 0.0, 0.0]),
                ("left_elbow", [0.6, 0.0, 0.0]),
            ],
            -1.2,
            -0.4,
            0.3,
        ),
        (
            "the left leg raised",
            vec![
                ("left_hip", [0.0, 0.0, 1.2]),
                ("left_knee", [-1.3, 0.0, 0.0]),
                ("right_shoulder", [-0.5, 0.0, 0.2]),
                ("left_shoulder", [0.5, 0.0, -0.2]),
            ],
            2.4,
            0.5,
            0.4,
        ),
        (
            "arms crossed",
            vec![
                ("right_shoulder", [0.5, 0.0, 1.0]),
                ("left_shoulder", [-0.5, 0.0, 1.0]),
                ("right_elbow", [2.1, 0.0, 0.0]),
                ("left_elbow", [2.1, 0.0, 0.0]),
            ],
            -2.6,
            -0.3,
            -0.5,
        ),
    ]
}

/// What an initialisation from a start pose came to.
struct Outcome {
    /// Frame sets after the empty room before the initialisation's pose (`u64::MAX`: none).
    first_fit: u64,
    /// That pose's MPJPE, mm.
    first_mm: f64,
    /// Frame sets before the first pose of any kind (the initialisation's provisional ones
    /// come first), and its MPJPE, mm.
    first_provisional: (u64, f64),
    /// The MPJPE of the last of 30 frame sets, mm.
    last_mm: f64,
}

/// The subject held in `start` for 30 frame sets after the empty room, tracked.
fn track_start(rig: &rig_config::Rig, start: &Start) -> Outcome {
    let body = humanoid(&rig.subject).unwrap();
    let pose = stance(&body, &start.1, start.2, start.3, start.4);
    let motion = Motion::new(1.0 / rig.max_fps(), vec![pose; 40]);
    let world = Arc::new(SimWorld::new(rig, &motion).unwrap());
    let mut sources = world.sources();
    let mut bufs: Vec<Vec<u8>> = sources
        .iter()
        .map(|s| vec![0u8; s.format().frame_bytes()])
        .collect();
    let mut step = rigtrack::pipeline::FrameSetStep::new(rig).unwrap();
    let empty = world.empty_frames();
    let mut outcome = Outcome {
        first_fit: u64::MAX,
        first_mm: f64::INFINITY,
        first_provisional: (u64::MAX, f64::INFINITY),
        last_mm: f64::INFINITY,
    };
    for seq in 0..empty + 30 {
        for (s, b) in sources.iter_mut().zip(bufs.iter_mut()) {
            s.next_frame(b).unwrap();
        }
        let frames: Vec<Option<FrameIn<'_>>> = bufs
            .iter()
            .map(|b| {
                Some(FrameIn {
                    pixels: b.as_slice(),
                    sequence: seq,
                    timestamp_us: 0,
                })
            })
            .collect();
        let out = step.step(&frames).track;
        let fitted = matches!(out.status, PoseStatus::Tracked | PoseStatus::Degraded);
        if seq < empty || !fitted {
            continue;
        }
        let truth = world.ground_truth_pose(0, seq).unwrap();
        let model = step.tracker().model();
        let joints = MetricJoints::of(model).unwrap();
        let mm = frame_errors(model, &world.rendered_body, &joints, &out.pose, &truth).mpjpe_mm;
        if outcome.first_provisional.0 == u64::MAX {
            outcome.first_provisional = (seq - empty, mm);
        }
        if outcome.first_fit == u64::MAX && out.initialised {
            outcome.first_fit = seq - empty;
            outcome.first_mm = mm;
        }
        outcome.last_mm = mm;
    }
    outcome
}

/// The must-show for one start pose on one rig.
fn check(rig: rig_config::Rig, name: &str, stance: &str) {
    let start = starts().into_iter().find(|s| s.0 == stance).unwrap();
    let o = track_start(&rig, &start);
    eprintln!(
        "{name}, {}: the initialisation's pose after {} frame sets, {:.1} mm (a provisional one \
         after {}, {:.1} mm); {:.1} mm at frame set 30",
        start.0, o.first_fit, o.first_mm, o.first_provisional.0, o.first_provisional.1, o.last_mm
    );
    assert!(
        o.first_fit <= 10 && o.first_mm <= 50.0,
        "{name}, {}: the initialisation's pose after {} frame sets, {:.1} mm",
        start.0,
        o.first_fit,
        o.first_mm
    );
}

fn four() -> rig_config::Rig {
    rig_config::default_rig().unwrap()
}

fn eight() -> rig_config::Rig {
    rig_config::parse_rig(
        rig_config::SIM_8CAM_TOML,
        "<embedded sim-8cam.toml>",
        std::path::Path::new("."),
    )
    .unwrap()
}

#[test]
fn leaning_with_the_arms_raised_on_four_cameras() {
    check(four(), "sim-4cam", "leaning with the arms raised");
}

#[test]
fn leaning_with_the_arms_raised_on_eight_cameras() {
    check(eight(), "sim-8cam", "leaning with the arms raised");
}

#[test]
fn crouching_on_four_cameras() {
    check(four(), "sim-4cam", "crouching");
}

#[test]
fn crouching_on_eight_cameras() {
    check(eight(), "sim-8cam", "crouching");
}

// Ignored from session 10 to 18: the first fitted pose was 60-65 mm off (the arms, hanging by
// the body, fitted 15-28 cm from where they are). Since session 19 (a model outline point is
// matched to its own image outline, not the nearest that faces the other way) 36 mm.
#[test]
fn the_left_leg_raised_on_four_cameras() {
    check(four(), "sim-4cam", "the left leg raised");
}

#[test]
fn the_left_leg_raised_on_eight_cameras() {
    check(eight(), "sim-8cam", "the left leg raised");
}

#[test]
fn arms_crossed_on_four_cameras() {
    check(four(), "sim-4cam", "arms crossed");
}

#[test]
fn arms_crossed_on_eight_cameras() {
    check(eight(), "sim-8cam", "arms crossed");
}
