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
HERE=$(realpath "$(dirname "$0")")
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT
cd "$W"
python3 "$HERE/held_recording.py" "$BIN" 3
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
