"""`lead-hil emulate laser`: a UTM-30LX on a pty (USB) or a TCP port (UTM-30LX-EW), standing still
in the paper's test room (hil.scene2d.paper_arena)."""

from __future__ import annotations

import argparse
import math

import numpy as np

from firmware_emulators.utm30lx import UTM_30LX, Utm30lx
from hil import arguments
from hil.devices import laser as device
from hil.emulate import serve_serial_on_pty, serve_serial_on_tcp
from hil.ports.tcp import DEFAULT_PORT
from hil.scene2d import paper_arena

DEVICE = device.NAME
HELP = "Hokuyo UTM-30LX (SCIP 2.0) on a pty, or on TCP like the UTM-30LX-EW"


def add_arguments(p: argparse.ArgumentParser) -> None:
    where = p.add_mutually_exclusive_group()
    where.add_argument("--link", type=arguments.link_path,
                       help="also make this symlink to the pty (e.g. /tmp/ttyACM-laser)")
    where.add_argument("--tcp", type=arguments.tcp_address, metavar="HOST:PORT", nargs="?",
                       const=("127.0.0.1", DEFAULT_PORT),
                       help=f"listen on TCP instead of a pty (default 127.0.0.1:{DEFAULT_PORT}; "
                            "port 0 = any free one)")
    p.add_argument("--pose", type=arguments.pose, nargs=3, default=[1.0, 1.5, 90.0],
                   metavar=("X", "Y", "HEADING_DEG"),
                   help="the laser's pose in the room (m, m, deg)")
    p.add_argument("--seed", type=arguments.seed, default=0, help="seed of the range noise")


def run(args: argparse.Namespace) -> int:
    spec = UTM_30LX
    angles = (np.arange(spec.amin, spec.amax + 1, dtype=np.float64) - spec.afrt) * (2 * math.pi / spec.ares)
    x, y, heading = args.pose
    ranges = paper_arena().ranges(x, y, math.radians(heading), angles)
    device = Utm30lx(spec, seed=args.seed)
    if args.tcp is not None:
        host, port = args.tcp
        return serve_serial_on_tcp(device, lambda t: ranges, host, port, name="UTM-30LX")
    return serve_serial_on_pty(device, lambda t: ranges, args.link, name="UTM-30LX")
