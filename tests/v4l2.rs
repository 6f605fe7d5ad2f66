//! The V4L2 backend as far as a machine without cameras allows (a real kernel device is
//! exercised in the vivid VM harness): the real `v4l` code paths run against a missing node,
//! a node that is not a V4L2 device (the kernel answers ENOTTY), and an empty device list, and
//! every failure names the camera and the device and says what to do.

use std::process::Command;

fn rigtrack() -> Command {
    Command::new(env!("CARGO_BIN_EXE_rigtrack"))
}

/// The lab template rig with its four cameras on `device`.
fn rig_on(dir: &std::path::Path, device: &str) -> std::path::PathBuf {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/rig-config/rigs/lab-v4l2-4cam.toml"
    ))
    .expect("the lab template")
    .replace("/dev/video0", device);
    let path = dir.join("lab.toml");
    std::fs::write(&path, text).expect("rig written");
    path
}

fn run_fails_with(device: &str, expected: &str) {
    let dir = tempfile::tempdir().expect("temp dir");
    let rig = rig_on(dir.path(), device);
    let out = rigtrack()
        .args(["run", "--frames", "1", "--rig"])
        .arg(&rig)
        .output()
        .expect("rigtrack runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains(&format!("camera cam0: {device}:")),
        "names the camera and device: {stderr}"
    );
    assert!(stderr.contains(expected), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn a_missing_device_node_is_named_with_what_to_do() {
    run_fails_with("/dev/video-that-is-not-there", "no such device node");
}

#[test]
fn a_node_that_is_not_a_v4l2_device_is_refused() {
    // /dev/null takes the v4l crate's open and answers its VIDIOC_QUERYCAP with ENOTTY.
    run_fails_with("/dev/null", "not a V4L2 device");
}

#[test]
fn devices_lists_what_the_kernel_has_or_says_there_is_none() {
    let out = rigtrack().arg("devices").output().expect("rigtrack runs");
    assert!(out.status.success());
    let stdout = String::from_utf8_lossy(&out.stdout);
    let has_nodes = std::fs::read_dir("/sys/class/video4linux")
        .map(|d| d.count() > 0)
        .unwrap_or(false);
    if has_nodes {
        assert!(stdout.contains("/dev/video"), "{stdout}");
    } else {
        assert!(stdout.contains("no V4L2 devices"), "{stdout}");
    }
}
