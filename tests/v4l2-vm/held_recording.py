"""In the current directory: records the loopback's recording with BINARY as `rec/`
(sim-loop-2cam, 34 frame sets of two 640x480 YUYV cameras, as guest.sh does) and its background
as `bg`, then rebuilds it as `held/`: the first frame of the subject (10) held 40 times, as the
vivid loopback holds it for 4 s, and every later one shown REPEAT times; writes the recorded
frame behind each new frame set to `order.txt`. Used by held_replay.sh and knee_proxy.sh.

    python3 held_recording.py BINARY REPEAT
"""
import os
import shutil
import subprocess
import sys

binary, repeat = sys.argv[1], int(sys.argv[2])
rig = os.path.join(os.path.dirname(os.path.abspath(__file__)), "rigs", "sim-loop-2cam.toml")
quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "check": True}
subprocess.run([binary, "record", "--rig", rig, "--out", "rec", "--frames", "34", "--raw"], **quiet)
subprocess.run([binary, "segment", "--rig", "rec/rig.toml", "--out", "seg", "--frames", "1",
                "--save-background", "bg"], **quiet)
frame_bytes = 640 * 480 * 2
order = list(range(10)) + [10] * 40 + [k for k in range(11, 34) for _ in range(repeat)]
with open("order.txt", "w") as f:
    f.write(" ".join(map(str, order)))
os.makedirs("held", exist_ok=True)
shutil.copy("rec/rig.toml", "held/")
for cam in (0, 1):
    os.makedirs(f"held/cam{cam}", exist_ok=True)
    # The index names each frame's image too (the replay checks it is there).
    for name in os.listdir(f"rec/cam{cam}"):
        if name.endswith(".png"):
            shutil.copy(f"rec/cam{cam}/{name}", f"held/cam{cam}/")
    raw = open(f"rec/cam{cam}/frames.raw", "rb").read()
    header = open(f"rec/cam{cam}/index.csv").readline()
    with open(f"held/cam{cam}/frames.raw", "wb") as f, open(f"held/cam{cam}/index.csv", "w") as g:
        g.write(header)
        for i, k in enumerate(order):
            f.write(raw[k * frame_bytes:(k + 1) * frame_bytes])
            g.write(f"{i},{1000000 + round(i * 16683.3)},{frame_bytes},0,{k:06d}.png\n")
