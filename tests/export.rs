//! C3D and TRC files of a real run, read back by programs we did not write: the `c3d` package
//! (PyPI) for the C3D file and a plain TRC parser (below, from OpenSim's format description)
//! for the TRC. Frame count, rate, labels and coordinates must match the run's JSON lines
//! within 0.1 mm (the joint centres recomputed from each pose's values on the rig's body
//! model, with actor calibration off so the model is the rig file's).
//!
//! Needs python3 with `c3d` (and numpy): `RIGTRACK_PYTHON` names the interpreter (CI makes a
//! venv); without one the C3D half says so and is skipped, unless `RIGTRACK_REQUIRE_PYTHON`.

mod common;

use glam::DVec3;
use rigtrack::body::kinematics::forward_kinematics;
use rigtrack::body::{Pose, MAX_JOINTS};
use serde_json::Value;
use std::path::Path;
use std::process::Command;

/// The default rig with actor calibration off (the tracker's model stays the rig file's, so
/// the test can rebuild it) and ten frame sets of garbage from every camera, which lose the
/// track: LOST sets, whose markers the files must leave out (the initialisation has a pose
/// from its first frame set on).
fn rig_text() -> String {
    let rig =
        rig_config::DEFAULT_RIG_TOML.replacen("[subject]\n", "[subject]\ncalibrate = false\n", 1);
    assert!(
        rig.contains("\ncorrupt = []"),
        "the default rig's corrupt key moved"
    );
    rig.replacen("\ncorrupt = []", "\ncorrupt = [\"all:100-109:garbage\"]", 1)
}

/// The poses of a JSON-lines file: status and values.
fn poses(path: &Path) -> Vec<(String, Vec<f64>)> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str::<Value>(l).unwrap())
        .filter(|m| m["type"] == "pose")
        .map(|m| {
            let dofs = m["dofs"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            (m["status"].as_str().unwrap().to_string(), dofs)
        })
        .collect()
}

/// A TRC file as OpenSim describes it: rate and counts on line 3, names on line 4 (each over
/// three columns), coordinates from line 6; empty cells are missing markers.
struct Trc {
    rate: f64,
    frames: usize,
    units: String,
    labels: Vec<String>,
    rows: Vec<Vec<Option<f64>>>,
}

fn parse_trc(text: &str) -> Trc {
    let lines: Vec<&str> = text.lines().collect();
    assert!(
        lines[0].starts_with("PathFileType\t4\t(X/Y/Z)"),
        "{}",
        lines[0]
    );
    let header: Vec<&str> = lines[2].split('\t').collect();
    let labels: Vec<String> = lines[3]
        .split('\t')
        .skip(2)
        .filter(|s| !s.is_empty())
        .map(str::to_string)
        .collect();
    assert_eq!(header[3].parse::<usize>().unwrap(), labels.len());
    let rows = lines[5..]
        .iter()
        .filter(|l| !l.is_empty())
        .map(|l| {
            l.split('\t')
                .map(|c| (!c.is_empty()).then(|| c.parse::<f64>().unwrap()))
                .collect()
        })
        .collect();
    Trc {
        rate: header[0].parse().unwrap(),
        frames: header[2].parse().unwrap(),
        units: header[4].to_string(),
        labels,
        rows,
    }
}

#[test]
fn c3d_and_trc_of_a_run_read_back_as_the_run_sent_it() {
    let dir = tempfile::tempdir().unwrap();
    let rig = dir.path().join("rig.toml");
    std::fs::write(&rig, rig_text()).unwrap();
    let (c3d, trc, jsonl) = (
        dir.path().join("run.c3d"),
        dir.path().join("run.trc"),
        dir.path().join("run.jsonl"),
    );
    let out = Command::new(env!("CARGO_BIN_EXE_rigtrack"))
        .args(["run", "--frames", "300", "--replay-speed", "max", "--rig"])
        .arg(&rig)
        .arg("--record-c3d")
        .arg(&c3d)
        .arg("--record-trc")
        .arg(&trc)
        .arg("--output")
        .arg(format!("jsonl:{}", jsonl.display()))
        .output()
        .unwrap();
    common::assert_succeeded(&out);

    // What the run sent, and the points it implies on the rig's body model.
    let parsed = rig_config::parse_rig(&rig_text(), "rig.toml", dir.path()).unwrap();
    let tracker = rigtrack::track::Tracker::new(&parsed).unwrap();
    let model = tracker.model();
    let sent = poses(&jsonl);
    assert_eq!(sent.len(), 300);
    let joints = model.skeleton.joints().len();
    let expected: Vec<Option<Vec<DVec3>>> = sent
        .iter()
        .map(|(status, dofs)| {
            (status != "Lost").then(|| {
                let mut pose = Pose::zero(&model.skeleton);
                pose.values_mut()[..dofs.len()].copy_from_slice(dofs);
                let mut frames = [glam::DAffine3::IDENTITY; MAX_JOINTS];
                forward_kinematics(&model.skeleton, &pose, &mut frames);
                frames[..joints]
                    .iter()
                    .map(|f| f.translation * 1000.0)
                    .collect()
            })
        })
        .collect();
    let lost = expected.iter().filter(|e| e.is_none()).count();
    assert!(
        lost > 0 && lost < 30,
        "some LOST sets to check the missing markers: {lost}"
    );

    // TRC, by the plain parser.
    let t = parse_trc(&std::fs::read_to_string(&trc).unwrap());
    assert_eq!((t.frames, t.rows.len()), (300, 300));
    assert_eq!(t.rate, 60.0);
    assert_eq!(t.units, "mm");
    let names: Vec<&str> = model
        .skeleton
        .joints()
        .iter()
        .map(|j| j.name.as_str())
        .collect();
    assert_eq!(
        &t.labels[..joints],
        &names[..],
        "joint centres first, by joint name"
    );
    assert!(
        t.labels.len() > joints,
        "virtual markers after them: {:?}",
        t.labels
    );
    for (i, (row, exp)) in t.rows.iter().zip(&expected).enumerate() {
        assert_eq!(row[0], Some(i as f64 + 1.0));
        assert!((row[1].unwrap() - i as f64 / 60.0).abs() < 1e-6);
        match exp {
            Some(points) => {
                for (k, p) in points.iter().enumerate() {
                    let got = DVec3::new(
                        row[2 + 3 * k].unwrap(),
                        row[3 + 3 * k].unwrap(),
                        row[4 + 3 * k].unwrap(),
                    );
                    assert!(
                        (got - *p).length() < 0.1,
                        "frame {i} {}: {got} vs {p}",
                        t.labels[k]
                    );
                }
            }
            None => assert!(
                row[2..].iter().all(Option::is_none),
                "LOST frame {i}: missing"
            ),
        }
    }

    // C3D, by the `c3d` package.
    let Some(python) = common::python_with("c3d", "c3d") else {
        return;
    };
    let script = r#"
import json, sys, warnings
warnings.simplefilter("ignore")
import c3d
with open(sys.argv[1], "rb") as f:
    r = c3d.Reader(f)
    frames = [[[float(v) for v in p[:4]] for p in points] for _, points, _ in r.read_frames()]
    print(json.dumps({"rate": float(r.point_rate), "labels": [l.strip() for l in r.point_labels],
                      "units": r.get("POINT:UNITS").string_value.strip(), "frames": frames}))
"#;
    let out = Command::new(&python)
        .args(["-c", script])
        .arg(&c3d)
        .output()
        .unwrap();
    common::assert_succeeded(&out);
    let read: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(read["rate"], 60.0);
    assert_eq!(read["units"], "mm");
    let labels: Vec<&str> = read["labels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l.as_str().unwrap())
        .collect();
    assert_eq!(
        labels,
        t.labels.iter().map(String::as_str).collect::<Vec<_>>()
    );
    let frames = read["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 300);
    for (i, (frame, exp)) in frames.iter().zip(&expected).enumerate() {
        let points = frame.as_array().unwrap();
        match exp {
            Some(exp) => {
                for (k, p) in exp.iter().enumerate() {
                    let v: Vec<f64> = points[k]
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|x| x.as_f64().unwrap())
                        .collect();
                    assert!(v[3] >= 0.0, "frame {i} {}: measured", labels[k]);
                    let got = DVec3::new(v[0], v[1], v[2]);
                    assert!(
                        (got - *p).length() < 0.1,
                        "frame {i} {}: {got} vs {p}",
                        labels[k]
                    );
                }
            }
            None => {
                for p in points {
                    assert_eq!(p[3], -1.0, "LOST frame {i}: the point is flagged invalid");
                }
            }
        }
    }
}

#[test]
fn a_record_file_that_cannot_be_written_stops_the_run_before_it_starts() {
    let dir = tempfile::tempdir().unwrap();
    for (flag, path, says) in [
        (
            "--record-c3d",
            dir.path().join("no-such-dir/run.c3d"),
            "does not exist",
        ),
        (
            "--record-trc",
            dir.path().join("no-such-dir/run.trc"),
            "does not exist",
        ),
        (
            "--record-c3d",
            dir.path().join("run.txt"),
            "must end in .c3d",
        ),
    ] {
        let started = std::time::Instant::now();
        let out = Command::new(env!("CARGO_BIN_EXE_rigtrack"))
            .args([
                "run",
                "--frames",
                "600",
                "--replay-speed",
                "max",
                "--output",
                "none",
            ])
            .arg(flag)
            .arg(&path)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{err}");
        assert!(
            err.contains(says) && err.contains(&*path.to_string_lossy()),
            "{err}"
        );
        assert!(
            !err.contains("frame sets"),
            "stopped before tracking ({:?}): {err}",
            started.elapsed()
        );
    }
}
