"""Benchmarks of the virtual CAN bus and of the core's drive client (prints figures; not a test).

1. Hub: 4 client processes each offer frames at a fixed rate and receive everyone else's; prints frames/s
   on the bus, deliveries/s, losses and the latency sender -> receiver (median, p99), split into the hub's
   own part (arrival -> relay, from its recorder) and the rest (TCP + python-can on both ends). Run at the
   modelled 1 Mbit/s (bus queueing is real) and with the bus model effectively unlimited (1 Gbit/s).
2. Core: time from the control decision (the call of DifferentialDrives.cycle) to the RPDOs and the SYNC
   arriving at the hub, with the two drives emulated in another process.

`--burst`: only the burst figures of docs/can.md (4 python-can clients x 2000 8-byte frames/s = 8000
frames/s offered to the 1 Mbit/s bus model, which that nearly fills: frames queue, none may be lost).

Wall-clock reads here are measurements, which is what a benchmark is for.
"""

from __future__ import annotations

import argparse
import json
import select
import socket
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

import can  # noqa: E402
import canopen  # noqa: E402

from core import description  # noqa: E402
from core.drives import DifferentialDrives, WheelGeometry  # noqa: E402
from firmware_emulators.cia402 import EDS_PATH  # noqa: E402
from hil.canbus.hub import CanHub, Fate, MemoryRecorder, bus_config  # noqa: E402

CLIENT = r"""
import json, struct, sys, time, threading, logging, can
logging.getLogger("can.interfaces.socketcand.socketcand").setLevel(logging.ERROR)
port, me, n, rate, start, peers, size = (int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]),
                                         float(sys.argv[4]), float(sys.argv[5]), int(sys.argv[6]),
                                         int(sys.argv[7]))
bus = can.Bus(interface="socketcand", host="127.0.0.1", port=port, channel="can0", tcp_tune=True)
lat, got = [], 0
def receive():
    global got
    want = n * peers
    end = start + n / rate + 10
    while got < want and time.monotonic() < end:
        m = bus.recv(0.2)
        if m is not None:
            lat.append(time.monotonic_ns() // 1000 % 2**32 - struct.unpack("<I", bytes(m.data[:4]))[0])
            got += 1
rx = threading.Thread(target=receive)
rx.start()
while time.monotonic() < start:
    time.sleep(0.001)
for i in range(n):
    due = start + i / rate
    while time.monotonic() < due:
        time.sleep(0.0002)
    stamp = time.monotonic_ns() // 1000 % 2**32
    data = struct.pack("<I", stamp).ljust(size, b"\0")
    bus.send(can.Message(arbitration_id=0x100 + me, data=data, is_extended_id=False))
rx.join()
print(json.dumps({"got": got, "lat_us": [x % 2**32 for x in lat]}))
bus.shutdown()
"""


def pct(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(q * len(s)))]


class PlainRelay:
    """Baseline: the least a socketcand-protocol relay can do (handshake, then forward every `< send >`
    as a `< frame >` to the others), with no bus model, recording or faults."""

    def __init__(self) -> None:
        self.listener = socket.create_server(("127.0.0.1", 0))
        self.port = self.listener.getsockname()[1]
        self.clients: list[socket.socket] = []
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.serve, daemon=True)
        self.thread.start()

    def serve(self) -> None:
        bufs: dict[socket.socket, bytes] = {}
        while not self.stop.is_set():
            ready, _, _ = select.select([self.listener, *self.clients], [], [], 0.05)
            for s in ready:
                if s is self.listener:
                    c, _ = self.listener.accept()
                    c.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                    c.sendall(b"< hi >")
                    self.clients.append(c)
                    bufs[c] = b""
                    continue
                data = s.recv(65536)
                if not data:
                    self.clients.remove(s)
                    continue
                buf = bufs[s] + data
                out = []
                while b">" in buf:
                    msg, buf = buf.split(b">", 1)
                    body = msg[msg.find(b"<") + 1:].strip().decode()
                    if body.startswith("open") or body == "rawmode":
                        s.sendall(b"< ok >")
                    elif body.startswith("send "):
                        parts = body.split()
                        data = "".join(f"{int(b, 16):02x}" for b in parts[3:])
                        out.append(f"< frame {parts[1]} {time.monotonic():.6f} {data} >")
                bufs[s] = buf
                if out:
                    payload = "".join(out).encode()
                    for c in self.clients:
                        if c is not s:
                            c.sendall(payload)

    def close(self) -> None:
        self.stop.set()
        self.thread.join()
        for c in self.clients:
            c.close()
        self.listener.close()


def run_clients(port: int, rate_per_client: float, seconds: float, clients: int,
                size: int = 4) -> tuple[list[int], int]:
    n = int(rate_per_client * seconds)
    start = time.monotonic() + 1.5
    procs = [subprocess.Popen([sys.executable, "-c", CLIENT, str(port), str(i), str(n),
                               str(rate_per_client), str(start), str(clients - 1), str(size)],
                              stdout=subprocess.PIPE, text=True) for i in range(clients)]
    results = [json.loads(p.communicate(timeout=seconds + 30)[0]) for p in procs]
    lost = clients * (clients - 1) * n - sum(r["got"] for r in results)
    return [x for r in results for x in r["lat_us"]], lost


def bench_baseline(rate_per_client: float, seconds: float, clients: int = 4) -> float:
    relay = PlainRelay()
    time.sleep(0.1)
    try:
        lat, lost = run_clients(relay.port, rate_per_client, seconds, clients)
    finally:
        relay.close()
    print(f"baseline plain relay, {clients} clients, offered {clients * rate_per_client:.0f} frames/s: "
          f"lost {lost}, latency median {statistics.median(lat):.0f} us, p99 {pct(lat, 0.99):.0f} us")
    return pct(lat, 0.99)


def bench_hub(bitrate: int, rate_per_client: float, seconds: float, clients: int = 4, size: int = 4) -> None:
    with CanHub(bitrate=bitrate) as hub:
        rec = MemoryRecorder()
        hub.add_recorder(rec)
        lat, lost = run_clients(hub.port, rate_per_client, seconds, clients, size)
    relayed = [f for f in rec.frames if f.fate is Fate.RELAYED]
    span = relayed[-1].start - relayed[0].start
    hub_part = [(f.start - f.arrival) * 1e6 for f in relayed]
    offered = clients * rate_per_client
    sent = clients * int(rate_per_client * seconds)
    busy = sum(f.end - f.start for f in relayed) / span
    print(f"hub, {clients} clients, bus model {bitrate / 1e6:g} Mbit/s, offered {offered:.0f} frames/s "
          f"({size}-byte frames) for {seconds:g} s:")
    print(f"  frames offered {sent}, on the bus {len(relayed)}, deliveries {sent * (clients - 1) - lost} of "
          f"{sent * (clients - 1)}; bus load {busy:.0%}")
    print(f"  relayed {len(relayed) / span:.0f} frames/s on the bus, "
          f"{len(relayed) * (clients - 1) / span:.0f} deliveries/s, lost {lost}, "
          f"most frames waiting for the bus {hub.stats.max_queue}, "
          f"clients disconnected {hub.stats.disconnected}")
    print(f"  latency sender->receiver: median {statistics.median(lat):.0f} us, p99 {pct(lat, 0.99):.0f} us; "
          f"in the hub (arrival->relay, bus queueing included): median {statistics.median(hub_part):.0f} us, "
          f"p99 {pct(hub_part, 0.99):.0f} us")


RAW_CLIENT = r"""
import socket, sys, time, threading
port, me, n, start, peers = (int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4]),
                             int(sys.argv[5]))
s = socket.create_connection(("127.0.0.1", port))
s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
s.recv(64); s.sendall(b"< open can0 >"); s.recv(64); s.sendall(b"< rawmode >"); s.recv(64)
got = 0
def receive():
    global got
    want = n * peers
    while got < want:
        data = s.recv(1 << 16)
        if not data:
            break
        got += data.count(b">")  # one per frame; "< frame " may be split between reads
rx = threading.Thread(target=receive, daemon=True)
rx.start()
block = b"".join(b"< send %03X 2 %x %x >" % (0x100 + me, i & 0xFF, i >> 8 & 0xFF) for i in range(n))
while time.monotonic() < start:
    time.sleep(0.001)
s.sendall(block)
rx.join(60)
print(got, time.monotonic() - start)
"""


def bench_capacity(bitrate: int, per_client: int, clients: int = 4) -> None:
    """The hub's own ceiling: clients that blast pre-formatted frames and only count what they get."""
    with CanHub(bitrate=bitrate) as hub:
        start = time.monotonic() + 1.0
        procs = [subprocess.Popen([sys.executable, "-c", RAW_CLIENT, str(hub.port), str(i), str(per_client),
                                   str(start), str(clients - 1)], stdout=subprocess.PIPE, text=True)
                 for i in range(clients)]
        outs = [p.communicate(timeout=120)[0].split() for p in procs]
        relayed = hub.stats.relayed
    took = max(float(o[1]) for o in outs)
    lost = clients * (clients - 1) * per_client - sum(int(o[0]) for o in outs)
    print(f"hub capacity, {clients} raw-socket clients x {per_client} 2-byte frames at once, bus model "
          f"{bitrate / 1e6:g} Mbit/s: {relayed / took:.0f} frames/s relayed "
          f"({relayed * (clients - 1) / took:.0f} deliveries/s), lost {lost}")


def bench_core(cycles: int, period: float) -> None:
    from can_rig import hub_with_drives

    with hub_with_drives("1,2") as hub:
        network = canopen.Network(can.Bus(**bus_config(hub.port)))
        network.connect()
        drives = DifferentialDrives(network, EDS_PATH, WheelGeometry.from_description(description.load()))
        drives.start(0.0)
        rec = MemoryRecorder()
        hub.add_recorder(rec)
        decisions = []
        for k in range(cycles):
            decisions.append(hub.now())
            drives.cycle(k * period, 0.5, 0.1)
            time.sleep(period)
        drives.stop()
        time.sleep(0.1)
        drives.close()
    syncs = [f.arrival for f in rec.frames if f.can_id == 0x080]
    rpdo = {0x201: [f.arrival for f in rec.frames if f.can_id == 0x201],
            0x202: [f.arrival for f in rec.frames if f.can_id == 0x202]}
    to_sync = [(s - d) * 1e6 for s, d in zip(syncs, decisions, strict=False)]
    to_rpdo1 = [(s - d) * 1e6 for s, d in zip(rpdo[0x201], decisions, strict=False)]
    print(f"core, {cycles} control cycles at {1 / period:.0f} Hz (two drives emulated in another process):")
    print(f"  decision -> RPDO of drive 1 at the hub: median {statistics.median(to_rpdo1):.0f} us, "
          f"p99 {pct(to_rpdo1, 0.99):.0f} us")
    print(f"  decision -> SYNC (after both RPDOs) at the hub: median {statistics.median(to_sync):.0f} us, "
          f"p99 {pct(to_sync, 0.99):.0f} us")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=3.0)
    p.add_argument("--cycles", type=int, default=300)
    p.add_argument("--burst", action="store_true",
                   help="only the burst: 4 python-can clients x 2000 8-byte frames/s at 1 Mbit/s (the bus "
                        "is nearly full: frames queue, none may be lost)")
    args = p.parse_args()
    if args.burst:
        bench_hub(1_000_000, 2000, args.seconds, size=8)
        return
    bench_capacity(1_000_000, 20_000)
    bench_capacity(1_000_000_000, 20_000)
    for rate in (250, 2500):  # per client: 1000 and 10 000 frames/s in all
        bench_baseline(rate, args.seconds)
        bench_hub(1_000_000, rate, args.seconds)
        bench_hub(1_000_000_000, rate, args.seconds)
    bench_core(args.cycles, 0.01)


if __name__ == "__main__":
    main()
