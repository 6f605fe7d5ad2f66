//! ROS 2 output (`ros2:NAMESPACE`) checked by an independent DDS subscriber: the cyclonedds
//! package (PyPI, Eclipse Cyclone DDS; no ROS install) in `tests/ros2_receiver.py`, with the
//! JointState and TFMessage types declared there from their ROS definitions. A real run's poses
//! arrive as JointState messages with the DoF names and the values the run sent (its JSON
//! lines), stamped on the system clock, and its frames on /tf in REP 103's z-up world.
//!
//! Needs python3 with cyclonedds: `RIGTRACK_PYTHON` names the interpreter (CI makes a venv);
//! without one the test says so and skips, unless `RIGTRACK_REQUIRE_PYTHON` is set (CI).

mod common;

use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

fn python() -> Option<String> {
    common::python_with("cyclonedds", "cyclonedds")
}

#[test]
fn a_dds_subscriber_receives_the_runs_joint_states_and_frames() {
    let Some(python) = python() else { return };
    // A domain of its own, so parallel runs on this machine do not hear each other.
    let domain = 100 + std::process::id() % 100;
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/ros2_receiver.py");
    let mut receiver = Command::new(&python)
        .arg(script)
        .args([domain.to_string().as_str(), "/rigtrack", "4", "120"])
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("the subscriber starts");
    let mut out = BufReader::new(receiver.stdout.take().unwrap());
    let mut ready = String::new();
    out.read_line(&mut ready).unwrap();
    assert_eq!(ready.trim(), "ready");
    let lines = std::thread::spawn(move || out.lines().map_while(Result::ok).collect::<Vec<_>>());

    let dir = tempfile::tempdir().unwrap();
    let jsonl = dir.path().join("poses.jsonl");
    let before = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_secs_f64();
    let mut run = Command::new(env!("CARGO_BIN_EXE_rigtrack"))
        .args([
            "run",
            "--frames",
            "300",
            "--output",
            "ros2:/rigtrack",
            "--output",
        ])
        .arg(format!("jsonl:{}", jsonl.display()))
        .env("ROS_DOMAIN_ID", domain.to_string())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("rigtrack runs");
    let Some(status) = common::wait_within(&mut run, Duration::from_secs(120)) else {
        let _ = receiver.kill();
        let _ = receiver.wait();
        panic!("the run did not end within 120 s");
    };
    let after = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_secs_f64();
    let run_out = run.wait_with_output().unwrap();
    assert!(
        status.success(),
        "{}",
        String::from_utf8_lossy(&run_out.stderr)
    );
    // The subscriber stops 4 s after the last message; stop it anyway after 60 s.
    let _ = common::wait_within(&mut receiver, Duration::from_secs(60));
    let received: Vec<Value> = lines
        .join()
        .unwrap()
        .iter()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();

    // What the run sent: LOST sets publish no JointState (their values must not be used).
    let sent: Vec<Value> = std::fs::read_to_string(&jsonl)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str::<Value>(l).unwrap())
        .filter(|m| m["type"] == "pose")
        .collect();
    assert_eq!(sent.len(), 300);
    let fitted: Vec<&Value> = sent.iter().filter(|m| m["status"] != "Lost").collect();
    let dofs = |m: &Value| -> Vec<f64> {
        m["dofs"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect()
    };
    let states: Vec<&Value> = received
        .iter()
        .filter_map(|m| m.get("joint_state"))
        .collect();
    let names: Vec<String> = rigtrack::body::nominal_humanoid()
        .unwrap()
        .skeleton
        .dof_names()
        .to_vec();
    let mut next = 0;
    let mut last_stamp = 0.0;
    let mut first_heard = None;
    // The sent poses' indices the JointStates match, in order.
    let mut heard = Vec::new();
    for s in &states {
        let got_names: Vec<&str> = s["name"]
            .as_array()
            .unwrap()
            .iter()
            .map(|n| n.as_str().unwrap())
            .collect();
        assert_eq!(got_names, names, "the DoF names, in the pose link's order");
        let position: Vec<f64> = s["position"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        // In order: the next sent pose with these values (some may have been missed).
        let at = fitted[next..]
            .iter()
            .position(|m| {
                let d = dofs(m);
                d.len() == position.len()
                    && d.iter().zip(&position).all(|(a, b)| (a - b).abs() < 1e-5)
            })
            .unwrap_or_else(|| panic!("a JointState the run did not send: {position:?}"));
        first_heard.get_or_insert(next + at);
        heard.push(next + at);
        next += at + 1;
        let stamp = s["stamp"][0].as_f64().unwrap() + s["stamp"][1].as_f64().unwrap() * 1e-9;
        assert!(
            stamp > before - 5.0 && stamp < after + 1.0,
            "stamped on the system clock during the run: {stamp} not in {before}..{after}"
        );
        // Stamps rise: one pose per frame set, in order (late frames for a slot the drop
        // timer predicted are passed over).
        assert!(
            stamp > last_stamp,
            "stamps rise: {stamp} after {last_stamp}"
        );
        last_stamp = stamp;
    }

    // DDS delivers nothing before the subscriber and the run have discovered each other (a
    // volatile topic keeps no history): poses published in the first moments are lost by
    // design. Discovery must take under a second (60 frame sets). It is not one instant: the
    // first pose may get through before the reliable match is complete both ways, and the
    // next few be lost (CI, and this machine 2 runs in 3: pose 0 heard, poses 1–7 not). Half
    // a second after the first pose heard (MATCH_SETS), next to nothing may be lost.
    const MATCH_SETS: usize = 30;
    let first = first_heard.expect("at least one JointState");
    let settled = first + MATCH_SETS;
    let published = fitted.len().saturating_sub(settled);
    let received_settled = heard.iter().filter(|&&k| k >= settled).count();
    eprintln!(
        "{} of {} frame sets had a pose; the first JointState received was pose {first}; {} \
         received in all; {received_settled} of the {published} published from pose {settled} on",
        fitted.len(),
        sent.len(),
        states.len()
    );
    assert!(first < 60, "discovery took {first} frame sets");
    assert!(
        published >= 200,
        "only {published} poses after the match settled"
    );
    assert!(
        received_settled as f64 >= 0.97 * published as f64,
        "{received_settled} JointState received of {published} published once the match settled"
    );

    // /tf: every joint's frame, the root's in `world` (z up: rigtrack's (x, y, z) is
    // (x, −z, y) there).
    let tfs: Vec<&Value> = received.iter().filter_map(|m| m.get("tf")).collect();
    assert!(
        tfs.len() as f64 >= 0.97 * published as f64,
        "{} TF messages",
        tfs.len()
    );
    let roots: Vec<[f64; 3]> = fitted
        .iter()
        .map(|m| {
            let p = &m["root_position"];
            let v = |i: usize| p[i].as_f64().unwrap();
            [v(0), -v(2), v(1)]
        })
        .collect();
    for tf in &tfs {
        let frames = tf.as_array().unwrap();
        assert_eq!(frames.len(), 15, "one transform per joint");
        let root = &frames[0];
        assert_eq!(root[0], "world");
        assert_eq!(root[1], "rigtrack/root");
        let t: Vec<f64> = root[2]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert!(
            roots
                .iter()
                .any(|r| (0..3).all(|k| (r[k] - t[k]).abs() < 1e-5)),
            "the root's frame is a sent pose's, z up: {t:?}"
        );
        let knee = frames
            .iter()
            .find(|f| f[1] == "rigtrack/left_knee")
            .expect("the left knee's frame");
        assert_eq!(knee[0], "rigtrack/left_hip");
    }
}
