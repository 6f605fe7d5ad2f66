//! The motion-database prior: the branch-and-bound match returns what the full scan returns,
//! a motion in the database is predicted frame to frame and through a drop, a motion the
//! database lacks is carried through a drop by the subject's own previous cycle (in the prior
//! alone, and in a whole evaluation of the shared jog), and an evaluation refuses a database
//! that holds the motion under evaluation.

mod common;

use rigtrack::body::{humanoid, JointKind, Pose};
use rigtrack::motion::{generate_gait, GaitParams, Motion};
use rigtrack::prior::database::pose_features;
use rigtrack::prior::{full_scan, Clip, MotionDatabase, MotionPrior, Searcher};

fn gait(body: &rigtrack::body::BodyModel, p: GaitParams, seconds: f64) -> Motion {
    generate_gait(
        body,
        &GaitParams {
            duration: seconds,
            fps: 60.0,
            ..p
        },
    )
    .unwrap()
}

/// Largest joint-angle difference between two poses, degrees (ball joints: relative rotation).
fn max_joint_error_deg(sk: &rigtrack::body::Skeleton, a: &Pose, b: &Pose) -> f64 {
    use rigtrack::geometry::rotation::{quat_to_rotvec, rotvec_to_quat};
    let mut worst = 0.0f64;
    for j in sk.joints().iter().skip(1) {
        let s = j.dof_start;
        let e = match j.kind {
            JointKind::Hinge { .. } => (a.values()[s] - b.values()[s]).abs(),
            JointKind::Ball => {
                let q = rotvec_to_quat(glam::DVec3::from_slice(&a.values()[s..s + 3])).inverse()
                    * rotvec_to_quat(glam::DVec3::from_slice(&b.values()[s..s + 3]));
                quat_to_rotvec(q).length()
            }
            _ => 0.0,
        };
        worst = worst.max(e.to_degrees());
    }
    worst
}

#[test]
fn the_bounded_search_returns_what_the_full_scan_returns() {
    let rig = rig_config::default_rig().unwrap();
    let body = humanoid(&rig.subject).unwrap();
    let clips = vec![
        Clip {
            name: "walk".into(),
            motion: gait(&body, GaitParams::walking(), 4.0),
        },
        Clip {
            name: "jog".into(),
            motion: gait(&body, GaitParams::jogging(), 3.0),
        },
    ];
    let db = MotionDatabase::new(&body.skeleton, clips, 60.0, 0.1, 5);
    assert_eq!(db.copies.len(), 32, "16 scales of each clip");
    let mut searcher = Searcher::new(&db);
    // Queries: a slower walk of a different stride, with joint noise, at many phases.
    let query = gait(
        &body,
        GaitParams {
            speed: 1.0,
            step_frequency: 1.6,
            ..GaitParams::walking()
        },
        3.0,
    );
    let (d, m) = (db.dims, db.match_frames);
    let mut history = vec![0f32; d * m];
    let mut noise = 12345u64;
    let mut checked = 0;
    for t in (20..query.frames().len()).step_by(7) {
        for v in 0..m {
            let frame = t - v * rigtrack::prior::database::MATCH_STRIDE;
            pose_features(
                &query.frames()[frame],
                &db.weights,
                &mut history[v * d..(v + 1) * d],
            );
        }
        for h in history.iter_mut() {
            noise = noise
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            *h += ((noise >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 0.1;
        }
        let full = full_scan(&db, &history).unwrap();
        let fast = searcher.best(&db, &history, None).unwrap();
        assert!(
            !searcher.truncated(),
            "the search was cut short at frame {t}"
        );
        assert_eq!(fast, full, "query at frame {t}");
        // A hint (even a bad one) changes nothing but the speed.
        let hinted = searcher.best(&db, &history, Some((3, 40))).unwrap();
        assert_eq!(hinted, full, "hinted query at frame {t}");
        checked += 1;
    }
    assert!(checked >= 20);
}

#[test]
fn a_motion_in_the_database_is_predicted_and_carried_through_a_drop() {
    let rig = rig_config::default_rig().unwrap();
    let body = humanoid(&rig.subject).unwrap();
    let walk = gait(&body, GaitParams::walking(), 4.0);
    let db = MotionDatabase::new(
        &body.skeleton,
        vec![Clip {
            name: "walk".into(),
            motion: walk.clone(),
        }],
        60.0,
        0.1,
        5,
    );
    let mut prior = MotionPrior::new(db, 0.1);
    let frames = walk.frames();
    for p in &frames[..60] {
        prior.observe(p);
    }
    let m = prior.current().expect("a match");
    let copy = prior.database().copies[m.copy];
    assert!(
        (copy.scale - 1.0).abs() < 1e-9,
        "matched at scale {}",
        copy.scale
    );
    assert_eq!(m.frame, 59);
    let predicted = prior.predict(&body, &frames[59]).unwrap();
    let err = max_joint_error_deg(&body.skeleton, &predicted, &frames[60]);
    assert!(err < 0.5, "one-frame prediction {err:.2} deg off");
    let root = (predicted.root_translation() - frames[60].root_translation()).length();
    assert!(root < 0.005, "root {:.1} mm off", root * 1e3);
    // Ten frame sets without views: the prediction advances along the clip.
    let mut pose = frames[59];
    for (k, truth) in frames.iter().enumerate().take(70).skip(60) {
        pose = prior.predict(&body, &pose).unwrap();
        prior.advance();
        let err = max_joint_error_deg(&body.skeleton, &pose, truth);
        assert!(
            err < 2.0,
            "frame {k}: {err:.2} deg off after {} predicted frames",
            k - 59
        );
    }
}

#[test]
fn a_motion_the_database_lacks_is_carried_through_a_drop_by_its_own_previous_cycle() {
    let rig = rig_config::default_rig().unwrap();
    // The procedural jog's strides are sized for DeepMimic's legs: on the MakeHuman template's
    // shorter ones its foot targets run out of reach and the knees kink, which is the
    // generator's limit, not the prior's. This test is about the prior.
    let body = humanoid(&rig_config::Subject {
        template: rig_config::BodyTemplate::DeepMimic,
        ..rig.subject.clone()
    })
    .unwrap();
    // The database walks; the subject jogs.
    let db = MotionDatabase::new(
        &body.skeleton,
        vec![Clip {
            name: "walk".into(),
            motion: gait(&body, GaitParams::walking(), 4.0),
        }],
        60.0,
        0.1,
        5,
    );
    let mut prior = MotionPrior::new(db, 0.1);
    let jog = gait(&body, GaitParams::jogging(), 4.0);
    let frames = jog.frames();
    let (seen, drop) = (90, 11);
    for p in &frames[..seen] {
        prior.observe(p);
    }
    assert!(prior.follows_own_track(), "own {:?}", prior.own_match());
    let mut own = frames[seen - 1];
    let mut database = own;
    // Mean over the drop of each frame's worst joint.
    let (mut own_error, mut database_error) = (0.0f64, 0.0f64);
    for truth in &frames[seen..seen + drop] {
        own = prior
            .predict_through_drop(&body, &own, prior.predict(&body, &own))
            .unwrap();
        database = prior.predict(&body, &database).unwrap();
        prior.advance();
        own_error += max_joint_error_deg(&body.skeleton, &own, truth) / drop as f64;
        database_error += max_joint_error_deg(&body.skeleton, &database, truth) / drop as f64;
    }
    // The procedural jog's cycle is 44.4 frames: between whole frames, and its knee has kinks
    // that interpolation rounds off (a few degrees at one frame).
    assert!(
        own_error < 3.5,
        "{drop} frames on the own track: worst joint {own_error:.2} deg off on average"
    );
    assert!(
        database_error > 2.0 * own_error,
        "the walk database alone should do worse: {database_error:.2} deg (own {own_error:.2})"
    );
    // Shorter than a cycle (0.75 s) plus a window: no own match to follow.
    prior.reset();
    for p in &frames[..40] {
        prior.observe(p);
    }
    assert!(prior.own_match().is_none(), "{:?}", prior.own_match());
    assert!(!prior.follows_own_track());
}

/// The figure, end to end: the shared jog looped, the other shared clips as the
/// database, all cameras dropped for frame sets 60-70.
#[test]
fn the_shared_jog_is_carried_through_an_eleven_frame_drop() {
    let names = [
        "walk.bvh",
        "run.bvh",
        "cartwheel.bvh",
        "long_walk1.bvh",
        "long_walk1_mirror.bvh",
    ];
    let database: Vec<String> = names
        .iter()
        .map(|n| common::clip(n).display().to_string())
        .collect();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_rigtrack"))
        .args(["eval", "--loop", "2", "--noise", "4", "--perturb", "0.05"])
        // The figure was measured on the primitives subject ([robust] measures the mesh).
        .args(["--subject", "primitives"])
        // Initialised in the first frame set, as when the figure was measured (spread over
        // frame sets, the drop would come at another phase of the track's history).
        .arg("--init-at-once")
        .args(["--drop", "all:60-70", "--json", "--motion"])
        .arg(common::clip("jog.bvh"))
        .arg("--prior-motions")
        .arg(database.join(","))
        .output()
        .unwrap();
    common::assert_succeeded(&out);
    let m: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let knee = m["knee_mae_deg_drops"].as_f64().unwrap();
    assert!(knee <= 6.0, "knee error in the drop {knee} deg: {m}");
    assert_eq!(m["frames_lost"], 0, "{m}");
    assert_eq!(m["frames_predicted"], 11, "{m}");
    let back = m["recovery_sets"].as_u64().unwrap();
    assert!(back <= 5, "recovered {back} frame sets after the drop: {m}");
}

#[test]
fn eval_refuses_a_database_that_holds_the_evaluated_motion() {
    let walk = common::clip("walk.bvh");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_rigtrack"))
        .args(["eval", "--frames", "5", "--motion"])
        .arg(&walk)
        .arg("--prior-motions")
        .arg(&walk)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("contains the motion under evaluation"),
        "{err}"
    );
}
