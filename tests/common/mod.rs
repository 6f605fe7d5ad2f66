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
