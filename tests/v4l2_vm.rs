//! The V4L2 backend against a real kernel driver: runs `tests/v4l2-vm/run.sh`, which boots a
//! QEMU VM with Linux's vivid driver and runs rigtrack's device, capture, drop, loop, QBUF-error
//! and disconnect tests inside it (see that script and the README).
//!
//! It needs qemu-system-x86, busybox-static, cpio and v4l-utils, which `.ci/run` installs (and
//! sets RIGTRACK_REQUIRE_VM=1, so a missing tool fails CI). Elsewhere, without those tools, the
//! test says what to install and passes without running.

use std::process::Command;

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
        // The static build gets its own target directory: this test runs inside `cargo
        // test`, which holds the lock on the default one.
        .env(
            "CARGO_TARGET_DIR",
            format!("{repo}/target/v4l2-vm/cargo-target"),
        )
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
    // All seven tests reported (a guest that skipped some must not pass).
    assert_eq!(
        verdicts
            .iter()
            .filter(|l| l.starts_with("RIGTRACK-VM PASS"))
            .count(),
        7,
        "{stdout}"
    );
}
