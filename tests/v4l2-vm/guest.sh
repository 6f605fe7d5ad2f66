#!/bin/sh
# Runs inside the V4L2 test VM (busybox sh): every test prints one line
#   RIGTRACK-VM PASS|FAIL <test>: <what was measured>
# and the JSON it judged as RIGTRACK-VM LOG lines.
R=/bin/rigtrack
RIG=/rigs/vivid-2cam.toml
pass() { echo "RIGTRACK-VM PASS $*"; }
fail() { echo "RIGTRACK-VM FAIL $*"; }
log() { sed 's/^/RIGTRACK-VM LOG /' "$1"; }
# num FILE KEY [CAMERA]: the number after "KEY": in FILE (inside CAMERA's object when given).
num() {
    if [ -n "$3" ]; then
        grep -o "\"$3\":{[^}]*}" "$1" | grep -o "\"$2\":[0-9.]*" | head -1 | cut -d: -f2
    else
        grep -o "\"$2\":[0-9.]*" "$1" | head -1 | cut -d: -f2
    fi
}
gone() { grep -o "\"$2\":{[^}]*}" "$1" | grep -o '"gone":"[^"]*"' | head -1; }
lt() { awk "BEGIN { exit !($1 < $2) }"; }
le() { awk "BEGIN { exit !($1 <= $2) }"; }
no_panic() { ! grep -q panicked "$1"; }

# Start of exposure stamps (the default, end of frame, runs ~0.9 periods ahead of the clock).
v4l2-ctl -d /dev/video0 -c timestamp_source=1 2>/dev/null
v4l2-ctl -d /dev/video2 -c timestamp_source=1 2>/dev/null

# 1. rigtrack devices lists the capture and output nodes with their modes.
$R devices > /tmp/devices.txt 2>&1
log /tmp/devices.txt
if grep -q '^/dev/video0: .*\[capture\]' /tmp/devices.txt &&
    grep -q '^/dev/video1: .*\[output\]' /tmp/devices.txt &&
    grep -q 'YUYV' /tmp/devices.txt && grep -q '640x480 @ .*25' /tmp/devices.txt; then
    pass "devices: $(grep -c '^/dev/video' /tmp/devices.txt) nodes, vivid capture and output, YUYV 640x480 up to 25 fps"
else
    fail "devices: the vivid nodes or their modes are missing"
fi

# 2. Capture through capture::v4l2 and the synchronizer: monotonic timestamps, rising
# sequence numbers, sets grouped within the tolerance, drops counted.
$R capture-check --rig $RIG --frames 100 --json > /tmp/cap.json 2> /tmp/cap.err
status=$?
log /tmp/cap.json
sets=$(num /tmp/cap.json frame_sets); complete=$(num /tmp/cap.json complete_sets)
spread=$(num /tmp/cap.json spread_ms_max); tol=$(num /tmp/cap.json tolerance_ms)
f0=$(num /tmp/cap.json frames cam0); f1=$(num /tmp/cap.json frames cam1)
m0=$(num /tmp/cap.json monotonic_frames cam0); m1=$(num /tmp/cap.json monotonic_frames cam1)
r0=$(num /tmp/cap.json reordered cam0); r1=$(num /tmp/cap.json reordered cam1)
d0=$(num /tmp/cap.json drops cam0); d1=$(num /tmp/cap.json drops cam1)
lat=$(num /tmp/cap.json delivery_ms_p50 cam0)
if [ "$status" = 0 ] && [ "${sets:-0}" -ge 100 ] && [ "$m0" = "$f0" ] && [ "$m1" = "$f1" ] &&
    [ "$r0" = 0 ] && [ "$r1" = 0 ] && le "${spread:-99}" "${tol:-0}" && [ "${complete:-0}" -ge 90 ]; then
    pass "capture: $sets frame sets ($complete complete), spread max $spread ms (tolerance $tol ms), all frames monotonic, sequences rising, drops $d0/$d1, delivery p50 $lat ms"
else
    cat /tmp/cap.err
    fail "capture: status $status, sets $sets, complete $complete, spread $spread ms (tolerance $tol), monotonic $m0/$f0 $m1/$f1, reordered $r0/$r1"
fi

# 3a. The driver drops half of cam0's buffers: the gaps are counted, capture goes on. (At a
# quarter, emulation's uneven ticks gave as few as 12 gaps in 100 frames: too near the bound.)
v4l2-ctl -d /dev/video0 -c percentage_of_dropped_buffers=50
$R capture-check --rig $RIG --frames 100 --json > /tmp/drop.json 2> /tmp/drop.err
status=$?
v4l2-ctl -d /dev/video0 -c percentage_of_dropped_buffers=0
log /tmp/drop.json
sets=$(num /tmp/drop.json frame_sets); d0=$(num /tmp/drop.json drops cam0); d1=$(num /tmp/drop.json drops cam1)
if [ "$status" = 0 ] && [ "${sets:-0}" -ge 100 ] && [ "${d0:-0}" -ge 10 ]; then
    pass "drops: $d0 of cam0's frames dropped by the driver and counted (cam1: $d1), $sets frame sets"
else
    cat /tmp/drop.err
    fail "drops: status $status, sets $sets, cam0 drops $d0 (expected >= 10 of ~100 at 50 %)"
fi

# 3s. A stall: the driver drops every buffer of cam0 for 1.2 s, longer than the 0.25 s wait
# for a frame, then delivers again. cam0 is counted as stalled, not lost, and its frames come
# back (a timed-out wait once left a buffer queued twice: EINVAL, and the camera was gone).
$R capture-check --rig $RIG --frames 100 --json > /tmp/stall.json 2> /tmp/stall.err &
cc=$!
sleep 1.5
v4l2-ctl -d /dev/video0 -c percentage_of_dropped_buffers=100
sleep 1.2
v4l2-ctl -d /dev/video0 -c percentage_of_dropped_buffers=0
wait $cc
status=$?
log /tmp/stall.json
sets=$(num /tmp/stall.json frame_sets); f0=$(num /tmp/stall.json frames cam0)
s0=$(num /tmp/stall.json stalls cam0); g0=$(gone /tmp/stall.json cam0)
if [ "$status" = 0 ] && [ -z "$g0" ] && [ "${s0:-0}" -ge 1 ] && [ "${f0:-0}" -ge 50 ] &&
    no_panic /tmp/stall.err; then
    pass "stall: cam0 delivered nothing for 1.2 s, was counted stalled ($s0) and not gone, and delivered $f0 frames in $sets frame sets"
else
    cat /tmp/stall.err
    fail "stall: status $status, sets $sets, cam0 frames $f0, stalls $s0, $g0"
fi

# 3b. The real-time loop on the devices, with the driver dropping frames: every frame set
# gets a record, the summary counts the drops.
v4l2-ctl -d /dev/video0 -c percentage_of_dropped_buffers=10
$R run --rig $RIG --frames 50 --prior off --summary /tmp/run.json > /tmp/run.out 2> /tmp/run.err
status=$?
v4l2-ctl -d /dev/video0 -c percentage_of_dropped_buffers=0
log /tmp/run.json
sets=$(num /tmp/run.json frame_sets); d0=$(num /tmp/run.json drops cam0)
p50=$(num /tmp/run.json latency_ms_p50); p99=$(num /tmp/run.json latency_ms_p99)
if [ "$status" = 0 ] && [ "${sets:-0}" = 50 ] && no_panic /tmp/run.err; then
    pass "run: $sets frame sets on the vivid devices, cam0 drops $d0, latency p50 $p50 ms p99 $p99 ms (TCG)"
else
    tail -5 /tmp/run.err
    fail "run: status $status, frame sets $sets"
fi

# 4. Replay through the devices: a recording of the simulated rig (sim-loop-2cam.toml) is
# streamed into both instances' HDMI outputs with loopback on, captured back through
# capture::v4l2 and tracked live (vivid-loop-2cam.toml: the same calibration), then tracked
# again from the recording's files. --frame-log names each pose's frames by CRC-32, which
# identifies the recorded frame set behind a live pose (loopback repeats and skips frames).
# Here: the run worked and its poses came from the recording; whether they agree with the
# poses from the files is judged by tests/v4l2_vm.rs from the DATA lines.
FB=614400
$R record --rig /rigs/sim-loop-2cam.toml --out /tmp/rec --frames 34 --raw > /tmp/rec.out 2>&1
status=$?
# Both runs start from the background learned from the recording's empty room, kept fixed
# (the rigs' update_rate = 0): the same frame segments the same way in both.
$R segment --rig /tmp/rec/rig.toml --out /tmp/seg --frames 1 --save-background /tmp/bg \
    >> /tmp/rec.out 2>&1 || status=1
for c in 0 1; do
    mkdir -p /tmp/f$c
    for i in $(seq 0 33); do
        dd if=/tmp/rec/cam$c/frames.raw of=/tmp/f$c/$i bs=$FB skip=$i count=1 2>/dev/null
    done
    rm -f /tmp/rec/cam$c/frames.raw
done
for i in 0 1; do
    cap=/dev/video$((2 * i)); out=/dev/video$((2 * i + 1))
    v4l2-ctl -d $cap -i 3 > /dev/null && v4l2-ctl -d $out -o 1 > /dev/null &&
        v4l2-ctl -d $cap --set-dv-bt-timings index=0 > /dev/null &&
        v4l2-ctl -d $out --set-dv-bt-timings index=0 > /dev/null &&
        v4l2-ctl -d $cap -v width=640,height=480,pixelformat=YUYV &&
        v4l2-ctl -d $out -x width=640,height=480,pixelformat=YUYV &&
        v4l2-ctl -d $cap -c loop_video=1 -c osd_text_mode=2 || status=1
done
# The frame files of recorded frame set K, repeated N times: "held N K".
held() { j=0; while [ $j -lt "$1" ]; do printf ' /tmp/f%s/%s' "$3" "$2"; j=$((j + 1)); done; }
# Both outputs get one recorded frame set at a time together (each cat blocks until its
# output has taken the frames), so the streams stay within a few frames of each other: 5 s of
# the empty room (frames 0-9) to learn from, the first frame of the subject for 4 s (the
# initialisation takes ~2 s under TCG), then each frame for 20 output frames (333 ms: the
# live tracker under TCG takes 120-240 ms a frame set).
produce() {
    for n in $(seq 30); do
        cat $(for k in $(seq 0 9); do held 1 $k 0; done) >&3 &
        cat $(for k in $(seq 0 9); do held 1 $k 1; done) >&4
        wait
    done
    for k in $(seq 10 33); do
        hold=20; [ $k = 10 ] && hold=240
        cat $(held $hold $k 0) >&3 &
        cat $(held $hold $k 1) >&4
        wait
    done
}
rm -f /tmp/out0 /tmp/out1 && mkfifo /tmp/out0 /tmp/out1
v4l2-ctl -d /dev/video1 --stream-out-mmap --stream-from=/tmp/out0 > /tmp/out0.txt 2>&1 &
o0=$!
v4l2-ctl -d /dev/video3 --stream-out-mmap --stream-from=/tmp/out1 > /tmp/out1.txt 2>&1 &
o1=$!
produce 3> /tmp/out0 4> /tmp/out1 &
# Start tracking once both capture nodes show the recording, not vivid's test pattern.
empties=$(for k in $(seq 0 9); do crc32 /tmp/f0/$k; crc32 /tmp/f1/$k; done | cut -d' ' -f1)
looped=0
for try in $(seq 20); do
    sleep 0.5
    looped=1
    for cap in 0 2; do
        v4l2-ctl -d /dev/video$cap --stream-mmap --stream-count=1 --stream-to=/tmp/probe > /dev/null 2>&1
        echo "$empties" | grep -q "$(crc32 /tmp/probe | cut -d' ' -f1)" || looped=0
    done
    [ $looped = 1 ] && break
done
# The live run yields to the outputs (starved, they would show the test pattern instead).
$R run --rig /rigs/vivid-loop-2cam.toml --prior off --output jsonl:/tmp/live.jsonl \
    --load-background /tmp/bg --frame-log /tmp/live.csv --summary /tmp/live.json \
    > /tmp/live.out 2> /tmp/live.err &
rt=$!
renice -n 10 -p $rt > /dev/null
wait $o0 $o1
kill -INT $rt
wait $rt
live_status=$?
$R run --rig /tmp/rec/rig.toml --replay-speed max --prior off --output jsonl:/tmp/file.jsonl \
    --load-background /tmp/bg --frame-log /tmp/file.csv > /tmp/file.out 2> /tmp/file.err
file_status=$?
for f in live.csv live.jsonl file.csv file.jsonl; do sed "s/^/RIGTRACK-VM DATA $f /" /tmp/$f; done
log /tmp/live.json
# Live poses tracked from frames that are one recorded frame set on both cameras.
same=$(awk -F, 'NR == FNR { if (FNR > 1 && $3 != "Learning") set[$4 "," $5] = $1; next }
    FNR > 1 && $3 == "Tracked" && ($4 "," $5) in set { n++; seen[set[$4 "," $5]] = 1 }
    END { d = 0; for (k in seen) d++; print (n + 0) " " d }' /tmp/file.csv /tmp/live.csv)
n=${same% *}; distinct=${same#* }
tracked=$(grep -c ',Tracked,' /tmp/live.csv)
p50=$(num /tmp/live.json latency_ms_p50)
if [ "$status" = 0 ] && [ "$looped" = 1 ] && [ "$live_status" = 0 ] && [ "$file_status" = 0 ] &&
    no_panic /tmp/live.err && [ "${n:-0}" -ge 10 ] && [ "${distinct:-0}" -ge 6 ]; then
    pass "loopback: the recording streamed into both HDMI outputs and tracked live from the captures: $tracked tracked poses, $n of them from one recorded frame set on both cameras ($distinct distinct of the 24), latency p50 $p50 ms (TCG)"
else
    tail -5 /tmp/rec.out /tmp/live.err /tmp/file.err
    fail "loopback: record $status, loopback live $looped, live run $live_status, file run $file_status, $n poses from one recorded frame set ($distinct distinct)"
fi
# Back to the webcam inputs for the tests below.
for cap in 0 2; do v4l2-ctl -d /dev/video$cap -c loop_video=0 -i 0 > /dev/null; done

# 3c. A failing VIDIOC_QBUF at start-up: a clear error naming the device, no panic.
v4l2-ctl -d /dev/video0 -c inject_vidioc_qbuf_error=1
$R capture-check --rig $RIG --frames 10 --json > /tmp/qbuf0.json 2> /tmp/qbuf0.err
status=$?
log /tmp/qbuf0.err
if [ "$status" = 1 ] && no_panic /tmp/qbuf0.err && grep -q 'camera cam0: /dev/video0: ' /tmp/qbuf0.err; then
    pass "qbuf error at start: exit 1 with \"$(head -1 /tmp/qbuf0.err)\""
else
    fail "qbuf error at start: status $status, $(head -1 /tmp/qbuf0.err)"
fi

# 3d. A failing VIDIOC_QBUF while streaming: cam0 marked gone with the reason, cam1 goes on.
$R capture-check --rig $RIG --frames 60 --json > /tmp/qbuf.json 2> /tmp/qbuf.err &
pid=$!
sleep 2
v4l2-ctl -d /dev/video0 -c inject_vidioc_qbuf_error=1
wait $pid
status=$?
log /tmp/qbuf.json
g0=$(gone /tmp/qbuf.json cam0); f0=$(num /tmp/qbuf.json frames cam0); f1=$(num /tmp/qbuf.json frames cam1)
if [ "$status" = 0 ] && no_panic /tmp/qbuf.err && echo "$g0" | grep -q 'camera cam0: /dev/video0' &&
    [ "${f1:-0}" -ge 60 ] && [ "${f0:-0}" -gt 0 ]; then
    pass "qbuf error while streaming: cam0 gone after $f0 frames with $g0; cam1 went on ($f1 frames)"
else
    cat /tmp/qbuf.err
    fail "qbuf error while streaming: status $status, cam0 $g0 after $f0 frames, cam1 frames $f1"
fi

# 3e. cam1's device disconnects mid-run: it is marked gone, cam0 goes on.
$R capture-check --rig $RIG --frames 100 --json > /tmp/disc.json 2> /tmp/disc.err &
pid=$!
sleep 4
v4l2-ctl -d /dev/video2 -c disconnect=1
wait $pid
status=$?
log /tmp/disc.json
g1=$(gone /tmp/disc.json cam1); sets=$(num /tmp/disc.json frame_sets); f0=$(num /tmp/disc.json frames cam0)
f1=$(num /tmp/disc.json frames cam1)
if [ "$status" = 0 ] && no_panic /tmp/disc.err && [ -n "$g1" ] && [ "${sets:-0}" -ge 100 ] &&
    [ "${f1:-0}" -gt 0 ] && [ "${f0:-0}" -gt "${f1:-0}" ]; then
    pass "disconnect: cam1 gone after $f1 frames ($g1); cam0 went on to $f0 frames, $sets frame sets"
else
    cat /tmp/disc.err
    fail "disconnect: status $status, cam1 $g1 after $f1 frames, cam0 $f0 frames, sets $sets"
fi
