//! Motion files and the procedural gait: every shared clip imports with the frame count and
//! frame time its README gives; BVH export/import round-trips; broken BVH gives line-numbered
//! errors; resampling, looping and placement; the gait looks like a person walking.

mod common;

use glam::{DAffine3, DVec3};
use proptest::prelude::*;
use rig_config::{BvhMapping, Volume};
use rigtrack::body::kinematics::forward_kinematics;
use rigtrack::body::{nominal_humanoid, BodyModel, Pose, MAX_JOINTS};
use rigtrack::motion::bvh::{bvh_to_motion, parse_bvh, write_bvh};
use rigtrack::motion::{generate_gait, load_bvh_motion, GaitParams, Motion};

fn model() -> BodyModel {
    nominal_humanoid().unwrap()
}

fn load(name: &str) -> Motion {
    load_bvh_motion(
        &common::clip(name),
        &model().skeleton,
        &BvhMapping::default(),
    )
    .unwrap()
}

#[test]
fn every_shared_clip_imports_with_its_documented_frames_and_frame_time() {
    // From ../shared/data/motions/README.md.
    for (name, frames, frame_time) in [
        ("walk.bvh", 39, 0.033332),
        ("jog.bvh", 26, 0.0333333015),
        ("run.bvh", 25, 0.033332),
        ("cartwheel.bvh", 164, 0.016666),
        ("long_walk1.bvh", 3936, 0.0083330004),
        ("long_walk1_mirror.bvh", 3936, 0.0083330004),
    ] {
        let m = load(name);
        assert_eq!(m.frames().len(), frames, "{name}");
        assert!(
            (m.frame_time() - frame_time).abs() < 1e-12,
            "{name}: {}",
            m.frame_time()
        );
        assert!(m.frames().iter().all(Pose::is_finite), "{name}");
    }
}

#[test]
fn imported_clip_matches_the_bvh_forward_kinematics() {
    // walk.bvh frame 0 root: the README says short clips start at x = z = 0.
    let m = load("walk.bvh");
    let root = m.frames()[0].root_translation();
    assert!(root.x.abs() < 1e-9 && root.z.abs() < 1e-9, "{root:?}");
    // The knee is a hinge about z: the imported angle equals the file's Zrotation.
    let text = std::fs::read_to_string(common::clip("walk.bvh")).unwrap();
    let bvh = parse_bvh(&text, "walk.bvh").unwrap();
    let knee = bvh.joints.iter().find(|j| j.name == "right_knee").unwrap();
    let model = model();
    let ki = model.skeleton.joint_index("right_knee").unwrap();
    for f in [0, 10, 20, 38] {
        let file_deg = bvh.frame(f)[knee.channel_start];
        let ours = m.frames()[f].joint_values(&model.skeleton, ki)[0].to_degrees();
        assert!(
            (file_deg - ours).abs() < 1e-9,
            "frame {f}: {file_deg} vs {ours}"
        );
    }
}

fn assert_round_trip(model: &BodyModel, motion: &Motion) {
    let text = write_bvh(motion, model, 0.01);
    let bvh = parse_bvh(&text, "export.bvh").unwrap();
    let back = bvh_to_motion(&bvh, &model.skeleton, &BvhMapping::default(), "export.bvh").unwrap();
    assert_eq!(back.frames().len(), motion.frames().len());
    assert!((back.frame_time() - motion.frame_time()).abs() < 1e-9);
    for (a, b) in motion.frames().iter().zip(back.frames()) {
        for (k, (x, y)) in a.values().iter().zip(b.values()).enumerate() {
            assert!(
                (x - y).abs() < 1e-4,
                "dof {} ({}): {x} vs {y}",
                k,
                model.skeleton.dof_names()[k]
            );
        }
    }
}

#[test]
fn export_then_import_is_identity_on_a_real_clip_and_the_gait() {
    let model = model();
    assert_round_trip(&model, &load("cartwheel.bvh"));
    let gait = generate_gait(
        &model,
        &GaitParams {
            duration: 2.0,
            turn_rate: 0.4,
            ..GaitParams::walking()
        },
    )
    .unwrap();
    assert_round_trip(&model, &gait);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn export_then_import_is_identity_on_random_poses(values in proptest::collection::vec(-1.8f64..1.8, 34)) {
        // Every rotation vector is canonical (length < π), so its import is the same vector.
        let model = model();
        let frames = vec![Pose::from_values(&values).unwrap()];
        assert_round_trip(&model, &Motion::new(1.0 / 60.0, frames));
    }
}

/// A broken copy of walk.bvh and the line its error must name.
fn broken(edit: impl Fn(&str) -> String) -> String {
    edit(&std::fs::read_to_string(common::clip("walk.bvh")).unwrap())
}

fn error_of(text: &str) -> rigtrack::motion::BvhError {
    let model = model();
    match parse_bvh(text, "broken.bvh") {
        Err(e) => e,
        Ok(bvh) => bvh_to_motion(&bvh, &model.skeleton, &BvhMapping::default(), "broken.bvh")
            .expect_err("must fail"),
    }
}

#[test]
fn broken_bvh_files_give_line_numbered_errors() {
    let lines: Vec<String> = std::fs::read_to_string(common::clip("walk.bvh"))
        .unwrap()
        .lines()
        .map(str::to_string)
        .collect();
    let motion_line = lines.iter().position(|l| l == "MOTION").unwrap() + 1;
    // 0-based index of the first frame's line; its 1-based line number is one more.
    let first_frame = motion_line + 2;
    // Truncated: the last 5 frames cut off.
    let e = error_of(&broken(|t| {
        t.lines()
            .take(lines.len() - 5)
            .collect::<Vec<_>>()
            .join("\n")
    }));
    assert_eq!(e.line, lines.len() - 5, "{e}");
    assert!(
        e.message
            .contains("truncated: the file ends after 34 of the 39 declared frames"),
        "{e}"
    );
    // A frame with a value missing.
    let e = error_of(&broken(|t| {
        let mut l: Vec<String> = t.lines().map(str::to_string).collect();
        let cut = l[first_frame + 2].rfind(' ').unwrap();
        l[first_frame + 2].truncate(cut);
        l.join("\n")
    }));
    assert_eq!(e.line, first_frame + 3, "{e}");
    assert!(
        e.message
            .contains("frame 2 has 41 values; the hierarchy declares 42 channels"),
        "{e}"
    );
    // NaN in a frame.
    let e = error_of(&broken(|t| {
        let mut l: Vec<String> = t.lines().map(str::to_string).collect();
        let mut vals: Vec<String> = l[first_frame]
            .split_whitespace()
            .map(str::to_string)
            .collect();
        vals[27] = "nan".into();
        l[first_frame] = vals.join(" ");
        l.join("\n")
    }));
    assert_eq!(e.line, first_frame + 1, "{e}");
    assert!(
        e.message
            .contains("value 28 (right_knee Zrotation) is `nan`, not a finite number"),
        "{e}"
    );
    // An unknown joint.
    let e = error_of(&broken(|t| {
        t.replacen("JOINT left_hip", "JOINT left_tail", 1)
    }));
    assert!(e.message.contains("no joint `left_hip`"), "{e}");
    let e = error_of(&broken(|t| t.replacen("JOINT neck", "JOINT antenna", 1)));
    assert!(e.message.contains("no joint `neck`"), "{e}");
    // A channel-count mismatch in the hierarchy itself.
    let e = error_of(&broken(|t| {
        t.replacen(
            "CHANNELS 3 Zrotation Yrotation Xrotation",
            "CHANNELS 4 Zrotation Yrotation Xrotation",
            1,
        )
    }));
    assert_eq!(e.line, 10, "{e}");
    // Not a BVH at all.
    let e = error_of("hello\nworld\n");
    assert!(e.message.contains("no MOTION section"), "{e}");
    // The error prints as file:line: message.
    assert!(e.to_string().starts_with("broken.bvh:"), "{e}");
}

#[test]
fn an_extra_joint_must_be_mapped_or_ignored() {
    let text = broken(|t| {
        t.replacen(
            "\t\tJOINT neck\n",
            "\t\tJOINT spine2\n\t\t{\n\t\t\tOFFSET 0 1 0\n\t\t\tCHANNELS 0\n\t\tJOINT neck\n",
            1,
        )
        .replacen(
            "\t\t\t\tOFFSET 0.000000 27.750000 0.000000\n\t\t\t}\n\t\t}\n",
            "\t\t\t\tOFFSET 0.000000 27.750000 0.000000\n\t\t\t}\n\t\t}\n\t\t}\n",
            1,
        )
    });
    let e = error_of(&text);
    assert!(
        e.message
            .contains("BVH joint `spine2` has no tracker counterpart"),
        "{e}"
    );
    assert_eq!(e.line, 10, "{e}");
    let bvh = parse_bvh(&text, "x.bvh").unwrap();
    let mapping = BvhMapping {
        ignore: vec!["spine2".into()],
        ..BvhMapping::default()
    };
    let m = bvh_to_motion(&bvh, &model().skeleton, &mapping, "x.bvh").unwrap();
    assert_eq!(m.frames().len(), 39);
}

#[test]
fn renamed_joints_map_through_the_rig_table() {
    let text = broken(|t| t.replace("right_knee", "RightLeg"));
    let bvh = parse_bvh(&text, "x.bvh").unwrap();
    let mut mapping = BvhMapping::default();
    mapping
        .joints
        .insert("right_knee".into(), "RightLeg".into());
    let renamed = bvh_to_motion(&bvh, &model().skeleton, &mapping, "x.bvh").unwrap();
    assert_eq!(renamed, load("walk.bvh"));
}

#[test]
fn resampling_to_the_camera_rate_keeps_timing_and_poses() {
    let model = model();
    let walk = load("walk.bvh");
    let at60 = walk.resampled(&model.skeleton, 60.0);
    assert_eq!(
        at60.frames().len(),
        (walk.duration() * 60.0).floor() as usize + 1
    );
    assert!((at60.frame_time() - 1.0 / 60.0).abs() < 1e-15);
    // The 120 fps long walk resampled to 60 fps hits every other original frame (nearly).
    let long = load("long_walk1.bvh");
    let down = long.resampled(&model.skeleton, 60.0);
    let ki = model.skeleton.joint_index("left_knee").unwrap();
    for k in [0usize, 100, 1000] {
        let t = k as f64 / 60.0;
        let i = (t / long.frame_time()).round() as usize;
        let a = down.frames()[k].joint_values(&model.skeleton, ki)[0];
        let b = long.frames()[i].joint_values(&model.skeleton, ki)[0];
        assert!((a - b).abs() < 0.02, "frame {k}: {a} vs {b}");
    }
}

#[test]
fn looping_continues_the_root_path() {
    let model = model();
    let jog = load("jog.bvh");
    let n = jog.frames().len();
    let twice = jog.looped(&model.skeleton, 2);
    assert_eq!(twice.frames().len(), 2 * (n - 1) + 1);
    // The second repetition starts where the first ended (frame N−1 ≈ frame 0 moved on).
    let end_first = jog.frames()[n - 1].root_translation();
    let start_second = twice.frames()[n - 1].root_translation();
    assert!(
        (end_first - start_second).length() < 0.05,
        "{end_first:?} vs {start_second:?}"
    );
    // It travels about twice the 2.33 m of one cycle.
    let travelled =
        twice.frames().last().unwrap().root_translation() - twice.frames()[0].root_translation();
    assert!(
        (DVec3::new(travelled.x, 0.0, travelled.z).length() - 2.0 * 2.33).abs() < 0.2,
        "{travelled:?}"
    );
}

#[test]
fn placement_centres_the_motion_and_reports_leaving_the_volume() {
    let volume = Volume {
        min: DVec3::new(-2.5, 0.0, -2.5),
        max: DVec3::new(2.5, 2.0, 2.5),
    };
    let (placed, report) = load("long_walk1.bvh").placed(&volume, false);
    assert!(report.warning.is_none(), "{:?}", report.warning);
    let (lo, hi) = placed
        .frames()
        .iter()
        .fold((DVec3::MAX, DVec3::MIN), |(lo, hi), p| {
            (lo.min(p.root_translation()), hi.max(p.root_translation()))
        });
    assert!(((lo.x + hi.x) / 2.0).abs() < 1e-9 && ((lo.z + hi.z) / 2.0).abs() < 1e-9);
    let small = Volume {
        min: DVec3::new(-1.0, 0.0, -1.0),
        max: DVec3::new(1.0, 2.0, 1.0),
    };
    let (_, report) = load("long_walk1.bvh").placed(&small, false);
    let w = report.warning.expect("leaves a 2 x 2 m volume");
    assert!(report.outside_by > 0.5, "{w}");
    assert!(w.contains("leaves the capture volume by up to"), "{w}");
    let (kept, _) = load("walk.bvh").placed(&volume, true);
    assert_eq!(kept, load("walk.bvh"));
}

/// World positions of one joint over a motion.
fn track(model: &BodyModel, motion: &Motion, joint: &str) -> Vec<DVec3> {
    let j = model.skeleton.joint_index(joint).unwrap();
    motion
        .frames()
        .iter()
        .map(|p| {
            let mut t = [DAffine3::IDENTITY; MAX_JOINTS];
            forward_kinematics(&model.skeleton, p, &mut t);
            t[j].translation
        })
        .collect()
}

#[test]
fn the_procedural_walk_looks_like_a_person_walking() {
    let model = model();
    let p = GaitParams {
        duration: 6.0,
        ..GaitParams::walking()
    };
    let walk = generate_gait(&model, &p).unwrap();
    let sk = &model.skeleton;
    let knee = |side: &str, f: &Pose| {
        -f.joint_values(sk, sk.joint_index(&format!("{side}_knee")).unwrap())[0].to_degrees()
    };
    let right_knee: Vec<f64> = walk.frames().iter().map(|f| knee("right", f)).collect();
    let max_flex = right_knee.iter().cloned().fold(0.0, f64::max);
    let min_flex = right_knee.iter().cloned().fold(180.0, f64::min);
    assert!(
        (45.0..75.0).contains(&max_flex) && min_flex < 5.0,
        "knee flexion {min_flex:.1} ... {max_flex:.1} deg"
    );
    // Feet alternate and plant: each ankle has stationary spans (< 1 cm over 0.2 s), and the
    // two ankles are not stationary at the same time for long.
    let right = track(&model, &walk, "right_ankle");
    let left = track(&model, &walk, "left_ankle");
    let still = |a: &[DVec3], i: usize| i + 12 < a.len() && (a[i + 12] - a[i]).length() < 0.01;
    let right_still = (0..right.len()).filter(|&i| still(&right, i)).count();
    let left_still = (0..left.len()).filter(|&i| still(&left, i)).count();
    let both = (0..right.len())
        .filter(|&i| still(&right, i) && still(&left, i))
        .count();
    assert!(
        right_still > 60 && left_still > 60,
        "planted frames: right {right_still}, left {left_still}"
    );
    assert!(both * 5 < right_still, "both feet planted in {both} frames");
    // It walks at the requested speed.
    let root = track(&model, &walk, "root");
    let speed = (root.last().unwrap().x - root[0].x) / p.duration;
    assert!((speed - 1.2).abs() < 0.05, "{speed}");
    // The root bobs 2–8 cm and sways sideways.
    let (ylo, yhi) = root
        .iter()
        .fold((9.0f64, 0.0f64), |(a, b), r| (a.min(r.y), b.max(r.y)));
    assert!(
        (0.02..0.08).contains(&(yhi - ylo)),
        "bob {:.3} m",
        yhi - ylo
    );
    let (zlo, zhi) = root
        .iter()
        .fold((9.0f64, -9.0f64), |(a, b), r| (a.min(r.z), b.max(r.z)));
    assert!(
        (0.02..0.1).contains(&(zhi - zlo)),
        "sway {:.3} m",
        zhi - zlo
    );
    // Arms counter-swing: the right wrist is forward when the left ankle is.
    let wrist = track(&model, &walk, "right_wrist");
    let corr = correlation(
        &wrist
            .iter()
            .zip(&root)
            .map(|(w, r)| w.x - r.x)
            .collect::<Vec<_>>(),
        &left
            .iter()
            .zip(&root)
            .map(|(a, r)| a.x - r.x)
            .collect::<Vec<_>>(),
    );
    assert!(corr > 0.6, "right arm vs left leg correlation {corr:.2}");
    // Nothing goes through the floor.
    let mut placed = Vec::new();
    for f in walk.frames() {
        model.place_shapes(f, &mut placed);
        assert!(placed.iter().all(|s| s.lowest_y() > -0.01));
    }
}

fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let va: f64 = a.iter().map(|x| (x - ma) * (x - ma)).sum();
    let vb: f64 = b.iter().map(|y| (y - mb) * (y - mb)).sum();
    cov / (va * vb).sqrt()
}

#[test]
fn the_procedural_jog_and_turns_are_valid() {
    let model = model();
    let jog = generate_gait(
        &model,
        &GaitParams {
            duration: 3.0,
            ..GaitParams::jogging()
        },
    )
    .unwrap();
    assert!(jog.frames().iter().all(Pose::is_finite));
    let turn = generate_gait(
        &model,
        &GaitParams {
            duration: 5.0,
            turn_rate: 0.5,
            ..GaitParams::walking()
        },
    )
    .unwrap();
    let root = track(&model, &turn, "root");
    // Turning at 0.5 rad/s at 1.2 m/s: a circle of radius 2.4 m.
    let centre = DVec3::new(0.0, 0.0, -2.4);
    for r in &root {
        let d = (DVec3::new(r.x, 0.0, r.z) - centre).length();
        assert!((d - 2.4).abs() < 0.1, "{d}");
    }
    assert!(generate_gait(
        &model,
        &GaitParams {
            speed: -1.0,
            ..GaitParams::walking()
        }
    )
    .is_err());
}
