//! VMC output (`vmc:HOST:PORT`) checked by a receiver that is not ours: `tests/vmc_receiver.py`
//! decodes every datagram with python-osc (PyPI) on 127.0.0.1. A real run's frame sets each
//! arrive as one bundle with Unity's bone names, and a known pose decodes to the rotations
//! Unity's conventions give it (worked out here by hand, not by the sender's code).
//!
//! Needs python3 with python-osc: `RIGTRACK_PYTHON` names the interpreter (CI makes a venv);
//! without one the tests say so and skip, unless `RIGTRACK_REQUIRE_PYTHON` is set (CI).

mod common;

use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

fn python() -> Option<String> {
    common::python_with("pythonosc", "python-osc")
}

/// The receiver, started, with its port; its output is read as it comes (a full pipe would
/// stall it and its socket would drop datagrams).
struct Receiver {
    child: Child,
    port: u16,
    lines: std::thread::JoinHandle<Vec<String>>,
}

impl Receiver {
    fn start(python: &str, idle_s: f64) -> Self {
        let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/vmc_receiver.py");
        let mut child = Command::new(python)
            .arg(script)
            .arg(idle_s.to_string())
            .arg("120")
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("the receiver starts");
        let mut out = BufReader::new(child.stdout.take().unwrap());
        let mut first = String::new();
        out.read_line(&mut first).unwrap();
        let port = first.trim().parse().expect("the receiver prints its port");
        let lines = std::thread::spawn(move || out.lines().map_while(Result::ok).collect());
        Receiver { child, port, lines }
    }

    /// Every bundle it decoded, once it has stopped (idle) or been stopped after `limit`.
    fn bundles(mut self, limit: Duration) -> Vec<Value> {
        // Stopped by its idle timeout, or killed after `limit`: its output is read either way.
        let _ = common::wait_within(&mut self.child, limit);
        let lines = self.lines.join().unwrap();
        lines
            .iter()
            .map(|l| serde_json::from_str(l.trim()).expect("a JSON line"))
            .collect()
    }
}

const UNITY_BONES: [&str; 17] = [
    "Hips",
    "Spine",
    "Chest",
    "Neck",
    "Head",
    "LeftUpperArm",
    "LeftLowerArm",
    "LeftHand",
    "RightUpperArm",
    "RightLowerArm",
    "RightHand",
    "LeftUpperLeg",
    "LeftLowerLeg",
    "LeftFoot",
    "RightUpperLeg",
    "RightLowerLeg",
    "RightFoot",
];

#[test]
fn every_frame_set_of_a_run_arrives_as_one_bundle_with_unitys_bones() {
    let Some(python) = python() else { return };
    let receiver = Receiver::start(&python, 3.0);
    let mut run = Command::new(env!("CARGO_BIN_EXE_rigtrack"))
        .args(["run", "--frames", "300", "--output"])
        .arg(format!("vmc:127.0.0.1:{}", receiver.port))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("rigtrack runs");
    let status =
        common::wait_within(&mut run, Duration::from_secs(120)).expect("the run ends within 120 s");
    let out = run.wait_with_output().unwrap();
    assert!(status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let bundles = receiver.bundles(Duration::from_secs(30));
    assert_eq!(bundles.len(), 300, "one datagram per frame set");
    let mut with_bones = 0;
    for b in &bundles {
        assert_eq!(b["bundle"], true, "{b}");
        assert!(b["t"].is_number(), "every bundle has /VMC/Ext/T: {b}");
        let ok = b["ok"].as_array().expect("/VMC/Ext/OK");
        assert_eq!(ok[0], 1, "loaded");
        assert!(b.get("other").is_none(), "only VMC addresses: {b}");
        let bones = b["bones"].as_object().unwrap();
        if !bones.is_empty() {
            with_bones += 1;
            let mut names: Vec<&str> = bones.keys().map(String::as_str).collect();
            names.sort_unstable();
            let mut expected = UNITY_BONES.to_vec();
            expected.sort_unstable();
            assert_eq!(names, expected, "Unity's HumanBodyBones names");
            assert_eq!(b["root"][0], "root");
            for values in bones.values() {
                let v: Vec<f64> = values
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap())
                    .collect();
                assert_eq!(v.len(), 7);
                let norm = (v[3] * v[3] + v[4] * v[4] + v[5] * v[5] + v[6] * v[6]).sqrt();
                assert!((norm - 1.0).abs() < 1e-4, "a unit quaternion: {v:?}");
            }
        } else {
            assert_eq!(ok[3], 0, "no bones only while the track is lost: {b}");
        }
    }
    assert!(with_bones > 250, "bones in {with_bones} of 300 bundles");
    // The sender's time moves on, a frame period apart on average.
    let (t0, t1) = (
        bundles[0]["t"].as_f64().unwrap(),
        bundles[299]["t"].as_f64().unwrap(),
    );
    assert!(
        (t1 - t0 - 299.0 / 60.0).abs() < 0.5,
        "T from {t0} to {t1} s over 300 sets at 60 fps"
    );
}

fn close(got: &Value, expected: [f64; 7], what: &str) {
    let v: Vec<f64> = got
        .as_array()
        .unwrap_or_else(|| panic!("{what} missing"))
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    for (g, e) in v.iter().zip(expected) {
        assert!(
            (g - e).abs() < 1e-5,
            "{what}: got {v:?}, expected {expected:?}"
        );
    }
}

#[test]
fn a_known_pose_decodes_to_unitys_rotations() {
    use rigtrack::output::{hello_for, pose_record, Outputs, PoseInfo};
    let Some(python) = python() else { return };
    let receiver = Receiver::start(&python, 1.5);
    let model = rigtrack::body::nominal_humanoid().unwrap();
    let sk = &model.skeleton;
    let mut pose = rigtrack::body::Pose::zero(sk);
    // The body at (1, 0.9, 2) m, turned 90° to its left (about +y, right-handed), the right
    // knee bent 60° (flexion is negative in rigtrack's convention).
    pose.values_mut()[..3].copy_from_slice(&[1.0, 0.9, 2.0]);
    pose.set_root_rotation(glam::DVec3::new(0.0, std::f64::consts::FRAC_PI_2, 0.0));
    let knee = sk.dof_start_of("right_knee").unwrap();
    pose.values_mut()[knee] = -std::f64::consts::FRAC_PI_3;
    let info = PoseInfo {
        seq: 0,
        capture_us: 1_000_000,
        emit_us: 1_004_000,
        status: firmware_host::PoseStatus::Tracked,
        views_used: 4,
        icp_iterations: 5,
        residual: 1.0,
    };
    let outputs = Outputs::start(
        &[rig_config::OutputSink::Vmc {
            host: "127.0.0.1".into(),
            port: receiver.port,
        }],
        sk,
        &hello_for(sk, 60.0),
        4,
        Duration::from_secs(1),
        0,
        &rigtrack::clock::system_clock(),
    )
    .unwrap();
    outputs.send(&pose_record(&pose, &info), None);
    outputs.close();
    let bundles = receiver.bundles(Duration::from_secs(30));
    assert_eq!(bundles.len(), 1);
    let bones = &bundles[0]["bones"];
    let (s45, s30, c30) = (std::f64::consts::FRAC_1_SQRT_2, 0.5, 3f64.sqrt() / 2.0);
    // Unity is left-handed with the avatar facing +z, its right at +x; rigtrack's body faces
    // +x with its right at +z. A point's x and z swap: (1, 0.9, 2) is (2, 0.9, 1) in Unity.
    // Turning left is a negative rotation about Unity's +y: (x, y, z, w) = (0, −sin 45°, 0,
    // cos 45°).
    close(&bones["Hips"], [2.0, 0.9, 1.0, 0.0, -s45, 0.0, s45], "Hips");
    // A knee bending (the shank swinging back, −z in Unity) is a positive rotation about the
    // avatar's right, Unity's +x: (sin 30°, 0, 0, cos 30°).
    let lower = bones["RightLowerLeg"].as_array().unwrap();
    close(
        &Value::Array(lower.clone()),
        [
            lower[0].as_f64().unwrap(),
            lower[1].as_f64().unwrap(),
            lower[2].as_f64().unwrap(),
            s30,
            0.0,
            0.0,
            c30,
        ],
        "RightLowerLeg",
    );
    let straight = bones["LeftLowerLeg"].as_array().unwrap();
    assert!(
        (straight[6].as_f64().unwrap() - 1.0).abs() < 1e-6,
        "the left knee straight"
    );
    // rigtrack's arms hang at rest where the T pose holds them out: the right upper arm turned
    // from Unity's +x down to −y is −90° about +z; the left one, from −x, +90°.
    let arm = |name: &str| bones[name].as_array().unwrap()[3..].to_vec();
    let q = arm("RightUpperArm");
    assert!(
        (q[2].as_f64().unwrap() + s45).abs() < 1e-5 && (q[3].as_f64().unwrap() - s45).abs() < 1e-5,
        "{q:?}"
    );
    let q = arm("LeftUpperArm");
    assert!(
        (q[2].as_f64().unwrap() - s45).abs() < 1e-5 && (q[3].as_f64().unwrap() - s45).abs() < 1e-5,
        "{q:?}"
    );
    // The forearm hangs in line with the upper arm: no rotation of its own.
    let q = arm("RightLowerArm");
    assert!((q[3].as_f64().unwrap() - 1.0).abs() < 1e-6, "{q:?}");
}
