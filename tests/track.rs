//! The tracker's core: one linearised solve, ICP convergence on simulated views, and automatic
//! initialisation, all on noise-free views of a body shaped like the tracker's model.

mod common;

use firmware_host::PoseStatus;
use glam::DVec3;
use rigtrack::body::kinematics::forward_kinematics;
use rigtrack::body::{humanoid, BodyModel, JointKind, Pose, ShapeKind, MAX_JOINTS};
use rigtrack::capture::sim::SimWorld;
use rigtrack::capture::FrameSource;
use rigtrack::geometry::rotation::{quat_to_rotvec, rotvec_to_quat};
use rigtrack::geometry::{PinholeCamera, PluckerLine};
use rigtrack::motion::{generate_gait, GaitParams, Motion};
use rigtrack::segment::FrameIn;
use rigtrack::track::evidence::ViewEvidence;
use rigtrack::track::init::Initialiser;
use rigtrack::track::recovery::{candidate_pose, Candidate};
use rigtrack::track::{Correspondence, Icp, IcpSettings, SkinMatches};
use std::sync::Arc;

fn walk(body: &BodyModel, rig: &rig_config::Rig) -> Motion {
    let p = GaitParams {
        duration: 2.0,
        fps: rig.max_fps(),
        ..GaitParams::walking()
    };
    generate_gait(body, &p)
        .unwrap()
        .placed(&rig.volume, false)
        .0
}

/// Every joint's hinge and ball swing components moved by `angle` radians (alternating signs),
/// the neck's twist left alone (a sphere's twist cannot be seen).
fn offset_joints(body: &BodyModel, pose: &Pose, angle: f64) -> Pose {
    let mut p = *pose;
    let sk = &body.skeleton;
    for (j, joint) in sk.joints().iter().enumerate() {
        let sign = if j % 2 == 0 { 1.0 } else { -1.0 };
        let s = joint.dof_start;
        match joint.kind {
            JointKind::Hinge { .. } => p.values_mut()[s] += sign * angle,
            JointKind::Ball if joint.name != "neck" && joint.name != "chest" => {
                let r = DVec3::from_slice(&p.values()[s..s + 3]);
                let q = rotvec_to_quat(r)
                    * rotvec_to_quat(
                        DVec3::new(sign * angle, 0.0, angle) * std::f64::consts::FRAC_1_SQRT_2,
                    );
                p.values_mut()[s..s + 3].copy_from_slice(&quat_to_rotvec(q).to_array());
            }
            _ => {}
        }
    }
    p.clamp_to_limits(sk);
    p
}

fn offset_root(pose: &Pose, metres: DVec3, degrees: f64) -> Pose {
    let mut p = *pose;
    p.set_root_translation(p.root_translation() + metres);
    let q =
        glam::DQuat::from_axis_angle(DVec3::new(0.3, 1.0, 0.2).normalize(), degrees.to_radians())
            * rotvec_to_quat(p.root_rotation());
    p.set_root_rotation(quat_to_rotvec(q));
    p
}

/// Mean distance between the joints of two poses, metres.
fn joint_distance(body: &BodyModel, a: &Pose, b: &Pose) -> f64 {
    let mut ta = [glam::DAffine3::IDENTITY; MAX_JOINTS];
    let mut tb = ta;
    forward_kinematics(&body.skeleton, a, &mut ta);
    forward_kinematics(&body.skeleton, b, &mut tb);
    let n = body.skeleton.joints().len();
    (0..n)
        .map(|k| (ta[k].translation - tb[k].translation).length())
        .sum::<f64>()
        / n as f64
}

fn hinge_error_deg(body: &BodyModel, a: &Pose, b: &Pose, name: &str) -> f64 {
    let s = body.skeleton.dof_start_of(name).unwrap();
    (a.values()[s] - b.values()[s]).abs().to_degrees()
}

/// Root-sum-square of every joint's angle error, degrees (ball joints: the relative rotation).
fn angle_error(body: &BodyModel, a: &Pose, b: &Pose) -> f64 {
    let mut sum = 0.0;
    for joint in body.skeleton.joints().iter().skip(1) {
        let s = joint.dof_start;
        let e = match joint.kind {
            JointKind::Hinge { .. } => (a.values()[s] - b.values()[s]).abs(),
            JointKind::Ball => {
                let q = rotvec_to_quat(DVec3::from_slice(&a.values()[s..s + 3])).inverse()
                    * rotvec_to_quat(DVec3::from_slice(&b.values()[s..s + 3]));
                quat_to_rotvec(q).length()
            }
            _ => 0.0,
        };
        sum += e.to_degrees().powi(2);
    }
    sum.sqrt()
}

/// Points on every shape's surface, in its joint frame.
fn surface_points(body: &BodyModel) -> Vec<(usize, DVec3)> {
    let mut out = Vec::new();
    let dirs: Vec<DVec3> = (0..14)
        .map(|k| {
            let z = 1.0 - 2.0 * (k as f64 + 0.5) / 14.0;
            let a = k as f64 * 2.399_963;
            let r = (1.0 - z * z).sqrt();
            DVec3::new(r * a.cos(), z, r * a.sin())
        })
        .collect();
    for s in &body.shapes {
        match s.kind {
            ShapeKind::Sphere { centre, radius } => {
                out.extend(dirs.iter().map(|d| (s.joint, centre + *d * radius)))
            }
            ShapeKind::Capsule { a, b, radius } => {
                for (k, d) in dirs.iter().enumerate() {
                    let t = k as f64 / 13.0;
                    out.push((s.joint, a + (b - a) * t + *d * radius));
                }
            }
            ShapeKind::Box {
                centre,
                half_extents,
            } => out.extend(dirs.iter().map(|d| (s.joint, centre + *d * half_extents))),
        }
    }
    out
}

#[test]
fn one_linearised_solve_cuts_a_known_pose_error_by_ninety_percent() {
    let rig = rig_config::default_rig().unwrap();
    let body = humanoid(&rig.subject).unwrap();
    let truth = walk(&body, &rig).frames()[70];
    let start = offset_joints(
        &body,
        &offset_root(&truth, DVec3::new(0.015, -0.01, 0.01), 2.0),
        0.035,
    );
    let cameras: Vec<PinholeCamera> = rig.cameras.iter().map(PinholeCamera::from_rig).collect();
    let mut t_start = [glam::DAffine3::IDENTITY; MAX_JOINTS];
    let mut t_true = t_start;
    forward_kinematics(&body.skeleton, &start, &mut t_start);
    forward_kinematics(&body.skeleton, &truth, &mut t_true);
    let mut pairs = Vec::new();
    for (joint, local) in surface_points(&body) {
        let (x0, x1) = (
            t_start[joint].transform_point3(local),
            t_true[joint].transform_point3(local),
        );
        for cam in &cameras {
            let line = PluckerLine::from_point_direction(cam.centre(), x1 - cam.centre()).unwrap();
            pairs.push(Correspondence {
                world: x0,
                joint,
                line,
                centre: cam.centre(),
                focal_px: cam.intrinsics.fx,
            });
        }
    }
    let settings = IcpSettings {
        damping: 1e-6,
        huber_px: 1e9,
        ..IcpSettings::default()
    };
    let mut icp = Icp::new(&body, cameras.len(), 640, 480, settings);
    let before = joint_distance(&body, &start, &truth);
    let mut pose = start;
    assert!(icp.step_with(&body, &mut pose, &pairs, 0.0));
    let after = joint_distance(&body, &pose, &truth);
    assert!(
        after <= 0.1 * before,
        "one step took the mean joint error from {:.1} mm to {:.1} mm",
        before * 1e3,
        after * 1e3
    );
    let (b, a) = (
        angle_error(&body, &start, &truth),
        angle_error(&body, &pose, &truth),
    );
    eprintln!(
        "one step: joints {:.2} -> {:.2} mm, angles {b:.2} -> {a:.2} deg",
        before * 1e3,
        after * 1e3
    );
    assert!(
        a <= 0.1 * b,
        "one step took the joint-angle error from {b:.2} to {a:.2} deg"
    );
}

/// Frames as the per-frame-set step takes them (sequence and time do not matter here).
fn frames_of<'a>(frames: &[Option<&'a [u8]>]) -> Vec<Option<FrameIn<'a>>> {
    frames
        .iter()
        .map(|f| {
            f.map(|pixels| FrameIn {
                pixels,
                sequence: 0,
                timestamp_us: 0,
            })
        })
        .collect()
}

/// The default rig rendering the tracker's own body shape (these tests check ICP and the
/// initialisation where the model can fit exactly), without noise or an empty room.
fn exact_primitives_rig() -> rig_config::Rig {
    let mut rig = rig_config::default_rig().unwrap();
    rig.sim.subject.model = rig_config::SubjectModel::Primitives;
    rig.sim.noise_sigma = 0.0;
    rig.sim.length_perturbation = 0.0;
    rig.sim.radius_perturbation = 0.0;
    rig.sim.empty_frames = 0;
    rig
}

/// The default rig rendering the tracker's own body shape without noise, and its views of
/// frame `frame` of the walk built from the exact masks.
fn noise_free_views(frame: u64) -> (rig_config::Rig, BodyModel, Vec<ViewEvidence>, Pose) {
    let rig = exact_primitives_rig();
    let body = humanoid(&rig.subject).unwrap();
    let world = Arc::new(SimWorld::new(&rig, &walk(&body, &rig)).unwrap());
    let mut views = Vec::new();
    let mut truth = None;
    for (c, mut source) in world.sources().into_iter().enumerate() {
        let mut buf = vec![0u8; source.format().frame_bytes()];
        for _ in 0..=frame {
            source.next_frame(&mut buf).unwrap();
        }
        truth = source.ground_truth_pose();
        let mut v = ViewEvidence::new(&rig, c);
        v.set_mask(source.ground_truth_mask().unwrap());
        v.prepare(150);
        assert!(v.usable);
        views.push(v);
    }
    (rig, body, views, truth.unwrap())
}

#[test]
fn icp_converges_from_a_10cm_15deg_root_offset_and_20deg_joint_offsets() {
    let (rig, body, views, truth) = noise_free_views(70);
    let start = offset_joints(
        &body,
        &offset_root(&truth, DVec3::new(0.07, -0.03, 0.064), 15.0),
        20f64.to_radians(),
    );
    // The (re-)initialisation settings: light damping, up to 40 iterations.
    let settings = IcpSettings::initialisation();
    let mut icp = Icp::new(&body, rig.cameras.len(), 640, 480, settings);
    let before = joint_distance(&body, &start, &truth);
    let mut pose = start;
    let report = icp.refine(&body, &views, &mut pose, None);
    let after = joint_distance(&body, &pose, &truth);
    let knees = [
        hinge_error_deg(&body, &pose, &truth, "right_knee"),
        hinge_error_deg(&body, &pose, &truth, "left_knee"),
    ];
    let root = (pose.root_translation() - truth.root_translation()).length();
    eprintln!(
        "{} iterations: joints {:.1} -> {:.1} mm, root {:.1} mm, knees {knees:.2?} deg",
        report.iterations,
        before * 1e3,
        after * 1e3,
        root * 1e3
    );
    assert!(
        after < 0.015 && root < 0.02 && knees.iter().all(|&k| k < 3.0),
        "after {} iterations: joints {:.1} mm off (from {:.1} mm), root {:.1} mm, knees {knees:?} deg",
        report.iterations,
        after * 1e3,
        before * 1e3,
        root * 1e3
    );
}

#[test]
fn initialisation_finds_the_subject_without_being_told_the_pose() {
    let (rig, body, views, truth) = noise_free_views(40);
    let mut icp = Icp::new(&body, rig.cameras.len(), 640, 480, IcpSettings::default());
    let mut init = Initialiser::new(&body);
    let (pose, overlap) = init.initialise(&body, &views, &mut icp).expect("a pose");
    let err = joint_distance(&body, &pose, &truth);
    assert!(
        overlap > 0.8 && err < 0.03,
        "overlap {overlap:.2}, joints {:.1} mm off",
        err * 1e3
    );
}

/// Spread over frame sets, the initialisation takes the frame sets its schedule says
/// (`INIT_FRAME_SETS`: provisional poses from the search's set on, then the pose found), and
/// no set runs more ICP iterations than its share plus the refit of the best pose so far.
#[test]
fn the_spread_initialisation_keeps_to_its_schedule_and_its_share_a_set() {
    use rigtrack::track::init::{
        InitStep, INIT_FRAME_SETS, ITERATIONS_PER_SET, REFRESH_ITERATIONS,
    };
    let (rig, body, views, truth) = noise_free_views(40);
    let mut icp = Icp::new(&body, rig.cameras.len(), 640, 480, IcpSettings::default());
    let mut init = Initialiser::new(&body);
    let mut most = 0;
    for set in 0..INIT_FRAME_SETS + 5 {
        let step = init.step(&body, &views, &mut icp);
        most = most.max(init.iterations());
        let last = set + 1 == INIT_FRAME_SETS;
        match step {
            InitStep::Working => panic!("set {set}: no pose"),
            InitStep::Provisional(..) => assert!(!last, "set {set}: provisional"),
            InitStep::Found(pose, _) => {
                assert!(last, "found in set {set}, not {}", INIT_FRAME_SETS - 1);
                let err = joint_distance(&body, &pose, &truth);
                assert!(err < 0.03, "joints {:.1} mm off", err * 1e3);
                break;
            }
            InitStep::Failed => panic!("set {set}: failed"),
        }
        assert!(!last, "nothing found by set {set}");
    }
    assert!(
        most <= ITERATIONS_PER_SET + REFRESH_ITERATIONS,
        "{most} ICP iterations in one frame set"
    );
}

/// The initialisation scores its candidates on two threads where there are two cores; on one
/// it must come to the very same pose (the scores are the same to the bit, so every choice is).
#[test]
fn the_initialisation_finds_the_same_pose_on_one_thread_as_on_two() {
    let (rig, body, views, _) = noise_free_views(40);
    let run = |parallel: bool| {
        let mut icp = Icp::new(&body, rig.cameras.len(), 640, 480, IcpSettings::default());
        icp.set_parallel(false);
        let mut init = Initialiser::new(&body);
        init.set_parallel(parallel);
        init.initialise(&body, &views, &mut icp).expect("a pose")
    };
    let (one, one_overlap) = run(false);
    let (two, two_overlap) = run(true);
    assert_eq!(one_overlap.to_bits(), two_overlap.to_bits());
    assert_eq!(one.values(), two.values());
}

#[test]
fn a_lost_track_is_detected_and_the_subject_found_again() {
    let mut rig = rig_config::default_rig().unwrap();
    rig.sim.subject.model = rig_config::SubjectModel::Primitives;
    let body = humanoid(&rig.subject).unwrap();
    let world = Arc::new(SimWorld::new(&rig, &walk(&body, &rig)).unwrap());
    let mut sources = world.sources();
    let mut step = rigtrack::pipeline::FrameSetStep::new(&rig).unwrap();
    let mut bufs: Vec<Vec<u8>> = sources
        .iter()
        .map(|s| vec![0u8; s.format().frame_bytes()])
        .collect();
    let empty = world.empty_frames();
    let wrong_at = empty + 20;
    let mut reinitialised_after = None;
    let mut last_error = f64::INFINITY;
    for seq in 0..empty + 60 {
        for (s, b) in sources.iter_mut().zip(bufs.iter_mut()) {
            s.next_frame(b).unwrap();
        }
        if seq == wrong_at {
            // A wrong track: the whole body a metre to the side.
            let mut p = world.ground_truth_pose(0, seq).unwrap();
            p.set_root_translation(p.root_translation() + DVec3::new(1.0, 0.0, 0.0));
            step.tracker_mut().reset_to(p);
        }
        let frames: Vec<Option<&[u8]>> = bufs.iter().map(|b| Some(b.as_slice())).collect();
        let out = step.step(&frames_of(&frames)).track;
        if seq > wrong_at && out.initialised && reinitialised_after.is_none() {
            reinitialised_after = Some(seq - wrong_at);
        }
        if let Some(truth) = world.ground_truth_pose(0, seq) {
            last_error = (out.pose.root_translation() - truth.root_translation()).length();
        }
    }
    let after = reinitialised_after.expect("the wrong track was never noticed");
    assert!(
        after
            <= u64::from(
                rigtrack::track::tracker::LOST_AFTER + rigtrack::track::init::INIT_FRAME_SETS
            ),
        "re-initialised {after} frame sets after the track went wrong"
    );
    assert!(
        last_error < 0.05,
        "root {:.0} mm off at the end",
        last_error * 1e3
    );
}

#[test]
fn garbage_short_and_missing_frames_never_panic_or_give_nan() {
    let rig = rig_config::default_rig().unwrap();
    let mut step = rigtrack::pipeline::FrameSetStep::new(&rig).unwrap();
    let full = 640 * 480 * 2;
    let mut seed = 7u64;
    let mut bytes = |n: usize| -> Vec<u8> {
        (0..n)
            .map(|_| {
                seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
                (seed >> 56) as u8
            })
            .collect()
    };
    // Learn a flat grey room, then feed noise, truncated buffers, empty buffers and gaps.
    let grey = vec![128u8; full];
    for _ in 0..rig.segmentation.learn_frames {
        let frames: Vec<Option<&[u8]>> = (0..4).map(|_| Some(grey.as_slice())).collect();
        step.step(&frames_of(&frames));
    }
    let noise: Vec<Vec<u8>> = (0..4).map(|_| bytes(full)).collect();
    let short = bytes(1000);
    let cases: Vec<Vec<Option<&[u8]>>> = vec![
        noise.iter().map(|n| Some(n.as_slice())).collect(),
        vec![Some(short.as_slice()); 4],
        vec![Some(&[][..]); 4],
        vec![None; 4],
        vec![
            Some(noise[0].as_slice()),
            None,
            Some(short.as_slice()),
            Some(grey.as_slice()),
        ],
        vec![Some(grey.as_slice())],
        Vec::new(),
    ];
    for frames in &cases {
        let out = step.step(&frames_of(frames)).track;
        assert!(out.pose.is_finite() && out.rms_px.is_finite() && out.overlap.is_finite());
    }
}

/// The default rig's simulated walk: the world, its cameras, a frame buffer per camera, and
/// the per-frame-set step for the rig.
fn walking_default_rig() -> (
    Arc<SimWorld>,
    Vec<rigtrack::capture::sim::SimCamera>,
    Vec<Vec<u8>>,
    rigtrack::pipeline::FrameSetStep,
) {
    let rig = rig_config::default_rig().unwrap();
    let body = humanoid(&rig.subject).unwrap();
    let world = Arc::new(SimWorld::new(&rig, &walk(&body, &rig)).unwrap());
    let sources = world.sources();
    let bufs = sources
        .iter()
        .map(|s| vec![0u8; s.format().frame_bytes()])
        .collect();
    let step = rigtrack::pipeline::FrameSetStep::new(&rig).unwrap();
    (world, sources, bufs, step)
}

#[test]
fn a_spent_time_budget_cuts_icp_to_one_iteration_and_flags_the_pose_degraded() {
    let (world, mut sources, mut bufs, mut step) = walking_default_rig();
    let empty = world.empty_frames();
    let (mut cut, mut fitted) = (0, 0);
    for seq in 0..empty + u64::from(rigtrack::track::init::INIT_FRAME_SETS) + 12 {
        for (s, b) in sources.iter_mut().zip(bufs.iter_mut()) {
            s.next_frame(b).unwrap();
        }
        // Tracking from frame set empty + INIT_FRAME_SETS on: first with no budget, then with
        // one already spent when ICP starts (segmentation alone takes longer than a
        // microsecond).
        let tracking = empty + u64::from(rigtrack::track::init::INIT_FRAME_SETS);
        let spent = seq >= tracking + 7;
        step.tracker_mut()
            .set_budget(spent.then_some(std::time::Duration::from_micros(1)));
        let frames: Vec<Option<&[u8]>> = bufs.iter().map(|b| Some(b.as_slice())).collect();
        let out = step.step(&frames_of(&frames)).track;
        if seq < tracking || out.initialised {
            continue;
        }
        if spent {
            // One iteration, then cut (unless that one converged).
            assert_eq!(out.iterations, 1, "frame set {seq}: {out:?}");
            if out.budget_cut {
                assert_eq!(out.status, PoseStatus::Degraded, "frame set {seq}");
                cut += 1;
            }
        } else {
            // Unbudgeted ICP runs to convergence: usually several iterations, now and then
            // one when the prediction was already right.
            assert!(!out.budget_cut, "frame set {seq}");
            if out.iterations > 1 {
                fitted += 1;
            }
        }
        assert!(out.pose.is_finite());
    }
    assert!(cut >= 3 && fitted >= 3, "cut {cut}, fitted {fitted}");
}

#[test]
fn the_time_budget_is_measured_on_the_tracker_clock() {
    // A 1 µs budget on a clock that stands still is never spent: ICP runs to convergence, as
    // it does on the host's clock only without a budget.
    let (world, mut sources, mut bufs, mut step) = walking_default_rig();
    step.tracker_mut()
        .set_clock(Arc::new(rigtrack::clock::SimulatedClock::new(0)));
    step.tracker_mut()
        .set_budget(Some(std::time::Duration::from_micros(1)));
    let empty = world.empty_frames();
    let mut several = 0;
    for seq in 0..empty + u64::from(rigtrack::track::init::INIT_FRAME_SETS) + 12 {
        for (s, b) in sources.iter_mut().zip(bufs.iter_mut()) {
            s.next_frame(b).unwrap();
        }
        let frames: Vec<Option<&[u8]>> = bufs.iter().map(|b| Some(b.as_slice())).collect();
        let out = step.step(&frames_of(&frames)).track;
        assert!(!out.budget_cut, "frame set {seq}: {out:?}");
        several += usize::from(out.iterations > 1);
    }
    assert!(
        several >= 3,
        "ICP iterated more than once in {several} frame sets"
    );
}

/// The default rig's noise-free views of the tracker's own body held in `pose` (its root
/// placed in the middle of the volume).
fn views_of_pose(pose_of: impl Fn(&BodyModel) -> Pose) -> (BodyModel, Vec<ViewEvidence>, Pose) {
    let rig = exact_primitives_rig();
    let body = humanoid(&rig.subject).unwrap();
    let mut pose = pose_of(&body);
    let c = rig.volume.centre();
    pose.set_root_translation(DVec3::new(c[0], 0.93, c[2]));
    let motion = Motion::new(1.0 / rig.max_fps(), vec![pose; 4]);
    let world = Arc::new(SimWorld::new(&rig, &motion).unwrap());
    let mut views = Vec::new();
    for (c, mut source) in world.sources().into_iter().enumerate() {
        let mut buf = vec![0u8; source.format().frame_bytes()];
        source.next_frame(&mut buf).unwrap();
        let mut v = ViewEvidence::new(&rig, c);
        v.set_mask(source.ground_truth_mask().unwrap());
        v.prepare(150);
        views.push(v);
    }
    (body, views, pose)
}

/// The first pose value of joint `name`.
fn dof(body: &BodyModel, name: &str) -> usize {
    let sk = &body.skeleton;
    sk.dof_start_of(name).unwrap()
}

#[test]
fn while_tracking_an_arm_is_kept_out_of_the_torso() {
    use rigtrack::track::collision::SelfCollision;
    // The person holds the right forearm across the front of the belly, seen by two cameras
    // facing each other across the person (cam0 and cam2): their outlines are nearly mirror
    // images, and neither can tell the forearm from one inside the body. (With all four, the
    // side views' outlines push it out as well: 0 mm without the term since the outline rays
    // pass where the outline lies, session 20.)
    let (body, mut views, truth) = views_of_pose(|body| {
        let mut p = Pose::zero(&body.skeleton);
        let s = dof(body, "right_shoulder");
        p.values_mut()[s..s + 3].copy_from_slice(&[0.1, 0.0, 0.35]);
        p.values_mut()[dof(body, "right_elbow")] = 1.6;
        p
    });
    // The track has the forearm through the torso.
    let mut start = truth;
    let s = dof(&body, "right_shoulder");
    start.values_mut()[s..s + 3].copy_from_slice(&[0.6, 0.0, 0.1]);
    let collision = SelfCollision::new(&body);
    let depth = |p: &Pose| {
        let mut shapes = Vec::new();
        body.place_shapes(p, &mut shapes);
        collision.worst_penetration(&shapes)
    };
    assert_eq!(depth(&truth), 0.0, "the true pose keeps its distances");
    for (c, v) in views.iter_mut().enumerate() {
        v.usable = c == 0 || c == 2;
    }
    let track = |self_collision: bool| {
        let settings = IcpSettings {
            self_collision,
            ..IcpSettings::tracking(8)
        };
        ten_frame_sets(&body, &views, start, settings)
    };
    let (with, without) = (track(true), track(false));
    eprintln!(
        "forearm {:.0} mm inside the torso at the start (beyond its allowance); after 10 frame \
         sets {:.0} mm with the term, {:.0} mm without",
        depth(&start) * 1e3,
        depth(&with) * 1e3,
        depth(&without) * 1e3
    );
    assert!(
        depth(&start) > 0.03,
        "the start is inside: {}",
        depth(&start)
    );
    assert!(
        depth(&without) > 0.02,
        "nothing else pushes it out: {}",
        depth(&without)
    );
    assert!(depth(&with) < 0.005, "the term does: {}", depth(&with));
}

/// `start` tracked with `settings` through 10 frame sets of the same `views`.
fn ten_frame_sets(
    body: &BodyModel,
    views: &[ViewEvidence],
    start: Pose,
    settings: IcpSettings,
) -> Pose {
    let mut icp = Icp::new(body, views.len(), 640, 480, settings);
    let mut pose = start;
    for _ in 0..10 {
        icp.refine(body, views, &mut pose, None);
    }
    pose
}

/// The default rig's noise-free views of the tracker's own body in `truth`, as the segmentation
/// stage hands them over (the exact masks), with what `add` puts into each camera's result
/// from its rendered frame and mask.
fn segmented_views(
    truth: &Pose,
    mut add: impl FnMut(usize, &[u8], &[u8], &mut rigtrack::segment::SegmentedView),
) -> (rig_config::Rig, Vec<ViewEvidence>) {
    use rigtrack::segment::stage::{mask_stats, SegmentedView, ViewState};
    let rig = exact_primitives_rig();
    let motion = Motion::new(1.0 / rig.max_fps(), vec![*truth; 4]);
    let world = Arc::new(SimWorld::new(&rig, &motion).unwrap());
    let mut views = Vec::new();
    for (c, mut source) in world.sources().into_iter().enumerate() {
        let mut buf = vec![0u8; source.format().frame_bytes()];
        source.next_frame(&mut buf).unwrap();
        let mask = source.ground_truth_mask().unwrap();
        let (w, h) = (
            rig.cameras[c].width as usize,
            rig.cameras[c].height as usize,
        );
        let mut segmented = SegmentedView::new(c, w, h);
        segmented.state = ViewState::Segmented;
        segmented.stats = mask_stats(mask, w, (0, h));
        segmented.mask.pack(mask, w, segmented.stats.bbox);
        add(c, &buf, mask, &mut segmented);
        let mut v = ViewEvidence::new(&rig, c);
        v.accept(&segmented, 150);
        views.push(v);
    }
    (rig, views)
}

/// [`segmented_views`] with an edge inside the silhouette wherever a part's outline is seen
/// in front of another (the image of a forearm across the chest in a shirt of another colour).
fn segmented_views_with_interior_edges(
    body: &BodyModel,
    truth: &Pose,
) -> (rig_config::Rig, Vec<ViewEvidence>) {
    use rigtrack::segment::edges::EdgePixel;
    use rigtrack::track::contour::{model_contour, MAX_CONTOUR_POINTS};
    let rig = exact_primitives_rig();
    let mut shapes = Vec::new();
    body.place_shapes(truth, &mut shapes);
    let mut contour = Vec::with_capacity(MAX_CONTOUR_POINTS);
    segmented_views(truth, |c, _, _, segmented| {
        model_contour(
            &PinholeCamera::from_rig(&rig.cameras[c]),
            &shapes,
            &mut contour,
        );
        for cp in contour.iter().filter(|cp| cp.interior) {
            let q = |v: f64| (v * 127.0).round() as i8;
            segmented.edges.push(EdgePixel {
                x: cp.pixel.x as u16,
                y: cp.pixel.y as u16,
                normal: [q(cp.normal.x), q(cp.normal.y)],
            });
        }
    })
}

#[test]
fn an_arm_in_front_of_the_body_is_fitted_to_the_edges_inside_the_silhouette() {
    let rig = exact_primitives_rig();
    let body = humanoid(&rig.subject).unwrap();
    let sk = &body.skeleton;
    let dof = |name: &str| sk.dof_start_of(name).unwrap();
    // The right forearm held across the chest, in front of it.
    let mut truth = Pose::zero(sk);
    let c = rig.volume.centre();
    truth.set_root_translation(DVec3::new(c[0], 0.93, c[2]));
    let s = dof("right_shoulder");
    truth.values_mut()[s..s + 3].copy_from_slice(&[0.1, 0.0, 0.35]);
    truth.values_mut()[dof("right_elbow")] = 1.6;
    let (rig, all) = segmented_views_with_interior_edges(&body, &truth);
    // The view facing the person (who faces +x): there the forearm is inside the outline, and
    // only the edges can place it. (From the side it sticks out of the outline.)
    let facing = |c: &rig_config::Camera| {
        let o = PinholeCamera::from_rig(c).centre() - truth.root_translation();
        o.x / o.length()
    };
    let front = (0..all.len())
        .max_by(|&a, &b| facing(&rig.cameras[a]).total_cmp(&facing(&rig.cameras[b])))
        .unwrap();
    let views = &all[front..=front];
    // The track holds it lower, still in front of the body: within the silhouette either way.
    let mut start = truth;
    start.values_mut()[s..s + 3].copy_from_slice(&[0.1, 0.0, 0.75]);
    // One view places the wrist in its image, not along its ray: the error is measured there,
    // pixels. (In 3D the fit may slide along the ray: 35 mm from the truth with the rays
    // through the boundary pixels' centres, 116 mm with them where the outline lies, both
    // within half a pixel of it in the image.)
    let camera = PinholeCamera::from_rig(&rig.cameras[front]);
    let wrist = sk.joint_index("right_wrist").unwrap();
    let wrist_px = |p: &Pose| {
        let mut joints = [Default::default(); MAX_JOINTS];
        forward_kinematics(sk, p, &mut joints);
        camera.project(joints[wrist].translation).unwrap()
    };
    let wrist_error = |p: &Pose| (wrist_px(p) - wrist_px(&truth)).length();
    let track = |interior_weight: f64| {
        let settings = IcpSettings {
            interior_weight,
            ..IcpSettings::tracking(8)
        };
        ten_frame_sets(&body, views, start, settings)
    };
    let (with, without) = (track(1.0), track(0.0));
    eprintln!(
        "wrist {:.1} px off in the view at the start; after 10 frame sets {:.1} px with the \
         edges, {:.1} px without",
        wrist_error(&start),
        wrist_error(&with),
        wrist_error(&without)
    );
    // Measured: 10.5 px at the start, 10.0 without the edges, 0.3 with them.
    assert!(wrist_error(&start) > 8.0, "{}", wrist_error(&start));
    assert!(
        wrist_error(&without) > 0.8 * wrist_error(&start),
        "the outline alone cannot tell: {}",
        wrist_error(&without)
    );
    assert!(
        wrist_error(&with) < 0.1 * wrist_error(&start),
        "the edges do: {}",
        wrist_error(&with)
    );
}

/// World position of joint `name` of `pose`, metres.
fn joint_position(body: &BodyModel, pose: &Pose, name: &str) -> DVec3 {
    let mut t = [glam::DAffine3::IDENTITY; MAX_JOINTS];
    forward_kinematics(&body.skeleton, pose, &mut t);
    t[body.skeleton.joint_index(name).unwrap()].translation
}

#[test]
fn a_forearm_turned_the_wrong_way_round_the_upper_arm_is_turned_back() {
    use rigtrack::track::twist::TwistCheck;
    // A runner's arm: the upper arm hanging, the forearm held forwards.
    let (body, views, truth) = views_of_pose(|body| {
        let mut p = Pose::zero(&body.skeleton);
        p.values_mut()[dof(body, "right_elbow")] = 1.6;
        p.values_mut()[dof(body, "left_elbow")] = 1.6;
        p
    });
    // The track has the right forearm turned a quarter round the upper arm: across the belly,
    // inside the torso's silhouette from the front.
    let mut start = truth;
    let s = dof(&body, "right_shoulder");
    start.values_mut()[s..s + 3].copy_from_slice(&[0.0, 1.5, 0.0]);
    let wrist_error = |p: &Pose| {
        (joint_position(&body, p, "right_wrist") - joint_position(&body, &truth, "right_wrist"))
            .length()
    };
    let pixels = views.iter().map(|v| v.width() * v.height()).max().unwrap();
    let (w, h) = (views[0].width(), views[0].height());
    let mut icp = Icp::new(&body, views.len(), w, h, IcpSettings::tracking(8));
    // Fewer usable views than the check asks for: no check.
    let mut strict = TwistCheck::new(&body, pixels, views.len() + 1);
    assert!(strict.check(&body, &views, &mut icp, &start).is_none());
    let mut check = TwistCheck::new(&body, pixels, views.len());
    let fixed = check
        .check(&body, &views, &mut icp, &start)
        .expect("the twisted forearm is noticed");
    eprintln!(
        "right wrist {:.0} mm off at the start, {:.0} mm after the check",
        wrist_error(&start) * 1e3,
        wrist_error(&fixed) * 1e3
    );
    assert!(wrist_error(&start) > 0.15, "{}", wrist_error(&start));
    assert!(wrist_error(&fixed) < 0.03, "{}", wrist_error(&fixed));
    assert_eq!(check.adopted(), 1);
    // The true pose stands, for either arm.
    for _ in 0..2 {
        assert!(check.check(&body, &views, &mut icp, &truth).is_none());
    }
    assert_eq!(check.adopted(), 1);
}

/// [`segmented_views`] with the outline of the skin the rendered frames show inside the masks
/// (forearms, hands and face in skin colour, a shirt and trousers of others).
fn segmented_views_with_skin(truth: &Pose) -> Vec<ViewEvidence> {
    use rigtrack::segment::skin::{SkinDetector, SkinLocus};
    let rig = exact_primitives_rig();
    segmented_views(truth, |c, frame, mask, segmented| {
        let camera = &rig.cameras[c];
        let (w, h) = (camera.width as usize, camera.height as usize);
        let mut skin = SkinDetector::new(w, h, camera.pixel_format, Some(SkinLocus::default()));
        skin.detect(frame, mask, segmented.stats.bbox, &mut segmented.skin);
    })
    .1
}

#[test]
fn a_hand_hanging_beside_the_body_pulls_a_folded_forearm_down_by_its_skin() {
    // The arms hang beside the body; the track holds the right forearm bent 1 rad forwards,
    // partly in front of the body from the front and the back.
    let rig = exact_primitives_rig();
    let body = humanoid(&rig.subject).unwrap();
    let sk = &body.skeleton;
    let c = rig.volume.centre();
    let mut truth = Pose::zero(sk);
    truth.set_root_translation(DVec3::new(c[0], body.standing_root_height(), c[2]));
    let s = dof(&body, "right_shoulder");
    truth.values_mut()[s..s + 3].copy_from_slice(&[0.0, 0.0, 0.15]);
    truth.values_mut()[dof(&body, "right_elbow")] = 0.2;
    let views = segmented_views_with_skin(&truth);
    assert!(
        views
            .iter()
            .all(|v| v.usable && !v.skin_samples().is_empty()),
        "every view shows skin"
    );
    let mut start = truth;
    start.values_mut()[dof(&body, "right_elbow")] = 1.0;
    let wrist = |p: &Pose| joint_position(&body, p, "right_wrist");
    let error = |p: &Pose| (wrist(p) - wrist(&truth)).length();
    // 40 frame sets of the same views: the damping keeps each set's step short.
    let track = |skin: SkinMatches| {
        let settings = IcpSettings {
            skin,
            ..IcpSettings::tracking(8)
        };
        let mut icp = Icp::new(&body, views.len(), 640, 480, settings);
        let mut pose = start;
        for _ in 0..40 {
            icp.refine(&body, &views, &mut pose, None);
        }
        pose
    };
    let (with, without) = (track(SkinMatches::Both), track(SkinMatches::Off));
    eprintln!(
        "right wrist {:.0} mm off at the start; after 40 frame sets {:.0} mm with the skin, \
         {:.0} mm without",
        error(&start) * 1e3,
        error(&with) * 1e3,
        error(&without) * 1e3
    );
    // Measured: 171 mm at the start, 29 mm from the silhouettes alone (59 mm before session
    // 19 matched a model outline point to its own image outline), 5 mm with the skin's.
    assert!(error(&start) > 0.15, "{}", error(&start));
    assert!(
        error(&without) > 2.0 * error(&with),
        "the silhouettes alone leave it more bent: {} against {}",
        error(&without),
        error(&with)
    );
    assert!(
        error(&with) < 0.015,
        "the skin brings it down: {}",
        error(&with)
    );
}

/// While tracking every ICP step is kept: undoing a step whose cost per correspondence rose a
/// little (the correspondences change every iteration) and damping ten times harder stalled a
/// knee a few pixels off for the rest of the frame set. From a walking pose with both knees
/// 0.12 rad off, one frame set's fit closes most of the knees' error, keeping every step at
/// least as well as with the guard (noise-free views: 13.8° summed → 5.4°, the guard 5.9°,
/// since session 20's outline rays where the outline lies; before them 4.1° both, and before
/// session 19's outline matching 4.2° against 4.9°). Over more iterations the rays where the
/// outline lies bring the joints closer (16: 4.0 mm against 4.4, 64: 4.2 against 5.4) but
/// this frame's left knee settles 2° off (the other one 1° off without them).
#[test]
fn tracking_keeps_every_step_and_closes_most_of_a_knee_error_in_one_frame_set() {
    let (rig, body, views, truth) = noise_free_views(60);
    let mut start = truth;
    for knee in ["right_knee", "left_knee"] {
        start.values_mut()[dof(&body, knee)] += 0.12;
    }
    let fit = |keep_every_step: bool| {
        let settings = IcpSettings {
            keep_every_step,
            ..IcpSettings::tracking(8)
        };
        let mut icp = Icp::new(&body, rig.cameras.len(), 640, 480, settings);
        let mut pose = start;
        icp.refine(&body, &views, &mut pose, None);
        let knees = hinge_error_deg(&body, &pose, &truth, "right_knee")
            + hinge_error_deg(&body, &pose, &truth, "left_knee");
        (knees, pose)
    };
    let ((kept, kept_pose), (guarded, _)) = (fit(true), fit(false));
    let before = 2.0 * 0.12f64.to_degrees();
    eprintln!("knee errors summed after one frame set: {kept:.2} deg keeping every step, {guarded:.2} with the guard (from {before:.2})");
    assert!(
        kept <= guarded + 1e-9,
        "{kept:.2} deg keeping every step, {guarded:.2} with the guard"
    );
    assert!(kept < 0.45 * before, "{kept:.2} deg left of {before:.2}");
    assert!(kept_pose.is_finite());
}

/// Tracks the vivid loopback's 2-camera walk (10 empty frame sets, then 24 of a walk) with
/// frame set 10, the subject's first, shown `held` times more (the loopback holds it for 4 s),
/// asserting that no TRACKED pose faces more than 90° from the subject; returns how many were
/// TRACKED.
fn tracked_facing_the_walk_on_two_cameras(held: usize) -> usize {
    let repo = env!("CARGO_MANIFEST_DIR");
    let rig = rig_config::load_rig(std::path::Path::new(&format!(
        "{repo}/tests/v4l2-vm/rigs/sim-loop-2cam.toml"
    )))
    .unwrap();
    // The walk `rigtrack record` gives this rig by default (a circle at 1.2 m/s).
    let choice = rigtrack::motion::select::MotionChoice {
        file: None,
        loops: 1,
        keep_coordinates: false,
        duration: 20.0,
    };
    let (motion, _) = rigtrack::motion::select::rig_motion(&rig, &choice).unwrap();
    let world = Arc::new(SimWorld::new(&rig, &motion).unwrap());
    let mut sources = world.sources();
    let mut bufs: Vec<Vec<u8>> = sources
        .iter()
        .map(|s| vec![0u8; s.format().frame_bytes()])
        .collect();
    let mut step = rigtrack::pipeline::FrameSetStep::new(&rig).unwrap();
    let forward = |p: &Pose| {
        let f = rotvec_to_quat(p.root_rotation()) * DVec3::X;
        DVec3::new(f.x, 0.0, f.z).normalize()
    };
    let mut tracked = 0;
    for seq in 0..34 {
        for (s, b) in sources.iter_mut().zip(bufs.iter_mut()) {
            s.next_frame(b).unwrap();
        }
        let shown = if seq == 10 { 1 + held } else { 1 };
        for _ in 0..shown {
            let frames: Vec<Option<&[u8]>> = bufs.iter().map(|b| Some(b.as_slice())).collect();
            let out = step.step(&frames_of(&frames)).track;
            let Some(truth) = world.ground_truth_pose(0, seq) else {
                continue;
            };
            if out.status != PoseStatus::Tracked {
                continue;
            }
            tracked += 1;
            let angle = forward(&out.pose)
                .dot(forward(&truth))
                .clamp(-1.0, 1.0)
                .acos();
            assert!(
                angle.to_degrees() < 90.0,
                "frame set {seq} (held {held}): the track faces {:.0}° from the subject",
                angle.to_degrees()
            );
        }
    }
    tracked
}

/// On two cameras silhouettes cannot tell front from back, and the initialisation may come out
/// facing backwards; the heading is checked against the way the subject walks from the
/// initialisation's provisional poses on, so a short recording has no tracked pose facing the
/// wrong way.
#[test]
fn on_two_cameras_no_tracked_pose_faces_against_the_walk() {
    let tracked = tracked_facing_the_walk_on_two_cameras(0);
    assert!(tracked >= 10, "only {tracked} tracked poses");
}

/// A subject who stands still on two cameras gives the heading check no travel to go by: the
/// initialisation's facing is a guess (the loopback's held frame was fitted facing backwards),
/// and its poses are DEGRADED until the walk settles it, never TRACKED facing backwards.
#[test]
fn on_two_cameras_a_subject_standing_still_is_not_tracked_facing_backwards() {
    let tracked = tracked_facing_the_walk_on_two_cameras(40);
    assert!(tracked >= 10, "only {tracked} tracked poses");
}

/// Turned round, a pose facing backwards also has its legs' front/back order to settle: the
/// turn alone keeps each leg's angles, and with the silhouettes' few views the stride may have
/// been fitted on the wrong legs. The heading check's turn refits the pose turned and turned
/// with the legs swapped, and keeps the one the views agree with.
#[test]
fn a_pose_turned_round_has_its_legs_swapped_when_the_views_say_so() {
    let (rig, body, views, truth) = noise_free_views(50);
    let sk = &body.skeleton;
    let knees = |p: &Pose| {
        hinge_error_deg(&body, p, &truth, "right_knee")
            + hinge_error_deg(&body, p, &truth, "left_knee")
    };
    let mut icp = Icp::new(&body, rig.cameras.len(), 640, 480, IcpSettings::default());
    let mut init = Initialiser::new(&body);
    // Mid-stride, the knees differ by over 20°: the legs swapped is a wrong pose.
    let swapped = candidate_pose(sk, &truth, Candidate::SwapLegs);
    assert!(knees(&swapped) > 20.0, "{:.1}", knees(&swapped));
    for (name, facing_backwards) in [
        ("turned", candidate_pose(sk, &truth, Candidate::TurnAround)),
        (
            "turned, legs swapped",
            candidate_pose(sk, &truth, Candidate::TurnAroundSwapLegs),
        ),
    ] {
        let pose = init.turned_around(&body, &views, &mut icp, &facing_backwards);
        let err = joint_distance(&body, &pose, &truth);
        eprintln!(
            "{name}: turned round {:.1} mm, knees {:.1} deg off",
            err * 1e3,
            knees(&pose)
        );
        assert!(
            err < 0.02 && knees(&pose) < 6.0,
            "{name}: turned round {:.1} mm, knees {:.1} deg off",
            err * 1e3,
            knees(&pose)
        );
    }
}
