//! The rig files shipped in the repo: the examples are valid, and every broken file under
//! tests/rigs/broken gives exactly the problems listed in its `# expect:` lines, through the
//! library and through `rigtrack check-rig` (exit status 1).

use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn broken_files() -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(repo().join("tests/rigs/broken"))
        .expect("tests/rigs/broken exists")
        .map(|e| e.expect("readable entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    files
}

fn expectations(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .expect("readable rig file")
        .lines()
        .filter_map(|l| l.strip_prefix("# expect: ").map(str::to_string))
        .collect()
}

fn rigtrack() -> Command {
    Command::new(env!("CARGO_BIN_EXE_rigtrack"))
}

#[test]
fn there_are_at_least_twelve_broken_rigs_each_with_expectations() {
    let files = broken_files();
    assert!(files.len() >= 12, "only {} broken rig files", files.len());
    for f in &files {
        assert!(
            !expectations(f).is_empty(),
            "{} has no # expect: lines",
            f.display()
        );
    }
}

#[test]
fn broken_rigs_report_exactly_their_expected_problems() {
    for file in broken_files() {
        let err = rig_config::load_rig(&file).expect_err("a broken rig must not validate");
        let got: Vec<String> = err.problems().iter().map(|p| p.to_string()).collect();
        assert_eq!(got, expectations(&file), "problems of {}", file.display());
    }
}

#[test]
fn check_rig_prints_file_line_column_and_exits_1_for_each_broken_rig() {
    for file in broken_files() {
        let out = rigtrack()
            .arg("check-rig")
            .arg(&file)
            .output()
            .expect("rigtrack runs");
        assert_eq!(
            out.status.code(),
            Some(1),
            "exit status for {}",
            file.display()
        );
        let stderr = String::from_utf8_lossy(&out.stderr);
        for expected in expectations(&file) {
            let line = format!("{}:{expected}", file.display());
            assert!(
                stderr.lines().any(|l| l == line),
                "{}: missing line {line:?} in:\n{stderr}",
                file.display()
            );
        }
    }
}

#[test]
fn example_rigs_are_valid() {
    let dir = repo().join("rig-config/rigs");
    let mut cmd = rigtrack();
    cmd.arg("check-rig");
    let mut count = 0;
    for name in ["sim-4cam.toml", "sim-8cam.toml", "lab-v4l2-4cam.toml"] {
        cmd.arg(dir.join(name));
        count += 1;
    }
    cmd.arg(repo().join("tests/rigs/valid-two-cameras.toml"));
    let out = cmd.output().expect("rigtrack runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(0),
        "stdout:\n{stdout}\nstderr:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        stdout.lines().filter(|l| l.starts_with("ok: ")).count(),
        count + 1
    );
    assert!(stdout.contains("sim-8cam.toml (8 cameras)"));
    assert!(stdout.contains("sim-4cam.toml (4 cameras)"));
}

#[test]
fn one_bad_file_among_good_ones_gives_exit_1_and_still_checks_the_rest() {
    let out = rigtrack()
        .arg("check-rig")
        .arg(repo().join("rig-config/rigs/sim-4cam.toml"))
        .arg(repo().join("tests/rigs/broken/07-negative-focal-length.toml"))
        .output()
        .expect("rigtrack runs");
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stdout).contains("sim-4cam.toml (4 cameras)"));
}

#[test]
fn usage_errors_exit_2() {
    let out = rigtrack().arg("check-rig").output().expect("rigtrack runs");
    assert_eq!(out.status.code(), Some(2));
    let out = rigtrack()
        .arg("--no-such-flag")
        .output()
        .expect("rigtrack runs");
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn a_missing_file_is_named_in_the_error() {
    let out = rigtrack()
        .args(["check-rig", "no/such/rig.toml"])
        .output()
        .expect("rigtrack runs");
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("no/such/rig.toml: cannot read the rig file"),
        "{stderr}"
    );
}

#[test]
fn no_arguments_runs_the_embedded_default_and_stops_cleanly_on_sigint() {
    use std::io::Read;
    let mut child = rigtrack()
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("rigtrack runs");
    // Background learning (30 frame sets), initialisation, then a few seconds of tracking.
    std::thread::sleep(std::time::Duration::from_secs(4));
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(child.id() as i32),
        nix::sys::signal::Signal::SIGINT,
    )
    .expect("signal delivered");
    let mut stdout = String::new();
    let mut stderr = String::new();
    child
        .stdout
        .take()
        .expect("piped")
        .read_to_string(&mut stdout)
        .expect("stdout");
    child
        .stderr
        .take()
        .expect("piped")
        .read_to_string(&mut stderr)
        .expect("stderr");
    let status = child.wait().expect("rigtrack ends");
    assert_eq!(status.code(), Some(0), "{stderr}");
    assert!(stderr.contains("sim-4cam"), "{stderr}");
    assert!(stderr.contains("latency"), "the run summary: {stderr}");
    let lines: Vec<&str> = stdout.lines().collect();
    assert!(lines[0].contains("\"type\":\"hello\""), "{}", lines[0]);
    // Fitted poses: TRACKED, or DEGRADED where the frame set's time budget cut ICP short (on a
    // loaded machine, as when the tests run side by side).
    let tracked = lines
        .iter()
        .filter(|l| {
            l.contains("\"type\":\"pose\"")
                && (l.contains("\"Tracked\"") || l.contains("\"Degraded\""))
        })
        .count();
    assert!(tracked >= 60, "{tracked} fitted poses in 4 s:\n{stderr}");
    // Every line is whole JSON: the output was flushed, not cut off.
    for l in &lines {
        serde_json::from_str::<serde_json::Value>(l).expect("a whole JSON line");
    }
}

#[test]
fn every_shipped_rig_is_valid_without_warnings() {
    let mut files: Vec<PathBuf> = std::fs::read_dir(repo().join("rig-config/rigs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 5, "{files:?}");
    let out = rigtrack().arg("check-rig").args(&files).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}");
    assert_eq!(
        stdout.lines().filter(|l| l.starts_with("ok: ")).count(),
        files.len()
    );
    assert!(!stdout.contains("warning:"), "{stdout}");
}

#[test]
fn a_rig_in_millimetres_is_valid_but_warned_about() {
    // valid-two-cameras.toml with its volume and translations in millimetres.
    let text = std::fs::read_to_string(repo().join("tests/rigs/valid-two-cameras.toml"))
        .unwrap()
        .replace("min = [-2.5, 0.0, -2.5]", "min = [-2500.0, 0.0, -2500.0]")
        .replace("max = [2.5, 2.0, 2.5]", "max = [2500.0, 2000.0, 2500.0]")
        .replace(
            "translation = [0.0, 0.977016, 5.842554]",
            "translation = [0.0, 977.016, 5842.554]",
        );
    assert!(text.contains("5842.554") && text.contains("2500.0"));
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("mm.toml");
    std::fs::write(&file, text).unwrap();
    let out = rigtrack().arg("check-rig").arg(&file).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}");
    assert!(
        stdout.contains("warning:") && stdout.contains("looks like millimetres"),
        "{stdout}"
    );
    assert!(stdout.contains("m from the capture volume"), "{stdout}");
}
