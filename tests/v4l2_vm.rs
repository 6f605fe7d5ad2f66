//! The V4L2 backend against a real kernel driver: runs `tests/v4l2-vm/run.sh`, which boots a
//! QEMU VM with Linux's vivid driver and runs rigtrack's device, capture, drop, loop, QBUF-error
//! and disconnect tests inside it (see that script and the README), and the loopback replay:
//! a recording of the simulated rig streamed into vivid's outputs, captured back and tracked
//! live. Here the live poses are compared with the poses tracked from the recording's files,
//! frame set by frame set, the frame sets identified by content (`--frame-log` CRCs).
//!
//! It needs qemu-system-x86, busybox-static, cpio and v4l-utils, which `.ci/run` installs (and
//! sets RIGTRACK_REQUIRE_VM=1, so a missing tool fails CI). Elsewhere, without those tools, the
//! test says what to install and passes without running.

use rigtrack::body::{humanoid, Pose};
use rigtrack::eval::metrics::{frame_errors, MetricJoints};
use std::collections::HashMap;
use std::process::Command;

/// The lines the guest printed of `file` (`RIGTRACK-VM DATA file LINE`).
fn data_lines<'a>(stdout: &'a str, file: &str) -> Vec<&'a str> {
    let prefix = format!("RIGTRACK-VM DATA {file} ");
    stdout
        .lines()
        .filter_map(|l| l.strip_prefix(prefix.as_str()))
        .collect()
}

/// A frame log's rows: seq → (status, the cameras' CRCs joined).
fn frame_log(lines: &[&str]) -> HashMap<u64, (String, String)> {
    lines
        .iter()
        .skip(1)
        .filter_map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let seq = f.first()?.parse().ok()?;
            Some((seq, (f.get(2)?.to_string(), f[3..].join(","))))
        })
        .collect()
}

/// A JSON-lines pose stream's poses by seq.
fn poses(lines: &[&str]) -> HashMap<u64, Pose> {
    lines
        .iter()
        .filter_map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).ok()?;
            (v["type"] == "pose").then_some(())?;
            let dofs: Vec<f64> = v["dofs"]
                .as_array()?
                .iter()
                .filter_map(|d| d.as_f64())
                .collect();
            Some((v["seq"].as_u64()?, Pose::from_values(&dofs)?))
        })
        .collect()
}

/// How the live poses from the loopback compare with the poses tracked from the files.
#[derive(Debug)]
struct Agreement {
    /// Live poses compared (tracked from frames that are one recorded frame set, and that set
    /// tracked from the files too).
    compared: usize,
    /// Joint positions, live against file, millimetres: median and worst.
    median_mm: f64,
    worst_mm: f64,
    /// Knee angles, live against file, degrees, mean of both knees.
    knee_deg: f64,
}

/// Live poses against the poses tracked from the recording's files, for every live pose whose
/// frames are one recorded frame set on every camera.
fn compare_loopback(stdout: &str) -> Agreement {
    let repo = env!("CARGO_MANIFEST_DIR");
    let rig = rig_config::load_rig(std::path::Path::new(&format!(
        "{repo}/tests/v4l2-vm/rigs/vivid-loop-2cam.toml"
    )))
    .expect("the loopback rig loads");
    let model = humanoid(&rig.subject).expect("the model builds");
    let joints = MetricJoints::of(&model).expect("knees and elbows");
    let file_log = frame_log(&data_lines(stdout, "file.csv"));
    let live_log = frame_log(&data_lines(stdout, "live.csv"));
    let file_poses = poses(&data_lines(stdout, "file.jsonl"));
    let live_poses = poses(&data_lines(stdout, "live.jsonl"));
    let by_frames: HashMap<&str, u64> = file_log
        .iter()
        .map(|(seq, (_, crcs))| (crcs.as_str(), *seq))
        .collect();
    let mut apart = Vec::new();
    let mut knee = 0.0;
    for (seq, (status, crcs)) in &live_log {
        let Some(file_seq) = by_frames.get(crcs.as_str()) else {
            continue;
        };
        if status != "Tracked" || file_log[file_seq].0 != "Tracked" {
            continue;
        }
        let (Some(live), Some(file)) = (live_poses.get(seq), file_poses.get(file_seq)) else {
            continue;
        };
        let e = frame_errors(&model, &model, &joints, live, file);
        apart.push(e.mpjpe_mm);
        knee += (e.knee_deg[0] + e.knee_deg[1]) / 2.0;
    }
    apart.sort_by(f64::total_cmp);
    let n = apart.len().max(1) as f64;
    Agreement {
        compared: apart.len(),
        median_mm: apart.get(apart.len() / 2).copied().unwrap_or(f64::NAN),
        worst_mm: apart.last().copied().unwrap_or(f64::NAN),
        knee_deg: knee / n,
    }
}

fn have(tool: &str) -> bool {
    Command::new("sh")
        .args(["-c", &format!("command -v {tool}")])
        .output()
        .is_ok_and(|o| o.status.success())
}

#[test]
fn v4l2_backend_in_a_vivid_vm() {
    let tools = ["qemu-system-x86_64", "busybox", "cpio", "v4l2-ctl", "xz"];
    let missing: Vec<&str> = tools.iter().copied().filter(|t| !have(t)).collect();
    let required = std::env::var_os("RIGTRACK_REQUIRE_VM").is_some();
    if !missing.is_empty() {
        assert!(
            !required,
            "RIGTRACK_REQUIRE_VM is set but {missing:?} are missing (apt-get install qemu-system-x86 busybox-static cpio v4l-utils xz-utils)"
        );
        eprintln!(
            "note: the vivid VM test did not run: {missing:?} missing (apt-get install qemu-system-x86 busybox-static cpio v4l-utils xz-utils)"
        );
        return;
    }
    let repo = env!("CARGO_MANIFEST_DIR");
    let out = Command::new("bash")
        .arg(format!("{repo}/tests/v4l2-vm/run.sh"))
        // The binary `cargo test` built: a build of its own would cost minutes and ~450 MB.
        .env("RIGTRACK_VM_BIN", env!("CARGO_BIN_EXE_rigtrack"))
        .output()
        .expect("the harness runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    let verdicts: Vec<&str> = stdout
        .lines()
        .filter(|l| l.starts_with("RIGTRACK-VM PASS") || l.starts_with("RIGTRACK-VM FAIL"))
        .collect();
    eprintln!("{}", verdicts.join("\n"));
    assert!(
        out.status.success(),
        "the vivid VM tests failed:\n{stdout}\n{stderr}"
    );
    judge(&stdout);
}

/// The verdicts and the loopback comparison of a harness run's output.
fn judge(stdout: &str) {
    let verdicts: Vec<&str> = stdout
        .lines()
        .filter(|l| l.starts_with("RIGTRACK-VM PASS"))
        .collect();
    // All nine tests reported (a guest that skipped some must not pass).
    assert_eq!(verdicts.len(), 9, "{stdout}");
    // The live poses from the loopback agree with the poses from the files: the live track
    // skips frames (it runs ~5 frame sets a second under emulation) and its history differs,
    // so not bit for bit, but typically within this 2-camera rig's own error against the
    // ground truth (`rigtrack eval`: 22-28 mm). (A track that initialised facing the other way
    // is ~300 mm apart.) The knees differ by 4-5 deg on average now that each recorded frame
    // set is seen many times (4.25 and 5.03 deg in two harness runs of session 9, one before
    // and one after the [arch] changes, 1237-1457 poses compared; 2-3 deg in session 6 with
    // 34-47): 8 deg leaves room for that spread and still fails a track on the wrong leg.
    let a = compare_loopback(stdout);
    eprintln!(
        "loopback against files: {} live poses compared; joint positions {:.1} mm apart (median, worst {:.1} mm), knees {:.2} deg apart (mean)",
        a.compared, a.median_mm, a.worst_mm, a.knee_deg
    );
    assert!(
        a.compared >= 10,
        "only {} live poses could be compared:\n{stdout}",
        a.compared
    );
    assert!(
        a.median_mm <= 30.0 && a.knee_deg <= 8.0,
        "the live poses differ from the file poses: {a:?}"
    );
}

/// Judges a saved console log again without booting the VM (while working on the loopback
/// comparison): `RIGTRACK_VM_CONSOLE=target/v4l2-vm/console.txt cargo test --test v4l2_vm --
/// --ignored`.
#[test]
#[ignore = "judges a saved console log named by RIGTRACK_VM_CONSOLE"]
fn judge_a_saved_console_log() {
    let path = std::env::var("RIGTRACK_VM_CONSOLE").expect("RIGTRACK_VM_CONSOLE names the log");
    let text = std::fs::read_to_string(&path).expect("the log reads");
    judge(&text);
}
