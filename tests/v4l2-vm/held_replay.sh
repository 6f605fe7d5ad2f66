#!/bin/bash
# The vivid loopback's frame pattern without the VM: records sim-loop-2cam (34 frame sets, as
# guest.sh does), rebuilds the recording with the first frame of the subject held 40 times and
# the rest 3 times each, replays it with BIN, and prints each pose's status and heading
# (degrees; about 0 is forwards for this recording). A track whose heading sits near 180 from
# the first tracked sets on is what fails `v4l2_backend_in_a_vivid_vm`.
#
#   tests/v4l2-vm/held_replay.sh target/release/rigtrack
set -euo pipefail
BIN=$(realpath "${1:?usage: held_replay.sh RIGTRACK_BINARY}")
RIG=$(realpath "$(dirname "$0")/rigs/sim-loop-2cam.toml")
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT
cd "$W"
"$BIN" record --rig "$RIG" --out rec --frames 34 --raw > /dev/null 2>&1
"$BIN" segment --rig rec/rig.toml --out seg --frames 1 --save-background bg > /dev/null 2>&1
python3 - <<'PY'
import os
frame_bytes = 640 * 480 * 2
order = list(range(10)) + [10] * 40 + [k for k in range(11, 34) for _ in range(3)]
os.makedirs("held", exist_ok=True)
os.system("cp rec/rig.toml held/")
for cam in (0, 1):
    os.makedirs(f"held/cam{cam}", exist_ok=True)
    # The index names each frame's image too (the replay checks it is there).
    os.system(f"cp rec/cam{cam}/*.png held/cam{cam}/")
    raw = open(f"rec/cam{cam}/frames.raw", "rb").read()
    header = open(f"rec/cam{cam}/index.csv").readline()
    with open(f"held/cam{cam}/frames.raw", "wb") as f, open(f"held/cam{cam}/index.csv", "w") as g:
        g.write(header)
        for i, k in enumerate(order):
            f.write(raw[k * frame_bytes:(k + 1) * frame_bytes])
            g.write(f"{i},{1000000 + round(i * 16683.3)},{frame_bytes},0,{k:06d}.png\n")
PY
"$BIN" run --rig held/rig.toml --replay-speed max --prior off --output jsonl:held.jsonl \
    --load-background bg > /dev/null
python3 - <<'PY'
import json, math
out = []
for line in open("held.jsonl"):
    d = json.loads(line)
    if d.get("type") != "pose" or d["status"] in ("Learning", "Lost"):
        continue
    w, x, y, z = d["root_orientation"]
    fx, fz = 1 - 2 * (y * y + z * z), 2 * (x * z - w * y)
    out.append(f"{d['seq']}:{d['status'][0]}:{math.degrees(math.atan2(-fz, fx)):.0f}")
print(" ".join(out))
PY
