#!/usr/bin/env bash
# Makes docs/builds.png: the mesh subject in six builds side by side (cam0 of the default rig,
# frame 60 of the built-in walk, at twice the size, cropped). Needs a release build and
# ImageMagick 6 (Debian's imagemagick: /usr/bin/convert, /usr/bin/montage).
set -euo pipefail
cd "$(dirname "$0")/.."
bin=target/release/rigtrack
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
builds=(
  ""
  "caucasian-female-young=1"
  "african-male-young=1"
  "universal-male-young-averagemuscle-maxweight=1"
  "asian-female-young=1,universal-female-young-minmuscle-maxweight=1"
  "caucasian-male-young=1,universal-male-young-maxmuscle-averageweight=1"
)
tiles=()
for i in "${!builds[@]}"; do
  b=${builds[$i]}
  if [ -n "$b" ]; then
    "$bin" preview --out "$tmp/$i" --frame 60 --scale 2 --build "$b" >/dev/null
  else
    "$bin" preview --out "$tmp/$i" --frame 60 --scale 2 >/dev/null
  fi
  /usr/bin/convert "$tmp/$i/cam0.png" -crop 240x420+360+390 +repage "$tmp/$i.png"
  tiles+=("$tmp/$i.png")
done
/usr/bin/montage "${tiles[@]}" -tile 6x1 -geometry +2+0 docs/builds.png
echo "wrote docs/builds.png"
