#!/bin/bash
# The vivid loopback's knee comparison without the VM: records sim-loop-2cam (34 frame sets, as
# guest.sh does), replays it as it is (the loopback test's "file" run) and rebuilt with the first
# frame of the subject held 40 times and every later one shown REPEAT times (default 20; the
# live run sees each about that often), both with BIN, and prints the knees of the two runs'
# TRACKED poses on the same recorded frame set apart (mean, degrees, and per recorded frame), and
# each run's knees from the recording's ground truth. `v4l2_backend_in_a_vivid_vm` fails above 8°
# apart; a run that sees each frame set once trails a knee's swing more than one that sees it
# twenty times (BENCHMARKS.md, session 24).
#
#   tests/v4l2-vm/knee_proxy.sh target/release/rigtrack [REPEAT]
set -euo pipefail
BIN=$(realpath "${1:?usage: knee_proxy.sh RIGTRACK_BINARY [REPEAT]}")
REPEAT=${2:-20}
HERE=$(realpath "$(dirname "$0")")
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT
cd "$W"
python3 "$HERE/held_recording.py" "$BIN" "$REPEAT"
for run in held rec; do
    "$BIN" run --rig $run/rig.toml --replay-speed max --prior off --output jsonl:$run.jsonl \
        --load-background bg > /dev/null 2>&1
done
python3 - <<'PY'
import csv, json, math
order = list(map(int, open("order.txt").read().split()))
rows = list(csv.reader(open("rec/ground_truth/poses.csv")))
# The ground truth's columns are the frame, then the pose's values in the tracker's order.
knees = [rows[0].index(k) - 1 for k in ("right_knee", "left_knee")]
truth = {int(r[0]): list(map(float, r[1:])) for r in rows[1:]}
def poses(path):
    out = {}
    for line in open(path):
        d = json.loads(line)
        if d.get("type") == "pose" and d["status"] == "Tracked":
            out[d["seq"]] = d["dofs"]
    return out
def apart(a, b):
    return sum(abs(a[k] - b[k]) for k in knees) / len(knees) * 180 / math.pi
held, file = poses("held.jsonl"), poses("rec.jsonl")
per_frame = {}
for seq, dofs in held.items():
    if seq < len(order) and order[seq] in file:
        per_frame.setdefault(order[seq], []).append(apart(dofs, file[order[seq]]))
every = [x for v in per_frame.values() for x in v]
mean = lambda v: sum(v) / max(1, len(v))
print(f"{len(every)} poses compared: knees {mean(every):.2f} deg apart (mean); by recorded frame",
      " ".join(f"{k}:{mean(v):.1f}" for k, v in sorted(per_frame.items())))
held_err = [mean([apart(d, truth[order[s]]) for s, d in held.items()
                  if s < len(order) and order[s] == k]) for k in per_frame if k in truth]
file_err = [apart(file[k], truth[k]) for k in per_frame if k in truth]
print(f"knees from the ground truth: file run {mean(file_err):.2f} deg, held run {mean(held_err):.2f} deg")
PY
