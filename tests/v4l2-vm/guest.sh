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

# 3a. The driver drops a quarter of cam0's buffers: the gaps are counted, capture goes on.
v4l2-ctl -d /dev/video0 -c percentage_of_dropped_buffers=25
$R capture-check --rig $RIG --frames 100 --json > /tmp/drop.json 2> /tmp/drop.err
status=$?
v4l2-ctl -d /dev/video0 -c percentage_of_dropped_buffers=0
log /tmp/drop.json
sets=$(num /tmp/drop.json frame_sets); d0=$(num /tmp/drop.json drops cam0); d1=$(num /tmp/drop.json drops cam1)
if [ "$status" = 0 ] && [ "${sets:-0}" -ge 100 ] && [ "${d0:-0}" -ge 10 ]; then
    pass "drops: $d0 of cam0's frames dropped by the driver and counted (cam1: $d1), $sets frame sets"
else
    cat /tmp/drop.err
    fail "drops: status $status, sets $sets, cam0 drops $d0 (expected >= 10 of ~100 at 25 %)"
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
