//! The realistic simulated person: the MakeHuman files (read from `../shared/data/human`, or
//! `$RIGTRACK_HUMAN`) built, rigged and posed; the embedded asset holds the same body; the
//! rasteriser's mask is the set of pixels the body covers; the mesh follows the motion.

use glam::{DVec3, Vec3};
use rigtrack::body::Pose;
use rigtrack::capture::sim::mesh::reference_mask;
use rigtrack::capture::sim::{RenderScratch, SimWorld};
use rigtrack::human::{makehuman, HumanSource, MeshSubject};
use std::path::PathBuf;
use std::sync::Arc;

fn human_dir() -> PathBuf {
    let dir = makehuman::default_dir();
    assert!(
        dir.join("base.obj").exists(),
        "the MakeHuman files are not at {} (set RIGTRACK_HUMAN to their directory)",
        dir.display()
    );
    dir
}

/// `base.obj`'s first `n` vertices, read here without the crate's parser.
fn base_vertices(n: usize) -> Vec<DVec3> {
    let text = std::fs::read_to_string(human_dir().join("base.obj")).unwrap();
    text.lines()
        .filter_map(|l| l.strip_prefix("v "))
        .take(n)
        .map(|rest| {
            let c: Vec<f64> = rest
                .split_whitespace()
                .map(|t| t.parse().unwrap())
                .collect();
            DVec3::new(c[0], c[1], c[2])
        })
        .collect()
}

/// A target's displacements, read here without the crate's parser.
fn target(name: &str) -> Vec<(usize, DVec3)> {
    let path = human_dir().join("targets").join(format!("{name}.target"));
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let t: Vec<&str> = l.split_whitespace().collect();
            let d = |k: usize| t[k].parse::<f64>().unwrap();
            (t[0].parse().unwrap(), DVec3::new(d(1), d(2), d(3)))
        })
        .collect()
}

#[test]
fn the_posed_mesh_at_its_rest_pose_is_base_obj_plus_its_targets() {
    let source = makehuman::load(&human_dir()).unwrap();
    assert_eq!(source.body_count, 13_380, "the `body` group's vertices");
    let build = vec![
        ("caucasian-female-young".to_string(), 0.7),
        (
            "universal-female-young-minmuscle-maxweight".to_string(),
            0.4,
        ),
    ];
    let subject = MeshSubject::new(&source, &build, 1.70).unwrap();
    let mut expected = base_vertices(source.body_count);
    for (name, w) in &build {
        for (i, d) in target(name) {
            if let Some(p) = expected.get_mut(i) {
                *p += d * *w;
            }
        }
    }
    let mut posed = vec![Vec3::ZERO; subject.vertex_count()];
    subject.skin(subject.bind_pose(), &mut posed);
    let worst = posed
        .iter()
        .zip(&expected)
        .map(|(p, e)| (p.as_dvec3() - subject.place(*e)).length())
        .fold(0.0, f64::max);
    assert!(
        worst < 1e-5,
        "worst vertex {worst:.2e} m from base.obj + targets"
    );
    let top = posed.iter().map(|p| p.y).fold(f32::MIN, f32::max);
    let bottom = posed.iter().map(|p| p.y).fold(f32::MAX, f32::min);
    assert!(
        (f64::from(top - bottom) - 1.70).abs() < 1e-4,
        "scaled to the height asked for: {top} - {bottom}"
    );
}

#[test]
fn the_embedded_asset_is_the_shared_files_body() {
    let from_files = makehuman::load(&human_dir()).unwrap();
    let embedded = HumanSource::embedded().unwrap();
    assert_eq!(
        from_files.to_asset().unwrap(),
        rigtrack::human::source::EMBEDDED_ASSET,
        "assets/makehuman-body.bin is stale: run `rigtrack make-human-asset`"
    );
    assert_eq!(embedded.body_count, from_files.body_count);
    assert_eq!(embedded.quads, from_files.quads);
    assert_eq!(embedded.joints, from_files.joints);
    assert_eq!(embedded.target_names(), from_files.target_names());
    assert!(
        rigtrack::human::source::EMBEDDED_ASSET.len() < 2 << 20,
        "the asset stays under 2 MB"
    );
}

#[test]
fn a_damaged_asset_is_an_error_never_a_panic() {
    let asset = rigtrack::human::source::EMBEDDED_ASSET;
    for cut in [
        0,
        4,
        8,
        9,
        100,
        asset.len() / 3,
        asset.len() / 2,
        asset.len() - 1,
    ] {
        assert!(
            HumanSource::from_asset(&asset[..cut]).is_err(),
            "cut at {cut}"
        );
    }
    let mut garbage = asset.to_vec();
    for (i, b) in garbage.iter_mut().enumerate().skip(8).step_by(7) {
        *b = (i * 31 % 251) as u8;
    }
    let _ = HumanSource::from_asset(&garbage);
    let mut wrong = asset.to_vec();
    wrong[0] = b'X';
    assert!(HumanSource::from_asset(&wrong).is_err());
}

/// The default rig with the mesh subject, no noise, and a few frames.
fn mesh_world() -> Arc<SimWorld> {
    let mut rig = rig_config::default_rig().unwrap();
    rig.sim.noise_sigma = 0.0;
    rig.sim.subject.model = rig_config::SubjectModel::Mesh;
    let body = rigtrack::body::humanoid(&rig.subject).unwrap();
    let params = rigtrack::motion::gait::GaitParams {
        duration: 2.0,
        fps: rig.max_fps(),
        ..rigtrack::motion::gait::GaitParams::walking()
    };
    let motion = rigtrack::motion::gait::generate(&body, &params)
        .unwrap()
        .placed(&rig.volume, false)
        .0;
    Arc::new(SimWorld::new(&rig, &motion).unwrap())
}

#[test]
fn the_exact_mask_is_the_pixels_the_body_covers() {
    let world = mesh_world();
    let mesh = world.mesh.as_ref().expect("a mesh subject");
    let mut scratch = RenderScratch::default();
    let e = world.empty_frames();
    for (camera, frame) in [(0, e + 10), (1, e + 45), (2, e + 80), (3, e + 110)] {
        let f = world.format(camera);
        let mut buf = vec![0u8; f.frame_bytes()];
        let mut mask = vec![0u8; f.pixel_count()];
        world.render_frame(camera, frame, &mut scratch, &mut buf, &mut mask);
        let camera_model = rigtrack::geometry::PinholeCamera::from_rig(
            &rig_config::default_rig().unwrap().cameras[camera],
        );
        let mut reference = vec![0u8; f.pixel_count()];
        reference_mask(
            &camera_model,
            &scratch.posed,
            mesh.triangles(),
            &mut reference,
        );
        let covered = reference.iter().filter(|&&m| m != 0).count();
        let differ = mask.iter().zip(&reference).filter(|(a, b)| a != b).count();
        assert!(
            covered > 2_000,
            "camera {camera} frame {frame}: {covered} pixels"
        );
        // Only pixel centres exactly on a silhouette edge may differ (the reference counts
        // them inside, the rasteriser by the top-left rule).
        assert!(
            differ * 1000 <= covered,
            "camera {camera} frame {frame}: {differ} of {covered} pixels differ"
        );
    }
}

#[test]
fn a_bent_knee_in_the_motion_is_the_same_bend_of_the_mesh() {
    let source = HumanSource::embedded().unwrap();
    let subject = MeshSubject::new(&source, &[], 1.62).unwrap();
    let sk = &subject.body.skeleton;
    let (hip, knee, ankle) = (
        sk.joint_index("right_hip").unwrap(),
        sk.joint_index("right_knee").unwrap(),
        sk.joint_index("right_ankle").unwrap(),
    );
    let posed_at = |pose: &Pose| {
        let mut posed = vec![Vec3::ZERO; subject.vertex_count()];
        subject.skin(pose, &mut posed);
        posed
    };
    // The shank's rigid vertices (all their weight on the knee) and the thigh's.
    let rigid = |joint: usize| -> Vec<usize> {
        (0..subject.vertex_count())
            .filter(|&i| subject.weight(i, joint) > 0.9999)
            .collect()
    };
    let (shank, thigh) = (rigid(knee), rigid(hip));
    assert!(
        shank.len() >= 30 && thigh.len() >= 30,
        "{} {}",
        shank.len(),
        thigh.len()
    );
    let straight = posed_at(&Pose::zero(sk));
    for bend in [20.0f64, 45.0, 70.0, 95.0] {
        let mut pose = Pose::zero(sk);
        pose.set_hinge(sk, knee, -bend.to_radians());
        let posed = posed_at(&pose);
        // The thigh stays where it was.
        let moved = thigh
            .iter()
            .map(|&i| (posed[i] - straight[i]).length())
            .fold(0.0f32, f32::max);
        assert!(moved < 1e-5, "the thigh moved {moved} m");
        // The shank turns as a whole about the knee's axis (z at rest) by the bend: the angle
        // between each vertex's offset from the first one, before and after, in the x-y plane.
        let mut angles: Vec<f64> = shank
            .iter()
            .skip(1)
            .step_by(7)
            .filter_map(|&i| {
                let a = (straight[i] - straight[shank[0]]).truncate().as_dvec2();
                let b = (posed[i] - posed[shank[0]]).truncate().as_dvec2();
                (a.length() > 0.05).then(|| a.angle_to(b).to_degrees().abs())
            })
            .collect();
        angles.sort_by(f64::total_cmp);
        let measured = angles[angles.len() / 2];
        assert!(
            (measured - bend).abs() < 1.0,
            "knee bent {bend} deg in the motion: the mesh's shank turned {measured:.2} deg"
        );
        // The ground-truth joint centres bend the same way.
        let mut frames = [glam::DAffine3::IDENTITY; rigtrack::body::MAX_JOINTS];
        rigtrack::body::kinematics::forward_kinematics(sk, &pose, &mut frames);
        let upper = frames[knee].translation - frames[hip].translation;
        let lower = frames[ankle].translation - frames[knee].translation;
        let joint_bend = upper.angle_between(lower).to_degrees();
        assert!(
            (joint_bend - bend).abs() < 1.0,
            "joint centres bend {joint_bend:.2} deg for {bend} deg"
        );
    }
}

/// The highest point of the body's column at `z` seen from the front (within 1 cm, any
/// depth), metres, at the zero pose: of the skin's vertices, and of the tracker's template
/// (sampled every 2 mm down).
fn front_profile_tops(z: f64) -> (f64, f64) {
    let source = HumanSource::embedded().unwrap();
    let subject = MeshSubject::new(&source, &[], 1.62).unwrap();
    let model = rigtrack::body::humanoid(&rig_config::Subject::with_height(1.62)).unwrap();
    let mut skin = vec![Vec3::ZERO; subject.vertex_count()];
    subject.skin(&Pose::zero(&subject.body.skeleton), &mut skin);
    let skin_top = skin
        .iter()
        .filter(|p| (f64::from(p.z) - z).abs() < 0.01)
        .map(|p| f64::from(p.y))
        .fold(f64::MIN, f64::max);
    let mut placed = Vec::new();
    model.place_shapes(&Pose::zero(&model.skeleton), &mut placed);
    let covered = |y: f64| {
        (-150..=150).any(|k| {
            let p = DVec3::new(f64::from(k) * 0.004, y, z);
            placed.iter().any(|s| s.contains(p))
        })
    };
    let model_top = (0..1000)
        .map(|k| 1.0 - f64::from(k) * 0.002)
        .find(|&y| covered(y))
        .unwrap_or(f64::MIN);
    (skin_top, model_top)
}

/// The tracker's template reaches the skin's upper edges seen from the front (the crown and
/// the shoulders): the silhouette's top is what fixes the body's height, and a template short
/// of it is pulled up as a whole (crown 45 mm and shoulders 35–40 mm short: the body tracked
/// 25 mm above the subject).
#[test]
fn the_templates_crown_and_shoulders_reach_the_skins() {
    let (skin, model) = front_profile_tops(0.0);
    assert!(
        (skin - model).abs() < 0.006,
        "crown: skin {skin:.3} m, template {model:.3} m"
    );
    for z in [-0.18, -0.16, 0.16, 0.18] {
        let (skin, model) = front_profile_tops(z);
        assert!(
            (skin - model).abs() < 0.012,
            "shoulder at z = {z}: skin {skin:.3} m, template {model:.3} m"
        );
    }
}
