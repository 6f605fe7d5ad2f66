"""A VMC Marionette for the tests: python-osc (PyPI), not rigtrack's code, decodes what arrives.

Binds a UDP port on 127.0.0.1 (the OS picks a free one), prints it on the first line, then
prints one JSON object per datagram: the bundle's messages by address ("ok", "t", "root" and
"bones", name -> [px, py, pz, qx, qy, qz, qw]). Stops after IDLE seconds without a datagram once
one has arrived, or after LIMIT seconds in all.

usage: python vmc_receiver.py [IDLE] [LIMIT]
"""
import json
import socket
import sys
import time

from pythonosc.osc_packet import OscPacket

idle = float(sys.argv[1]) if len(sys.argv) > 1 else 2.0
limit = float(sys.argv[2]) if len(sys.argv) > 2 else 120.0
sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
sock.bind(("127.0.0.1", 0))
sock.settimeout(0.2)
print(sock.getsockname()[1], flush=True)
start = time.monotonic()
last = None
while time.monotonic() - start < limit:
    if last is not None and time.monotonic() - last > idle:
        break
    try:
        dgram, _ = sock.recvfrom(65536)
    except socket.timeout:
        continue
    last = time.monotonic()
    packet = OscPacket(dgram)
    out = {"bundle": dgram.startswith(b"#bundle"), "bones": {}}
    for timed in packet.messages:
        m = timed.message
        if m.address == "/VMC/Ext/OK":
            out["ok"] = list(m.params)
        elif m.address == "/VMC/Ext/T":
            out["t"] = m.params[0]
        elif m.address == "/VMC/Ext/Root/Pos":
            out["root"] = [m.params[0]] + list(m.params[1:])
        elif m.address == "/VMC/Ext/Bone/Pos":
            out["bones"][m.params[0]] = list(m.params[1:])
        else:
            out.setdefault("other", []).append(m.address)
    print(json.dumps(out), flush=True)
