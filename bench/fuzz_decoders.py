"""Fuzz every stream decoder (hil.stream_decoders finds them): feed each one --inputs chunks made from
its valid frames, mangled (bits flipped, bytes set to awkward values, cut, spliced, repeated) and mixed
with random bytes, and check after every chunk that it did not raise and held at most MAX_PENDING
bytes, and at the end that every byte is a frame, dropped or pending. Prints per decoder: inputs,
bytes, frames, dropped bytes, the most it held pending, exceptions (must be 0) and the time.
Exit status 1 on any exception or broken invariant.

    nice python bench/fuzz_decoders.py --inputs 1000000 [--seed 1] [--only XbusDecoder]
"""

from __future__ import annotations

import argparse
import itertools
import random
import sys
import time
import traceback
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from core.protocols import encoder_board as eb
from core.protocols import scip2, stargazer, xbus
from core.protocols.stream import StreamDecoder
from firmware_emulators import kinect_wire
from hil.stream_decoders import every_stream_decoder

# Bytes that have a meaning somewhere: sync and preamble bytes, line ends, STX/ETX, the top of the SCIP
# alphabet, latin-1 digits that str.isdigit() takes, 0xFF as a length.
AWKWARD = bytes([0x00, 0x0A, 0x0D, 0x2F, 0x30, 0x3B, 0x6F, 0x70, 0x7E, 0x60, 0x7C, 0x7F, 0x80, 0xA5, 0x5A,
                 0xB2, 0xB9, 0xFA, 0xFE, 0xFF])


def _scan(start: int, n: int, stamp: int, nchars: int = 3) -> bytes:
    m = scip2.Measure("MD" if nchars == 3 else "MS", start, start + n - 1, 1, 0, 0)
    return scip2.encode_scan(m.command_line().echo, "99", stamp, np.arange(n) % 4000 + 20, nchars)


def _sample(seq: int) -> bytes:
    return eb.encode_sample(eb.Sample(seq, seq * 4000, 1, 0x21, 0xFF, (1000,) * 8, (3000,) * 8, (3,) * 8))


# Valid frames of each decoder; a decoder missing here is an error (so a new one is fuzzed too).
CORPUS: dict[str, Callable[[], list[bytes]]] = {
    "XbusDecoder": lambda: [xbus.encode(xbus.Mid.GOTO_CONFIG), xbus.encode(xbus.Mid.MTDATA, bytes(55)),
                            xbus.encode(xbus.Mid.MTDATA2, bytes(range(60))), xbus.encode_error(4),
                            xbus.encode(xbus.Mid.MTDATA2, bytes(range(256)) * 2)],  # extended length
    "FrameDecoder": lambda: [_sample(7), _sample(65535), eb.encode_identify(), eb.encode_set_rate(250),
                             eb.encode_reply(eb.Reply(eb.Type.SET_RATE, eb.Status.OK))],
    "CommandDecoder": lambda: [b"QT\n", b"BM\n", b"MD0000108001000\n", b"GS0540054000;tag\n", b"SCIP2.0\r",
                               b"PP\n", b"%ST\n", b"TM1\n"],
    "ReplyDecoder": lambda: [_scan(0, 1081, 123456), _scan(100, 12, (1 << 24) - 1), _scan(5, 40, 99, 2),
                             scip2.encode_reply(b"QT", "00"), scip2.encode_reply(b"MD0000108001000", "00"),
                             scip2.encode_info(b"PP", [("DMIN", "23"), ("AMAX", "1080"), ("SCAN", "2400")]),
                             scip2.encode_reply(b"TM1", "00", [scip2.encode_int(5, 4)])],
    "StarGazerDecoder": lambda: [stargazer.Pose(594, -12.5, 10.25, -3.5, 190.0).encode(),
                                 stargazer.DEAD_ZONE.encode(), stargazer.read("MarkType"),
                                 stargazer.Message("$", "MarkHeight", ("2500",)).encode(),
                                 stargazer.PARAMETER_UPDATE.encode()],
    "ModeDecoder": lambda: [kinect_wire.encode_mode(kinect_wire.Mode(320, 240, 30)),
                            kinect_wire.encode_mode(kinect_wire.Mode(640, 480, 30))],
}


def mangle(rng: random.Random, frame: bytes, corpus: list[bytes]) -> bytes:
    b = bytearray(frame)
    how = rng.randrange(8)
    at = rng.randrange(len(b) + 1)
    if how == 0 and b:  # flip a bit
        b[min(at, len(b) - 1)] ^= 1 << rng.randrange(8)
    elif how == 1 and b:  # an awkward byte
        b[min(at, len(b) - 1)] = AWKWARD[rng.randrange(len(AWKWARD))]
    elif how == 2:  # cut
        del b[at:]
    elif how == 3:  # a run of one byte, as a stuck line gives
        b[at:at] = bytes([AWKWARD[rng.randrange(len(AWKWARD))]]) * rng.randrange(1, 400)
    elif how == 4:  # the head of one frame, the tail of another
        other = corpus[rng.randrange(len(corpus))]
        b = b[:at] + other[rng.randrange(len(other) + 1):]
    elif how == 5:  # random bytes inserted
        b[at:at] = rng.randbytes(rng.randrange(1, 16))
    elif how == 6:  # a byte lost
        del b[at:at + 1]
    else:  # the same frame twice, the second damaged
        b += mangle(rng, frame, corpus)
    return bytes(b)


def inputs(rng: random.Random, corpus: list[bytes]) -> Iterator[bytes]:
    while True:
        r = rng.random()
        frame = corpus[rng.randrange(len(corpus))]
        if r < 0.3:
            yield frame
        elif r < 0.8:
            yield mangle(rng, frame, corpus)
        elif r < 0.95:
            yield rng.randbytes(rng.randrange(65))
        else:  # a frame in two reads
            cut = rng.randrange(len(frame) + 1)
            yield frame[:cut]
            yield frame[cut:]


def fuzz(cls: type[StreamDecoder[Any]], n: int, seed: int) -> dict[str, Any]:
    rng = random.Random(seed)
    corpus = CORPUS[cls.__name__]()
    d = cls()
    fed = frames = max_pending = errors = broken = 0
    first: str | None = None
    t0 = time.perf_counter()
    for data in itertools.islice(inputs(rng, corpus), n):
        fed += 1
        try:
            frames += len(d.feed(data))
        except Exception:  # the property under test: any exception is a defect, counted and shown
            errors += 1
            first = first or f"{data!r}\n{traceback.format_exc()}"
            d = cls()
        max_pending = max(max_pending, d.pending)
        broken += d.pending > cls.MAX_PENDING
    s = d.stats
    broken += s.frame_bytes + s.dropped_bytes + d.pending != s.bytes_in
    return {"name": cls.__name__, "inputs": fed, "bytes": s.bytes_in, "frames": frames,
            "dropped": s.dropped_bytes, "max_pending": max_pending, "bound": cls.MAX_PENDING,
            "exceptions": errors, "broken": broken, "seconds": time.perf_counter() - t0, "first": first}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--inputs", type=int, default=100_000, help="chunks fed to each decoder")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--only", help="one decoder, by class name")
    args = ap.parse_args()
    decoders = [c for c in every_stream_decoder() if args.only in (None, c.__name__)]
    missing = [c.__name__ for c in decoders if c.__name__ not in CORPUS]
    if missing or not decoders:
        print(f"fuzz_decoders: no corpus for {', '.join(missing) or args.only}", file=sys.stderr)
        return 2
    print(f"{'decoder':18} {'inputs':>9} {'bytes':>12} {'frames':>9} {'dropped':>11} {'max pending':>12} "
          f"{'(bound)':>8} {'exceptions':>10} {'broken':>6} {'seconds':>8}")
    bad = 0
    for cls in decoders:
        r = fuzz(cls, args.inputs, args.seed)
        print(f"{r['name']:18} {r['inputs']:9d} {r['bytes']:12d} {r['frames']:9d} {r['dropped']:11d} "
              f"{r['max_pending']:12d} {r['bound']:8d} {r['exceptions']:10d} {r['broken']:6d} "
              f"{r['seconds']:8.1f}", flush=True)
        if r["first"]:
            print(f"  first exception, after input:\n{r['first']}")
        bad += r["exceptions"] + r["broken"]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
