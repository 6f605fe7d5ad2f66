#!/usr/bin/env bash
# The tracker on the mesh subject against the primitives (issue [human]): `rigtrack eval` on
# five shared clips x seeds 1-5 x both subjects, noise 4 (the default rig's), prior on. Prints
# one CSV row per run and a markdown table of the medians over seeds.
#   benches/subject_sweep.sh [SEEDS...]     (default 1 2 3 4 5)
# Needs a release build (cargo build --release) and ../shared/data/motions (or RIGTRACK_MOTIONS).
set -euo pipefail
cd "$(dirname "$0")/.."
bin=target/release/rigtrack
motions=${RIGTRACK_MOTIONS:-../shared/data/motions}
seeds=${*:-1 2 3 4 5}
# clip, extra arguments: the short cycles looped as far as the path stays in the capture volume
# (`rigtrack preview --motion ... --loop N` warns when it does not: walk x5, jog x3, run x2 leave
# it, and a subject that leaves the cameras' view is lost for good).
clips=(
  "walk|--motion $motions/walk.bvh --loop 3"
  "jog|--motion $motions/jog.bvh --loop 2"
  "run|--motion $motions/run.bvh"
  "cartwheel|--motion $motions/cartwheel.bvh"
  "long_walk1|--motion $motions/long_walk1.bvh --frames 600"
)
out=$(mktemp)
echo "clip,subject,seed,frames,mpjpe_mm,knee_mae_deg,elbow_mae_deg,frames_lost,frames_degraded"
for entry in "${clips[@]}"; do
  clip=${entry%%|*}; args=${entry#*|}
  for subject in primitives mesh; do
    for seed in $seeds; do
      # shellcheck disable=SC2086
      json=$($bin eval $args --seed "$seed" --subject "$subject" --json 2>/dev/null)
      row=$(python3 -c "import json,sys; d=json.loads(sys.argv[1]); print(','.join(str(d[k]) for k in ['frames','mpjpe_mm','knee_mae_deg','elbow_mae_deg','frames_lost','frames_degraded']))" "$json")
      echo "$clip,$subject,$seed,$row" | tee -a "$out"
    done
  done
done
python3 - "$out" <<'PY'
import csv, statistics, sys
rows = list(csv.reader(open(sys.argv[1])))
print()
print("| clip | subject | MPJPE mm (median; per seed) | knee deg | elbow deg | lost | degraded |")
print("|---|---|---|---|---|---|---|")
for clip in dict.fromkeys(r[0] for r in rows):
    for subject in ("primitives", "mesh"):
        rs = [r for r in rows if r[0] == clip and r[1] == subject]
        if not rs:
            continue
        med = lambda k: statistics.median(float(r[k]) for r in rs)
        per = " / ".join(f"{float(r[4]):.0f}" for r in rs)
        frames = rs[0][3]
        lost = sum(int(r[7]) for r in rs)
        deg = sum(int(r[8]) for r in rs)
        total = sum(int(r[3]) for r in rs)
        print(f"| {clip} ({frames} sets) | {subject} | {med(4):.1f} ({per}) | {med(5):.2f} | {med(6):.2f} | {lost} of {total} | {deg} of {total} |")
PY
rm -f "$out"
