//! Shared helpers for the integration tests.
#![allow(dead_code)]

use std::path::PathBuf;

/// The shared motion clips: `$RIGTRACK_MOTIONS`, or `../shared/data/motions` beside the repo.
pub fn motions_dir() -> PathBuf {
    std::env::var_os("RIGTRACK_MOTIONS")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/motions"))
}

/// Path of one shared clip; panics with a clear message when the data is missing.
pub fn clip(name: &str) -> PathBuf {
    let p = motions_dir().join(name);
    assert!(
        p.exists(),
        "motion clip {} not found: set RIGTRACK_MOTIONS to the folder of the shared BVH clips",
        p.display()
    );
    p
}

/// The default rig at 320x240 with two cameras, plus extra `[sim]` lines.
pub fn small_rig_text(sim: &str, pixel_format: &str) -> String {
    let mut text = rig_config::DEFAULT_RIG_TOML
        .replace("width = 640", "width = 320")
        .replace("height = 480", "height = 240")
        .replace(
            "fx = 480, fy = 480, cx = 320, cy = 240",
            "fx = 240, fy = 240, cx = 160, cy = 120",
        )
        .replace(
            "pixel_format = \"YUYV\"",
            &format!("pixel_format = \"{pixel_format}\""),
        )
        .replace("max_missing = 2", "max_missing = 1");
    // Keep cameras 0 and 2 (opposite corners).
    let parts: Vec<&str> = text.split("[[camera]]").collect();
    text = format!("{}[[camera]]{}[[camera]]{}", parts[0], parts[1], parts[3])
        .replace("id = \"cam2\"", "id = \"cam1\"");
    let start = text.find("[sim]").expect("default rig has [sim]");
    let end = text[start..].find("\n\n").map_or(text.len(), |e| start + e);
    let mut section: Vec<String> = text[start..end].lines().map(str::to_string).collect();
    for line in sim.lines().filter(|l| !l.trim().is_empty()) {
        let key = line.split('=').next().unwrap().trim();
        section.retain(|l| l.split('=').next().map(str::trim) != Some(key));
        section.push(line.to_string());
    }
    // The tracker's own shapes as the subject: these small rigs test the pipeline, not the
    // tracker on a person.
    format!("{}{}{}", &text[..start], section.join("\n"), &text[end..])
        .replace("model = \"mesh\"", "model = \"primitives\"")
}

/// The Python interpreter that can import `module` (`RIGTRACK_PYTHON`, else `python3`), or
/// `None` after saying what to install (`pip_name`) when it cannot. With
/// `RIGTRACK_REQUIRE_PYTHON` set (CI) a missing module fails the test instead of skipping it.
pub fn python_with(module: &str, pip_name: &str) -> Option<String> {
    let python = std::env::var("RIGTRACK_PYTHON").unwrap_or_else(|_| "python3".into());
    let ok = std::process::Command::new(&python)
        .args(["-c", &format!("import {module}")])
        .output()
        .is_ok_and(|o| o.status.success());
    if ok {
        return Some(python);
    }
    assert!(
        std::env::var_os("RIGTRACK_REQUIRE_PYTHON").is_none(),
        "{python} cannot import {module}: pip install {pip_name} (or set RIGTRACK_PYTHON)"
    );
    eprintln!("{python} has no {module}: skipped (pip install {pip_name}; CI installs it)");
    None
}

/// Waits for `child` at most `limit`; past it, kills and reaps it and returns `None`.
pub fn wait_within(
    child: &mut std::process::Child,
    limit: std::time::Duration,
) -> Option<std::process::ExitStatus> {
    let deadline = std::time::Instant::now() + limit;
    loop {
        if let Ok(Some(status)) = child.try_wait() {
            return Some(status);
        }
        if std::time::Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
}

/// Fails with the command's standard error unless it exited successfully.
pub fn assert_succeeded(out: &std::process::Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// One lens of each model, with realistic coefficients (each passes check-rig): Brown–Conrady,
/// rational (16 % barrel at a 640 × 480 image's corners at f = 480), fisheye.
pub fn lenses() -> [rig_config::Distortion; 3] {
    use rig_config::{Distortion, LensModel};
    [
        Distortion {
            model: LensModel::Pinhole,
            k1: -0.21,
            k2: 0.05,
            p1: 0.0012,
            p2: -0.0008,
            k3: -0.004,
            ..Distortion::default()
        },
        Distortion {
            model: LensModel::Rational,
            k1: 0.8,
            k2: -0.3,
            p1: 0.001,
            p2: -0.0015,
            k3: 0.05,
            k4: 1.1,
            k5: -0.2,
            k6: 0.08,
        },
        Distortion {
            model: LensModel::Fisheye,
            k1: -0.02,
            k2: 0.01,
            k3: -0.004,
            k4: 0.001,
            ..Distortion::default()
        },
    ]
}
