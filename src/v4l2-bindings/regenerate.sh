#!/usr/bin/env bash
# Regenerates the committed V4L2 bindings (src/x86_64-linux.rs, src/aarch64-linux.rs) from the
# kernel's user-space headers, exactly as the crates.io crate v4l2-sys-mit 0.3.0 does in its
# build script (bindgen's defaults on `#include <linux/videodev2.h>`), once per target.
#
# Needs (only to regenerate; building rigtrack needs none of it):
#   cargo install bindgen-cli --version 0.65.1 --locked     # the bindgen v4l2-sys-mit uses
#   apt-get install libclang-14-dev linux-libc-dev libc6-dev linux-libc-dev-arm64-cross libc6-dev-arm64-cross
set -euo pipefail
cd "$(dirname "$0")"
header=$(mktemp --suffix=.h)
trap 'rm -f "$header"' EXIT
echo '#include <linux/videodev2.h>' > "$header"

generate() { # clang target, output file, extra clang arguments
    bindgen "$header" -o "$2" -- --target="$1" "${@:3}"
    echo "wrote $2 ($(wc -l < "$2") lines) for $1"
}
# Natively clang finds /usr/include and /usr/include/x86_64-linux-gnu itself; the aarch64
# headers are Debian's cross packages.
generate x86_64-linux-gnu src/x86_64-linux.rs
generate aarch64-linux-gnu src/aarch64-linux.rs -isystem /usr/aarch64-linux-gnu/include
