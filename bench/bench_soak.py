"""Soak: a long real-time walk with the core (`lead-hil run walk --realtime`, the command a user runs),
watched from outside.

Sampled every --interval s of wall time: the resident memory (VmRSS) of the rig's process, the core's and
the recorder's. Printed per process: RSS once the scenario has run --settle s (from the core's first
cycle: the recorder's first chunks allocate zstd's buffers, caches fill) and at the end,
the growth (the least RSS of the scenario's last third minus that of its first: the recorder's process
fills and empties a 4 MiB chunk buffer, which is not growth) and the least-squares slope (MB per hour).
From the recording, per device that stamps its own samples (the encoder board, the master clock of the
core's time base; the laser's SCIP timer): the offset between the rig's clock (the sample's recorded
time) and the device's timestamp, its spread (max - min) over the run and its drift (slope). From the
run's own output: how far the rig's loop fell behind the wall clock (printed, not bounded: it is the
machine's load as much as the rig's). The run's exit status is printed; the bench fails (exit 1) if it
is not 0 or a bound is exceeded.

    nice bench/bench_soak.py --minutes 30     # issue 16's soak: growth <= 20 MB per process
    nice bench/bench_soak.py --minutes 4      # a shorter one (bounds scaled to its length)
"""

from __future__ import annotations

import argparse
import base64
import json
import re
import select
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mcap.reader import make_reader

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from core.protocols import encoder_board, scip2
from hil.child_env import checkout_env

GROWTH_30MIN = 20.0  # MB per process over 30 min (issue 16)
GROWTH_FLOOR = 3.0  # MB: the least bound, for a short run (arenas and the recorder's chunk buffer come and
# go a few MB at a time: the recorder +1.1 / +1.6 MB in two 30 s runs, -0.2 MB over 4 min)
OFFSET_SPREAD = 0.002  # s: a device's rig-minus-device offset may move by its line time and tick, no more
ROLES = {"core": " core --config ", "recorder": "hil.recording.process"}  # in their command lines


@dataclass
class Memory:
    t: list[float] = field(default_factory=list)  # s of wall time since the run started
    rss: list[float] = field(default_factory=list)  # MB


def rss_mb(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except (FileNotFoundError, ProcessLookupError):
        return None
    return None


def children(pid: int) -> dict[str, int]:
    """The rig's core and recorder processes by role."""
    out = {}
    try:
        kids = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    except FileNotFoundError:
        return out
    for kid in kids:
        try:
            cmd = Path(f"/proc/{kid}/cmdline").read_bytes().replace(b"\0", b" ").decode() + " "
        except FileNotFoundError:
            continue
        for role, mark in ROLES.items():
            if mark in cmd:
                out[role] = int(kid)
    return out


def device_times(path: Path, port: str) -> tuple[np.ndarray, np.ndarray]:
    """(recorded time, device timestamp) in s for each sample `port` sent, from its bytes."""
    rig, dev = [], []
    encoders = port == "encoders"
    decoder = encoder_board.FrameDecoder() if encoders else scip2.ReplyDecoder()
    with path.open("rb") as f:
        for _, _, message in make_reader(f).iter_messages(topics=[f"/serial/{port}/device_to_host"]):
            t = message.log_time / 1e9
            for frame in decoder.feed(base64.b64decode(json.loads(message.data)["data"])):
                if encoders and frame.type == encoder_board.Type.SAMPLE:
                    rig.append(t)
                    dev.append(encoder_board.decode_sample(frame.payload).timestamp_us * 1e-6)
                elif not encoders and isinstance(frame, scip2.Scan):
                    rig.append(t)
                    dev.append(frame.timestamp_ms * 1e-3)
    modulus = 2**32 * 1e-6 if encoders else scip2.TIMESTAMP_MODULUS * 1e-3
    dev_a = np.asarray(dev)
    wraps = np.concatenate([[0], np.cumsum(np.diff(dev_a) < -modulus / 2)])  # the counter rolled over
    return np.asarray(rig), dev_a + wraps * modulus


def slope(t: list[float] | np.ndarray, y: list[float] | np.ndarray) -> float:
    return float(np.polyfit(np.asarray(t), np.asarray(y), 1)[0]) if len(t) >= 2 else 0.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--minutes", type=float, default=30.0, help="of world (= wall) time, the scenario's")
    ap.add_argument("--interval", type=float, default=5.0, help="s between memory samples")
    ap.add_argument("--settle", type=float, default=10.0,
                    help="s of the scenario before memory counts (its buffers and caches fill)")
    ap.add_argument("--out", type=Path, default=None, help="directory for the recording (default: temporary)")
    ap.add_argument("--keep", action="store_true", help="keep the recording (default: removed)")
    args = ap.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="bench-soak-"))
    argv = [sys.executable, "-m", "hil.cli", "run", "walk", "--realtime", "--force",
            "--duration", str(args.minutes * 60), "--out", str(out)]
    print("$ " + " ".join(argv[2:]), flush=True)
    wall0 = time.monotonic()
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, text=True, env=checkout_env())
    assert proc.stdout is not None
    mem: dict[str, Memory] = {"rig": Memory(), "core": Memory(), "recorder": Memory()}
    lines: list[str] = []
    cycling_at: float | None = None
    next_sample = 0.0
    while True:
        now = time.monotonic() - wall0
        if now >= next_sample:
            next_sample = now + args.interval
            for role, pid in {"rig": proc.pid, **children(proc.pid)}.items():
                if (mb := rss_mb(pid)) is not None:
                    mem[role].t.append(now)
                    mem[role].rss.append(mb)
        if select.select([proc.stdout], [], [], 0.2)[0]:
            line = proc.stdout.readline()
            if not line:
                break
            lines.append(line)
            if cycling_at is None and line.startswith("core: cycling"):
                cycling_at = time.monotonic() - wall0
                next_sample = 0.0  # a sample at the scenario's start
    status = proc.wait()
    wall = time.monotonic() - wall0
    print(f"run: exit status {status}, {wall:.0f} s of wall time; scenario from {cycling_at} s", flush=True)
    scale = args.minutes / 30.0
    bound = max(GROWTH_30MIN * scale, GROWTH_FLOOR)
    ok = status == 0
    start = (cycling_at or 0.0) + args.settle
    end = (cycling_at or 0.0) + args.minutes * 60  # the scenario's end on the wall: the rig's close after it
    print(f"memory (VmRSS, MB; growth bound {bound:.1f} MB: {GROWTH_30MIN:g} MB x {args.minutes:g}/30 min, "
          f"at least {GROWTH_FLOOR:g}):")
    for role, m in mem.items():
        idx = [i for i, t in enumerate(m.t) if start <= t <= end]
        if len(idx) < 3:
            print(f"  {role}: too few samples ({len(idx)})")
            ok = False
            continue
        t = [m.t[i] for i in idx]
        rss = [m.rss[i] for i in idx]
        third = len(rss) // 3
        growth = min(rss[-third:]) - min(rss[:third])
        per_hour = slope(t, rss) * 3600
        ok &= growth <= bound
        print(f"  {role}: {rss[0]:.1f} -> {rss[-1]:.1f} (max {max(rss):.1f}), growth {growth:+.1f}, "
              f"slope {per_hour:+.1f} MB/h over {t[-1] - t[0]:.0f} s")
    mcap = out / "walk-seed0.mcap"
    print(f"clock offsets, rig time - device timestamp (bound: spread <= {OFFSET_SPREAD * 1e3:g} ms):")
    for port in ("encoders", "laser"):
        rig_t, dev_t = device_times(mcap, port)
        if len(rig_t) < 2:
            print(f"  {port}: no samples")
            ok = False
            continue
        off = rig_t - dev_t
        spread = float(off.max() - off.min())
        ok &= spread <= OFFSET_SPREAD
        print(f"  {port}: {len(off)} samples, offset {off[0] * 1e3:.3f} ms at the first, spread "
              f"{spread * 1e3:.3f} ms, drift {slope(rig_t, off) * 3.6e6:+.3f} ms/h")
    late = next((ln.strip() for ln in lines if ln.startswith("real time:")), "real time: (not printed)")
    print(late)
    if m := re.search(r"fell at most ([\d.]+) ms", late):
        print(f"  the rig's clock behind the wall: at most {m.group(1)} ms")
    if not args.keep and args.out is None:
        for p in out.iterdir():
            p.unlink()
        out.rmdir()
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
