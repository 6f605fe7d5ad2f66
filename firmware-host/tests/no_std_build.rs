//! The protocol crate builds without std. With the bare-metal target installed
//! (`rustup target add thumbv7em-none-eabihf`, which .ci/run does) it is built for a Cortex-M4F,
//! where std does not exist at all; otherwise it is built for the host without default
//! features, which still compiles it as `#![no_std]`. The test prints which it verified.

use std::path::PathBuf;
use std::process::Command;

const TARGET: &str = "thumbv7em-none-eabihf";

fn target_installed() -> bool {
    let out = Command::new("rustc").args(["--print", "sysroot"]).output();
    let Ok(out) = out else { return false };
    let sysroot = PathBuf::from(String::from_utf8_lossy(&out.stdout).trim());
    sysroot.join("lib/rustlib").join(TARGET).exists()
}

#[test]
fn builds_without_std() {
    let manifest = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let target_dir = manifest.join("../target/no-std-check");
    let mut cmd = Command::new(env!("CARGO"));
    cmd.args([
        "build",
        "--offline",
        "--quiet",
        "-p",
        "firmware-host",
        "--no-default-features",
        "--lib",
    ])
    .current_dir(&manifest)
    .env("CARGO_TARGET_DIR", &target_dir);
    let what = if target_installed() {
        cmd.args(["--target", TARGET]);
        format!("bare-metal {TARGET}")
    } else {
        "the host without default features (bare-metal target not installed)".to_string()
    };
    let out = cmd.output().expect("cargo runs");
    assert!(
        out.status.success(),
        "no_std build for {what} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    println!("firmware-host built without std for {what}");
}
