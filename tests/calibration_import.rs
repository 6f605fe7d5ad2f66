//! `rigtrack import-calibration` on files written here in each format for one rig of four
//! cameras (one fisheye, one in the rational model): every format gives the same cameras
//! (centres within 1 mm, projections of 100 points within 0.01 px), the rig it writes passes
//! check-rig, and bad files give an error naming the file and what was wrong, exit 1.

mod common;

use glam::{DMat3, DQuat, DVec3};
use rig_config::{Distortion, LensModel};
use rigtrack::geometry::rotation::mat3_to_rotvec;
use rigtrack::geometry::PinholeCamera;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The reference rig: the default rig's four cameras, cam1 with a rational lens, cam3 with
/// a fisheye lens.
fn reference() -> Vec<PinholeCamera> {
    let rig = rig_config::default_rig().unwrap();
    let mut cams: Vec<PinholeCamera> = rig.cameras.iter().map(PinholeCamera::from_rig).collect();
    let [brown, rational, fisheye] = common::lenses();
    cams[0].intrinsics.distortion = brown;
    cams[1].intrinsics.distortion = rational;
    cams[3].intrinsics.distortion = fisheye;
    cams
}

/// `cams` in a z-up world (as Qualisys and Vicon keep it): world_z_up = qᵀ · world, so
/// that `--up z` turns it back.
fn in_z_up_world(cams: &[PinholeCamera]) -> Vec<PinholeCamera> {
    let q = DMat3::from_rotation_x(-std::f64::consts::FRAC_PI_2);
    cams.iter()
        .map(|c| {
            PinholeCamera::new(
                c.width,
                c.height,
                c.intrinsics,
                c.world_to_camera * glam::DAffine3::from_mat3(q),
            )
        })
        .collect()
}

/// cam0's lens.
fn brown_lens() -> Distortion {
    reference()[0].intrinsics.distortion
}

fn name(i: usize) -> String {
    format!("cam{i}")
}

fn coefficients(d: &Distortion) -> Vec<f64> {
    match d.model {
        LensModel::Pinhole => vec![d.k1, d.k2, d.p1, d.p2, d.k3],
        LensModel::Rational => vec![d.k1, d.k2, d.p1, d.p2, d.k3, d.k4, d.k5, d.k6],
        LensModel::Fisheye => vec![d.k1, d.k2, d.k3, d.k4],
    }
}

fn list(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x:?}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn rotation(c: &PinholeCamera) -> DMat3 {
    DMat3::from_cols(
        c.world_to_camera.matrix3.x_axis,
        c.world_to_camera.matrix3.y_axis,
        c.world_to_camera.matrix3.z_axis,
    )
}

/// anipose's calibration.toml (translations in `scale` units per metre) or Pose2Sim's.
fn toml_file(cams: &[PinholeCamera], scale: f64, pose2sim: bool) -> String {
    let mut s = String::new();
    for (i, c) in cams.iter().enumerate() {
        let k = &c.intrinsics;
        let r = mat3_to_rotvec(rotation(c));
        let t = c.world_to_camera.translation * scale;
        s += &format!(
            "[cam_{i}]\nname = \"{}\"\nsize = [ {}, {},]\nmatrix = [ [ {:?}, 0.0, {:?},], [ 0.0, {:?}, {:?},], [ 0.0, 0.0, 1.0,],]\ndistortions = [ {},]\nrotation = [ {},]\ntranslation = [ {},]\n",
            name(i), c.width, c.height, k.fx, k.cx, k.fy, k.cy,
            list(&coefficients(&k.distortion)),
            list(&[r.x, r.y, r.z]),
            list(&[t.x, t.y, t.z])
        );
        // Pose2Sim writes the flag for every camera, aniposelib for its fisheye ones.
        let fisheye = k.distortion.model == LensModel::Fisheye;
        if pose2sim || fisheye {
            s += &format!("fisheye = {fisheye}\n");
        }
        s += "\n";
    }
    s += "[metadata]\nadjusted = false\nerror = 0.0\n";
    s
}

fn opencv_yaml(c: &PinholeCamera) -> String {
    let k = &c.intrinsics;
    let d = coefficients(&k.distortion);
    let r = rotation(c).transpose().to_cols_array(); // row-major
    let t = c.world_to_camera.translation;
    format!(
        "%YAML:1.0\n---\nimage_width: {}\nimage_height: {}\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ {:?}, 0., {:?}, 0., {:?}, {:?}, 0., 0., 1. ]\ndistortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: {}\n   dt: d\n   data: [ {} ]\nfisheye: {}\nR: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ {} ]\nT: !!opencv-matrix\n   rows: 3\n   cols: 1\n   dt: d\n   data: [ {} ]\n",
        c.width, c.height, k.fx, k.cx, k.fy, k.cy, d.len(), list(&d),
        i32::from(k.distortion.model == LensModel::Fisheye),
        list(&r), list(&[t.x, t.y, t.z])
    )
}

fn opencv_xml(c: &PinholeCamera) -> String {
    let k = &c.intrinsics;
    let d = coefficients(&k.distortion);
    let r = mat3_to_rotvec(rotation(c));
    let t = c.world_to_camera.translation;
    let m = |name: &str, rows: usize, cols: usize, v: &[f64]| {
        let data: Vec<String> = v.iter().map(|x| format!("{x:e}")).collect();
        format!(
            "<{name} type_id=\"opencv-matrix\">\n  <rows>{rows}</rows>\n  <cols>{cols}</cols>\n  <dt>d</dt>\n  <data>\n    {}</data></{name}>\n",
            data.join(" ")
        )
    };
    format!(
        "<?xml version=\"1.0\"?>\n<opencv_storage>\n<image_width>{}</image_width>\n<image_height>{}</image_height>\n{}{}<fisheye>{}</fisheye>\n{}{}</opencv_storage>\n",
        c.width,
        c.height,
        m("camera_matrix", 3, 3, &[k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0]),
        m("distortion_coefficients", d.len(), 1, &d),
        i32::from(k.distortion.model == LensModel::Fisheye),
        m("rvec", 3, 1, &[r.x, r.y, r.z]),
        m("tvec", 3, 1, &[t.x, t.y, t.z]),
    )
}

fn opencv_json(c: &PinholeCamera) -> String {
    let k = &c.intrinsics;
    let d = coefficients(&k.distortion);
    let r = mat3_to_rotvec(rotation(c));
    let t = c.world_to_camera.translation;
    let m = |rows: usize, cols: usize, v: &[f64]| serde_json::json!({"type_id": "opencv-matrix", "rows": rows, "cols": cols, "dt": "d", "data": v});
    serde_json::json!({
        "image_width": c.width,
        "image_height": c.height,
        "camera_matrix": m(3, 3, &[k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0]),
        "distortion_coefficients": m(1, d.len(), &d),
        "fisheye": k.distortion.model == LensModel::Fisheye,
        "rvec": m(3, 1, &[r.x, r.y, r.z]),
        "tvec": m(3, 1, &[t.x, t.y, t.z]),
    })
    .to_string()
}

/// EasyMocap's intri.yml and extri.yml (fisheye lenses cannot be said in them: the caller
/// gives pinhole and rational cameras).
fn easymocap(cams: &[PinholeCamera]) -> (String, String) {
    let m = |key: String, rows: usize, cols: usize, v: &[f64]| {
        format!(
            "{key}: !!opencv-matrix\n  rows: {rows}\n  cols: {cols}\n  dt: d\n  data: [{}]\n",
            list(v)
        )
    };
    let names: String = (0..cams.len())
        .map(|i| format!("  - \"{}\"\n", name(i)))
        .collect();
    let (mut intri, mut extri) = (
        format!("%YAML:1.0\n---\nnames:\n{names}"),
        format!("%YAML:1.0\n---\nnames:\n{names}"),
    );
    for (i, c) in cams.iter().enumerate() {
        let k = &c.intrinsics;
        let d = coefficients(&k.distortion);
        intri += &m(
            format!("K_{}", name(i)),
            3,
            3,
            &[k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0],
        );
        intri += &m(format!("dist_{}", name(i)), 1, d.len(), &d);
        let r = mat3_to_rotvec(rotation(c));
        let t = c.world_to_camera.translation;
        extri += &m(format!("R_{}", name(i)), 3, 1, &[r.x, r.y, r.z]);
        extri += &m(
            format!("Rot_{}", name(i)),
            3,
            3,
            &rotation(c).transpose().to_cols_array(),
        );
        extri += &m(format!("T_{}", name(i)), 3, 1, &[t.x, t.y, t.z]);
    }
    (intri, extri)
}

/// A Qualisys QTM export (Pose2Sim's conventions): the video window at (8, 4), intrinsics
/// in 1/64 px, the camera's position in mm and its orientation for a camera looking down
/// −z. Brown–Conrady k1 k2 p1 p2 only.
fn qca(cams: &[PinholeCamera]) -> String {
    let flip = DMat3::from_diagonal(DVec3::new(1.0, -1.0, -1.0));
    let mut s = "<?xml version='1.0' encoding='ASCII'?>\n<calibration source=\"test\" type=\"regular\">\n  <cameras>\n".to_string();
    for (i, c) in cams.iter().enumerate() {
        let k = &c.intrinsics;
        let d = &k.distortion;
        let q = flip * rotation(c);
        let p = c.centre() * 1000.0;
        let r = |a: usize, b: usize| q.col(b)[a];
        s += &format!(
            "    <camera active=\"1\" model=\"Miqus Video\" serial=\"{}\">\n      <fov_video left=\"8\" top=\"4\" right=\"{}\" bottom=\"{}\"/>\n      <transform x=\"{:?}\" y=\"{:?}\" z=\"{:?}\" r11=\"{:?}\" r12=\"{:?}\" r13=\"{:?}\" r21=\"{:?}\" r22=\"{:?}\" r23=\"{:?}\" r31=\"{:?}\" r32=\"{:?}\" r33=\"{:?}\"/>\n      <intrinsic focalLengthU=\"{:?}\" focalLengthV=\"{:?}\" centerPointU=\"{:?}\" centerPointV=\"{:?}\" radialDistortion1=\"{:?}\" radialDistortion2=\"{:?}\" tangentalDistortion1=\"{:?}\" tangentalDistortion2=\"{:?}\"/>\n    </camera>\n",
            name(i), 8 + c.width, 4 + c.height, p.x, p.y, p.z,
            r(0, 0), r(0, 1), r(0, 2), r(1, 0), r(1, 1), r(1, 2), r(2, 0), r(2, 1), r(2, 2),
            k.fx * 64.0, k.fy * 64.0, (k.cx + 8.0) * 64.0, (k.cy + 4.0) * 64.0,
            d.k1 * 64.0, d.k2 * 64.0, d.p1 * 64.0, d.p2 * 64.0
        );
    }
    s + "  </cameras>\n</calibration>\n"
}

fn colmap(cams: &[PinholeCamera]) -> (String, String) {
    let mut cameras = "# Camera list with one line of data per camera:\n".to_string();
    let mut images = "# Image list with two lines of data per image:\n".to_string();
    for (i, c) in cams.iter().enumerate() {
        let k = &c.intrinsics;
        let d = &k.distortion;
        let (model, extra) = match d.model {
            LensModel::Pinhole if d.k3 == 0.0 => ("OPENCV", vec![d.k1, d.k2, d.p1, d.p2]),
            LensModel::Pinhole => (
                "FULL_OPENCV",
                vec![d.k1, d.k2, d.p1, d.p2, d.k3, 0.0, 0.0, 0.0],
            ),
            LensModel::Rational => ("FULL_OPENCV", coefficients(d)),
            LensModel::Fisheye => ("OPENCV_FISHEYE", coefficients(d)),
        };
        let mut params = vec![k.fx, k.fy, k.cx, k.cy];
        params.extend(extra);
        cameras += &format!(
            "{} {model} {} {} {}\n",
            i + 1,
            c.width,
            c.height,
            params
                .iter()
                .map(|x| format!("{x:?}"))
                .collect::<Vec<_>>()
                .join(" ")
        );
        let q = DQuat::from_mat3(&rotation(c));
        let t = c.world_to_camera.translation;
        images += &format!(
            "{} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {} {}.png\n\n",
            i + 1,
            q.w,
            q.x,
            q.y,
            q.z,
            t.x,
            t.y,
            t.z,
            i + 1,
            name(i)
        );
    }
    (cameras, images)
}

fn import(files: &[PathBuf], extra: &[&str], out: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_rigtrack"))
        .arg("import-calibration")
        .args(files)
        .args(extra)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

/// The imported rig's cameras against the reference: centres within 1 mm and 100 points
/// over the volume projected within 0.01 px.
fn compare(rig_file: &Path, what: &str, reference: &[PinholeCamera]) {
    let rig = rig_config::load_rig(rig_file).unwrap_or_else(|e| panic!("{what}: {e}"));
    assert_eq!(rig.cameras.len(), reference.len(), "{what}");
    for (i, (cam, want)) in rig.cameras.iter().zip(reference).enumerate() {
        assert_eq!(cam.id, name(i), "{what}: camera ids in the source's order");
        let got = PinholeCamera::from_rig(cam);
        let moved = (got.centre() - want.centre()).length();
        assert!(
            moved < 1e-3,
            "{what}: {} centre {:.4} mm off",
            cam.id,
            moved * 1e3
        );
        assert_eq!(
            got.intrinsics.distortion.model, want.intrinsics.distortion.model,
            "{what}"
        );
        let mut seen = 0;
        for n in 0..100 {
            let f = n as f64;
            let p = DVec3::new(
                (f * 0.37).sin() * 2.0,
                0.1 + (f * 0.11).fract() * 1.8,
                (f * 0.53).cos() * 2.0,
            );
            if let (Some(a), Some(b)) = (got.project(p), want.project(p)) {
                assert!(
                    (a - b).length() < 0.01,
                    "{what}: {} point {p}: {a} vs {b}",
                    cam.id
                );
                seen += 1;
            }
        }
        assert!(seen > 50, "{what}: {} sees {seen} of the points", cam.id);
    }
}

#[test]
fn every_format_gives_the_same_cameras() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cams = reference();
    let write = |name: &str, text: &str| {
        let p = d.join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let mut cases: Vec<(&str, Vec<PathBuf>, Vec<&str>)> = vec![
        (
            "anipose, mm",
            vec![write("calibration.toml", &toml_file(&cams, 1000.0, false))],
            vec!["--unit", "mm"],
        ),
        (
            "Pose2Sim",
            vec![write("Calib.toml", &toml_file(&cams, 1.0, true))],
            vec![],
        ),
    ];
    let z_up = in_z_up_world(&cams);
    cases.push((
        "Pose2Sim, z up",
        vec![write("Calib-z-up.toml", &toml_file(&z_up, 1.0, true))],
        vec!["--up", "z"],
    ));
    let yaml: Vec<PathBuf> = cams
        .iter()
        .enumerate()
        .map(|(i, c)| write(&format!("{}.yml", name(i)), &opencv_yaml(c)))
        .collect();
    let sub = d.join("json");
    std::fs::create_dir(&sub).unwrap();
    let json: Vec<PathBuf> = cams
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let p = sub.join(format!("{}.json", name(i)));
            std::fs::write(&p, opencv_json(c)).unwrap();
            p
        })
        .collect();
    let sub = d.join("xml");
    std::fs::create_dir(&sub).unwrap();
    let xml: Vec<PathBuf> = cams
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let p = sub.join(format!("{}.xml", name(i)));
            std::fs::write(&p, opencv_xml(c)).unwrap();
            p
        })
        .collect();
    cases.push(("OpenCV XML", xml, vec![]));
    let (cameras_txt, images_txt) = colmap(&cams);
    cases.push(("OpenCV YAML", yaml, vec![]));
    cases.push(("OpenCV JSON", json, vec![]));
    cases.push((
        "COLMAP",
        vec![
            write("cameras.txt", &cameras_txt),
            write("images.txt", &images_txt),
        ],
        vec![],
    ));
    for (k, (what, files, extra)) in cases.iter().enumerate() {
        let out_file = d.join(format!("rig{k}.toml"));
        let out = import(files, extra, &out_file);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{what}: {stderr}");
        assert!(stderr.contains("passes check-rig"), "{what}: {stderr}");
        // Per camera its centre and image size.
        assert!(
            stderr.contains("cam3: centre (") && stderr.contains("640x480 px, fisheye lens"),
            "{what}: {stderr}"
        );
        compare(&out_file, what, &cams);
    }
    // EasyMocap has no fisheye lens: its rig's cam3 is a pinhole one, and it gives no image
    // size (2·cx × 2·cy = 640 × 480 here).
    let mut no_fisheye = reference();
    no_fisheye[3].intrinsics.distortion = no_fisheye[0].intrinsics.distortion;
    let (intri, extri) = easymocap(&no_fisheye);
    // Qualisys: Brown–Conrady without k3 only, and a z-up world.
    let mut brown = reference();
    for c in &mut brown {
        c.intrinsics.distortion = Distortion {
            k3: 0.0,
            ..brown_lens()
        };
    }
    let brown_z_up = in_z_up_world(&brown);
    let qca_file = write("rig.qca.txt", &qca(&brown_z_up));
    let out_file = d.join("rig-qualisys.toml");
    let out = import(&[qca_file], &["--up", "z"], &out_file);
    assert!(
        out.status.success(),
        "Qualisys: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    compare(&out_file, "Qualisys", &brown);
    let files = vec![write("intri.yml", &intri), write("extri.yml", &extri)];
    let out_file = d.join("rig-easymocap.toml");
    let out = import(&files, &[], &out_file);
    assert!(
        out.status.success(),
        "EasyMocap: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    compare(&out_file, "EasyMocap", &no_fisheye);
}

/// `images` with the first image's quaternion scaled by 3.
fn scaled_quaternion(images: &str) -> String {
    images
        .lines()
        .map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            if f.len() >= 10 && f[0] == "1" {
                let w: f64 = f[1].parse().unwrap();
                let mut f: Vec<String> = f.iter().map(|s| s.to_string()).collect();
                f[1] = format!("{:?}", 3.0 * w + 3.0);
                f.join(" ")
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// `yaml` with its R scaled along z: det 2.
fn not_a_rotation(yaml: &str) -> String {
    let (r, t) = (yaml.find("R: !!").unwrap(), yaml.find("T: !!").unwrap());
    format!(
        "{}R: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 1., 0., 0., 0., 1., 0., 0., 0., 2. ]\n{}",
        &yaml[..r],
        &yaml[t..]
    )
}

#[test]
fn bad_calibration_files_name_the_file_and_what_is_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cams = reference();
    let good_toml = toml_file(&cams, 1.0, true);
    let good_yaml = opencv_yaml(&cams[0]);
    let good_xml = opencv_xml(&cams[0]);
    let (cameras_txt, images_txt) = colmap(&cams);
    let (intri, extri) = easymocap(&cams[..3]);
    let cases: Vec<(&str, &str, String, &str)> = vec![
        (
            "truncated XML",
            "cam0.xml",
            good_xml[..good_xml.len() / 2].to_string(),
            "cam0.xml",
        ),
        (
            "a name without its K_",
            "intri.yml",
            intri.replacen("names:\n", "names:\n  - \"cam9\"\n", 1),
            "K_cam9",
        ),
        (
            "truncated TOML",
            "Calib.toml",
            good_toml[..good_toml.len() / 3].to_string(),
            "Calib.toml",
        ),
        (
            "not TOML",
            "Calib.toml",
            "[cam_0\nname = ".into(),
            "not valid TOML",
        ),
        (
            "a 2 × 3 matrix",
            "Calib.toml",
            good_toml.replacen("[ 0.0, 0.0, 1.0,],]", "]", 1),
            "matrix",
        ),
        (
            "NaN in the distortion",
            "cam0.yml",
            {
                // The first distortion coefficient made NaN.
                let at = good_yaml.find("distortion_coefficients").unwrap();
                let (head, tail) = good_yaml.split_at(at);
                let start = tail.find("data: [ ").unwrap() + "data: [ ".len();
                let end = start + tail[start..].find(',').unwrap();
                format!("{head}{}.nan{}", &tail[..start], &tail[end..])
            },
            "distortion_coefficients: matrix data must be finite numbers",
        ),
        (
            "a rotation that is not one",
            "cam0.yml",
            not_a_rotation(&good_yaml),
            "R: not a rotation matrix",
        ),
        (
            "six distortion coefficients",
            "Calib.toml",
            good_toml.replacen("distortions = [ ", "distortions = [ 0.0, ", 1),
            "distortions",
        ),
        (
            "rows × cols against data",
            "cam0.yml",
            good_yaml.replacen("cols: 5", "cols: 4", 1),
            "distortion_coefficients",
        ),
        (
            "no tvec or T",
            "cam0.yml",
            good_yaml[..good_yaml.find("T: !!").unwrap()].to_string(),
            "tvec",
        ),
        (
            "an unknown format",
            "notes.txt",
            "camera one is on the left\n".into(),
            "not a calibration format",
        ),
        (
            "a camera missing from cameras.txt",
            "images.txt",
            images_txt.replacen(" 4 cam3.png", " 9 cam3.png", 1),
            "CAMERA_ID 9 is not in cameras.txt",
        ),
        (
            "a quaternion that is not unit",
            "images.txt",
            scaled_quaternion(&images_txt),
            "unit length",
        ),
        (
            "an unsupported COLMAP model",
            "cameras.txt",
            cameras_txt.replacen("OPENCV_FISHEYE", "THIN_PRISM_FISHEYE", 1),
            "THIN_PRISM_FISHEYE",
        ),
    ];
    assert!(cases.len() >= 10);
    for (what, file, text, expect) in &cases {
        let case = d.join(what.replace(' ', "_"));
        std::fs::create_dir(&case).unwrap();
        let path = case.join(file);
        std::fs::write(&path, text).unwrap();
        let mut files = vec![path.clone()];
        // COLMAP needs both files: the other one good.
        match *file {
            "images.txt" => {
                let p = case.join("cameras.txt");
                std::fs::write(&p, &cameras_txt).unwrap();
                files.push(p);
            }
            "cameras.txt" => {
                let p = case.join("images.txt");
                std::fs::write(&p, &images_txt).unwrap();
                files.push(p);
            }
            "intri.yml" => {
                let p = case.join("extri.yml");
                std::fs::write(&p, &extri).unwrap();
                files.push(p);
            }
            _ => {}
        }
        let out = import(&files, &[], &case.join("rig.toml"));
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{what}: {stderr}");
        assert!(
            stderr.contains(expect),
            "{what}: expected {expect:?} in: {stderr}"
        );
        assert!(!stderr.contains("panicked"), "{what}: {stderr}");
    }
}
