//! The three lens models against OpenCV (`opencv-python-headless` from PyPI): projection
//! (`cv2.projectPoints`, `cv2.fisheye.projectPoints`) and undistortion
//! (`cv2.undistortPoints`, `cv2.fisheye.undistortPoints`, iterated to convergence) of points
//! over the whole image agree with rigtrack's to 0.01 px.

mod common;

use glam::{DAffine3, DVec2, DVec3};
use rig_config::{Intrinsics, LensModel};
use rigtrack::geometry::rotation::rotvec_to_mat3;
use rigtrack::geometry::PinholeCamera;
use serde_json::{json, Value};
use std::process::Command;

const CHECK: &str = r#"
import json, sys
import numpy as np
import cv2
cases = json.load(open(sys.argv[1]))
out = []
crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-15)
for c in cases:
    K = np.array(c["K"], dtype=np.float64)
    rvec = np.array(c["rvec"], dtype=np.float64)
    tvec = np.array(c["tvec"], dtype=np.float64)
    pts = np.array(c["points"], dtype=np.float64).reshape(-1, 1, 3)
    query = np.array(c["query"], dtype=np.float64).reshape(-1, 1, 2)
    f = np.array([K[0][0], K[1][1]])
    if c["model"] == "fisheye":
        D = np.array(c["fisheye_D"], dtype=np.float64)
        px, _ = cv2.fisheye.projectPoints(pts, rvec, tvec, K, D)
        und = cv2.fisheye.undistortPoints(query, K, D, criteria=crit)
    else:
        D = np.array(c["D"], dtype=np.float64)
        px, _ = cv2.projectPoints(pts, rvec, tvec, K, D)
        und = cv2.undistortPoints(query, K, D, criteria=crit)
    px = px.reshape(-1, 2)
    und = und.reshape(-1, 2)
    proj_err = np.abs(px - np.array(c["pixels"])).max()
    und_err = (np.abs(und - np.array(c["normalized"])) * f).max()
    out.append({"model": c["model"], "project_px": float(proj_err), "undistort_px": float(und_err)})
print(json.dumps(out))
"#;

/// A small deterministic generator (no dependency for a test's random numbers).
struct Lcg(u64);

impl Lcg {
    fn unit(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[test]
fn projection_and_undistortion_agree_with_opencv_for_every_lens_model() {
    let Some(python) = common::python_with("cv2", "opencv-python-headless") else {
        return;
    };
    let mut rng = Lcg(12345);
    let mut cases = Vec::new();
    for d in common::lenses() {
        // A fisheye lens sees far wider for the same focal length: a shorter one for it.
        let f = if d.model == LensModel::Fisheye {
            260.0
        } else {
            520.0
        };
        let intrinsics = Intrinsics {
            fx: f,
            fy: f * 1.01,
            cx: 322.5,
            cy: 236.0,
            distortion: d,
        };
        let rvec = DVec3::new(0.3, -0.8, 0.1);
        let tvec = DVec3::new(0.2, -0.1, 4.0);
        let camera = PinholeCamera::new(
            640,
            480,
            intrinsics,
            DAffine3::from_mat3_translation(rotvec_to_mat3(rvec), tvec),
        );
        // World points seen over the whole image (the rays of random pixels, at random depths)
        // and pixels over the whole image for the undistortion.
        let (mut points, mut pixels, mut query, mut normalized) = (vec![], vec![], vec![], vec![]);
        for _ in 0..200 {
            let q = DVec2::new(rng.unit() * 640.0, rng.unit() * 480.0);
            let ray = camera.unproject(q);
            let p = ray.origin + ray.direction * (1.0 + 6.0 * rng.unit());
            let px = camera.project(p).expect("in front of the camera");
            points.push([p.x, p.y, p.z]);
            pixels.push([px.x, px.y]);
            let q = DVec2::new(rng.unit() * 640.0, rng.unit() * 480.0);
            let n = camera.pixel_to_normalized(q);
            query.push([q.x, q.y]);
            normalized.push([n.x, n.y]);
        }
        cases.push(json!({
            "model": d.model.name(),
            "K": [[intrinsics.fx, 0.0, intrinsics.cx], [0.0, intrinsics.fy, intrinsics.cy], [0.0, 0.0, 1.0]],
            "D": [d.k1, d.k2, d.p1, d.p2, d.k3, d.k4, d.k5, d.k6],
            "fisheye_D": [d.k1, d.k2, d.k3, d.k4],
            "rvec": [rvec.x, rvec.y, rvec.z],
            "tvec": [tvec.x, tvec.y, tvec.z],
            "points": points,
            "pixels": pixels,
            "query": query,
            "normalized": normalized,
        }));
    }
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("cases.json");
    std::fs::write(&file, serde_json::to_string(&cases).unwrap()).unwrap();
    let out = Command::new(&python)
        .args(["-c", CHECK])
        .arg(&file)
        .output()
        .unwrap();
    common::assert_succeeded(&out);
    let results: Vec<Value> = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(results.len(), 3);
    for r in &results {
        eprintln!("{r}");
        let (p, u) = (
            r["project_px"].as_f64().unwrap(),
            r["undistort_px"].as_f64().unwrap(),
        );
        assert!(p <= 0.01, "projection differs from OpenCV's by {p} px: {r}");
        assert!(
            u <= 0.01,
            "undistortion differs from OpenCV's by {u} px: {r}"
        );
    }
}

#[test]
fn rig_files_carry_the_lens_model_into_the_camera() {
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/rigs/valid-two-cameras.toml"),
    )
    .unwrap()
    .replace(
        "intrinsics = { fx = 480, fy = 480, cx = 320, cy = 240 }",
        "intrinsics = { fx = 480, fy = 480, cx = 320, cy = 240, model = \"rational\", k1 = 0.8, k2 = -0.3, p1 = 0.001, p2 = -0.0015, k3 = 0.05, k4 = 1.1, k5 = -0.2, k6 = 0.08 }",
    )
    .replace(
        "cy = 240.0\n",
        "cy = 240.0\nmodel = \"fisheye\"\nk1 = -0.02\nk2 = 0.01\nk3 = -0.004\nk4 = 0.001\n",
    );
    let rig = rig_config::parse_rig(&text, "rig.toml", std::path::Path::new(".")).unwrap();
    let lenses = common::lenses();
    for (camera, expected) in rig.cameras.iter().zip([&lenses[1], &lenses[2]]) {
        assert_eq!(&camera.intrinsics.distortion, expected, "{}", camera.id);
        // The rig's camera projects through its lens: a point off the axis lands where the
        // model puts it.
        let cam = PinholeCamera::from_rig(camera);
        let p = cam
            .camera_to_world
            .transform_point3(DVec3::new(0.4, -0.3, 1.0));
        let (xd, yd) = expected.apply(0.4, -0.3);
        let px = cam.project(p).unwrap();
        assert!((px - DVec2::new(480.0 * xd + 320.0, 480.0 * yd + 240.0)).length() < 1e-9);
    }
}
