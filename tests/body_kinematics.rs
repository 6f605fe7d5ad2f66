//! The body model: rest positions from the shared skeleton table, knee flexion, product of
//! exponentials against the transform chain, rest twists against numerical derivatives, and
//! scaling to the subject.

use glam::{DAffine3, DVec3};
use proptest::prelude::*;
use rig_config::BodyTemplate;
use rig_config::{SegmentOverride, Subject};
use rigtrack::body::kinematics::{forward_kinematics, forward_kinematics_poe, rest_twists};
use rigtrack::body::{humanoid, nominal_humanoid, BodyPart, JointKind, Pose, MAX_JOINTS};
use rigtrack::geometry::Twist;
use std::collections::BTreeMap;

fn fk(model: &rigtrack::body::BodyModel, pose: &Pose) -> [DAffine3; MAX_JOINTS] {
    let mut out = [DAffine3::IDENTITY; MAX_JOINTS];
    forward_kinematics(&model.skeleton, pose, &mut out);
    out
}

fn position(model: &rigtrack::body::BodyModel, t: &[DAffine3], name: &str) -> DVec3 {
    t[model.skeleton.joint_index(name).expect(name)].translation
}

#[test]
fn the_default_skeleton_has_15_joints_and_34_dof() {
    let m = nominal_humanoid().unwrap();
    assert_eq!(m.skeleton.joints().len(), 15);
    assert_eq!(m.skeleton.dof_count(), 34);
    assert_eq!(
        &m.skeleton.dof_names()[..6],
        ["root_tx", "root_ty", "root_tz", "root_rx", "root_ry", "root_rz"]
    );
    assert!(m.skeleton.dof_names().contains(&"right_knee".to_string()));
    assert!(m
        .skeleton
        .dof_names()
        .contains(&"left_shoulder_y".to_string()));
}

#[test]
fn zero_pose_puts_joints_at_the_summed_offsets() {
    let m = nominal_humanoid().unwrap();
    let mut pose = Pose::zero(&m.skeleton);
    pose.set_root_translation(DVec3::new(1.0, 0.9, -2.0));
    let t = fk(&m, &pose);
    let root = DVec3::new(1.0, 0.9, -2.0);
    // Offsets from the motion README, in cm.
    let cm = |x: f64, y: f64, z: f64| DVec3::new(x, y, z) / 100.0;
    let expect = [
        ("neck", root + cm(0.0, 23.6151 + 22.3894, 0.0)),
        (
            "right_wrist",
            root + cm(0.0, 23.6151, 0.0)
                + cm(-2.405, 24.35, 18.311)
                + cm(0.0, -27.4788 - 25.8947, 0.0),
        ),
        (
            "left_ankle",
            root + cm(0.0, 0.0, -8.4887) + cm(0.0, -42.1546 - 40.987, 0.0),
        ),
    ];
    for (name, p) in expect {
        assert!(
            position(&m, &t, name).abs_diff_eq(p, 1e-12),
            "{name}: {:?} vs {p:?}",
            position(&m, &t, name)
        );
    }
}

#[test]
fn ninety_degree_knee_flexion_swings_the_ankle_backwards() {
    let m = nominal_humanoid().unwrap();
    let mut pose = Pose::zero(&m.skeleton);
    let knee = m.skeleton.joint_index("right_knee").unwrap();
    // Knee flexion is negative about the local z (left-right) axis; the character faces +x.
    pose.set_hinge(&m.skeleton, knee, -std::f64::consts::FRAC_PI_2);
    let t = fk(&m, &pose);
    let knee_pos = position(&m, &t, "right_knee");
    let ankle = position(&m, &t, "right_ankle");
    assert!(knee_pos.abs_diff_eq(DVec3::new(0.0, -0.421546, 0.084887), 1e-12));
    assert!(
        ankle.abs_diff_eq(knee_pos + DVec3::new(-0.40987, 0.0, 0.0), 1e-12),
        "ankle at {ankle:?}"
    );
    // The other leg is untouched.
    assert!(
        position(&m, &t, "left_ankle").abs_diff_eq(DVec3::new(0.0, -0.831416, -0.084887), 1e-12)
    );
}

#[test]
fn rest_twists_are_the_derivatives_of_forward_kinematics() {
    let m = nominal_humanoid().unwrap();
    let n = m.skeleton.dof_count();
    let mut twists = [Twist::ZERO; 48];
    rest_twists(&m.skeleton, &mut twists);
    let rest = fk(&m, &Pose::zero(&m.skeleton));
    let h = 1e-6;
    for (k, twist) in twists.iter().enumerate().take(n) {
        let mut pose = Pose::zero(&m.skeleton);
        pose.values_mut()[k] = h;
        let moved = fk(&m, &pose);
        for (j, joint) in m.skeleton.joints().iter().enumerate() {
            // A point 5 cm off the joint, so rotations about the joint itself show.
            let x_local = DVec3::new(0.05, -0.03, 0.02);
            let x0 = rest[j].transform_point3(x_local);
            let velocity = (moved[j].transform_point3(x_local) - x0) / h;
            let mut chain = [0usize; MAX_JOINTS];
            let len = m.skeleton.chain(j, &mut chain);
            let owner = m
                .skeleton
                .joints()
                .iter()
                .position(|jj| jj.dof_start <= k && k < jj.dof_start + jj.kind.dof_count())
                .unwrap();
            let expected = if chain[..len].contains(&owner) {
                twist.w.cross(x0) + twist.v
            } else {
                DVec3::ZERO
            };
            assert!(
                velocity.abs_diff_eq(expected, 1e-5),
                "dof {} ({}) on joint {}: {velocity:?} vs {expected:?}",
                k,
                m.skeleton.dof_names()[k],
                joint.name
            );
        }
    }
}

#[test]
fn the_nominal_body_is_the_shared_clips_size_and_scales_to_the_subject() {
    let m = nominal_humanoid().unwrap();
    // Head top 0.737545 m above the root, foot soles 0.881416 m below.
    assert!((m.height() - 1.618961).abs() < 1e-6, "{}", m.height());
    assert!((m.standing_root_height() - 0.881416).abs() < 1e-6);
    let deepmimic = |height| Subject {
        template: BodyTemplate::DeepMimic,
        ..Subject::with_height(height)
    };
    let tall = humanoid(&deepmimic(1.85)).unwrap();
    assert!((tall.height() - 1.85).abs() < 1e-9);
    // The MakeHuman template is scaled by its skin (in MakeHuman's A pose), whose crown its
    // head reaches and whose soles its feet stop 2 mm short of; at the zero pose the
    // straightened legs stand a little taller (1.8555 m for 1.85).
    let person = humanoid(&Subject::with_height(1.85)).unwrap();
    assert!(
        (person.height() - 1.85).abs() < 0.01 * 1.85,
        "{}",
        person.height()
    );
    let mut segments = BTreeMap::new();
    segments.insert(
        "thigh".to_string(),
        SegmentOverride {
            length: Some(0.5),
            radius: Some(0.08),
            pin: false,
        },
    );
    segments.insert(
        "head".to_string(),
        SegmentOverride {
            length: Some(0.3),
            radius: None,
            pin: false,
        },
    );
    let custom = humanoid(&Subject {
        segments,
        ..deepmimic(1.62)
    })
    .unwrap();
    assert!((custom.segment_length(BodyPart::Thigh) - 0.5).abs() < 1e-12);
    assert!((custom.segment_length(BodyPart::Head) - 0.3).abs() < 1e-12);
    let thigh = custom
        .shapes
        .iter()
        .find(|s| s.part == BodyPart::Thigh)
        .unwrap();
    assert!(
        matches!(thigh.kind, rigtrack::body::ShapeKind::Capsule { radius, .. } if radius == 0.08)
    );
}

#[test]
fn clamping_respects_hinge_limits() {
    let m = nominal_humanoid().unwrap();
    let mut pose = Pose::zero(&m.skeleton);
    let knee = m.skeleton.joint_index("left_knee").unwrap();
    let elbow = m.skeleton.joint_index("left_elbow").unwrap();
    pose.set_hinge(&m.skeleton, knee, 0.7);
    pose.set_hinge(&m.skeleton, elbow, -0.4);
    pose.clamp_to_limits(&m.skeleton);
    assert_eq!(pose.joint_values(&m.skeleton, knee), [0.0]);
    assert_eq!(pose.joint_values(&m.skeleton, elbow), [0.0]);
    assert!(matches!(
        m.skeleton.joints()[knee].kind,
        JointKind::Hinge { .. }
    ));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn product_of_exponentials_equals_the_transform_chain(values in proptest::collection::vec(-2.5f64..2.5, 34)) {
        let m = nominal_humanoid().unwrap();
        let pose = Pose::from_values(&values).unwrap();
        let chain = fk(&m, &pose);
        let mut poe = [DAffine3::IDENTITY; MAX_JOINTS];
        forward_kinematics_poe(&m.skeleton, &pose, &mut poe);
        for j in 0..m.skeleton.joints().len() {
            prop_assert!(chain[j].matrix3.abs_diff_eq(poe[j].matrix3, 1e-9));
            prop_assert!(chain[j].translation.abs_diff_eq(poe[j].translation, 1e-9), "joint {}", j);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]
    /// The neck joins the head to the chest whatever the subject's sizes (the simulated
    /// subject's are ±15 % off): a head floating free of the body is cut off by the fast mask.
    #[test]
    fn the_neck_joins_head_and_chest(
        height in 1.4f64..2.1,
        head in 0.8f64..1.2,
        head_radius in 0.8f64..1.2,
        torso in 0.8f64..1.2,
        torso_radius in 0.8f64..1.2,
        nod in -1.0f64..1.0,
        makehuman in proptest::bool::ANY,
    ) {
        let template = if makehuman { BodyTemplate::MakeHuman } else { BodyTemplate::DeepMimic };
        let subject = Subject { template, ..Subject::with_height(height) };
        let nominal = humanoid(&subject).unwrap();
        let sphere = |m: &rigtrack::body::BodyModel, part| m.shapes.iter().find_map(|s| match s.kind {
            rigtrack::body::ShapeKind::Sphere { radius, .. } | rigtrack::body::ShapeKind::Capsule { radius, .. } if s.part == part => Some(radius),
            _ => None,
        }).unwrap();
        let mut segments = BTreeMap::new();
        segments.insert("head".to_string(), SegmentOverride {
            length: Some(nominal.segment_length(BodyPart::Head) * head),
            radius: Some(sphere(&nominal, BodyPart::Head) * head_radius),
            pin: false,
        });
        segments.insert("torso".to_string(), SegmentOverride {
            length: Some(nominal.segment_length(BodyPart::Torso) * torso),
            radius: Some(sphere(&nominal, BodyPart::Torso) * torso_radius),
            pin: false,
        });
        let m = humanoid(&Subject { segments, ..subject.clone() }).unwrap();
        let mut pose = Pose::zero(&m.skeleton);
        let neck_dof = m.skeleton.dof_names().iter().position(|n| n == "neck_x").unwrap();
        pose.values_mut()[neck_dof] = nod;
        let mut placed = Vec::new();
        m.place_shapes(&pose, &mut placed);
        // Each solid as a core segment and a radius (a sphere's core is its centre).
        let solids: Vec<(BodyPart, DVec3, DVec3, f64)> = placed.iter().filter_map(|s| match s.kind {
            rigtrack::body::ShapeKind::Sphere { centre, radius } => Some((s.part, centre, centre, radius)),
            rigtrack::body::ShapeKind::Capsule { a, b, radius } => Some((s.part, a, b, radius)),
            _ => None,
        }).collect();
        let core_distance = |p: DVec3, a: DVec3, b: DVec3| {
            let ab = b - a;
            let t = if ab.length_squared() > 0.0 { ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0) } else { 0.0 };
            p.distance(a + ab * t)
        };
        let (_, head_centre, _, head_r) = solids.iter().find(|s| s.0 == BodyPart::Head).copied().unwrap();
        let chest: Vec<_> = solids.iter().filter(|s| s.0 == BodyPart::Torso).copied().collect();
        let chest_r = chest.iter().map(|s| s.3).fold(f64::MAX, f64::min);
        let necks: Vec<(DVec3, DVec3, f64)> = placed.iter().filter_map(|s| match s.kind {
            rigtrack::body::ShapeKind::Capsule { a, b, radius } if s.part == BodyPart::Head => Some((a, b, radius)),
            _ => None,
        }).collect();
        prop_assert_eq!(necks.len(), 1);
        let (top, bottom, r) = necks[0];
        // The solids overlap by at least 1 cm, so their silhouettes join from any side.
        prop_assert!(top.distance(head_centre) < head_r, "top {top} outside the head");
        prop_assert!(
            chest.iter().any(|&(_, a, b, cr)| core_distance(bottom, a, b) < cr + r - 0.01),
            "bottom {bottom} too far from the chest ({chest:?})"
        );
        prop_assert!(r < head_r && r < chest_r);
    }
}
