//! The commands a lab engineer runs, end to end through the real binary on a small simulated
//! rig: record a few frames, replay the recording through `segment` with ground truth, preview,
//! and the errors a person sees for a bad argument.

mod common;

use std::path::Path;
use std::process::Command;

fn rigtrack() -> Command {
    Command::new(env!("CARGO_BIN_EXE_rigtrack"))
}

/// A 2-camera 320x240 version of the default rig with 3 empty frames, written to `dir`.
fn small_rig(dir: &Path) -> std::path::PathBuf {
    let text = common::small_rig_text("empty_frames = 3\n", "YUYV")
        .replace("[output]", "[segmentation]\nlearn_frames = 3\n\n[output]");
    let path = dir.join("small.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn record_then_segment_the_recording_with_ground_truth() {
    let dir = tempfile::tempdir().unwrap();
    let rig = small_rig(dir.path());
    let rec = dir.path().join("rec");
    let out = rigtrack()
        .args(["record", "--rig"])
        .arg(&rig)
        .arg("--out")
        .arg(&rec)
        .args(["--frames", "8", "--duration", "1"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("recorded 8 frame sets from 2 cameras"),
        "{stdout}"
    );
    let check = rigtrack()
        .arg("check-rig")
        .arg(rec.join("rig.toml"))
        .output()
        .unwrap();
    assert_eq!(
        check.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&check.stderr)
    );

    let masks = dir.path().join("masks");
    let out = rigtrack()
        .args(["segment", "--rig"])
        .arg(rec.join("rig.toml"))
        .arg("--out")
        .arg(&masks)
        .args(["--frames", "5", "--refine", "true"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("cam0: 5 frames, fast mask F1"), "{stdout}");
    assert!(stdout.contains("refined F1"), "{stdout}");
    // Frames 3..7 have the subject (3 empty frames learned the background).
    for seq in 3..8 {
        assert!(
            masks.join("cam1").join(format!("{seq:06}.png")).exists(),
            "mask {seq}"
        );
    }
}

#[test]
fn preview_writes_one_picture_per_camera_and_bad_arguments_are_explained() {
    let dir = tempfile::tempdir().unwrap();
    let rig = small_rig(dir.path());
    let out = rigtrack()
        .args(["preview", "--rig"])
        .arg(&rig)
        .arg("--out")
        .arg(dir.path().join("p"))
        .args(["--frame", "5", "--scale", "0.5", "--duration", "1"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let img = image::open(dir.path().join("p/cam1.png")).unwrap();
    assert_eq!((img.width(), img.height()), (160, 120));

    let out = rigtrack()
        .args(["preview", "--rig"])
        .arg(&rig)
        .arg("--out")
        .arg(dir.path().join("q"))
        .args(["--frame", "100000", "--duration", "1"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("end of stream"));

    let out = rigtrack()
        .args(["record", "--rig"])
        .arg(&rig)
        .arg("--out")
        .arg(dir.path().join("r"))
        .args(["--motion", "no/such.bvh"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("no/such.bvh:0: cannot read the BVH file"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let out = rigtrack()
        .args([
            "stream",
            "--output",
            "serial:/dev/ttyUSB9@115200",
            "--frames",
            "1",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("115200 baud cannot carry 60 poses/s"));
}
