//! Raw V4L2 bindings: `linux/videodev2.h` as bindgen 0.65.1 renders it, generated once and
//! committed, so that building rigtrack needs no libclang. It stands in for the crates.io
//! crate `v4l2-sys-mit` 0.3.0 (which runs bindgen in its build script) through the workspace's
//! `[patch.crates-io]`; `regenerate.sh` beside this crate writes the files again.
//!
//! The kernel's user-space API is the same on every Linux, but type sizes follow the target,
//! so each target architecture has its own file; another one needs its file generated first.

#![allow(clippy::all)]
#![allow(deref_nullptr)]
#![allow(non_camel_case_types)]
#![allow(non_snake_case)]
#![allow(non_upper_case_globals)]
#![allow(dead_code)]

#[cfg(all(target_os = "linux", target_arch = "x86_64"))]
include!("x86_64-linux.rs");

#[cfg(all(target_os = "linux", target_arch = "aarch64"))]
include!("aarch64-linux.rs");

#[cfg(not(all(
    target_os = "linux",
    any(target_arch = "x86_64", target_arch = "aarch64")
)))]
compile_error!(
    "V4L2 bindings are committed for x86_64 and aarch64 Linux only: run \
     src/v4l2-bindings/regenerate.sh with this target's kernel headers (see its comments)"
);
