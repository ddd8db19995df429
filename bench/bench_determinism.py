"""Are seeded lockstep runs with the core reproducible? N consecutive `lead-hil run walk --seed S
--duration D` runs (the production core as its own process, every device emulated), each recording read
back: a digest per topic (every message's log time and bytes), and per topic whether all runs agree and,
where not, the first message that differs.

Topics that carry wall-clock measurements (how long the start-up took, the rig's profile) differ by
nature; they are listed as such and do not count. Every other topic (devices, CAN, the core's telemetry,
truth) must agree: the exit status is 1 if one does not.

`--load` keeps one core busy with a spinning process meanwhile (a loaded machine must not change a
lockstep run). Usage: bench/bench_determinism.py [--runs 20] [--seed 0] [--duration 1] [--load]
"""

from __future__ import annotations

import argparse
import collections
import hashlib
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mcap.reader import make_reader

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT)]

from hil.child_env import checkout_env  # noqa: E402

# what a run measures of the wall clock, by topic: expected to differ
WALL_CLOCK = {"/rig/startup", "/rig/profile", "/rig/run"}

Messages = list[tuple[int, bytes]]


def run_once(out: Path, seed: int, duration: float) -> Path | str:
    """The recording, or why the run failed (its last lines)."""
    argv = [sys.executable, "-m", "hil.cli", "run", "walk", "--seed", str(seed), "--duration", str(duration),
            "--out", str(out)]
    done = subprocess.run(argv, capture_output=True, text=True, timeout=600, env=checkout_env(), cwd=ROOT)
    if done.returncode != 0:
        return f"exit status {done.returncode}: " + " | ".join((done.stdout + done.stderr).splitlines()[-4:])
    return out / f"walk-seed{seed}.mcap"


def topics(path: Path) -> dict[str, Messages]:
    out: dict[str, Messages] = {}
    with path.open("rb") as f:
        for _, channel, message in make_reader(f).iter_messages(log_time_order=True):
            out.setdefault(channel.topic, []).append((message.log_time, bytes(message.data)))
    return out


def digest(messages: Messages) -> str:
    h = hashlib.sha256()
    for t, data in messages:
        h.update(t.to_bytes(8, "little", signed=True))
        h.update(len(data).to_bytes(4, "little"))
        h.update(data)
    return h.hexdigest()[:16]


def first_difference(a: Messages, b: Messages) -> str:
    for i, (x, y) in enumerate(zip(a, b, strict=False)):
        if x != y:
            return (f"message {i}: t={x[0] * 1e-9:.6f} {x[1][:80]!r} vs t={y[0] * 1e-9:.6f} {y[1][:80]!r}")
    return f"{len(a)} vs {len(b)} messages"


def bus_order(messages: Messages) -> list[tuple[int, int]]:
    """A CAN topic's frames as (bus time, identifier): the order the bus put them in, data aside."""
    return [(t, json.loads(data)["arbitration_id"]) for t, data in messages]


def spinner() -> subprocess.Popen[bytes]:
    return subprocess.Popen([sys.executable, "-c", "while True: pass"])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--duration", type=float, default=1.0)
    ap.add_argument("--load", action="store_true", help="keep one core busy with a spinning process")
    args = ap.parse_args()
    load = spinner() if args.load else None
    runs: list[dict[str, Messages]] = []
    failures = 0
    t0 = time.monotonic()
    try:
        with tempfile.TemporaryDirectory(prefix="bench-determinism-") as tmp:
            for i in range(args.runs):
                started = time.monotonic()
                got = run_once(Path(tmp) / str(i), args.seed, args.duration)
                if isinstance(got, str):
                    failures += 1
                    print(f"run {i + 1}/{args.runs} FAILED ({time.monotonic() - started:.1f} s): {got}",
                          flush=True)
                    continue
                runs.append(topics(got))
                print(f"run {i + 1}/{args.runs}: {time.monotonic() - started:.1f} s", flush=True)
    finally:
        if load is not None:
            load.kill()
            load.wait()
    print(f"\n{args.runs} runs of walk, seed {args.seed}, {args.duration} s each"
          f"{', one core kept busy' if args.load else ''}: {time.monotonic() - t0:.0f} s; "
          f"{len(runs)} finished, {failures} failed")
    if not runs:
        return 1
    names = sorted(set().union(*runs))
    failed = 0
    for name in names:
        per_run = [r.get(name, []) for r in runs]
        digests = [digest(m) for m in per_run]
        if name in WALL_CLOCK:
            print(f"  {name:28} wall-clock measurements ({len(set(digests))} distinct: expected)")
            continue
        common, agreeing = collections.Counter(digests).most_common(1)[0]
        if agreeing == len(runs):
            print(f"  {name:28} all {len(runs)} agree  {len(per_run[0]):6} messages  {common}")
        else:
            failed += 1
            ref = digests.index(common)
            other = next(i for i, d in enumerate(digests) if d != common)
            print(f"  {name:28} DIFFER: {agreeing}/{len(runs)} as run {ref + 1}; run {other + 1}: "
                  f"{first_difference(per_run[ref], per_run[other])}")
        if name.startswith("/can/"):
            orders = collections.Counter(str(bus_order(m)) for m in per_run)
            print(f"  {'':28} (bus time, id) order: {orders.most_common(1)[0][1]}/{len(runs)} agree")
    print(f"{len(names) - failed - len(WALL_CLOCK & set(names))} topics agree, {failed} differ")
    return 1 if failed or failures else 0


if __name__ == "__main__":
    sys.exit(main())
