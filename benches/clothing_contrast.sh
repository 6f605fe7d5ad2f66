#!/usr/bin/env bash
# Fast-mask F1 against clothing contrast: the default rig (rig-config/rigs/sim-4cam.toml) with
# only `[sim.clothing]` changed, each variant segmented with `rigtrack segment` against the
# sim's exact masks. The table in BENCHMARKS.md ("Clothing contrast") comes from it.
#
#   cargo build --release
#   benches/clothing_contrast.sh [FRAMES]        # default 120 frames per camera
#
# RIGTRACK=PATH picks the binary (default target/release/rigtrack). Prints one line per variant.
set -euo pipefail

repo=$(cd "$(dirname "$0")/.." && pwd)
bin=${RIGTRACK:-$repo/target/release/rigtrack}
frames=${1:-120}
[ -x "$bin" ] || { echo "clothing_contrast: $bin not built (cargo build --release)" >&2; exit 1; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# name | shirt | trousers (RGB); the wall paint is (150, 150, 145).
variants="default|150, 152, 140|92, 90, 98
shirt-16|145, 158, 132|92, 90, 98
shirt-27|140, 165, 125|92, 90, 98
shirt-50|120, 170, 110|92, 90, 98
shirt-50-trousers-dark|120, 170, 110|60, 62, 80
blue-and-black|70, 110, 170|50, 50, 60"

while IFS='|' read -r name shirt trousers; do
    rig=$work/$name.toml
    # The clothing table goes before the first camera, where the [sim] table ends.
    awk -v shirt="$shirt" -v trousers="$trousers" '
        /^\[\[camera\]\]$/ && !done { print "[sim.clothing]"; print "shirt = [" shirt "]";
                                      print "trousers = [" trousers "]"; print ""; done = 1 }
        { print }' "$repo/rig-config/rigs/sim-4cam.toml" > "$rig"
    # Relative paths in the rig file (none in sim-4cam) would resolve against $work.
    f1=$("$bin" segment --rig "$rig" --out "$work/$name" --frames "$frames" 2>&1 |
        sed -n 's/^all cameras: //p')
    printf '%-24s shirt (%s) trousers (%s): %s\n' "$name" "$shirt" "$trousers" "$f1"
done <<< "$variants"
