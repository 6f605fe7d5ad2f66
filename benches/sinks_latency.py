"""Latency with one output against three at once (serial pose link on a pty, VMC over UDP,
ROS 2 over DDS), in one sitting, alternating the two setups so the machine's drift hits both.

The latency is the run summary's (`--summary`): from a frame set's last frame arriving to its
pose bytes written by the first output's thread, which is the serial link in both setups. The
pty's other end and a UDP socket for VMC are drained here; ROS 2 gets a cyclonedds subscriber
when the package is importable (else DDS publishes to nobody, which costs less).

usage: python benches/sinks_latency.py [RIGTRACK] [ROUNDS] [FRAMES]
"""
import json
import os
import pty
import socket
import statistics
import subprocess
import sys
import tempfile
import threading

rigtrack = sys.argv[1] if len(sys.argv) > 1 else "target/release/rigtrack"
rounds = int(sys.argv[2]) if len(sys.argv) > 2 else 4
frames = sys.argv[3] if len(sys.argv) > 3 else "600"


def drain_fd(fd, stop):
    while not stop.is_set():
        try:
            os.read(fd, 65536)
        except OSError:
            return


def drain_udp(sock, stop):
    sock.settimeout(0.2)
    while not stop.is_set():
        try:
            sock.recv(65536)
        except (socket.timeout, OSError):
            pass


def run(outputs, summary):
    cmd = [rigtrack, "run", "--frames", frames, "--summary", summary]
    for o in outputs:
        cmd += ["--output", o]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   env=dict(os.environ, ROS_DOMAIN_ID="77"))
    with open(summary) as f:
        s = json.load(f)
    return s["latency_ms_p50"], s["latency_ms_p99"]


stop = threading.Event()
master, slave = pty.openpty()
threading.Thread(target=drain_fd, args=(master, stop), daemon=True).start()
udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
udp.bind(("127.0.0.1", 0))
threading.Thread(target=drain_udp, args=(udp, stop), daemon=True).start()
subscriber = None
try:
    import cyclonedds  # noqa: F401
    here = os.path.dirname(os.path.abspath(__file__))
    subscriber = subprocess.Popen(
        [sys.executable, os.path.join(here, "..", "tests", "ros2_receiver.py"), "77",
         "/bench", "600", "3600"], stdout=subprocess.DEVNULL)
except ImportError:
    pass
serial = "serial:%s@921600" % os.ttyname(slave)
one = [serial]
three = [serial, "vmc:127.0.0.1:%d" % udp.getsockname()[1], "ros2:/bench"]
results = {"one": [], "three": []}
with tempfile.TemporaryDirectory() as d:
    summary = os.path.join(d, "summary.json")
    for r in range(rounds):
        for name, outputs in (("one", one), ("three", three)):
            results[name].append(run(outputs, summary))
            print(name, r, results[name][-1], flush=True)
stop.set()
if subscriber:
    subscriber.kill()
for name in ("one", "three"):
    p50 = [x[0] for x in results[name]]
    p99 = [x[1] for x in results[name]]
    print("%-5s p50 median %.3f ms (runs %s), p99 median %.3f ms (runs %s)" % (
        name, statistics.median(p50), p50, statistics.median(p99), p99))
print("ros2 subscriber:", "cyclonedds" if subscriber else "none")
